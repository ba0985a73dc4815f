#!/usr/bin/env bash
# The Slurm stage of the tests (issue #29): deploy/slurm/ on a real,
# one-node Slurm on this machine. It installs Slurm and munge from Debian's
# packages if they are missing (slurm-wlm, munge), writes a slurm.conf into
# a scratch folder (SLURM_CONF: nothing in /etc is used or changed), starts
# munged, slurmctld and slurmd there on 127.0.0.1 (free ports, their own
# munge socket and key, MaxArraySize=2 so that submit.sh must split 3
# shards into two arrays), and then does what a user does after a failure:
#
#   1. deploy/slurm/submit.sh of a small 3-shard `sweep stereo` (held, so
#      that one element can be cancelled before it runs: deterministic);
#   2. scancel of shard 1's element; the others run; the merge is left
#      waiting forever (DependencyNeverSatisfied);
#   3. ONLY=1 submit.sh: shard 1 alone (`--array=1`), and a new merge;
#      scancel of the stale merge;
#   4. the new merge's results.csv equal, byte for byte (cmp), to one
#      process's (`servocell sweep ...` without shards), and a second
#      merge into the same folder (--overwrite) equal again.
#
# Logs must land in the output folder, not where submit.sh ran. The
# daemons are stopped on exit whatever happens (and any process they
# started), and the scratch folder removed (SERVOCELL_KEEP_SLURM_SCRATCH=1
# keeps it). About 15 s once the packages are installed. Needs root (slurmd
# runs the jobs as their user), no systemd. The binary: SERVOCELL (default
# target/release/servocell). SERVOCELL_SKIP_SLURM=1 skips the stage.
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$(pwd)

if [ "${SERVOCELL_SKIP_SLURM:-0}" = 1 ]; then
  echo "test-slurm.sh: skipped (SERVOCELL_SKIP_SLURM=1)"
  exit 0
fi
started=$(date +%s)
fail() {
  echo "test-slurm.sh: $*" >&2
  exit 1
}
# (Replaced by the cleanup below once the cluster's folder exists.)
trap 'status=$?; [ "$status" = 0 ] || echo "test-slurm.sh: FAIL (the Slurm stage)"' EXIT
SERVOCELL=${SERVOCELL:-$repo/target/release/servocell}
[ -x "$SERVOCELL" ] || fail "no servocell binary at $SERVOCELL (cargo build --release, or set SERVOCELL)"
SERVOCELL=$(cd "$(dirname "$SERVOCELL")" && pwd)/$(basename "$SERVOCELL")
[ "$(id -u)" = 0 ] || fail "needs root: slurmd runs the jobs as their user"
export PATH=$PATH:/usr/sbin:/sbin

# Slurm and munge from Debian's packages.
missing=0
for tool in munged mungekey slurmctld slurmd sbatch squeue scontrol scancel sinfo; do
  command -v "$tool" >/dev/null || missing=1
done
if [ "$missing" = 1 ]; then
  command -v apt-get >/dev/null || fail "Slurm or munge is missing and there is no apt-get to install them"
  echo "test-slurm.sh: installing slurm-wlm and munge (Debian's packages)"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
fi

# Polls CONDITION... every 0.2 s until it holds, for at most SECONDS.
wait_for() {
  local what=$1 seconds=$2
  shift 2
  local until=$(($(date +%s) + seconds))
  until "$@"; do
    [ "$(date +%s)" -lt "$until" ] || fail "timed out after ${seconds} s waiting for $what"
    sleep 0.2
  done
}

scratch=$(mktemp -d /tmp/servocell-slurm.XXXXXX)
chmod 755 "$scratch"
mkdir -p "$scratch"/{munge,state,spool,log,run,submit}
chmod 700 "$scratch/munge"
mkdir -p "$scratch/munge-socket" && chmod 755 "$scratch/munge-socket"
# Every process of this stage's cluster (daemons, job steps, servocell)
# carries this in its environment: the cleanup finds them by it.
export SERVOCELL_SLURM_TEST=$scratch
munged_pid='' slurmctld_pid='' slurmd_pid=''

