#!/usr/bin/env bash
# The merge step of a sharded sweep (queued by submit.sh with
# --dependency=afterok on the shards' arrays): `servocell report` joins the
# shards' journals into the files one process writes (results.csv or
# physics_results.csv, summary.md, the plots) in $OUT. It refuses, with a
# clear error naming them, shards of different parameters, a case given
# twice and missing or unfinished shards.
#
# --overwrite: the merge can be run again into the same folder (after a
# resubmitted shard, or by hand: OUT=... sbatch --export=ALL
# deploy/slurm/merge.sbatch); it replaces only the merged outputs, never the
# shards' journals in $OUT/shards or the logs in $OUT/logs.
#SBATCH --job-name=servocell-report
#SBATCH --cpus-per-task=1
#SBATCH --mem=1G
#SBATCH --time=00:30:00
# (submit.sh puts the log in $OUT/logs; this is the fallback of a bare sbatch.)
#SBATCH --output=servocell-report-%j.log
set -euo pipefail

: "${OUT:?set OUT to the output folder of the sweep}"
SERVOCELL=${SERVOCELL:-servocell}
exec "$SERVOCELL" report "$OUT"/shards/* --out "$OUT" --overwrite
