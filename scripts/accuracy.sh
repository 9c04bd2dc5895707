#!/usr/bin/env bash
# The resolution table of docs/ACCURACY.md: the shared spot labelled at depths 6 to 9, each
# meshed from its labels and compared with the cleaned, normalised input by `gen-dataset eval`.
# Usage: scripts/accuracy.sh [FIELD]   (label, the default, or sdf)
set -euo pipefail
cd "$(dirname "$0")/.."
field=${1:-label}
cargo build --release --quiet --bin gen-dataset
bin=${CARGO_TARGET_DIR:-target}/release/gen-dataset
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
spot=tests/fixtures/classic/spot_triangulated.obj
echo "| depth | grid | faces | Chamfer-L2 (x1e-5) | Chamfer-L2 sampled (x1e-5) | F-score @1% | F-score @0.1% | normal consistency |"
echo "|---|---|---|---|---|---|---|---|"
for depth in 6 7 8 9; do
  "$bin" -i "$spot" --depth "$depth" -o "$work/d$depth" --progress quiet >/dev/null
  "$bin" eval "$work/d$depth" --field "$field" -o "$work/e$depth.json" >/dev/null
  # The same with tau = 0.1% of the cube's diagonal (F@1% saturates at 1 from depth 6 on).
  "$bin" eval "$work/d$depth" --field "$field" --tau 0.0017320508 -o "$work/t$depth.json" >/dev/null
  python3 - "$work/e$depth.json" "$work/t$depth.json" "$depth" <<'PY'
import json, sys
e = json.load(open(sys.argv[1]))[0]
t = json.load(open(sys.argv[2]))[0]
d = int(sys.argv[3])
print(f"| {d} | {2**d}^3 | {e['faces']:,} | {e['chamfer_l2']*1e5:.4f} | {e['chamfer_l2_sampled']*1e5:.4f} "
      f"| {e['fscore']:.4f} | {t['fscore']:.4f} | {e['normal_consistency']:.4f} |")
PY
done
