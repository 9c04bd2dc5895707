#!/usr/bin/env bash
# Plane by plane against in memory, for two gen-dataset binaries side by side (issue 16 item 2:
# the plane index by blocks of leaves, so a batch of planes no longer re-scans every leaf). Per
# run, each binary labels MESH at DEPTH twice, `--threads $THREADS` (default 2) and
# `--in-flight 1`: with --max-memory
# 64G (in memory) and with LIMIT (small enough that the shape goes plane by plane; the run's
# stats must say so). The four runs are interleaved so all see the same machine load.
#
#   scripts/bench/planes-ab.sh OLD_BIN NEW_BIN MESH DEPTH LIMIT [RUNS]   (default 5 runs)
#
# Prints per binary and path the median wall seconds and the median labelling + writing
# seconds (in memory: the label and write stages; plane by plane the writer labels, so its
# write stage holds both), the ratio plane by plane / in memory, and whether every plane-by-
# plane points shard equals the in-memory one byte for byte.
set -euo pipefail
old=$1 new=$2 mesh=$3 depth=$4 limit=$5 runs=${6:-5} threads=${THREADS:-2}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
one() { # bin mem out -> "wall label+write plane_by_plane"
  /usr/bin/time -f "%e" -o "$work/time" "$1" -i "$mesh" --depth "$depth" --threads "$threads" \
    --in-flight 1 --max-memory "$2" -o "$3" --overwrite --progress quiet >/dev/null 2>&1
  python3 -c 'import json,sys
s=json.load(open(sys.argv[1])); t=s["stage_seconds"]; p=s.get("shapes_plane_by_plane", 0)
w=s["write_seconds"]
print(open(sys.argv[2]).read().split()[-1], w if p else t["label"] + w, p)' \
    "$3/stats/00000.json" "$work/time"
}
median() { sort -g | awk '{a[NR]=$1} END{print a[int((NR+1)/2)]}'; }
same=yes
for _ in $(seq "$runs"); do
  for b in old new; do
    bin=${!b}
    one "$bin" 64G "$work/$b-whole" >>"$work/$b-whole.txt"
    one "$bin" "$limit" "$work/$b-planes" >>"$work/$b-planes.txt"
    cmp -s "$work/$b-whole/points/part-00000-000.parquet" "$work/$b-planes/points/part-00000-000.parquet" || same=NO
  done
done
echo "$mesh depth $depth, --threads $threads, plane by plane at --max-memory $limit, $runs runs; load average at the end: $(cut -d' ' -f1-3 /proc/loadavg)"
for b in old new; do
  [ "$(awk '$3 != 1' "$work/$b-planes.txt" | wc -l)" = 0 ] || echo "$b: a $limit run did not go plane by plane"
  ww=$(cut -d' ' -f1 "$work/$b-whole.txt" | median); wl=$(cut -d' ' -f2 "$work/$b-whole.txt" | median)
  pw=$(cut -d' ' -f1 "$work/$b-planes.txt" | median); pl=$(cut -d' ' -f2 "$work/$b-planes.txt" | median)
  python3 -c 'import sys; b,ww,wl,pw,pl=sys.argv[1],*map(float,sys.argv[2:]); print(f"{b}: in memory wall {ww:.2f} s, label+write {wl:.2f} s; plane by plane wall {pw:.2f} s (x{pw/ww:.3f}), label+write {pl:.2f} s (x{pl/wl:.3f})")' \
    "$b" "$ww" "$wl" "$pw" "$pl"
done
echo "plane-by-plane shards equal to in memory: $same"
