#!/bin/bash
# Submits a sweep as a SLURM job array of N shards plus one merge job that runs when every
# shard has succeeded:  sweeps/cluster/submit.sh SWEEP.toml OUTDIR N
set -euo pipefail
SWEEP=${1:?usage: submit.sh SWEEP.toml OUTDIR N}
OUTDIR=${2:?usage: submit.sh SWEEP.toml OUTDIR N}
N=${3:?usage: submit.sh SWEEP.toml OUTDIR N}
VBISWEEP=${VBISWEEP:-vbisweep}
HERE=$(dirname "$0")
mkdir -p "$OUTDIR"
ARRAY=$(sbatch --parsable --array=0-$((N - 1)) "$HERE/slurm-array.sh" "$SWEEP" "$OUTDIR")
MERGE=$(sbatch --parsable --dependency=afterok:"$ARRAY" --job-name=vbisweep-merge \
  --output="$OUTDIR/merge-%j.log" \
  --wrap "$VBISWEEP merge $OUTDIR/shard-* --out $OUTDIR/merged")
echo "array job $ARRAY ($N shards), merge job $MERGE → $OUTDIR/merged"
