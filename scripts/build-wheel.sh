#!/usr/bin/env bash
# Builds the wheel a PyPI user installs (issue 40) into dist/:
#   dist/gen_dataset-VERSION-cp39-abi3-manylinux_2_X_x86_64.whl
# abi3 (one wheel for every CPython >= 3.9), carrying the reader, the native module
# gen_dataset._native (gen_dataset.label) and the gen-dataset binary, which pip installs as the
# venv's `gen-dataset` command; auditwheel gives it the manylinux tag of the oldest glibc its
# symbols allow (the glibc of the build machine sets the floor) and strips both ELF files.
#
# Rust is compiled with cargo --release into the repository's target/ (or CARGO_TARGET_DIR), so
# after `cargo build --release` only the extension crate is compiled (about 1 minute on 2 cores).
#
# Environment:
#   GEN_DATASET_CACHE   where the tools venv lives [${XDG_CACHE_HOME:-~/.cache}/gen-dataset]
#   PYTHON              the interpreter the tools venv is made from [python3]
# Prints the wheel's path as its last line.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
CACHE=${GEN_DATASET_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/gen-dataset}
REQ=python/requirements-wheel.txt
TAG=$("$PY" -c 'import sys, platform; print("py%d%d-%s" % (sys.version_info[:2] + (platform.machine(),)))')
TOOLS=$CACHE/wheel-tools-$TAG
WANT=$("$PY" -c 'import hashlib, sys; print(hashlib.sha256(open(sys.argv[1], "rb").read()).hexdigest())' "$REQ")

command -v cargo >/dev/null || { echo "build-wheel: cargo is not on PATH (the wheel carries Rust code)" >&2; exit 1; }
mkdir -p "$CACHE"
if command -v flock >/dev/null; then exec 8>"$CACHE/.wheel-tools.lock"; flock 8; fi
if [ "$(cat "$TOOLS/.stamp" 2>/dev/null || true)" != "$WANT" ]; then
    echo "== creating the tools venv $TOOLS (pip install -r $REQ)"
    rm -rf "$TOOLS"
    "$PY" -m venv "$TOOLS"
    "$TOOLS/bin/python" -m pip install --quiet --progress-bar off -r "$REQ"
    echo "$WANT" > "$TOOLS/.stamp"
fi

RAW=$(mktemp -d "${TMPDIR:-/tmp}/gen-dataset-wheel.XXXXXX")
trap 'rm -rf "$RAW"' EXIT
rm -rf python/build python/*.egg-info
echo "== pip wheel ./python (cargo build --release of the extension and the binary)"
"$TOOLS/bin/python" -m pip wheel --quiet --no-deps --no-build-isolation -w "$RAW" ./python
rm -rf python/build python/*.egg-info
raw=$(ls "$RAW"/gen_dataset-*.whl)
case $raw in *-abi3-*) ;; *) echo "build-wheel: $raw is not an abi3 wheel with the native module" >&2; exit 1 ;; esac

echo "== auditwheel repair --strip (the manylinux tag)"
mkdir -p dist
rm -f dist/gen_dataset-*.whl
PATH=$TOOLS/bin:$PATH "$TOOLS/bin/auditwheel" repair --strip -w dist "$raw" >/dev/null   # patchelf is in the venv
wheel=$(ls dist/gen_dataset-*.whl)
for member in gen_dataset/_native.abi3.so "gen_dataset-*.data/scripts/gen-dataset"; do
    "$TOOLS/bin/python" - "$wheel" "$member" <<'EOF' || exit 1
import fnmatch, sys, zipfile
names = zipfile.ZipFile(sys.argv[1]).namelist()
if not fnmatch.filter(names, sys.argv[2]):
    sys.exit(f"build-wheel: {sys.argv[1]} lacks {sys.argv[2]}")
EOF
done
ls -l "$wheel" | awk '{print "== " $5 " bytes"}'
echo "$wheel"
