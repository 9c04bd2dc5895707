#!/usr/bin/env bash
# One stage of two builds side by side: old and new run at the same time, one thread each, each
# pinned to its own core (taskset), swapped every pair, so both see the same machine and the
# same memory traffic (docs/PERFORMANCE.md, issue 16 sixth sitting). Each run is
# `RAYON_NUM_THREADS=1 examples/stage_bench MESH 1 DEPTH ...`: for `label` one octree labelled
# three times, for `octree` seven octree builds; the line printed is stage_bench's median.
#
#   scripts/bench/stage-ab.sh OLD_DIR NEW_DIR label|octree MESH [PAIRS] [DEPTH]
#
# OLD_DIR and NEW_DIR hold a release build's examples/stage_bench (a target/release/examples,
# or a folder it was copied to). PAIRS defaults to 6, DEPTH to 10. Needs 2 cores. Prints each
# pair's two medians and their ratio, then the median ratio.
set -euo pipefail
old=$1 new=$2 stage=$3 mesh=$4 pairs=${5:-6} depth=${6:-10}
case $stage in
  label) counts=(1 3) ;;
  octree) counts=(7 1) ;;
  *) echo "stage-ab.sh: stage must be label or octree, not $stage" >&2; exit 2 ;;
esac
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
run() { # DIR CORE OUT
  RAYON_NUM_THREADS=1 taskset -c "$2" "$1/stage_bench" "$mesh" 1 "$depth" "${counts[@]}" 2>&1 |
    awk -v s="$stage" '$1 == s && $2 == "median" { print $3 }' >"$3"
}
for r in $(seq "$pairs"); do
  if ((r % 2)); then a=0 b=1; else a=1 b=0; fi
  run "$old" "$a" "$work/old" &
  run "$new" "$b" "$work/new" &
  wait
  read -r o <"$work/old"
  read -r n <"$work/new"
  echo "pair $r: old $o s, new $n s, new/old $(python3 -c "print(f'{$n / $o:.3f}')")" |
    tee -a "$work/pairs"
done
python3 - "$work/pairs" <<'PY'
import statistics, sys
r = [float(l.split()[-1]) for l in open(sys.argv[1])]
print(f"median new/old {statistics.median(r):.3f}; new lower in {sum(x < 1 for x in r)} of {len(r)}")
PY
