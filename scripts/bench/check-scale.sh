#!/usr/bin/env bash
# Readers at dataset scale (issue 36): the time of the run that writes N shapes and of
# `gen-dataset check` on its output, for N shapes in one shard and in shards of N/10 shapes.
# The shapes are N small closed boxes of different proportions (one OBJ each), labelled at
# depth DEPTH with the per-shape tables a trainer asks for (a surface cloud and two sample
# sets), so `check` reads four tables per shard. A reader that reopens a shard per shape is
# quadratic in shapes per shard: its check/run ratio grows with N in the one-shard column.
#
# Usage: scripts/bench/check-scale.sh [N ...]        (default: 3000 10000)
# Environment:
#   DEPTH        octree depth [5]
#   BIN          the gen-dataset binary [target/release/gen-dataset, built here]
#   BASE_BIN     a second binary to time side by side (e.g. a build of an older commit)
#   LAYOUTS      which layouts to run: "one ten", "one" or "ten" [one ten]
#   WORK         scratch folder, kept [a new one under /tmp, removed at the end]
# Prints one line per (binary, N, layout): shards, run seconds, check seconds, ratio.
set -euo pipefail
cd "$(dirname "$0")/../.."
depth=${DEPTH:-5}
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(3000 10000)
if [ -z "${BIN:-}" ]; then
  cargo build --release --quiet --bin gen-dataset
  BIN=${CARGO_TARGET_DIR:-target}/release/gen-dataset
fi
if [ -n "${WORK:-}" ]; then
  mkdir -p "$WORK"
  work=$WORK
else
  work=$(mktemp -d /tmp/check-scale.XXXXXX)
  trap 'rm -rf "$work"' EXIT
fi

boxes() { # N DIR: N boxes, box00000.obj ..., sides 1 + (s%7)/10, 1 + (s%5)/5, 1 + (s%3)*0.3
  mkdir -p "$2"
  awk -v n="$1" -v dir="$2" 'BEGIN {
    for (s = 0; s < n; s++) {
      a = 1 + (s % 7) * 0.1; b = 1 + (s % 5) * 0.2; c = 1 + (s % 3) * 0.3
      f = sprintf("%s/box%05d.obj", dir, s)
      for (v = 0; v < 8; v++)
        printf "v %g %g %g\n", (v % 2) * a, (int(v / 2) % 2) * b, (int(v / 4) % 2) * c > f
      printf "f 1 3 4\nf 1 4 2\nf 5 6 8\nf 5 8 7\nf 1 2 6\nf 1 6 5\n" > f
      printf "f 3 7 8\nf 3 8 4\nf 1 5 7\nf 1 7 3\nf 2 4 8\nf 2 8 6\n" > f
      close(f)
    }
  }'
}

seconds() { # COMMAND...: runs it, prints its wall seconds; fails when it fails
  local t0 t1
  t0=$(date +%s.%N)
  "$@" >/dev/null
  t1=$(date +%s.%N)
  awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.2f", b - a }'
}

one() { # BIN N LAYOUT
  local bin=$1 n=$2 layout=$3 out=$work/out-$n-$3 shard_size
  # One shard: a size no run of these reaches. Ten shards: a tenth of the one-shard points file.
  if [ "$layout" = one ]; then shard_size=100GiB; else
    shard_size=$(( $(stat -c %s "$work"/out-"$n"-one/points/*.parquet) / 10 + 1 ))
  fi
  rm -rf "$out"
  local run check shards
  run=$(seconds "$bin" -i "$work/in-$n" -o "$out" --depth "$depth" --progress quiet \
    --shard-size "$shard_size" --surface-points 256 --samples uniform:8,random:1000)
  check=$(seconds "$bin" check "$out")
  shards=$(find "$out/points" -name '*.parquet' | wc -l)
  awk -v b="$(basename "$bin")" -v n="$n" -v l="$layout" -v s="$shards" -v r="$run" -v c="$check" \
    'BEGIN { printf "%-14s %6d shapes  %-4s %3d shards  run %7.2f s  check %7.2f s  check/run %5.2f\n", b, n, l, s, r, c, c / r }'
}

for n in "${sizes[@]}"; do
  [ -d "$work/in-$n" ] || boxes "$n" "$work/in-$n"
  for bin in "$BIN" ${BASE_BIN:+"$BASE_BIN"}; do
    for layout in ${LAYOUTS:-one ten}; do
      [ "$layout" = one ] || [ -d "$work/out-$n-one" ] || one "$bin" "$n" one >/dev/null
      one "$bin" "$n" "$layout"
    done
  done
done
