#!/usr/bin/env bash
# Scale of distributed runs (docs/DISTRIBUTED.md, docs/PERFORMANCE.md):
#   1. plan time and plan size for a generated tree of FILES small OBJ files (default 50,000);
#   2. throughput of 1, 2 and 4 concurrent rank processes (one thread each, like Slurm tasks
#      with --cpus-per-task=1) on COPIES copies of tests/fixtures (15 shapes each) at depth 7,
#      plus 1 rank with 2 threads; wall time from the first start to the last rank's end, and
#      CPU seconds (user + sys) summed over the ranks.
# Medians of RUNS runs. Usage: scripts/bench/distributed.sh [RUNS] [FILES] [COPIES]  (3 50000 4)
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=${1:-3} files=${2:-50000} copies=${3:-4}
cargo build --release --quiet --bin gen-dataset
bin=${CARGO_TARGET_DIR:-target}/release/gen-dataset
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
median() { sort -g | awk '{a[NR]=$1} END{print a[int((NR+1)/2)]}'; }
now() { date +%s.%N; }

# 1. A tree of $files OBJ files, 100 per folder (shell builtins only: no fork per file).
obj=$'v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n'
for ((i = 0; i < files; i++)); do
  d=$work/tree/d$((i / 100))
  ((i % 100 == 0)) && mkdir -p "$d"
  printf '%s' "$obj" >"$d/f$i.obj"
done
times=()
for _ in $(seq "$runs"); do
  rm -rf "$work/plan-out"
  t0=$(now)
  "$bin" plan -i "$work/tree" -o "$work/plan-out" --world 64 >/dev/null
  t1=$(now)
  times+=("$(echo "$t1 - $t0" | bc)")
done
size=$(stat -c %s "$work/plan-out/plan.json")
echo "plan of $files files: median $(printf '%s\n' "${times[@]}" | median) s over $runs runs (all: ${times[*]}); plan.json $size bytes ($((size / files)) bytes per shape)"

# 2. Throughput of 1, 2, 4 ranks.
for c in $(seq "$copies"); do
  mkdir -p "$work/in/copy$c"
  cp -r tests/fixtures/. "$work/in/copy$c/"
done
shapes=$((15 * copies))
measure() { # label world threads
  local label=$1 world=$2 threads=$3 walls=() cpus=() points=0
  for _ in $(seq "$runs"); do
    local out=$work/out-$world-$threads
    rm -rf "$out"
    "$bin" plan -i "$work/in" --depth 7 -o "$out" --world "$world" >/dev/null
    local t0 t1 pids=()
    t0=$(now)
    for ((r = 0; r < world; r++)); do
      /usr/bin/time -f "%U %S" -o "$out.time$r" \
        "$bin" run -o "$out" --rank "$r" --threads "$threads" --progress quiet >/dev/null 2>&1 &
      pids+=($!)
    done
    for p in "${pids[@]}"; do wait "$p"; done
    t1=$(now)
    "$bin" finalize "$out" >/dev/null
    points=$(sed -n '/"totals"/,/}/p' "$out/manifest.json" | grep '"points"' | tr -dc 0-9)
    walls+=("$(echo "$t1 - $t0" | bc)")
    cpus+=("$(cat "$out".time* | awk '{s += $1 + $2} END {print s}')")
    rm -f "$out".time*
  done
  local w
  w=$(printf '%s\n' "${walls[@]}" | median)
  echo "$label: median wall ${w}s over $runs runs (all: ${walls[*]}); CPU s (user+sys, all ranks) median $(printf '%s\n' "${cpus[@]}" | median); $shapes shapes, $points points; $(echo "scale=1; $shapes / $w" | bc) shapes/s, $(echo "scale=2; $points / $w / 1000000" | bc) M points/s"
}
measure "1 task x 1 thread " 1 1
measure "2 tasks x 1 thread" 2 1
measure "4 tasks x 1 thread" 4 1
measure "1 task x 2 threads" 1 2
