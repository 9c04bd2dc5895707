#!/usr/bin/env bash
# Whole-run timings of the core targets (docs/PERFORMANCE.md), median of N runs each:
#   1. the shared spot (5,856 faces) at depth 8 on one thread, core stages only;
#   2. spot subdivided twice (93,696 faces) at depth 10 on two threads, with peak RSS;
#   3. the everyday call with orientation; and orientation of the 94k-face mesh alone.
# Usage: scripts/bench/core.sh [RUNS]   (default 5)
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=${1:-5}
cargo build --release --quiet --bin gen-dataset --example subdivide
bin=target/release/gen-dataset
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
spot=tests/fixtures/classic/spot_triangulated.obj
target/release/examples/subdivide "$spot" 2 "$work/spot94k.obj" 2>/dev/null

measure() { # name threads depth input orient
  local name=$1 threads=$2 depth=$3 input=$4 orient=$5 times=() rss=()
  for r in $(seq "$runs"); do
    /usr/bin/time -f "%e %M" -o "$work/t" "$bin" -i "$input" --depth "$depth" --threads "$threads" \
      --orient "$orient" -o "$work/out" --overwrite --progress quiet >/dev/null
    read -r t m <"$work/t"
    times+=("$t"); rss+=("$m")
  done
  local mt mr
  mt=$(printf '%s\n' "${times[@]}" | sort -g | awk '{a[NR]=$1} END{print a[int((NR+1)/2)]}')
  mr=$(printf '%s\n' "${rss[@]}" | sort -g | awk '{a[NR]=$1} END{print a[int((NR+1)/2)]}')
  echo "$name: median wall ${mt} s, median peak RSS $((mr / 1024)) MiB over $runs runs (all: ${times[*]})"
}
measure "spot depth 8, 1 thread, core only (--orient none)" 1 8 "$spot" none
measure "spot 94k faces depth 10, 2 threads, core only (--orient none)" 2 10 "$work/spot94k.obj" none
measure "spot depth 8, 2 threads, with orientation" 2 8 "$spot" visibility
cargo build --release --quiet --example orient_bench
echo "orientation alone: $(target/release/examples/orient_bench "$work/spot94k.obj" "$runs")"
