#!/usr/bin/env bash
#SBATCH --job-name=gen-dataset-finalize
#SBATCH --output=gen-dataset-finalize-%j.out
#SBATCH --cpus-per-task=1
#
# Writes OUT/manifest.json once every rank is complete; submitted by scripts/slurm/submit.sh
# with --dependency=afterok on the array job.
#   sbatch --dependency=afterok:ARRAY_JOB scripts/slurm/finalize.sbatch OUT [--allow-partial]
set -euo pipefail
out=${1:?usage: sbatch finalize.sbatch OUT [--allow-partial]}
shift
"${GEN_DATASET_BIN:-gen-dataset}" finalize "$out" "$@"
"${GEN_DATASET_BIN:-gen-dataset}" status "$out"
