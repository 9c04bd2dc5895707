#!/usr/bin/env bash
# Do two gen-dataset binaries write the same rows? Both label 11 inputs (spot at depth 9, and at
# 8 with --closest global; the MakeHuman garment; truck x2 (examples/subdivide of the bench
# truck, twice) at depth 9 with and without orientation; blub; the five topology fixtures at
# depth 7) and scripts/bench/same_rows.py compares every column of every table but shapes/
# (which holds timings). For a change meant to keep every label and distance bit for bit.
#
#   scripts/bench/same-rows.sh OLD_BIN NEW_BIN
#
# Needs the bench venv's pyarrow (scripts/bench/compare.sh makes it; GEN_DATASET_BENCH_VENV).
# Prints "NAME: same" or "NAME: DIFFERENT" per input; exits 1 when any differs or fails.
set -euo pipefail
cd "$(dirname "$0")/../.."
old=$(realpath "$1") new=$(realpath "$2")
py=${GEN_DATASET_BENCH_VENV:-$HOME/.cache/gen-dataset-bench/venv}/bin/python
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cargo build --release --quiet --example subdivide
target/release/examples/subdivide scripts/bench/data/truck/model_normalized.obj 2 "$work/truck2.obj"
fail=0
run() { # NAME ARGS...
  local name=$1
  shift
  for b in old new; do
    local bin=$old
    [[ $b == new ]] && bin=$new
    if ! "$bin" "$@" -o "$work/$b" --overwrite --progress quiet >/dev/null 2>&1; then
      echo "$name: $b failed"
      fail=1
    fi
  done
  if "$py" scripts/bench/same_rows.py "$work/old" "$work/new"; then
    echo "$name: same"
  else
    echo "$name: DIFFERENT"
    fail=1
  fi
}
f=tests/fixtures
run spot9 -i $f/classic/spot_triangulated.obj --depth 9
run spot8-global -i $f/classic/spot_triangulated.obj --depth 8 --closest global
run garment9 -i $f/garments/makehuman/female_casualsuit01.obj --depth 9
run truck2-9-none -i "$work/truck2.obj" --depth 9 --orient none
run truck2-9 -i "$work/truck2.obj" --depth 9
run blub8 -i $f/classic/blub_open.obj --depth 8
for t in $f/topology/*.obj; do
  run "$(basename "$t" .obj)-7" -i "$t" --depth 7
done
exit $fail
