#!/bin/bash
# Submits a sweep as a SLURM job array of N shards plus one merge job that runs when every
# shard has succeeded. Run it from the repository root (or anywhere: paths are taken as
# given).
usage() {
  cat <<'EOF'
usage: submit.sh [--dry-run] [--shards I,J,…] SWEEP.toml OUTDIR N [-- SBATCH_OPTION…]

  Submits shards 0 … N−1 of SWEEP.toml as one job array (each task runs
  `vbisweep run SWEEP --shard I/N --out OUTDIR/shard-I`, resuming if it had started),
  then `vbisweep merge OUTDIR/shard-* --out OUTDIR/merged` as a job that depends on it.

  --dry-run        print the sbatch commands instead of running them
  --shards LIST    submit only these indices (e.g. --shards 1,3 after a failure), with a
                   merge job that depends on them
  -- OPTION…       passed to sbatch for the shards, e.g. --partition=short
                   --cpus-per-task=8 --time=01:00:00 --account=proj --mem=4G;
                   --gpus-per-task=1 (or --gpus… / --gres=gpu…) makes every shard run
                   with --backend gpu. The merge job gets the same options except the
                   CPU and GPU counts (it needs one CPU). Give options as --opt=value.

  The merge job is submitted with --kill-on-invalid-dep=yes: if a shard fails for good,
  SLURM removes the merge job instead of leaving it pending forever. Then
  `vbisweep merge --check OUTDIR` lists the missing and unfinished shards with the
  commands that resume them, and `submit.sh --shards I …` resubmits them.

  Environment: VBISWEEP (default: vbisweep) is the binary every job runs.
EOF
}
set -euo pipefail

DRY=0
SHARDS=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --dry-run) DRY=1; shift ;;
    --shards) SHARDS=${2:?--shards needs a list, e.g. 1,3}; shift 2 ;;
    --shards=*) SHARDS=${1#--shards=}; shift ;;
    -h|--help) usage; exit 0 ;;
    *) break ;;
  esac
done
if [[ $# -lt 3 ]]; then usage >&2; exit 2; fi
SWEEP=$1 OUTDIR=$2 N=$3
shift 3
if [[ $# -gt 0 ]]; then
  [[ "$1" == "--" ]] || { echo "submit.sh: unexpected '$1' (sbatch options go after --)" >&2; exit 2; }
  shift
fi
if ! [[ "$N" =~ ^[1-9][0-9]*$ ]]; then
  echo "submit.sh: N = '$N': expected a shard count ≥ 1" >&2; exit 2
fi
[[ -f "$SWEEP" ]] || { echo "submit.sh: $SWEEP: no such sweep file" >&2; exit 2; }
ARRAY_SPEC="0-$((N - 1))"
if [[ -n "$SHARDS" ]]; then
  for i in ${SHARDS//,/ }; do
    if ! [[ "$i" =~ ^[0-9]+$ ]] || (( i >= N )); then
      echo "submit.sh: --shards $SHARDS: '$i' is not a shard index 0 … $((N - 1))" >&2; exit 2
    fi
  done
  ARRAY_SPEC=$SHARDS
fi

VBISWEEP=${VBISWEEP:-vbisweep}
HERE=$(cd "$(dirname "$0")" && pwd)
SHARD_OPTS=("$@")
MERGE_OPTS=()
for o in "$@"; do
  case "$o" in
    --cpus-per-task*|--gpus*|--gres*|-c*|-G*) ;;   # the merge needs one CPU and no GPU
    *) MERGE_OPTS+=("$o") ;;
  esac
done

run() {
  if [[ $DRY -eq 1 ]]; then
    echo "JOB"            # stands for the job id sbatch would print
  else
    "$@"
  fi
}

[[ $DRY -eq 1 ]] || mkdir -p "$OUTDIR"
ARRAY_CMD=(sbatch --parsable --job-name=vbisweep --array="$ARRAY_SPEC"
  --output="$OUTDIR/shard-%a.log" "${SHARD_OPTS[@]}"
  --export=ALL,VBISWEEP="$VBISWEEP"
  "$HERE/slurm-array.sh" "$SWEEP" "$OUTDIR" "$N")
ARRAY=$(run "${ARRAY_CMD[@]}" | tail -1)
MERGE_CMD=(sbatch --parsable --job-name=vbisweep-merge
  --dependency=afterok:"$ARRAY" --kill-on-invalid-dep=yes
  --output="$OUTDIR/merge-%j.log" "${MERGE_OPTS[@]}"
  --wrap "$VBISWEEP merge $OUTDIR/shard-*/ --out $OUTDIR/merged")
MERGE=$(run "${MERGE_CMD[@]}" | tail -1)
if [[ $DRY -eq 1 ]]; then
  printf '%q ' "${ARRAY_CMD[@]}"; echo
  printf '%q ' "${MERGE_CMD[@]}"; echo
else
  echo "array job $ARRAY (shards $ARRAY_SPEC of $N), merge job $MERGE → $OUTDIR/merged"
fi
