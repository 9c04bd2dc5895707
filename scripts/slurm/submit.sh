#!/usr/bin/env bash
# Plans a dataset (once), submits one Slurm array task per rank and a finalize job that runs
# when every task succeeded (afterok). Called again on the same OUT, it submits only the ranks
# that need a run and that Slurm does not already have: a rank whose task is pending or
# running in a job this script submitted (it records them in OUT/slurm/jobs and asks squeue)
# or that a live worker holds is left alone.
#
# Usage: scripts/slurm/submit.sh OUT N [--replan] [--retry-failed] [gen-dataset plan flags...] [-- gen-dataset run flags...]
#   scripts/slurm/submit.sh /scratch/shapenet-d9 64 --pipeline pipelines/shapenet.toml
#   scripts/slurm/submit.sh out 4 --input meshes/ --depth 8 -- --shard-size 1GB
# An existing OUT/plan.json is the contract and is reused as it is (the plan flags are then
# not used); --replan plans again (refused once ranks wrote shards for other work).
# --retry-failed also submits the completed ranks with failed shapes (OUT/failures/): their
# rerun keeps what they committed and retries only the failed shapes.
#
# Environment:
#   GEN_DATASET_BIN    the binary (default: gen-dataset on PATH); must be visible on the nodes
#   GEN_DATASET_CPUS   --cpus-per-task of the array tasks (default 1)
#   GEN_DATASET_LOGS   folder for the task logs (default: OUT.logs next to OUT)
#   SBATCH_PARTITION, SBATCH_TIMELIMIT, SBATCH_ACCOUNT, ...: sbatch's own variables apply
# Prints array_job=ID, array=SPEC and finalize_job=ID lines (or nothing_to_do=1), and
# active=SPEC for the ranks Slurm already has.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
usage() { sed -n '2,23p' "$0" >&2; exit 2; }
[ $# -ge 2 ] || usage
out=$1 world=$2
shift 2
case $world in ''|*[!0-9]*) echo "submit: N must be a number, got $world" >&2; exit 2 ;; esac
plan_flags=() run_flags=() replan=0 which=(--incomplete)
while [ $# -gt 0 ]; do
  case $1 in
    --) shift; run_flags=("$@"); break ;;
    --replan) replan=1 ;;
    --retry-failed) which=(--incomplete --failed) ;;
    *) plan_flags+=("$1") ;;
  esac
  shift
done
bin=${GEN_DATASET_BIN:-gen-dataset}
cpus=${GEN_DATASET_CPUS:-1}
mkdir -p "$out"
out=$(cd "$out" && pwd)
logs=${GEN_DATASET_LOGS:-$out.logs}
mkdir -p "$logs" "$out/slurm"
jobs_file=$out/slurm/jobs
touch "$jobs_file"
# One submit.sh at a time on this OUT (two at once would both see a rank as unsubmitted).
if command -v flock >/dev/null; then
  exec 9>"$out/slurm/submit.lock"
  flock 9
fi

# 1. The plan: reused when there is one, unless --replan.
if [ -f "$out/plan.json" ] && [ "$replan" = 0 ]; then
  echo "submit: reusing $out/plan.json${plan_flags[*]:+ (the plan flags are not used; --replan plans again)}" >&2
else
  "$bin" plan --output "$out" --world "$world" "${plan_flags[@]}"
fi
status_json=$("$bin" status "$out" --json)
planned_world=$(printf '%s\n' "$status_json" | sed -n 's/^  "world": \([0-9][0-9]*\),\{0,1\}$/\1/p' | head -1)
if [ -n "$planned_world" ] && [ "$planned_world" != "$world" ]; then
  echo "submit: $out is a dataset of $planned_world ranks, not $world; call submit.sh $out $planned_world" >&2
  exit 2
fi

# 2. What Slurm already has: the pending or running tasks of the jobs recorded here.
declare -A kind=()
while IFS=$'\t' read -r k id _; do
  [ -n "${id:-}" ] && kind[$id]=$k
done <"$jobs_file"
active=() deps=() finalizers=()
if [ ${#kind[@]} -gt 0 ]; then
  if ! queue=$(squeue -h -r -u "$(id -un)" -o '%F %K %T'); then
    echo "submit: squeue failed: cannot tell which ranks Slurm already has; nothing submitted" >&2
    exit 1
  fi
  while read -r job task state; do
    [ -n "${job:-}" ] || continue
    case $state in
      COMPLETED|CANCELLED|FAILED|TIMEOUT|NODE_FAIL|PREEMPTED|BOOT_FAIL|DEADLINE|OUT_OF_MEMORY) continue ;;
    esac
    case ${kind[$job]:-} in
      array) active+=("$task"); deps+=("${job}_$task") ;;
      finalize) finalizers+=("$job") ;;
    esac
  done <<<"$queue"
