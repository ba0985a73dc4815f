#!/usr/bin/env bash
# One shard of a servocell sweep per array task: task K of an array
# --array=0-(N-1) runs `servocell ARGS --shard K/N --resume --out
# $OUT/shards/K`. Submit it with deploy/slurm/submit.sh, which sets the
# array and queues the merge (merge.sbatch) after it.
#
# Shards are numbered from 0, as $SLURM_ARRAY_TASK_ID is with
# --array=0-(N-1); N is the array's task count. $OUT must be on a file
# system every node sees.
#
# Stops and restarts: Slurm sends SIGTERM (here 120 s before the time limit,
# --signal, and on preemption); servocell finishes the case under way, keeps
# every finished case in $OUT/shards/K/cases.jsonl and exits with 130. A
# requeued or resubmitted task passes --resume and redoes none of them.
#SBATCH --job-name=servocell-sweep
#SBATCH --cpus-per-task=2
#SBATCH --mem=1G
#SBATCH --time=04:00:00
#SBATCH --signal=B:TERM@120
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=servocell-sweep-%A_%a.log
set -euo pipefail

: "${OUT:?set OUT to the output folder of the sweep (shared by every node)}"
SERVOCELL=${SERVOCELL:-servocell}
if [ "${SLURM_ARRAY_TASK_MIN:-0}" -ne 0 ]; then
  echo "sweep.sbatch: the array must start at 0 (--array=0-(N-1)), not ${SLURM_ARRAY_TASK_MIN}" >&2
  exit 2
fi
N=${SHARDS:-$SLURM_ARRAY_TASK_COUNT}
K=$SLURM_ARRAY_TASK_ID

# servocell's threads (the cases' rayon pool, llvmpipe's rasteriser) on the
# CPUs Slurm gave the task.
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
export LP_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}

mkdir -p "$OUT/shards"
# exec: servocell itself receives Slurm's SIGTERM.
exec "$SERVOCELL" "$@" --shard "$K/$N" --resume --out "$OUT/shards/$K"
