#!/usr/bin/env bash
# Submits a servocell sweep as Slurm job arrays of N shards and its merge:
#
#   deploy/slurm/submit.sh N OUT [sbatch options...] -- sweep SUBCOMMAND [FLAGS...]
#
# e.g. Kim's Section V through the loop, one start per (law, type, angle):
#
#   SERVOCELL=/opt/servocell/bin/servocell deploy/slurm/submit.sh 64 /scratch/$USER/kim-physics -- \
#     sweep stereo --mode physics --starts 1 --angles 0:30:2 --types representatives \
#     --laws global-newton,global-gradient,local-newton,local-gradient
#
# SERVOCELL    the servocell binary on the nodes (default: servocell on PATH).
# ONLY         the shards to (re)submit, e.g. ONLY=1 or ONLY=3,17,40-47
#              (default: all of 0..N-1). N and the sweep must be the ones of
#              the first submission.
# MAX_ARRAY_SIZE  the cluster's MaxArraySize (default: `scontrol show config`).
#
# The sbatch options apply to the shards (e.g. --time=2:00:00
# --cpus-per-task=4); for both the shards and the merge set sbatch's
# variables (SBATCH_ACCOUNT, SBATCH_PARTITION, SBATCH_QOS). Logs go to
# OUT/logs, the job ids to OUT/logs/jobs.txt. Past MaxArraySize the shards
# are split into several arrays, and the merge waits for all of them.
# Resubmitting the same command after a stop continues every shard.
set -euo pipefail
if [ "$#" -lt 4 ]; then
  sed -n '2,23p' "$0" >&2
  exit 2
fi
here=$(cd "$(dirname "$0")" && pwd)
N=$1 OUT=$2
shift 2
fail() {
  echo "submit.sh: $*" >&2
  exit 2
}
case $N in
  '' | *[!0-9]* | 0*) fail "N must be a whole number of shards, at least 1, not '$N'" ;;
esac
options=()
while [ "$#" -gt 0 ] && [ "$1" != "--" ]; do
  options+=("$1")
  shift
done
[ "${1:-}" = "--" ] && shift
if [ "${1:-}" != "sweep" ]; then
  fail "the command after -- must be a sweep (sweep stereo ...)"
fi

# The time limit the shards get (their --time, or sweep.sbatch's), for the
# signal below.
time_limit=$(sed -n 's/^#SBATCH --time=//p' "$here/sweep.sbatch")
user_signal=
for ((i = 0; i < ${#options[@]}; i++)); do
  case ${options[i]} in
    --time=*) time_limit=${options[i]#--time=} ;;
    --time | -t) time_limit=${options[i + 1]:-} ;;
    -t*) time_limit=${options[i]#-t} ;;
    --signal | --signal=*) user_signal=1 ;;
    --array | --array=* | -a | -a*)
      fail "the arrays are submit.sh's: choose shards with ONLY=LIST, not ${options[i]}" ;;
  esac
