#!/usr/bin/env bash
# Meshing timings (docs/PERFORMANCE.md): `gen-dataset mesh` on the shared spot (5,856 faces)
# labelled at depth 9 and 10, two threads, median of N runs each. Reports the marching-cubes
# seconds the verb prints, the whole verb's wall time (read + mesh + write PLY) and peak RSS.
# Usage: scripts/bench/mesh.sh [RUNS]   (default 5)
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=${1:-5}
cargo build --release --quiet --bin gen-dataset
bin=${CARGO_TARGET_DIR:-target}/release/gen-dataset
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
spot=tests/fixtures/classic/spot_triangulated.obj
median() { sort -g | awk '{a[NR]=$1} END{print a[int((NR+1)/2)]}'; }
for depth in 9 10; do
  "$bin" -i "$spot" --depth "$depth" -o "$work/d$depth" --progress quiet >/dev/null
  mc=(); wall=(); rss=()
  for r in $(seq "$runs"); do
    RAYON_NUM_THREADS=2 /usr/bin/time -f "%e %M" -o "$work/t" "$bin" mesh "$work/d$depth" \
      --shape spot_triangulated.obj -o "$work/m.ply" >"$work/out"
    mc+=("$(sed -n 's/.*marching cubes \([0-9.]*\),.*/\1/p' "$work/out")")
    read -r t m <"$work/t"
    wall+=("$t"); rss+=("$m")
  done
  faces=$(sed -n 's/.* \([0-9]*\) faces/\1/p' "$work/out")
  echo "spot depth $depth ($faces faces): marching cubes median $(printf '%s\n' "${mc[@]}" | median) s," \
    "whole verb median $(printf '%s\n' "${wall[@]}" | median) s," \
    "peak RSS median $(( $(printf '%s\n' "${rss[@]}" | median) / 1024 )) MiB over $runs runs" \
    "(marching cubes: ${mc[*]}; wall: ${wall[*]})"
done
