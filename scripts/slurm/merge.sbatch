#!/usr/bin/env bash
# Joins the shard outputs of a finished job array into one: submit it after the array,
#   sbatch --dependency=afterok:$jid scripts/slurm/merge.sbatch DIR
# DIR is the CACHE of convert.sbatch or the OUT of stats.sbatch / eval.sbatch; `lasermix merge`
# checks that all N shards are there with the same parameters and names any that is missing.
#SBATCH --job-name=lasermix-merge
#SBATCH --output=lasermix-merge-%j.log
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: sbatch $0 DIR" >&2; exit 2; }
exec "${LASERMIX:-lasermix}" merge "$@"
