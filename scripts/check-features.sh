#!/usr/bin/env bash
# Fails when `cargo build --release`, `cargo test --release` and the Python extension's build
# (python/native) would compile a shared dependency with different features (issue 40): cargo
# then compiles it, and everything above it, once per feature set. Compares `cargo tree`'s
# resolved features (seconds, nothing is compiled); the fix is in Cargo.toml's feature
# unification block.
set -euo pipefail
cd "$(dirname "$0")/.."
tree() { cargo tree --quiet --locked -p "$1" -e "$2" -f '{p} [{f}]' --prefix none | grep -v ' (\*)$' | sort -u; }
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
tree gen-dataset normal,build > "$T/build"
tree gen-dataset normal,build,dev > "$T/test"
tree gen-dataset-native normal,build > "$T/native"
# per package (name and version) the set of its feature lists: a package built for the host
# (proc-macros, build scripts) and for the target appears twice
python3 - "$T" <<'PY'
import sys
from pathlib import Path
def load(name):
    out = {}
    for line in (Path(sys.argv[1]) / name).read_text().splitlines():
        words = line.split()
        out.setdefault(" ".join(words[:2]), set()).add(line[line.rindex("["):])
    return out
build, bad = load("build"), False
for other in ("test", "native"):
    theirs = load(other)
    for pkg in sorted(set(build) & set(theirs)):
        if build[pkg] != theirs[pkg]:
            if not bad:
                print("check-features: features differ from cargo build --release's "
                      "(add them to Cargo.toml's feature unification block):", file=sys.stderr)
            bad = True
            print(f"  {other}: {pkg}: {sorted(build[pkg])} -> {sorted(theirs[pkg])}", file=sys.stderr)
if bad:
    sys.exit(1)
print("check-features: one feature set for the binary, the tests and the extension")
PY
