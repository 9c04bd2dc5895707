#!/usr/bin/env bash
# Peak RSS over runs of many shapes (docs/RELIABILITY.md): N copies of the fixture meshes
# (.obj and .glb, cycled) at depth 8 on two threads, for N = 25, 50, 100, 200. A flat peak
# means memory depends on the shapes in flight, not on how many shapes the run has done.
# For N = 200 the RSS is also sampled every 0.1 s: peak over the first and last quarter.
# Usage: scripts/bench/rss-many-shapes.sh [DEPTH]   (default 8)
set -euo pipefail
cd "$(dirname "$0")/../.."
depth=${1:-8}
cargo build --release --quiet --bin gen-dataset
target=${CARGO_TARGET_DIR:-target}
bin=$target/release/gen-dataset
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mapfile -t meshes < <(find tests/fixtures -name '*.obj' -o -name '*.glb' | grep -v 3dfront_mini | sort)
mkdir -p "$work/in"
for i in $(seq 0 199); do
  m=${meshes[$((i % ${#meshes[@]}))]}
  cp "$m" "$work/in/$(printf '%03d' "$i")-$(basename "$m")"
done
echo "${#meshes[@]} distinct meshes, 200 copies, depth $depth"
for n in 25 50 100 200; do
  rm -rf "$work/sel" && mkdir "$work/sel"
  mapfile -t all < <(ls "$work/in")
  for f in "${all[@]:0:$n}"; do ln -s "$work/in/$f" "$work/sel/$f"; done
  /usr/bin/time -f "%e %M" -o "$work/t" "$bin" -i "$work/sel" --depth "$depth" --threads 2 \
    -o "$work/out" --overwrite --progress quiet >/dev/null || true
  read -r t m <"$work/t"
  echo "$n shapes: wall $t s, peak RSS $((m / 1024)) MiB"
done
# RSS over time for 200 shapes.
"$bin" -i "$work/sel" --depth "$depth" --threads 2 -o "$work/out2" --progress quiet >/dev/null &
pid=$!
: >"$work/rss"
while kill -0 "$pid" 2>/dev/null; do
  awk '/VmRSS/ {print $2}' "/proc/$pid/status" 2>/dev/null >>"$work/rss" || true
  sleep 0.1
done
wait "$pid" || true
awk '{a[NR]=$1} END {q=int(NR/4); m1=0; m4=0;
  for (i=1;i<=q;i++) if (a[i]>m1) m1=a[i];
  for (i=NR-q+1;i<=NR;i++) if (a[i]>m4) m4=a[i];
  printf "200 shapes, %d samples: peak RSS first quarter %d MiB, last quarter %d MiB\n", NR, m1/1024, m4/1024}' "$work/rss"
