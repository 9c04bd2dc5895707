#!/usr/bin/env bash
#SBATCH --job-name=gen-dataset
#SBATCH --output=gen-dataset-%A_%a.out
#SBATCH --cpus-per-task=1
#
# One task of a job array = one rank of a gen-dataset run. The rank and world size come
# from the environment (SLURM_ARRAY_TASK_ID minus SLURM_ARRAY_TASK_MIN, or minus
# GEN_DATASET_ARRAY_BASE; SLURM_ARRAY_TASK_COUNT, or --world), read by gen-dataset itself.
# Run `gen-dataset plan --output OUT ...` first; scripts/slurm/submit.sh does all of it.
#
#   sbatch --array=0-15 scripts/slurm/gen-dataset.sbatch OUT [gen-dataset run flags...]
#
# Logs: one per task (%A = array job, %a = task; without %a every task would share a file).
# Threads: --cpus-per-task (SLURM_CPUS_PER_TASK) unless --threads is among the flags.
# Exit: 0 when the rank completed, also when some shapes failed (they are listed in
# OUT/failures/ and the rank is complete, so an afterok finalize job still runs);
# non-zero for errors (the rank is incomplete; resubmit to resume it).
# GEN_DATASET_BIN: the binary to run (default: gen-dataset on PATH).
set -euo pipefail
out=${1:?usage: sbatch --array=0-N-1 gen-dataset.sbatch OUT [gen-dataset run flags...]}
shift
bin=${GEN_DATASET_BIN:-gen-dataset}
threads=(--threads "${SLURM_CPUS_PER_TASK:-0}")
for a in "$@"; do
  case $a in --threads|--threads=*|-j) threads=() ;; esac
done
echo "gen-dataset: job ${SLURM_ARRAY_JOB_ID:-${SLURM_JOB_ID:-?}} task ${SLURM_ARRAY_TASK_ID:-?} on $(hostname), output $out"
set +e
"$bin" run --output "$out" --progress log "${threads[@]}" "$@"
rc=$?
set -e
if [ "$rc" -eq 1 ]; then
  echo "gen-dataset: some shapes failed (see $out/failures/); the rank is complete"
  exit 0
fi
exit "$rc"
