#!/usr/bin/env bash
# The samples stage (issue 14), as a run pays it: 100,000 near-surface samples (NDF's sigmas
# 0.08/0.02/0.003, shares 1/49/50) with 3PSDF label, unsigned distance and occupancy, and the
# surface clouds 300,3000,10000 alone, on spot subdivided once (23,424 faces) and twice (93,696
# faces), depth 8, 2 threads, --orient none (orientation is benched on its own). Each figure is
# the median over RUNS runs of the stage's own time from OUT/stats/00000.json (one shape, so the
# stage has both threads to itself), next to the octree and label stages of the same runs.
# Usage: scripts/bench/samples.sh [RUNS]   (default 5)
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=${1:-5}
cargo build --release --quiet --bin gen-dataset --example subdivide
bin=target/release/gen-dataset
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
spot=tests/fixtures/classic/spot_triangulated.obj
for level in 1 2; do
  target/release/examples/subdivide "$spot" "$level" "$work/spot-$level.obj" 2>/dev/null
done

median() { sort -g | awk '{a[NR]=$1} END{print a[int((NR+1)/2)]}'; }
stage() { # stats file, stage name
  python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["stage_seconds"].get(sys.argv[2], 0))' "$1" "$2"
}
measure() { # name input extra-flags...
  local name=$1 input=$2; shift 2
  local s=() o=() l=()
  for r in $(seq "$runs"); do
    "$bin" -i "$input" --depth 8 --threads 2 --orient none -o "$work/out" --overwrite \
      --progress quiet "$@" >/dev/null
    s+=("$(stage "$work/out/stats/00000.json" samples)")
    o+=("$(stage "$work/out/stats/00000.json" octree)")
    l+=("$(stage "$work/out/stats/00000.json" label)")
  done
  echo "$name: samples stage median $(printf '%s\n' "${s[@]}" | median) s (all: ${s[*]}); octree $(printf '%s\n' "${o[@]}" | median) s, label $(printf '%s\n' "${l[@]}" | median) s"
}
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
for level in 1 2; do
  faces=$(grep -c '^f ' "$work/spot-$level.obj")
  measure "spot $faces faces, 100k near-surface samples" "$work/spot-$level.obj" \
    --samples near-surface:100000:0.08/0.02/0.003:1/49/50
  measure "spot $faces faces, surface clouds 300,3000,10000" "$work/spot-$level.obj" \
    --surface-points 300,3000,10000
done
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
