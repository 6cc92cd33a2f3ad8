#!/bin/bash
# Build a dataset's shards as a SLURM array: task i builds slice i of N (shards i, i+N, ...).
# Each task resumes where it stopped, so a preempted or failed task is simply resubmitted.
#
#   mkdir -p logs  # SLURM writes the task logs there
#   ROOT=/data/acronym OUT=/scratch/$USER/acronym \
#     sbatch --array=0-63 jobs/build_data.sbatch
#   sbatch --dependency=afterok:<array job id> --export=OUT=/scratch/$USER/acronym \
#     jobs/index_data.sbatch
#
# Variables: OUT (dataset folder on a shared filesystem, required), CONFIG (default
# configs/data/acronym.yaml), ROOT (ACRONYM root, for the acronym config), EXTRA (more key=value
# overrides), DRY_RUN=1 (print the resolved config instead of building; used by the tests).
# Measured ~1 core-second per object (the subset's 153 in 79 s on 2 workers; docs/cluster.md):
# 8872 objects are ~2.5 core-hours, minutes for 64 tasks x 4 cores; the limit leaves room.
#SBATCH --job-name=vsigd-data
#SBATCH --cpus-per-task=4
#SBATCH --mem-per-cpu=2G
#SBATCH --time=04:00:00
#SBATCH --output=logs/%x-%A_%a.out
set -euo pipefail
: "${OUT:?set OUT to the dataset folder}"
CONFIG=${CONFIG:-configs/data/acronym.yaml}
OVERRIDES=()
if [[ -n "${ROOT:-}" ]]; then OVERRIDES+=("source.root=${ROOT}"); fi
# shellcheck disable=SC2206  # EXTRA is a space-separated list of key=value overrides
OVERRIDES+=(${EXTRA:-})
cd "${SLURM_SUBMIT_DIR:-.}"
PYTHON=${PYTHON:-.venv/bin/python}
exec "$PYTHON" -m data_prep build --config "$CONFIG" --out "$OUT" \
  --shard-index "${SLURM_ARRAY_TASK_ID:?submit with --array}" \
  --num-shards "${SLURM_ARRAY_TASK_COUNT:?submit with --array}" \
  --workers "${SLURM_CPUS_PER_TASK:-1}" --no-progress "${OVERRIDES[@]}" \
  ${DRY_RUN:+--print-config}
