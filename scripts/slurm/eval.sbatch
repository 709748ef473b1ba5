#!/usr/bin/env bash
# One shard of `lasermix eval` per task of a Slurm job array, all into one folder. On a login node:
#   jid=$(sbatch --parsable --array=0-7 scripts/slurm/eval.sbatch ROOT OUT --model M.onnx [eval options…])
#   sbatch --dependency=afterok:$jid scripts/slurm/merge.sbatch OUT
# (or `--predictions DIR` in place of `--model`). Each task scores shard I of N of the selected
# scans (`--shard auto`: I = SLURM_ARRAY_TASK_ID − SLURM_ARRAY_TASK_MIN, N = SLURM_ARRAY_TASK_COUNT)
# and writes OUT/eval.shard-I-of-N.json, on a file system every node sees; the merge adds the
# integer confusion matrices, computes every metric from the sum, and writes OUT/eval.json, byte
# for byte an unsharded `eval --out OUT`'s. Give every task the same eval options. A failed task is
# rerun alone by naming N: `sbatch --array=5 --export=ALL,LASERMIX_SHARDS=8 scripts/slurm/eval.sbatch …`.
# LASERMIX names the binary (default: lasermix on PATH).
#SBATCH --job-name=lasermix-eval
#SBATCH --output=lasermix-eval-%A_%a.log
#SBATCH --cpus-per-task=2
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: sbatch --array=0-N-1 $0 ROOT OUT --model M.onnx|--predictions DIR [eval options…]" >&2; exit 2; }
root=$1; out=$2; shift 2
exec "${LASERMIX:-lasermix}" eval "$root" --out "$out" --shard auto \
  --jobs "${SLURM_CPUS_PER_TASK:-0}" "$@"
