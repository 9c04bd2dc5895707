#!/usr/bin/env bash
# Rendered views (issue 15) as a run pays them: 24 views at 224x224 with RGBA and depth (the
# default maps) of a 56,160-face sphere and of spot subdivided once (23,424 faces) and twice
# (93,696 faces), depth 5, 2 threads, --orient none. Each figure is the median over RUNS runs of
# (a) the CPU seconds (user + sys of the whole process) with --views 24 minus those without,
# i.e. the work the views add, and (b) the wall time of the per-shape tables stage (the views
# alone) from OUT/stats/00000.json. On a loaded machine (b) is inflated; (a) / 2 is what the
# views would take on two free cores.
# Usage: scripts/bench/views.sh [RUNS]   (default 5)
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
python3 - "$work/sphere.obj" <<'PY'
import math, sys
seg, rings = 240, 118
v = ["v 0 0 0.5"] + ["v %.7f %.7f %.7f" % (0.5 * math.sin(math.pi * r / rings) * math.cos(2 * math.pi * s / seg),
     0.5 * math.sin(math.pi * r / rings) * math.sin(2 * math.pi * s / seg), 0.5 * math.cos(math.pi * r / rings))
     for r in range(1, rings) for s in range(seg)] + ["v 0 0 -0.5"]
f = [(1, 2 + s, 2 + (s + 1) % seg) for s in range(seg)]
for r in range(rings - 2):
    for s in range(seg):
        a, b = 2 + r * seg + s, 2 + r * seg + (s + 1) % seg
        f += [(a, a + seg, b + seg), (a, b + seg, b)]
base = 2 + (rings - 2) * seg
f += [(base + s, len(v), base + (s + 1) % seg) for s in range(seg)]
open(sys.argv[1], "w").write("\n".join(v) + "\n" + "\n".join("f %d %d %d" % t for t in f) + "\n")
PY
median() { sort -g | awk '{a[NR]=$1} END{print a[int((NR+1)/2)]}'; }
cpu() { # input views -> "cpu_seconds stage_wall"
  /usr/bin/time -f "%U %S" -o "$work/time" "$bin" -i "$1" -d 5 --orient none --threads 2 \
    -o "$work/out" --overwrite --progress quiet --views "$2" >/dev/null
  local t; t=$(awk '{print $1 + $2}' "$work/time")
  local s; s=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["stage_seconds"].get("samples", 0))' "$work/out/stats/00000.json")
  echo "$t $s"
}
printf '%-10s %8s %16s %18s\n' mesh faces "views CPU-s" "views stage wall"
for m in spot-1 sphere spot-2; do
  d=(); w=()
  for r in $(seq "$runs"); do
    read -r a _ < <(cpu "$work/$m.obj" 0)
    read -r b s < <(cpu "$work/$m.obj" 24)
    d+=("$(python3 -c "print(max(0.0, $b - $a))")"); w+=("$s")
  done
  faces=$(grep -c '^f ' "$work/$m.obj")
  printf '%-10s %8s %16s %18s\n' "$m" "$faces" "$(printf '%s\n' "${d[@]}" | median)" "$(printf '%s\n' "${w[@]}" | median)"
done