# Whether PID runs (a zombie, exited but not yet reaped, does not).
alive() {
  local state
  state=$(cut -d' ' -f3 "/proc/$1/stat" 2>/dev/null) || return 1
  [ -n "$state" ] && [ "$state" != Z ]
}
# Stops one of this script's daemons: SIGTERM, then SIGKILL after 5 s.
stop() {
  local pid=$1
  [ -n "$pid" ] || return 0
  kill -TERM "$pid" 2>/dev/null
  for _ in $(seq 50); do
    alive "$pid" || break
    sleep 0.1
  done
  alive "$pid" && kill -KILL "$pid" 2>/dev/null
  wait "$pid" 2>/dev/null
  return 0
}
cleanup() {
  local status=$? pid left f
  set +e
  trap - EXIT INT TERM
  if [ -n "$slurmctld_pid" ] && kill -0 "$slurmctld_pid" 2>/dev/null; then
    scancel --user="$(id -un)" 2>/dev/null
    for _ in $(seq 50); do
      [ -z "$(squeue -h 2>/dev/null)" ] && break
      sleep 0.2
    done
  fi
  stop "$slurmd_pid"
  stop "$slurmctld_pid"
  stop "$munged_pid"
  # Whatever they left (a job step whose daemon went first): by the mark.
  unset SERVOCELL_SLURM_TEST
  left=()
  for f in /proc/[0-9]*/environ; do
    pid=${f#/proc/}
    pid=${pid%/environ}
    [ "$pid" = $$ ] && continue
    if { tr '\0' '\n' <"$f"; } 2>/dev/null | grep -qxF "SERVOCELL_SLURM_TEST=$scratch"; then
      left+=("$pid")
    fi
  done
  if [ "${#left[@]}" -gt 0 ]; then
    echo "test-slurm.sh: killing what the cluster left running: ${left[*]}" >&2
    kill -KILL "${left[@]}" 2>/dev/null
  fi
  if [ "$status" != 0 ]; then
    for f in "$scratch"/log/*.log "$scratch"/out/logs/*; do
      [ -f "$f" ] && { echo "--- $f (last lines)"; tail -n 15 "$f"; }
    done >&2
    echo "test-slurm.sh: FAIL (the Slurm stage, after $(($(date +%s) - started)) s)"
  fi
  if [ "${SERVOCELL_KEEP_SLURM_SCRATCH:-0}" = 1 ]; then
    echo "test-slurm.sh: kept $scratch" >&2
  else
    rm -rf "$scratch"
  fi
  exit "$status"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# munge: a key and a socket of this stage's own.
mungekey --create --keyfile="$scratch/munge/munge.key"
socket=$scratch/munge-socket/munge.socket.2
munged --foreground --force --socket="$socket" --key-file="$scratch/munge/munge.key" \
  --pid-file="$scratch/munge/munged.pid" --log-file="$scratch/log/munged.log" \
  --seed-file="$scratch/munge/munged.seed" >"$scratch/log/munged.out" 2>&1 &
munged_pid=$!
wait_for "munged's socket" 10 test -S "$socket"

# Two free ports on the loopback, for slurmctld and slurmd.
read -r ctld_port slurmd_port < <(python3 -c '
import socket
s = [socket.socket() for _ in range(2)]
for x in s:
    x.bind(("127.0.0.1", 0))
print(*(x.getsockname()[1] for x in s))')
node=ci1
memory=$(awk '/^MemTotal:/ { m = int($2 / 1024 / 2); print (m > 4096 ? 4096 : m) }' /proc/meminfo)
export SLURM_CONF=$scratch/slurm.conf
cat >"$SLURM_CONF" <<EOF
# A one-node cluster on 127.0.0.1 for scripts/test-slurm.sh.
ClusterName=servocellci
SlurmctldHost=$(hostname -s)(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$scratch/state
SlurmdSpoolDir=$scratch/spool
SlurmctldPidFile=$scratch/run/slurmctld.pid
SlurmdPidFile=$scratch/run/slurmd.pid
SlurmctldLogFile=$scratch/log/slurmctld.log
SlurmdLogFile=$scratch/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
SchedulerParameters=bf_interval=1
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
SlurmdParameters=config_overrides
KillWait=5
# Small, so that submit.sh splits the 3 shards into two arrays (0-1, 2).
MaxArraySize=2
NodeName=$node NodeAddr=127.0.0.1 CPUs=2 RealMemory=$memory State=UNKNOWN
PartitionName=ci Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -D >"$scratch/log/slurmctld.out" 2>&1 &
slurmctld_pid=$!
slurmd -D -N "$node" >"$scratch/log/slurmd.out" 2>&1 &
slurmd_pid=$!
node_idle() { [ "$(sinfo -h -n "$node" -o %t 2>/dev/null)" = idle ]; }
wait_for "the node $node to be idle (sinfo)" 30 node_idle
echo "test-slurm.sh: a one-node Slurm $(sinfo -V | cut -d' ' -f2) is up after $(($(date +%s) - started)) s"

# The state of job ID (JobState=...), while slurmctld remembers it.
job_state() { scontrol show job "$1" -o 2>/dev/null | grep -o 'JobState=[A-Z_]*' | head -n 1 | cut -d= -f2; }
gone() { [ -z "$(squeue -h -j "$1" 2>/dev/null)" ]; }
finished() { case $(job_state "$1") in COMPLETED | FAILED | CANCELLED | TIMEOUT | NODE_FAIL | OUT_OF_MEMORY | PREEMPTED | BOOT_FAIL | DEADLINE) return 0 ;; *) return 1 ;; esac; }
reason_is() { [ "$(squeue -h -j "$1" -o %r 2>/dev/null)" = "$2" ]; }

sweep=(sweep stereo --points 20 --angles 0:20:10)
out=$scratch/out
jobs=$out/logs/jobs.txt
export SERVOCELL

# One process: the reference.
"$SERVOCELL" "${sweep[@]}" --out "$scratch/one" >"$scratch/log/one-process.log" 2>&1 ||
  fail "the one-process sweep failed: $(tail -n 5 "$scratch/log/one-process.log")"

# 1. The sweep as 3 shards, held; submit.sh runs from a folder of its own,
# which must stay empty (the logs go to $out/logs).
cd "$scratch/submit"
"$repo/deploy/slurm/submit.sh" 3 "$out" --hold --cpus-per-task=1 --time=5 -- "${sweep[@]}" \
  >"$scratch/log/submit-1.log" 2>&1 || fail "submit.sh failed: $(cat "$scratch/log/submit-1.log")"
mapfile -t arrays < <(awk '$2 == "array" { print $3 }' "$jobs")
merge1=$(awk '$2 == "merge" { print $3 }' "$jobs")
[ "${#arrays[@]}" = 2 ] || fail "submit.sh made ${#arrays[@]} arrays of 3 shards at MaxArraySize=2, not 2: $(cat "$jobs")"
[ -n "$merge1" ] || fail "submit.sh queued no merge: $(cat "$jobs")"

# 2. Shard 1 (task 1 of the first array) cancelled; the rest released.
scancel "${arrays[0]}_1"
scontrol release "${arrays[0]},${arrays[1]}"
wait_for "the arrays ${arrays[*]} to finish" 60 eval "gone ${arrays[0]} && gone ${arrays[1]}"
wait_for "the merge $merge1 to wait forever (DependencyNeverSatisfied)" 30 reason_is "$merge1" DependencyNeverSatisfied
for k in 0 2; do
  [ -s "$out/shards/$k/cases.jsonl" ] || fail "shard $k has no journal"
done
[ ! -e "$out/shards/1/cases.jsonl" ] || fail "the cancelled shard 1 has a journal"
[ -z "$(ls -A "$scratch/submit")" ] || fail "files landed in the folder submit.sh ran from: $(ls -A "$scratch/submit")"
ls "$out"/logs/sweep-*.log >/dev/null 2>&1 || fail "no shard logs in $out/logs"
echo "test-slurm.sh: shard 1 cancelled, shards 0 and 2 done, the merge $merge1 waiting forever (DependencyNeverSatisfied)"

# 3. Shard 1 alone, and the stale merge cancelled.
ONLY=1 "$repo/deploy/slurm/submit.sh" 3 "$out" --cpus-per-task=1 --time=5 -- "${sweep[@]}" \
  >"$scratch/log/submit-2.log" 2>&1 || fail "ONLY=1 submit.sh failed: $(cat "$scratch/log/submit-2.log")"
grep -q "merge of an earlier submission, job $merge1 .*still queued" "$scratch/log/submit-2.log" ||
  fail "submit.sh did not name the stale merge $merge1: $(cat "$scratch/log/submit-2.log")"
grep -q "shards 1 of 3 as array job" "$scratch/log/submit-2.log" ||
  fail "ONLY=1 did not submit shard 1 alone: $(cat "$scratch/log/submit-2.log")"
array3=$(awk '$2 == "array" { id = $3 } END { print id }' "$jobs")
merge2=$(awk '$2 == "merge" { id = $3 } END { print id }' "$jobs")
[ "$(scontrol show job "$array3" -o | grep -o 'ArrayTaskId=[^ ]*')" = ArrayTaskId=1 ] ||
  fail "the resubmitted array $array3 is not --array=1: $(scontrol show job "$array3" -o | grep -o 'ArrayTaskId=[^ ]*')"
scancel "$merge1"
wait_for "the merge $merge2 to finish" 60 finished "$merge2"
[ "$(job_state "$merge2")" = COMPLETED ] || fail "the merge $merge2 ended $(job_state "$merge2"): $(cat "$out"/logs/report-"$merge2".log)"
[ "$(job_state "$merge1")" = CANCELLED ] || fail "the stale merge $merge1 is $(job_state "$merge1"), not CANCELLED"

# 4. Equal to one process, byte for byte; and merged again (--overwrite).
cmp "$scratch/one/results.csv" "$out/results.csv" || fail "the merged results.csv differs from one process's"
echo "test-slurm.sh: shard 1 resubmitted alone (--array=1), the stale merge cancelled; the merge's results.csv equals one process's"
OUT=$out timeout 60 sbatch --wait --export=ALL --output="$out/logs/report-again-%j.log" \
  "$repo/deploy/slurm/merge.sbatch" >/dev/null || fail "the second merge into $out failed: $(cat "$out"/logs/report-again-*.log)"
cmp "$scratch/one/results.csv" "$out/results.csv" || fail "the second merge's results.csv differs from one process's"
echo "test-slurm.sh: merged again into the same folder (--overwrite): equal"
echo "test-slurm.sh: PASS (submit.sh's split arrays, a cancelled shard resubmitted alone, the stale merge cancelled, merges equal to one process; $(($(date +%s) - started)) s)"