fi

# Array specs <-> rank lists.
expand() {
  local part
  local IFS=,
  for part in $1; do
    case $part in
      *-*) seq "${part%-*}" "${part#*-}" ;;
      ?*) echo "$part" ;;
    esac
  done
}
spec() {
  local first='' last='' r s=''
  for r in "$@"; do
    if [ -n "$last" ] && [ "$r" -eq $((last + 1)) ]; then last=$r; continue; fi
    [ -n "$first" ] && s+="${s:+,}$first$([ "$first" = "$last" ] || echo "-$last")"
    first=$r last=$r
  done
  [ -n "$first" ] && s+="${s:+,}$first$([ "$first" = "$last" ] || echo "-$last")"
  echo "$s"
}
# shellcheck disable=SC2046  # split on purpose: rank numbers, one a line (none: no argument)
active_spec=$(spec $(printf '%s\n' "${active[@]}" | sort -n -u))
[ -n "$active_spec" ] && echo "active=$active_spec"

# 3. What needs a run: incomplete ranks (interrupted or not started), with --retry-failed also
# the completed ranks with failed shapes, that Slurm does not have.
todo=()
for r in $(expand "$("$bin" status "$out" "${which[@]}")"); do
  case " ${active[*]} " in *" $r "*) ;; *) todo+=("$r") ;; esac
done
todo_spec=$(spec "${todo[@]}")
running=$(printf '%s\n' "$status_json" | grep -c '"state": "running"' || true)

record() { printf '%s\t%s\t%s\t%s\n' "$1" "$2" "$3" "$(date +%s)" >>"$jobs_file"; }
submit_finalize() {  # $1: dependency list (job ids or JOB_TASK), may be empty
  local dep=() fin
  [ -n "$1" ] && dep=(--dependency="afterok:$1" --kill-on-invalid-dep=yes)
  fin=$(sbatch --parsable "${dep[@]}" --job-name=gen-dataset-finalize \
    --output="$logs/gen-dataset-finalize-%j.out" "$here/finalize.sbatch" "$out" | cut -d';' -f1)
  record finalize "$fin" -
  echo "finalize_job=$fin"
}
join_colon() { local IFS=:; echo "$*"; }

if [ -z "$todo_spec" ]; then
  if [ ${#finalizers[@]} -gt 0 ]; then
    echo "submit: ${active_spec:+ranks $active_spec are pending or running in Slurm; }finalize job ${finalizers[*]} is waiting" >&2
  elif [ ${#active[@]} -gt 0 ]; then
    echo "submit: ranks $active_spec are pending or running in Slurm; submitting only a finalize job after them" >&2
    submit_finalize "$(join_colon "${deps[@]}")"
    exit 0
  elif [ "$running" -gt 0 ]; then
    echo "submit: $running rank(s) are running outside the jobs recorded in $jobs_file; call again when they have ended" >&2
  elif printf '%s\n' "$status_json" | grep -q '"manifest": "complete"'; then
    echo "submit: every rank is complete and $out/manifest.json describes them" >&2
  else
    submit_finalize ""
    exit 0
  fi
  echo "nothing_to_do=1"
  exit 0
fi
rm -f "$out/manifest.json"   # a stale manifest must not outlive a resubmission

# 4. The array (indices are the ranks: GEN_DATASET_ARRAY_BASE=0, --world N), then one finalize
# job after it and after the tasks Slurm already had. An earlier finalize job still waiting
# would run too early: it is cancelled.
if [ ${#finalizers[@]} -gt 0 ]; then
  scancel "${finalizers[@]}"
  echo "submit: cancelled the waiting finalize job ${finalizers[*]} (a new one follows every rank)" >&2
fi
array=$(sbatch --parsable --array="$todo_spec" --job-name=gen-dataset --cpus-per-task="$cpus" \
  --output="$logs/gen-dataset-%A_%a.out" --export=ALL,GEN_DATASET_ARRAY_BASE=0 \
  "$here/gen-dataset.sbatch" "$out" --world "$world" "${run_flags[@]}" | cut -d';' -f1)
record array "$array" "$todo_spec"
echo "array_job=$array"
echo "array=$todo_spec"
submit_finalize "$(join_colon "$array" "${deps[@]}")"
echo "submit: ranks $todo_spec of $world submitted as job $array${active_spec:+ (ranks $active_spec were already in Slurm)}; logs in $logs" >&2
