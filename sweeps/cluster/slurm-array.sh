#!/bin/bash
# Runs one sweep as a SLURM job array: each array task computes one shard (a contiguous id
# range of about 1/N of the sweep's cost), then one dependent job merges the shards into
# the outputs a single run writes. Submit from the repository root:
#
#   sweeps/cluster/submit.sh sweeps/bench/scale-1e6.toml runs/scale 16
#
# which is, by hand:
#
#   J=$(sbatch --parsable --array=0-15 sweeps/cluster/slurm-array.sh SWEEP.toml runs/scale)
#   sbatch --dependency=afterok:$J --wrap "vbisweep merge runs/scale/shard-* --out runs/scale/merged"
#
# A task that was killed (pre-emption, time limit) is resubmitted with the same array
# index; it resumes from its manifest (completed chunks are kept), so re-running the whole
# array with `--resume` is safe too. Shards of another sweep or vbisweep version are
# refused by merge.
#SBATCH --job-name=vbisweep
#SBATCH --cpus-per-task=16
#SBATCH --time=02:00:00
#SBATCH --output=vbisweep-%A_%a.log
set -euo pipefail

SWEEP=${1:?usage: sbatch --array=0-(N-1) slurm-array.sh SWEEP.toml OUTDIR}
OUTDIR=${2:?usage: sbatch --array=0-(N-1) slurm-array.sh SWEEP.toml OUTDIR}
VBISWEEP=${VBISWEEP:-vbisweep}   # or target/release/vbisweep

I=${SLURM_ARRAY_TASK_ID:?run this as a job array: sbatch --array=0-(N-1)}
N=${SLURM_ARRAY_TASK_COUNT:?run this as a job array: sbatch --array=0-(N-1)}
SHARD_DIR="$OUTDIR/shard-$I"

RESUME=()
if [[ -f "$SHARD_DIR/manifest.json" ]]; then
  RESUME=(--resume)             # a resubmitted task continues where it stopped
fi
# --backend auto: the GPU if the node has one, else every CPU of the allocation.
"$VBISWEEP" run "$SWEEP" --out "$SHARD_DIR" --shard "$I/$N" \
  --threads "${SLURM_CPUS_PER_TASK:-0}" "${RESUME[@]}"
