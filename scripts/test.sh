#!/usr/bin/env bash
# The whole test suite (the README's test command): the Rust tests in release mode (geometry is
# heavy and obvhs validates every BVH in debug builds), then the Python loader's tests.
#
# The integration tests are one binary (tests/suite.rs). Two of its files mostly wait:
# `takeover` (a 15 s lease lapsing; a live holder watched over three leases) and `slurm` (a real
# cluster's jobs), about 90 s together for a few seconds of CPU. The harness starts tests in
# name order, so they would start last and their waits would add up at the end; they run in a
# second `cargo test` beside the rest instead, and their output is printed after the rest's.
# The examples are not built here (nothing runs them; `cargo clippy --all-targets` in .ci/run
# checks that they compile). Exit status: non-zero when any test failed.
set -euo pipefail
cd "$(dirname "$0")/.."
waiting=(slurm:: takeover::)

echo "== cargo test --release --no-run (the library, the binary and the test suite, compiled once)"
cargo test --release --no-run --lib --bins --tests

skip=()
for w in "${waiting[@]}"; do skip+=(--skip "$w"); done
beside=$(mktemp)
trap 'rm -f "$beside"' EXIT
echo "== cargo test --release: ${waiting[*]} (mostly waiting) beside the other tests"
cargo test --release --test suite -- "${waiting[@]}" >"$beside" 2>&1 &
pid=$!
status=0
cargo test --release --lib --bins --tests -- "${skip[@]}" || status=$?
cargo test --release --doc || status=$?
beside_status=0
wait "$pid" || beside_status=$?
echo "== the tests run beside the others (${waiting[*]}): exit $beside_status"
cat "$beside"
if [ "$status" != 0 ] || [ "$beside_status" != 0 ]; then
  echo "test.sh: Rust tests failed (the others: exit $status; ${waiting[*]}: exit $beside_status)" >&2
  exit 1
fi
scripts/test-python.sh
