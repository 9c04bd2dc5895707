#!/usr/bin/env bash
# Peak RSS and wall time of one shape with 10 million tiny faces (docs/RELIABILITY.md): a
# binary PLY height field of 2237 x 2237 quads (10,008,338 triangles, 190 MB), labelled at
# depth 6 and 8 with --orient none, and at depth 6 with the default visibility orientation.
# Usage: scripts/bench/rss-10m-faces.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release --quiet --bin gen-dataset
target=${CARGO_TARGET_DIR:-target}
bin=$target/release/gen-dataset
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 - "$work/grid.ply" <<'PY'
import array, math, sys
n = 2237
with open(sys.argv[1], "wb") as f:
    f.write(("ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\n"
             "property float y\nproperty float z\nelement face %d\n"
             "property list uchar int vertex_indices\nend_header\n" % ((n + 1) ** 2, 2 * n * n)).encode())
    for i in range(n + 1):
        row = array.array("f")
        x = i / n
        for j in range(n + 1):
            y = j / n
            row.extend((x, y, 0.1 * math.sin(6 * x) * math.cos(5 * y)))
        f.write(row.tobytes())
    for i in range(n):
        out = bytearray()
        for j in range(n):
            a, b = i * (n + 1) + j, (i + 1) * (n + 1) + j
            out += b"\x03" + array.array("i", (a, b, b + 1)).tobytes()
            out += b"\x03" + array.array("i", (a, b + 1, a + 1)).tobytes()
        f.write(out)
PY
ls -l "$work/grid.ply" | awk '{printf "input: %.0f MB\n", $5 / 1e6}'
for args in "--depth 6 --orient none" "--depth 8 --orient none" "--depth 6"; do
  # shellcheck disable=SC2086
  /usr/bin/time -f "%e %M" -o "$work/t" "$bin" -i "$work/grid.ply" $args --threads 2 \
    -o "$work/out" --overwrite --progress quiet >"$work/log"
  read -r t m <"$work/t"
  echo "$args: wall $t s, peak RSS $((m / 1024)) MiB ($(( m * 1024 / 10008338 )) B/face); $(grep 'stage seconds' "$work/log")"
done
