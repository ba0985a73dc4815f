#!/usr/bin/env bash
# Submits a servocell sweep as a Slurm job array of N shards and its merge:
#
#   deploy/slurm/submit.sh N OUT [sbatch options...] -- sweep SUBCOMMAND [FLAGS...]
#
# e.g. Kim's Section V through the loop, one start per (law, type, angle):
#
#   deploy/slurm/submit.sh 64 /scratch/$USER/kim-physics -- \
#     sweep stereo --mode physics --starts 1 --angles 0:30:2 --types representatives \
#     --laws global-newton,global-gradient,local-newton,local-gradient
#
# Resubmitting the same command after a stop continues every shard.
# SERVOCELL (default: servocell on PATH) names the binary on the nodes.
set -euo pipefail
if [ "$#" -lt 4 ]; then
  sed -n '2,13p' "$0" >&2
  exit 2
fi
here=$(cd "$(dirname "$0")" && pwd)
N=$1 OUT=$2
shift 2
options=()
while [ "$#" -gt 0 ] && [ "$1" != "--" ]; do
  options+=("$1")
  shift
done
[ "${1:-}" = "--" ] && shift
if [ "${1:-}" != "sweep" ]; then
  echo "submit.sh: the command after -- must be a sweep (sweep stereo ...)" >&2
  exit 2
fi
export OUT SHARDS=$N SERVOCELL=${SERVOCELL:-servocell}
mkdir -p "$OUT/shards"
array=$(sbatch --parsable --array=0-$((N - 1)) --export=ALL "${options[@]}" "$here/sweep.sbatch" "$@")
merge=$(sbatch --parsable --dependency=afterok:"${array%%;*}" --export=ALL "$here/merge.sbatch")
echo "submitted the shards as array job $array and the merge as job $merge; results in $OUT"
