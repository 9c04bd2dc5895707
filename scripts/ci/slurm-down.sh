#!/usr/bin/env bash
# Stops the cluster started by scripts/ci/slurm-up.sh in STATE_DIR: cancels its jobs, asks
# slurmctld to shut down (it stops slurmd too), then ends whatever is left by the PIDs
# recorded at start (never by process name).
# Usage: scripts/ci/slurm-down.sh [STATE_DIR]    (default: $SLURM_CI_DIR or /tmp/gen-dataset-slurm)
set -uo pipefail
dir=${1:-${SLURM_CI_DIR:-/tmp/gen-dataset-slurm}}
[ -d "$dir" ] || exit 0
export SLURM_CONF=$dir/slurm.conf
alive() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }
if [ -f "$SLURM_CONF" ] && alive "$dir/slurmctld.pid"; then
  scancel --quiet --user="$(id -un)" 2>/dev/null || true
  scontrol shutdown 2>/dev/null || true
fi
for name in slurmd slurmctld munged; do
  pidfile=$dir/$name.pid
  [ -f "$pidfile" ] || continue
  pid=$(cat "$pidfile")
  for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; [ "$name" = munged ] && kill -TERM "$pid" 2>/dev/null; sleep 0.1; done
  if kill -0 "$pid" 2>/dev/null; then kill -TERM "$pid" 2>/dev/null; sleep 1; kill -KILL "$pid" 2>/dev/null; fi
  rm -f "$pidfile"
done
echo "slurm-down: stopped the cluster in $dir"
