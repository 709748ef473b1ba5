#!/usr/bin/env bash
# One shard of `lasermix mix` per task of a Slurm job array. On a login node:
#   jid=$(sbatch --parsable --array=0-7 scripts/slurm/mix.sbatch ROOT OUT [mix options…])
#   sbatch --dependency=afterok:$jid scripts/slurm/merge.sbatch OUT
# ROOT is the dataset (or pass `-` and give `--cache CACHE` among the options). Each task mixes the
# pairs k with k mod N = I (`--shard auto`: I = SLURM_ARRAY_TASK_ID − SLURM_ARRAY_TASK_MIN,
# N = SLURM_ARRAY_TASK_COUNT) into OUT, on a file system every node sees. `--overwrite` removes only
# this shard's earlier files, so a failed task is rerun alone by naming N:
# `sbatch --array=5 --export=ALL,LASERMIX_SHARDS=8 scripts/slurm/mix.sbatch ROOT OUT …`.
# LASERMIX names the binary (default: lasermix on PATH).
#SBATCH --job-name=lasermix-mix
#SBATCH --output=lasermix-mix-%A_%a.log
#SBATCH --cpus-per-task=2
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: sbatch --array=0-N-1 $0 ROOT|- OUT [mix options…]" >&2; exit 2; }
root=$1; out=$2; shift 2
# a ROOT is mixed on the task's cores; `--cache` mixes pairs one after another (no --jobs)
if [ "$root" = - ]; then set -- "$@"; else set -- "$root" "$@" --jobs "${SLURM_CPUS_PER_TASK:-0}"; fi
exec "${LASERMIX:-lasermix}" mix "$@" --out "$out" --shard auto --overwrite
