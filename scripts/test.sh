#!/usr/bin/env bash
# The whole test suite (the README's test command): the Rust tests in release mode (geometry is
# heavy and obvhs validates every BVH in debug builds), then the Python loader's tests.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release
scripts/test-python.sh
