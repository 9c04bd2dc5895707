#!/usr/bin/env bash
# Side-by-side benchmark of gen-dataset against py3psdf, label rules v1 written the way a
# researcher would in Python (numpy octree, Open3D RaycastingScene, pyarrow); see
# docs/PERFORMANCE.md, "Side by side with Python/Open3D".
#
#   scripts/bench/compare.sh [compare.py options]   # the benchmark (about 20-25 minutes on 2 cores)
#   scripts/bench/compare.sh --check                 # agreement tests only (pytest, about a minute)
#   scripts/bench/compare.sh --shapes spot --depths 6,7,8 --runs 6:3,7:3,8:3   # a quick look
#   scripts/bench/compare.sh --update-docs [options]  # the benchmark, rewriting docs/bench/ and the plot
#
# Results go to $TMPDIR/gen-dataset-bench/compare (or --out DIR), never into the tracked tree,
# unless --update-docs (first) asks for docs/bench/compare.{json,md} and
# docs/compare-time-vs-depth.png, the files docs/PERFORMANCE-HISTORY.md shows.
#
# Builds the release binary, and a Python venv (cached in $GEN_DATASET_BENCH_VENV, default
# ~/.cache/gen-dataset-bench/venv; about 1.1 GB, rebuilt only when requirements.txt changes).
# Open3D needs libusb-1.0 at import time: installed with apt-get when missing and run as root.
set -euo pipefail
cd "$(dirname "$0")/../.."
target=${CARGO_TARGET_DIR:-target}
if [[ -n ${GEN_DATASET_BIN:-} ]]; then
  bin=$(realpath "$GEN_DATASET_BIN")
else
  cargo build --release --quiet --bin gen-dataset
  bin=$(realpath "$target/release/gen-dataset")
fi

venv=${GEN_DATASET_BENCH_VENV:-$HOME/.cache/gen-dataset-bench/venv}
req=scripts/bench/requirements.txt
stamp=$(sha256sum "$req" | cut -d' ' -f1)
if [[ ! -x "$venv/bin/python" || "$(cat "$venv/.requirements" 2>/dev/null)" != "$stamp" ]]; then
  echo "compare.sh: creating the Python venv in $venv" >&2
  python3 -m venv "$venv"
  if ! "$venv/bin/pip" install -q -r "$req"; then
    echo "compare.sh: open3d-cpu unavailable for $(python3 --version); using open3d" >&2
    "$venv/bin/pip" install -q -r <(sed 's/^open3d-cpu==/open3d==/' "$req")
  fi
  echo "$stamp" >"$venv/.requirements"
fi
if ! "$venv/bin/python" -c 'import open3d' 2>/dev/null; then
  if [[ $(id -u) == 0 ]] && command -v apt-get >/dev/null; then
    apt-get install -y -qq libusb-1.0-0 >/dev/null || { apt-get update -qq && apt-get install -y -qq libusb-1.0-0 >/dev/null; }
  fi
  "$venv/bin/python" -c 'import open3d' || { echo "compare.sh: Open3D does not import (libusb-1.0-0 missing?)" >&2; exit 2; }
fi

export GEN_DATASET_BIN=$bin
if [[ ${1:-} == --check ]]; then
  shift
  exec "$venv/bin/python" -m pytest -q -p no:cacheprovider -p no:dash scripts/bench/test_agreement.py "$@"
fi
if [[ ${1:-} == --update-docs ]]; then
  shift
  set -- --out docs/bench --plot docs/compare-time-vs-depth.png "$@"
fi
exec "$venv/bin/python" scripts/bench/compare.py --bin "$bin" "$@"