done
# Slurm's time formats: M, M:S, H:M:S, D-H, D-H:M, D-H:M:S; -1 if unlimited.
seconds() {
  local t=$1 d=0 h=0 m=0 s=0 a b c
  case $t in
    UNLIMITED | unlimited | INFINITE | infinite | -1) echo -1 && return ;;
  esac
  if [[ $t == *-* ]]; then
    d=${t%%-*}
    IFS=: read -r h m s <<<"${t#*-}"
  else
    IFS=: read -r a b c <<<"$t"
    if [ -n "${c:-}" ]; then h=$a m=$b s=$c; elif [ -n "${b:-}" ]; then m=$a s=$b; else m=$a; fi
  fi
  for x in "$d" "${h:-0}" "${m:-0}" "${s:-0}"; do
    case $x in '' | *[!0-9]*) fail "cannot read the time limit '$1' (--time)" ;; esac
  done
  echo $(((((10#$d * 24 + 10#${h:-0}) * 60 + 10#${m:-0}) * 60) + 10#${s:-0}))
}
limit=$(seconds "$time_limit")
# SIGTERM before the time limit, so the case under way can finish and the
# shard exit cleanly (130). Slurm may send it up to 60 s earlier than asked:
# 120 s before the limit from 10 min on, 60 s from 5 min; below that no
# early signal (a task would spend much of its time limit waiting for it),
# and Slurm's own SIGTERM at the limit (KillWait, 30 s by default, before
# SIGKILL) is the one servocell answers. An explicit --signal wins.
signal=()
if [ -z "$user_signal" ]; then
  if [ "$limit" -lt 0 ] || [ "$limit" -ge 600 ]; then
    signal=(--signal=B:TERM@120)
  elif [ "$limit" -ge 300 ]; then
    signal=(--signal=B:TERM@60)
  fi
fi

# The shards to submit, in order.
shards=()
if [ -z "${ONLY:-}" ]; then
  mapfile -t shards < <(seq 0 $((N - 1)))
else
  declare -A chosen=()
  IFS=, read -r -a items <<<"$ONLY"
  for item in "${items[@]}"; do
    case $item in
      '' | *[!0-9-]* | -* | *- | *-*-*) fail "ONLY: '$item' is not a shard K or a range A-B" ;;
    esac
    from=${item%-*} to=${item#*-}
    from=$((10#$from)) to=$((10#$to))
    if [ "$from" -gt "$to" ] || [ "$to" -ge "$N" ]; then
      fail "ONLY: '$item' is not within the $N shards 0..$((N - 1))"
    fi
    for ((k = from; k <= to; k++)); do chosen[$k]=1; done
  done
  mapfile -t shards < <(printf '%s\n' "${!chosen[@]}" | sort -n)
fi

# Slurm refuses array indices of MaxArraySize or more (1001 by default):
# the shards go in arrays of at most that many, shard K as task
# K - SHARD_OFFSET of the array of its block.
max_array=${MAX_ARRAY_SIZE:-$(scontrol show config 2>/dev/null | awk '$1 == "MaxArraySize" { print $3 }')}
max_array=${max_array:-1001}
case $max_array in
  '' | *[!0-9]* | 0) fail "job arrays are off or unknown on this cluster (MaxArraySize=$max_array)" ;;
esac

mkdir -p "$OUT/shards" "$OUT/logs"
OUT=$(cd "$OUT" && pwd)
SERVOCELL=${SERVOCELL:-servocell}
# A relative path to the binary, as an absolute one (the jobs may start
# elsewhere).
if [[ $SERVOCELL == */* ]] && [ -e "$SERVOCELL" ]; then
  SERVOCELL=$(cd "$(dirname "$SERVOCELL")" && pwd)/$(basename "$SERVOCELL")
fi
export OUT SHARDS=$N SERVOCELL
jobs_file=$OUT/logs/jobs.txt

# An earlier submission's merge still queued waits forever once one of its
# shards failed (DependencyNeverSatisfied): say so, it is the user's to
# cancel (deploy/README.md, "When a shard fails").
if [ -f "$jobs_file" ]; then
  while read -r _ kind id _; do
    state=$(squeue -h -j "$id" -o '%T %r' 2>/dev/null | head -n 1 || true)
    [ -n "$state" ] || continue
    if [ "$kind" = merge ]; then
      echo "submit.sh: the merge of an earlier submission, job $id ($state), is still queued: cancel it (scancel $id); the merge submitted now replaces it" >&2
    elif [ "$kind" = array ]; then
      echo "submit.sh: the array job $id of an earlier submission still has tasks queued or running ($state); the merge submitted now does not wait for them" >&2
    fi
  done <"$jobs_file"
fi

# Array specs of one block: runs of consecutive tasks as A-B.
arrays=()
submit_block() {
  local offset=$1 spec=$2 id
  shift 2
  id=$(SHARD_OFFSET=$offset sbatch --parsable --array="$spec" --export=ALL \
    --output="$OUT/logs/sweep-%A_%a.log" "${signal[@]}" "${options[@]}" "$here/sweep.sbatch" "$@")
  id=${id%%;*}
  arrays+=("$id")
  local what="shards $spec of $N"
  [ "$offset" -eq 0 ] || what="shards $offset + task for tasks $spec (SHARD_OFFSET=$offset) of $N"
  echo "$(date -u +%FT%TZ) array $id $what" >>"$jobs_file"
  echo "submit.sh: $what as array job $id"
}
block=-1 spec='' run_start='' prev=''
flush_run() {
  [ -n "$run_start" ] || return 0
  local a=$((run_start - block * max_array)) b=$((prev - block * max_array))
  if [ "$a" -eq "$b" ]; then spec+=${spec:+,}$a; else spec+=${spec:+,}$a-$b; fi
  run_start=
}
for k in "${shards[@]}" end; do
  if [ "$k" != end ] && [ $((k / max_array)) -eq "$block" ] && [ $((k - 1)) -eq "${prev:--2}" ]; then
    prev=$k
    continue
  fi
  flush_run
  if [ "$k" = end ] || [ $((k / max_array)) -ne "$block" ]; then
    [ -n "$spec" ] && submit_block $((block * max_array)) "$spec" "$@"
    spec=
    [ "$k" = end ] && break
    block=$((k / max_array))
  fi
  run_start=$k prev=$k
done

dependency=afterok$(printf ':%s' "${arrays[@]}")
merge=$(sbatch --parsable --dependency="$dependency" --export=ALL \
  --output="$OUT/logs/report-%j.log" "$here/merge.sbatch")
merge=${merge%%;*}
echo "$(date -u +%FT%TZ) merge $merge after ${arrays[*]}" >>"$jobs_file"
echo "submit.sh: the merge as job $merge (after the array jobs ${arrays[*]}); results in $OUT, logs in $OUT/logs"
