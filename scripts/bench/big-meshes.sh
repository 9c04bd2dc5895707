#!/usr/bin/env bash
# Big meshes (docs/PERFORMANCE.md, "Big meshes"; issue 16): cost against faces, per stage.
# The CesiumMilkTruck (scripts/bench/data/truck, 3,624 faces) subdivided 2, 4 and 5 times
# (57,984, 927,744 and 3,710,976 faces) and blub subdivided 5 times (11,927,552 faces), by
# examples/subdivide, then:
#   1. examples/stage_bench MESH RUNS 9: load, clean, normalise, octree in process (wall, CPU);
#   2. gen-dataset -i MESH --depth 9 --threads 2 (default settings), RUNS times: wall, CPU
#      (user + system) and peak RSS from GNU time, stage seconds from OUT/stats/00000.json;
#   3. with a Python venv (scripts/bench/compare.sh makes it) the core on equal work: the
#      57,984-face truck at depth 9 and 10, gen-dataset --orient none against py3psdf
#      --closest open3d (rules v1) and --closest global (global closest point, face normals).
# Usage: scripts/bench/big-meshes.sh [RUNS] [OLD_DIR]   (RUNS default 3; OLD_DIR: a target/release
# of another build, whose gen-dataset and examples/stage_bench run alternately with these)
# Env: BIG_MESHES_WORK (where the meshes are made; default a temporary folder), BIG_MESHES_PARTS
# (default "1 2 3"), GEN_DATASET_BENCH_VENV (default ~/.cache/gen-dataset-bench/venv).
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=${1:-3}
old=${2:-}
parts=${BIG_MESHES_PARTS:-1 2 3}
cargo build --release --quiet --bin gen-dataset --example subdivide --example stage_bench
new=$(realpath "${CARGO_TARGET_DIR:-target}/release")
work=${BIG_MESHES_WORK:-$(mktemp -d)}
mkdir -p "$work"
truck=scripts/bench/data/truck/model_normalized.obj
for l in 2 4 5; do
  [[ -s $work/truck$l.obj ]] || "$new/examples/subdivide" "$truck" "$l" "$work/truck$l.obj"
done
[[ -s $work/blub5.obj ]] || "$new/examples/subdivide" tests/fixtures/classic/blub_open.obj 5 "$work/blub5.obj"
meshes=("$work/truck2.obj" "$work/truck4.obj" "$work/truck5.obj" "$work/blub5.obj")
builds=("$new")
[[ -n $old ]] && builds+=("$(realpath "$old")")
echo "machine: $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%FT%TZ)"

if [[ " $parts " == *" 1 "* ]]; then
  for m in "${meshes[@]}"; do
    for b in "${builds[@]}"; do
      echo "== stage_bench ($b)"
      "$b/examples/stage_bench" "$m" "$runs" 9
    done
  done
fi

whole() { # BIN MESH ARGS... -> one line: wall cpu rss_mib stage seconds
  local bin=$1 mesh=$2
  shift 2
  /usr/bin/time -f "%e %U %S %M" -o "$work/time" "$bin" -i "$mesh" "$@" -o "$work/out" \
    --overwrite --progress quiet >/dev/null
  read -r wall user sys rss <"$work/time"
  python3 - "$work/out/stats/00000.json" "$wall" "$user" "$sys" "$rss" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))["stage_seconds"]
wall, user, sys_, rss = map(float, sys.argv[2:])
stages = " ".join(f"{k} {s.get(k, 0):.2f}" for k in
                  ["load", "clean", "orient", "normalise", "octree", "label"])
print(f"wall {wall:.2f} s, CPU {user + sys_:.2f} s, peak RSS {rss / 1024:.0f} MiB; {stages}")
PY
}

if [[ " $parts " == *" 2 "* ]]; then
  for m in "${meshes[@]}"; do
    for r in $(seq "$runs"); do
      for b in "${builds[@]}"; do
        echo "$(basename "$m") depth 9 run $r ($b): $(whole "$b/gen-dataset" "$m" --depth 9 --threads 2)"
      done
    done
  done
fi

venv=${GEN_DATASET_BENCH_VENV:-$HOME/.cache/gen-dataset-bench/venv}
if [[ " $parts " == *" 3 "* && -x $venv/bin/python ]]; then
  m=$work/truck2.obj
  for d in 9 10; do
    for r in $(seq "$runs"); do
      echo "truck2 depth $d run $r gen-dataset --orient none: $(whole "$new/gen-dataset" "$m" --depth "$d" --threads 2 --orient none)"
      for c in open3d global; do
        /usr/bin/time -f "%e %U %S %M" -o "$work/time" "$venv/bin/python" scripts/bench/py3psdf.py \
          -i "$m" -o "$work/py" --depth "$d" --closest "$c" >"$work/py.json"
        read -r wall user sys rss <"$work/time"
        echo "truck2 depth $d run $r py3psdf --closest $c: wall $wall s, CPU $(python3 -c "print(f'{$user + $sys:.2f}')") s, peak RSS $((${rss%.*} / 1024)) MiB;" \
          "$(python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); print("points", d["points"], "import", round(d["stage_seconds"]["import"], 2))' "$work/py.json")"
      done
    done
  done
fi
