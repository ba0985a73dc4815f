#!/usr/bin/env bash
# The merge step of a sharded sweep (queued by submit.sh with
# --dependency=afterok on the array): `servocell report` joins the shards'
# journals into the files one process writes (results.csv or
# physics_results.csv, summary.md, the plots) in $OUT. It refuses, with a
# clear error, shards of different parameters, a case given twice and
# missing cases.
#SBATCH --job-name=servocell-report
#SBATCH --cpus-per-task=1
#SBATCH --mem=1G
#SBATCH --time=00:30:00
#SBATCH --output=servocell-report-%j.log
set -euo pipefail

: "${OUT:?set OUT to the output folder of the sweep}"
SERVOCELL=${SERVOCELL:-servocell}
exec "$SERVOCELL" report "$OUT"/shards/* --out "$OUT"
