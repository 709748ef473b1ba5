#!/usr/bin/env bash
# One shard of `lasermix stats` per task of a Slurm job array, all into one folder. On a login node:
#   jid=$(sbatch --parsable --array=0-7 scripts/slurm/stats.sbatch ROOT OUT [stats options…])
#   sbatch --dependency=afterok:$jid scripts/slurm/merge.sbatch OUT
# Each task measures shard I of N (`--shard auto`: I = SLURM_ARRAY_TASK_ID − SLURM_ARRAY_TASK_MIN,
# N = SLURM_ARRAY_TASK_COUNT) and writes only OUT/stats.shard-I-of-N.json and
# OUT/heatmaps.shard-I-of-N.npy, on a file system every node sees; the merge adds the integer
# counts and heatmaps, so OUT then holds byte for byte what one unsharded run writes. Give every
# task the same stats options. A failed task is rerun alone by naming N:
# `sbatch --array=5 --export=ALL,LASERMIX_SHARDS=8 scripts/slurm/stats.sbatch ROOT OUT`.
# LASERMIX names the binary (default: lasermix on PATH).
#SBATCH --job-name=lasermix-stats
#SBATCH --output=lasermix-stats-%A_%a.log
#SBATCH --cpus-per-task=2
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: sbatch --array=0-N-1 $0 ROOT OUT [stats options…]" >&2; exit 2; }
root=$1; out=$2; shift 2
exec "${LASERMIX:-lasermix}" stats "$root" --out "$out" --shard auto \
  --jobs "${SLURM_CPUS_PER_TASK:-0}" "$@"
