#!/bin/bash
# One point of an nncomp sweep per Slurm array task; merge afterwards.
#
#   n=$(nncomp sweep envelope.toml --count)
#   sbatch --array=0-$((n - 1)) deploy/sweep/slurm-array.sh envelope.toml results
#   # when all tasks are done (or: sbatch --dependency=afterok:<jobid> ...):
#   nncomp sweep envelope.toml --merge results/point-*.jsonl --out envelope.jsonl
#
# Each task reads its point from SLURM_ARRAY_TASK_ID, which `nncomp sweep`
# picks up by itself, and writes one line into its own file, so tasks never
# share a file. A task that failed is run again by resubmitting its index
# (sbatch --array=K); `--merge` reports the points still missing.
#SBATCH --job-name=nncomp-sweep
#SBATCH --cpus-per-task=1
#SBATCH --time=00:10:00
#SBATCH --output=nncomp-sweep-%A_%a.log
set -euo pipefail
grid=${1:?usage: slurm-array.sh SWEEP.toml OUT_DIR}
out=${2:?usage: slurm-array.sh SWEEP.toml OUT_DIR}
mkdir -p "$out"
: "${SLURM_ARRAY_TASK_ID:?run me as a Slurm array task (sbatch --array=...)}"
exec "${NNCOMP:-nncomp}" sweep "$grid" --out "$out/point-$SLURM_ARRAY_TASK_ID.jsonl"
