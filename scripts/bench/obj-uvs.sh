#!/usr/bin/env bash
# OBJ loading with texture coordinates and materials (docs/PERFORMANCE.md, "Big meshes";
# issue 16): the CesiumMilkTruck subdivided 4 and 5 times by examples/subdivide (927,744 and
# 3,710,976 faces), with a `vt` per vertex, `f v/vt` faces (a tenth of them relative),
# `usemtl` every 5000 faces over four materials and a `.mtl` with a `map_Kd` texture, added by
# scripts/bench/obj-with-uvs.py. Then:
#   1. examples/load_bench MESH 1, RUNS times, old and new build alternately: wall, CPU and
#      MB/s of loading alone, and the digest of what was loaded (must be equal);
#   2. gen-dataset -i MESH --depth 6 --orient none --views 4 --threads 2, old and new: every
#      output file but the run's statistics, logs, manifest and shapes table byte-identical
#      (points, views), the shapes rows identical but for their stage seconds (with a Python
#      that has pyarrow: GEN_DATASET_BENCH_VENV, default ~/.cache/gen-dataset-bench/venv).
# Usage: scripts/bench/obj-uvs.sh [RUNS] OLD_DIR
#   RUNS default 5; OLD_DIR: the target/release of a build before the fast path read UVs and
#   materials (it needs examples/load_bench: copy examples/load_bench.rs into that tree).
# Env: OBJ_UVS_WORK (where the meshes are made; default a temporary folder).
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=${1:-5}
old=$(realpath "${2:?usage: obj-uvs.sh [RUNS] OLD_DIR}")
cargo build --release --quiet --bin gen-dataset --example subdivide --example load_bench
new=$(realpath "${CARGO_TARGET_DIR:-target}/release")
work=${OBJ_UVS_WORK:-$(mktemp -d)}
mkdir -p "$work"
truck=scripts/bench/data/truck/model_normalized.obj
for l in 4 5; do
  [[ -s $work/truck$l.obj ]] || "$new/examples/subdivide" "$truck" "$l" "$work/truck$l.obj"
  [[ -s $work/truck${l}_uv.obj ]] || python3 scripts/bench/obj-with-uvs.py "$work/truck$l.obj" "$work/truck${l}_uv.obj"
done
echo "machine: $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%FT%TZ)"

median() { sort -g | awk '{a[NR]=$1} END{print a[int((NR+1)/2)]}'; }
for m in truck4_uv truck5_uv; do
  : >"$work/$m.old" && : >"$work/$m.new"
  for _ in $(seq "$runs"); do
    for b in old new; do
      dir=$old && [[ $b == new ]] && dir=$new
      "$dir/examples/load_bench" "$work/$m.obj" 1 >"$work/$m.$b.out"
      # "  run: W s wall, C s CPU, R MB/s" and "  digest HEX (counts ...)"
      awk '/run:/{print $2, $5}' "$work/$m.$b.out" >>"$work/$m.$b"
      grep digest "$work/$m.$b.out" >"$work/$m.$b.digest"
    done
  done
  mb=$(stat -c %s "$work/$m.obj" | awk '{print $1 / 1e6}')
  for b in old new; do
    w=$(cut -d' ' -f1 "$work/$m.$b" | median)
    c=$(cut -d' ' -f2 "$work/$m.$b" | median)
    echo "$m ($mb MB) $b: median $w s wall ($(tr '\n' ' ' <"$work/$m.$b" | cut -c1-200)), $c s CPU," \
      "$(awk -v a="$mb" -v b="$w" 'BEGIN{printf "%.0f", a / b}') MB/s, $(awk -v a="$mb" -v b="$c" 'BEGIN{printf "%.0f", a / b}') MB per CPU s"
  done
  if cmp -s "$work/$m.old.digest" "$work/$m.new.digest"; then
    echo "$m: same mesh, UVs and materials: $(cut -c1-80 "$work/$m.new.digest")"
  else
    echo "$m: DIGESTS DIFFER"; cat "$work/$m.old.digest" "$work/$m.new.digest"; exit 1
  fi
done

# The views (and labels) from either build, file by file.
for b in old new; do
  dir=$old && [[ $b == new ]] && dir=$new
  /usr/bin/time -f "%e s wall, %U + %S s CPU, %M KiB peak" -o "$work/views.$b.time" \
    "$dir/gen-dataset" -i "$work/truck4_uv.obj" --depth 6 --orient none --views 4 --threads 2 \
    -o "$work/views.$b" --overwrite --progress quiet >/dev/null
  echo "views $b: $(cat "$work/views.$b.time")"
  # manifest.json and the shapes table hold the run's stage seconds: compared below.
  (cd "$work/views.$b" && find . -type f ! -path './stats/*' ! -path './logs/*' ! -name '*.log' \
    ! -name manifest.json ! -path './shapes/*' -print0 | sort -z | xargs -0 sha256sum) >"$work/views.$b.sums"
done
if cmp -s "$work/views.old.sums" "$work/views.new.sums"; then
  echo "views: $(wc -l <"$work/views.new.sums") output files byte-identical (points, views, ...)"
else
  echo "views: OUTPUTS DIFFER"; diff "$work/views.old.sums" "$work/views.new.sums" || true; exit 1
fi
py=${GEN_DATASET_BENCH_VENV:-$HOME/.cache/gen-dataset-bench/venv}/bin/python
if [[ -x $py ]] && "$py" -c 'import pyarrow' 2>/dev/null; then
  "$py" - "$work/views.old/shapes" "$work/views.new/shapes" <<'PY'
import sys
import pyarrow.parquet as pq
rows = [pq.read_table(d).to_pylist() for d in sys.argv[1:]]
strip = [[{k: v for k, v in r.items() if not (k.startswith("t_") and k.endswith("_s"))} for r in t] for t in rows]
assert strip[0] == strip[1], "shapes rows differ beyond the stage seconds"
print(f"shapes: {len(strip[0])} rows identical but for the stage seconds (t_*_s)")
PY
else
  echo "shapes: not compared (no Python with pyarrow at $py)"
fi
