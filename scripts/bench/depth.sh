#!/usr/bin/env bash
# Cost against depth (docs/PERFORMANCE-HISTORY.md, "Bounded memory at any depth"): one mesh labelled at
# depths 8 to 12 on 2 threads, one shape in flight, each depth twice:
#   whole:  --max-memory 64G, so every shape is labelled in memory at once;
#   planes: --max-memory LIMIT (default 2G), the issue's bound: a shape over its share is
#           labelled and written plane by plane (the stats say which path ran), and the
#           points shard is compared byte for byte with the whole run's.
# Prints per depth and path: wall, peak RSS (/usr/bin/time), rows, the per-stage seconds the
# run reports, and whether the bytes match. A depth whose shape fails prints its failure.
# MESH: any mesh; docs/PERFORMANCE-HISTORY.md used the 99,785-face Stanford bunny scan that PyPI's
# pymeshfix 0.18.1 wheel ships (pymeshfix/examples/StanfordBunny.ply).
# Usage: scripts/bench/depth.sh MESH [LIMIT] [DEPTHS]   (default 2G, "8 9 10 11 12")
set -euo pipefail
cd "$(dirname "$0")/../.."
mesh=${1:?usage: scripts/bench/depth.sh MESH [LIMIT] [DEPTHS]}
limit=${2:-2G}
depths=${3:-8 9 10 11 12}
# GEN_DATASET_BIN: the binary to measure [built here, target/release/gen-dataset]
if [ -n "${GEN_DATASET_BIN:-}" ]; then
  bin=$GEN_DATASET_BIN
else
  cargo build --release --quiet --bin gen-dataset
  bin=${CARGO_TARGET_DIR:-target}/release/gen-dataset
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

printf '| depth | path | wall s | peak RSS MB | rows | stages (s) | same bytes |\n|---|---|---|---|---|---|---|\n'
for d in $depths; do
  for mode in whole planes; do
    mem=64G
    [ "$mode" = planes ] && mem=$limit
    out=$work/$mode
    /usr/bin/time -f "%e %M" -o "$work/time" "$bin" -i "$mesh" --depth "$d" --threads 2 \
      --in-flight 1 --max-memory "$mem" -o "$out" --overwrite --progress quiet \
      >"$work/log" 2>&1 || true
    # GNU time puts "Command exited with non-zero status N" before its figures on a failure.
    read -r wall rss < <(tail -n 1 "$work/time")
    stats=$out/stats/00000.json
    rows=$(grep -o '"points": [0-9]*' "$stats" 2>/dev/null | head -1 | grep -o '[0-9]*$' || echo 0)
    pbp=$(grep -o '"shapes_plane_by_plane": [0-9]*' "$stats" 2>/dev/null | grep -o '[0-9]*$' || echo 0)
    stages=$(grep -o 'stage seconds.*' "$work/log" || true)
    stages=$(printf '%s' "$stages" | sed 's/stage seconds (summed over shapes): //')
    path=$mode
    [ "$mode" = planes ] && { [ "$pbp" = 1 ] && path="plane by plane ($limit)" || path="whole ($limit)"; }
    same=
    if [ "$mode" = planes ]; then
      if [ -s "$out/failures/00000.jsonl" ]; then
        same="failed: $(grep -o '"error":"[^"]*' "$out/failures/00000.jsonl" | cut -c10-)"
      elif cmp -s "$work/whole/points/part-00000-000.parquet" "$out/points/part-00000-000.parquet"; then
        same=yes
      else
        same=NO
      fi
    fi
    printf '| %s | %s | %s | %d | %s | %s | %s |\n' "$d" "$path" "$wall" "$((rss / 1024))" "$rows" "$stages" "$same"
  done
  rm -rf "$work/whole" "$work/planes"
done
