#!/usr/bin/env bash
# Side-by-side octree and label stage times of two gen-dataset binaries (issue 21: the exact
# triangle-box test against the widened f64 one), interleaved run by run so both see the same
# machine load. Shapes: the shared spot (5,856 faces) and the MakeHuman casual suit garment
# (tests/fixtures/garments/makehuman/female_casualsuit01.obj), depths 8 and 10, one shape per
# run, `--orient none --threads 2`; the stage seconds come from the run's stats/00000.json.
#
#   scripts/bench/octree-ab.sh OLD_BIN NEW_BIN [RUNS]     (default 7 runs per binary and case)
#
# Prints, per case, the median octree and label seconds of each binary and their ratio new/old.
set -euo pipefail
cd "$(dirname "$0")/../.."
old=$1 new=$2 runs=${3:-7}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
stage() { # bin input depth -> "octree label"
  "$1" -i "$2" --depth "$3" --threads 2 --orient none -o "$work/out" --overwrite --progress quiet >/dev/null
  python3 -c 'import json,sys; s=json.load(open(sys.argv[1]))["stage_seconds"]; print(s["octree"], s["label"])' \
    "$work/out/stats/00000.json"
}
median() { sort -g | awk '{a[NR]=$1} END{print a[int((NR+1)/2)]}'; }
for input in tests/fixtures/classic/spot_triangulated.obj tests/fixtures/garments/makehuman/female_casualsuit01.obj; do
  for depth in 8 10; do
    : >"$work/old" ; : >"$work/new"
    for _ in $(seq "$runs"); do
      stage "$old" "$input" "$depth" >>"$work/old"
      stage "$new" "$input" "$depth" >>"$work/new"
    done
    oo=$(cut -d' ' -f1 "$work/old" | median); ol=$(cut -d' ' -f2 "$work/old" | median)
    no=$(cut -d' ' -f1 "$work/new" | median); nl=$(cut -d' ' -f2 "$work/new" | median)
    python3 -c 'import sys; n,d,oo,no,ol,nl=sys.argv[1],sys.argv[2],*map(float,sys.argv[3:]); print(f"{n} depth {d}: octree old {oo:.4f} s new {no:.4f} s (x{no/oo:.3f}); label old {ol:.4f} s new {nl:.4f} s (x{nl/ol:.3f})")' \
      "$(basename "$input")" "$depth" "$oo" "$no" "$ol" "$nl"
  done
done
