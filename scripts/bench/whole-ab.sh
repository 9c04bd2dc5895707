#!/usr/bin/env bash
# Whole runs of two gen-dataset binaries side by side, alternating run by run so both see the
# same machine load (docs/PERFORMANCE.md, issue 16 fifth sitting). Each run labels MESH at
# DEPTH, `--orient none --threads 2`, one shape; wall and CPU (user + system) from GNU time,
# the label, octree and write seconds from the run's stats/00000.json.
#
#   scripts/bench/whole-ab.sh OLD_BIN NEW_BIN MESH DEPTH [RUNS]   (default 7 runs per binary)
#
# Prints per binary the medians of wall, CPU, label, octree and write, and every wall.
set -euo pipefail
old=$1 new=$2 mesh=$3 depth=$4 runs=${5:-7}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for _ in $(seq "$runs"); do
  for b in old new; do
    bin=${!b}
    /usr/bin/time -f "%e %U %S" -o "$work/time" "$bin" -i "$mesh" --depth "$depth" --threads 2 \
      --orient none -o "$work/out-$b" --overwrite --progress quiet >/dev/null 2>&1
    python3 - "$b" "$work/time" "$work/out-$b/stats/00000.json" >>"$work/rows" <<'PY'
import json, sys
b, time, stats = sys.argv[1:]
w, u, s = map(float, open(time).read().split()[-3:])
t = json.load(open(stats))
print(b, w, u + s, t["stage_seconds"]["label"], t["stage_seconds"]["octree"], t["write_seconds"])
PY
  done
done
python3 - "$work/rows" <<'PY'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1])]
for b in ("old", "new"):
    rs = [list(map(float, r[1:])) for r in rows if r[0] == b]
    med = [statistics.median(c) for c in zip(*rs)]
    print(f"{b}: wall {med[0]:.3f} s, CPU {med[1]:.2f} s, label {med[2]:.3f} s, "
          f"octree {med[3]:.3f} s, write {med[4]:.3f} s; walls {[r[0] for r in rs]}")
PY
