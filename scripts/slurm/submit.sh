#!/usr/bin/env bash
# Plans a dataset, submits one Slurm array task per rank and a finalize job that runs when
# every task succeeded (afterok). Called again on the same OUT, it resubmits only the ranks
# that are not complete (interrupted or not started; running ranks are left alone).
#
# Usage: scripts/slurm/submit.sh OUT N [gen-dataset plan flags...] [-- gen-dataset run flags...]
#   scripts/slurm/submit.sh /scratch/shapenet-d9 64 --pipeline pipelines/shapenet.toml
#   scripts/slurm/submit.sh out 4 --input meshes/ --depth 8 -- --shard-size 1GB
#
# Environment:
#   GEN_DATASET_BIN    the binary (default: gen-dataset on PATH); must be visible on the nodes
#   GEN_DATASET_CPUS   --cpus-per-task of the array tasks (default 1)
#   GEN_DATASET_LOGS   folder for the task logs (default: OUT.logs next to OUT)
#   SBATCH_PARTITION, SBATCH_TIMELIMIT, SBATCH_ACCOUNT, ...: sbatch's own variables apply
# Prints array_job=ID, array=SPEC and finalize_job=ID lines (or nothing_to_do=1).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
usage() { sed -n '2,15p' "$0" >&2; exit 2; }
[ $# -ge 2 ] || usage
out=$1 world=$2
shift 2
case $world in ''|*[!0-9]*) echo "submit: N must be a number, got $world" >&2; exit 2 ;; esac
plan_flags=() run_flags=()
while [ $# -gt 0 ]; do
  if [ "$1" = -- ]; then shift; run_flags=("$@"); break; fi
  plan_flags+=("$1"); shift
done
bin=${GEN_DATASET_BIN:-gen-dataset}
cpus=${GEN_DATASET_CPUS:-1}
mkdir -p "$out"
out=$(cd "$out" && pwd)
logs=${GEN_DATASET_LOGS:-$out.logs}
mkdir -p "$logs"

# 1. The plan (unchanged plans are kept; a plan for other work is refused once ranks wrote).
"$bin" plan --output "$out" --world "$world" "${plan_flags[@]}"

# 2. What is left to do.
todo=$("$bin" status "$out" --incomplete)
running=$("$bin" status "$out" --json | grep -c '"state": "running"' || true)
if [ "$running" -gt 0 ]; then
  echo "submit: $running rank(s) are running now and are not resubmitted" >&2
fi
if [ -z "$todo" ]; then
  if [ "$running" -gt 0 ]; then
    echo "submit: nothing to resubmit; call again when the running ranks have ended" >&2
  elif [ -f "$out/manifest.json" ]; then
    echo "submit: every rank is complete and $out/manifest.json exists" >&2
  else
    fin=$(sbatch --parsable --job-name=gen-dataset-finalize --output="$logs/gen-dataset-finalize-%j.out" \
      "$here/finalize.sbatch" "$out" | cut -d';' -f1)
    echo "finalize_job=$fin"
    exit 0
  fi
  echo "nothing_to_do=1"
  exit 0
fi
rm -f "$out/manifest.json"   # a stale manifest must not outlive a resubmission

# 3. The array (indices are the ranks: GEN_DATASET_ARRAY_BASE=0, --world N), then finalize.
array=$(sbatch --parsable --array="$todo" --job-name=gen-dataset --cpus-per-task="$cpus" \
  --output="$logs/gen-dataset-%A_%a.out" --export=ALL,GEN_DATASET_ARRAY_BASE=0 \
  "$here/gen-dataset.sbatch" "$out" --world "$world" "${run_flags[@]}" | cut -d';' -f1)
fin=$(sbatch --parsable --dependency="afterok:$array" --kill-on-invalid-dep=yes \
  --job-name=gen-dataset-finalize --output="$logs/gen-dataset-finalize-%j.out" \
  "$here/finalize.sbatch" "$out" | cut -d';' -f1)
echo "array_job=$array"
echo "array=$todo"
echo "finalize_job=$fin"
echo "submit: ranks $todo of $world submitted as job $array, finalize job $fin after it; logs in $logs" >&2
