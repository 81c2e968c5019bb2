#!/bin/bash
# One task of a sweep's SLURM job array: computes shard I of N (a contiguous id range of
# about 1/N of the sweep's cost) into OUTDIR/shard-I. Submit it with submit.sh, which also
# submits the merge job:
#
#   sweeps/cluster/submit.sh sweeps/bench/scale-1e6.toml runs/scale 16 -- --cpus-per-task=8
#
# or by hand:
#
#   J=$(sbatch --parsable --array=0-15 --cpus-per-task=8 sweeps/cluster/slurm-array.sh SWEEP.toml runs/scale 16)
#   sbatch --dependency=afterok:$J --kill-on-invalid-dep=yes --wrap "vbisweep merge runs/scale/shard-* --out runs/scale/merged"
#
# It uses the CPUs it was given (SLURM_CPUS_PER_TASK, else every CPU of the allocation)
# and runs on the GPU (--backend gpu) when SLURM allocated GPUs to it (--gpus-per-task,
# --gpus, --gres=gpu), else on the CPU. A task that was killed (pre-emption, time limit,
# scancel) is resubmitted with the same index; it resumes from its manifest (completed
# chunks are kept). Shards of another sweep or vbisweep version are refused by merge.
# VBISWEEP (the binary, default vbisweep) and VBISWEEP_RUN_ARGS (extra run arguments)
# come from the environment submit.sh exports.
#SBATCH --job-name=vbisweep
#SBATCH --time=02:00:00
set -euo pipefail

usage="usage: sbatch --array=0-(N-1) slurm-array.sh SWEEP.toml OUTDIR N
       slurm-array.sh --dry-run SWEEP.toml OUTDIR N   (prints the sbatch line; inside a
       task, with SLURM_ARRAY_TASK_ID set, the vbisweep command it would run)"
if [[ "${1:-}" == "-h" || "${1:-}" == "--help" ]]; then echo "$usage"; exit 0; fi
DRY=0
if [[ "${1:-}" == "--dry-run" ]]; then DRY=1; shift; fi
SWEEP=${1:?$usage}
OUTDIR=${2:?$usage}
N=${3:?$usage}
VBISWEEP=${VBISWEEP:-vbisweep}   # or target/release/vbisweep
if [[ $DRY -eq 1 && -z "${SLURM_ARRAY_TASK_ID:-}" ]]; then
  printf 'sbatch --array=0-%d %q %q %q %q\n' "$((N - 1))" "$0" "$SWEEP" "$OUTDIR" "$N"
  exit 0
fi
I=${SLURM_ARRAY_TASK_ID:?run this as a job array: $usage}
SHARD_DIR="$OUTDIR/shard-$I"

RESUME=()
if [[ -f "$SHARD_DIR/manifest.json" ]]; then
  RESUME=(--resume)             # a resubmitted task continues where it stopped
fi
BACKEND=cpu
if [[ -n "${SLURM_GPUS_ON_NODE:-}" && "${SLURM_GPUS_ON_NODE}" != "0" ]]; then
  BACKEND=gpu
fi
THREADS=${SLURM_CPUS_PER_TASK:-0}   # 0: every CPU the task may use
# Extra `vbisweep run` arguments for every shard, e.g. VBISWEEP_RUN_ARGS="--chunk 1024".
read -r -a EXTRA <<< "${VBISWEEP_RUN_ARGS:-}"
COMMAND=("$VBISWEEP" run "$SWEEP" --out "$SHARD_DIR" --shard "$I/$N" --backend "$BACKEND"
  --threads "$THREADS" "${RESUME[@]}" "${EXTRA[@]}")
if [[ $DRY -eq 1 ]]; then printf '%q ' "${COMMAND[@]}"; echo; exit 0; fi
echo "vbisweep shard $I/$N on $(hostname): backend $BACKEND, threads $THREADS${RESUME:+, resuming}"
exec "$VBISWEEP" run "$SWEEP" --out "$SHARD_DIR" --shard "$I/$N" --backend "$BACKEND" \
  --threads "$THREADS" "${RESUME[@]}" "${EXTRA[@]}"
