#!/usr/bin/env bash
# Trainer-side tests: builds the release binary and the wheel a PyPI user installs
# (scripts/build-wheel.sh: the reader, gen_dataset._native and the gen-dataset command), prepares
# a cached venv with pip, installs the wheel into a scratch folder and the package from source
# without Rust (the reader alone), and runs pytest on python/tests against them (the tests
# generate their small datasets with that binary; tests/test_label.py compares gen_dataset.label
# with it; tests/test_wheel.py installs the wheel into a fresh venv with no Rust on PATH and runs
# its gen-dataset command and gen_dataset.label; tests/test_sample_items.py runs python/README's
# snippets).
#
# Environment:
#   GEN_DATASET_CACHE   where the venvs live [${XDG_CACHE_HOME:-~/.cache}/gen-dataset]
#   GEN_DATASET_TORCH   1: also pip-install torch into the venv (several GB of CUDA wheels from
#                       PyPI, ~10 min here); 0: hide torch; unset: use torch if the venv has it
#   PYTHON              the interpreter the venv is made from [python3]
#   extra arguments go to pytest (e.g. -k torch -x)
# Exit status: non-zero when the build, the venv set-up or any test fails, or no test ran.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
PY=${PYTHON:-python3}
CACHE=${GEN_DATASET_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/gen-dataset}
TAG=$("$PY" -c 'import sys, platform; print("py%d%d-%s" % (sys.version_info[:2] + (platform.machine(),)))')
VENV=$CACHE/venv-$TAG
REQ=python/requirements-test.txt
STAMP_WANT=$("$PY" -c 'import hashlib, sys; print(hashlib.sha256(open(sys.argv[1], "rb").read()).hexdigest())' "$REQ")

echo "== cargo build --release (the gen-dataset binary the tests run)"
cargo build --release --quiet --bin gen-dataset
TARGET=${CARGO_TARGET_DIR:-target}
case $TARGET in /*) ;; *) TARGET=$ROOT/$TARGET ;; esac
export GEN_DATASET_BIN=$TARGET/release/gen-dataset
[ -x "$GEN_DATASET_BIN" ] || { echo "test-python: no binary at $GEN_DATASET_BIN" >&2; exit 1; }

mkdir -p "$CACHE"
if command -v flock >/dev/null; then   # two runs at once share one venv: one sets it up
    exec 9>"$CACHE/.lock"
    flock 9
fi
if [ "$(cat "$VENV/.gen-dataset-stamp" 2>/dev/null || true)" != "$STAMP_WANT" ]; then
    echo "== creating the venv $VENV (pip install -r $REQ)"
    rm -rf "$VENV"
    "$PY" -m venv "$VENV" || {
        echo "test-python: '$PY -m venv' failed (on Debian: apt-get install python3-venv)" >&2
        exit 1
    }
    "$VENV/bin/python" -m pip install --quiet --progress-bar off -r "$REQ"
    echo "$STAMP_WANT" > "$VENV/.gen-dataset-stamp"   # written last: a half-made venv is redone
else
    echo "== reusing the venv $VENV"
fi
VPY=$VENV/bin/python

case ${GEN_DATASET_TORCH:-} in
    1)
        if ! "$VPY" -c 'import torch' 2>/dev/null; then
            echo "== pip install torch (PyPI's Linux wheel brings CUDA libraries: several GB)"
            "$VPY" -m pip install --quiet --progress-bar off torch
        fi ;;
    0) export GEN_DATASET_NO_TORCH=1 ;;
    "") ;;
    *) echo "test-python: GEN_DATASET_TORCH must be 1, 0 or unset" >&2; exit 2 ;;
esac

# Test the package as pip installs it (not the source folder): a packaging mistake fails here.
WORK=$(mktemp -d "${TMPDIR:-/tmp}/gen-dataset-pytest.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
echo "== scripts/build-wheel.sh (the manylinux wheel; compiles only the extension crate after the build above)"
WHEEL=$(scripts/build-wheel.sh | tail -n 1)
case $WHEEL in /*) ;; *) WHEEL=$ROOT/$WHEEL ;; esac
cp "$WHEEL" "$WORK/"
export GEN_DATASET_WHEEL=$WORK/$(basename "$WHEEL")
echo "== pip install $(basename "$WHEEL") into a scratch folder"
"$VPY" -m pip install --quiet --no-deps --target "$WORK/site" "$GEN_DATASET_WHEEL"
ls "$WORK"/site/gen_dataset/_native*.so >/dev/null 2>&1 || {
    echo "test-python: the wheel has no gen_dataset._native" >&2
    exit 1
}
# The same from source without Rust (no rustc or cargo on PATH): the reader alone, as a trainer
# installs it from a checkout, and setup.py says so on the console although pip is --quiet.
NORUST_PATH=$(echo "$PATH" | tr ':' '\n' | while read -r d; do
    [ -n "$d" ] && [ ! -x "$d/rustc" ] && [ ! -x "$d/cargo" ] && printf '%s:' "$d"; done)
echo "== pip install ./python without Rust on PATH (the reader alone)"
PATH=${NORUST_PATH%:} "$VPY" -m pip install --quiet --no-deps --no-build-isolation \
    --target "$WORK/site-reader" ./python 2>&1 | tee "$WORK/reader.err"   # a pipe, as a console
grep -q "no cargo on PATH: installing the reader alone" "$WORK/reader.err" || {
    echo "test-python: pip install without Rust did not say it installs the reader alone" >&2
    exit 1
}
if ls "$WORK"/site-reader/gen_dataset/_native*.so >/dev/null 2>&1; then
    echo "test-python: the install without Rust still has gen_dataset._native" >&2
    exit 1
fi
rm -rf python/build python/*.egg-info
export PYTHONPATH=$WORK/site
export GEN_DATASET_SITE=$WORK/site   # a test checks gen_dataset is imported from there
export GEN_DATASET_READER_SITE=$WORK/site-reader   # tests/test_reader_alone.py imports it
export GEN_DATASET_REQUIRE_NATIVE=1  # tests/test_label.py fails, not skips, without it

echo "== pytest python/tests"
set +e
# the venv's pytest script, not `python -m pytest`, which would put python/ (the sources) first
(cd python && "$VENV/bin/pytest" -p no:cacheprovider --basetemp="$WORK/tmp" -ra tests "$@")
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
    echo "test-python: pytest collected no tests: failing" >&2
    exit 1
fi
exit "$rc"
