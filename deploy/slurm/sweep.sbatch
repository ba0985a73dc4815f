#!/usr/bin/env bash
# One shard of a servocell sweep per array task: task I of an array runs
#
#   servocell ARGS --shard K/N --resume --out $OUT/shards/K
#
# with K = SHARD_OFFSET + I (SHARD_OFFSET defaults to 0) and N = $SHARDS.
# Submit it with deploy/slurm/submit.sh, which sets the array (split in
# several arrays past the cluster's MaxArraySize), the variables, the log
# files and the signal, and queues the merge (merge.sbatch) after it.
#
# Shards are numbered from 0. N comes from $SHARDS, never from the array's
# range, so any subset of the shards can be (re)submitted on its own:
#
#   OUT=/scratch/$USER/kim SHARDS=64 sbatch --array=1,17 --export=ALL \
#     --output=/scratch/$USER/kim/logs/sweep-%A_%a.log deploy/slurm/sweep.sbatch SWEEP...
#
# $OUT must be on a file system every node sees; SERVOCELL (default:
# servocell on PATH) names the binary on the nodes.
#
# Stops and restarts: at the time limit and on preemption Slurm sends
# SIGTERM (and, with submit.sh, also a little before the time limit:
# --signal, chosen from --time); servocell finishes the case under way,
# keeps every finished case in $OUT/shards/K/cases.jsonl and exits with
# 130. A requeued or resubmitted task passes --resume and redoes none of
# them.
#SBATCH --job-name=servocell-sweep
#SBATCH --cpus-per-task=2
#SBATCH --mem=1G
#SBATCH --time=04:00:00
#SBATCH --requeue
#SBATCH --open-mode=append
# (submit.sh puts the log in $OUT/logs; this is the fallback of a bare sbatch.)
#SBATCH --output=servocell-sweep-%A_%a.log
set -euo pipefail

: "${OUT:?set OUT to the output folder of the sweep (shared by every node)}"
: "${SHARDS:?set SHARDS to the number of shards N of the sweep (the N of --shard K/N)}"
: "${SLURM_ARRAY_TASK_ID:?submit sweep.sbatch as an array job (sbatch --array=...)}"
SERVOCELL=${SERVOCELL:-servocell}
N=$SHARDS
K=$((${SHARD_OFFSET:-0} + SLURM_ARRAY_TASK_ID))
if ! [ "$N" -gt 0 ] 2>/dev/null || [ "$K" -ge "$N" ]; then
  echo "sweep.sbatch: shard $K is not one of the $N shards 0..$((N - 1)) (SHARDS=$SHARDS, SHARD_OFFSET=${SHARD_OFFSET:-0}, array task $SLURM_ARRAY_TASK_ID)" >&2
  exit 2
fi
echo "sweep.sbatch: shard $K/$N (job ${SLURM_ARRAY_JOB_ID:-?}_$SLURM_ARRAY_TASK_ID on $(hostname), restart ${SLURM_RESTART_COUNT:-0}) into $OUT/shards/$K"

# servocell's rayon pool on the CPUs Slurm gave the task. llvmpipe's
# threads are left to servocell: a physics sweep or a benchmark rasterises
# its small windows on the render thread, cheaper than any worker count.
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}

mkdir -p "$OUT/shards"
# exec: servocell itself receives Slurm's SIGTERM.
exec "$SERVOCELL" "$@" --shard "$K/$N" --resume --out "$OUT/shards/$K"
