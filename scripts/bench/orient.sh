#!/usr/bin/env bash
# What orientation costs (docs/PERFORMANCE.md, "Orientation"), median of RUNS alternating runs:
#   1. the everyday call on ShapeNet-sized meshes (the shapenet_v2 fixture set, spot, the
#      truck) at depth 8 on 2 threads: default orientation against --orient none, as a ratio;
#   2. orientation alone (examples/orient_bench) on big meshes: the truck subdivided to 0.93 M
#      and 3.7 M faces, spot subdivided to 1.5 M faces.
# With BASELINE (another gen-dataset binary, e.g. an older build), part 1 runs it too, in the
# same alternation, so both are measured side by side on the same machine state.
# Usage: scripts/bench/orient.sh [RUNS] [BASELINE]   (default 5 runs)
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=${1:-5}
baseline=${2:-}
cargo build --release --quiet --bin gen-dataset --example subdivide --example orient_bench
bin=target/release/gen-dataset
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

median() { sort -g | awk '{a[NR]=$1} END{print a[int((NR+1)/2)]}'; }
wall() { # BIN ARGS...: seconds of one run
  local s e
  s=$(date +%s.%N)
  "$@" >/dev/null 2>&1
  e=$(date +%s.%N)
  echo "$e - $s" | bc
}

inputs=(
  "shapenet_v2 set|-i tests/fixtures/shapenet_v2 --source shapenet"
  "spot|-i tests/fixtures/classic/spot_triangulated.obj"
  "truck|-i tests/fixtures/gltf/CesiumMilkTruck.glb"
)
echo "== whole runs, depth 8, 2 threads, median of $runs (alternating)"
for entry in "${inputs[@]}"; do
  name=${entry%%|*}
  read -r -a args <<<"${entry#*|}"
  declare -a none=() vis=() base=()
  for _ in $(seq "$runs"); do
    common=("${args[@]}" --depth 8 --threads 2 -o "$work/out" --overwrite --progress quiet)
    none+=("$(wall "$bin" "${common[@]}" --orient none)")
    vis+=("$(wall "$bin" "${common[@]}")")
    if [ -n "$baseline" ]; then
      base+=("$(wall "$baseline" "${common[@]}")")
    fi
  done
  mn=$(printf '%s\n' "${none[@]}" | median)
  mv=$(printf '%s\n' "${vis[@]}" | median)
  line="$name: --orient none ${mn} s, default ${mv} s, ratio $(echo "scale=2; $mv / $mn" | bc)"
  if [ -n "$baseline" ]; then
    mb=$(printf '%s\n' "${base[@]}" | median)
    line+="; baseline default ${mb} s (ratio to none $(echo "scale=2; $mb / $mn" | bc))"
  fi
  echo "$line"
done

echo "== orientation alone, 2 threads"
truck=tests/fixtures/gltf/CesiumMilkTruck.glb
target/release/examples/subdivide "$truck" 4 "$work/truck_l4.obj" 2>/dev/null
target/release/examples/subdivide "$truck" 5 "$work/truck_l5.obj" 2>/dev/null
target/release/examples/subdivide tests/fixtures/classic/spot_triangulated.obj 4 "$work/spot_l4.obj" 2>/dev/null
for m in truck_l4 spot_l4 truck_l5; do
  echo "$m: $(target/release/examples/orient_bench "$work/$m.obj" "$runs")"
done
