#!/usr/bin/env bash
# Starts a private single-node Slurm cluster (munged, slurmctld, slurmd) on loopback, for CI
# and the tests, as /work/shared/notes/slurm-local.md describes: no systemd, no hostname
# resolution, its own munge key and socket, daemons under setsid with their PIDs recorded.
#
# Usage: scripts/ci/slurm-up.sh [STATE_DIR]      (default: $SLURM_CI_DIR or /tmp/gen-dataset-slurm)
# Ports: SLURM_CI_CTLD_PORT (default 6817), SLURM_CI_SLURMD_PORT (default 6818).
# Afterwards: `source STATE_DIR/env` (sets SLURM_CONF) before sinfo / sbatch / squeue.
# Stop with scripts/ci/slurm-down.sh STATE_DIR. Starting again in the same folder works.
set -euo pipefail
dir=${1:-${SLURM_CI_DIR:-/tmp/gen-dataset-slurm}}
ctld_port=${SLURM_CI_CTLD_PORT:-6817}
slurmd_port=${SLURM_CI_SLURMD_PORT:-6818}
for tool in munged slurmctld slurmd sinfo sbatch scontrol; do
  command -v "$tool" >/dev/null || { echo "slurm-up: $tool is not installed (apt-get install slurmctld slurmd slurm-client munge)" >&2; exit 3; }
done
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
conf=$dir/slurm.conf
alive() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

if alive "$dir/slurmctld.pid" && alive "$dir/slurmd.pid" && alive "$dir/munged.pid" \
   && [ "$(SLURM_CONF=$conf sinfo -h -o %T 2>/dev/null | head -1)" = idle ]; then
  echo "slurm-up: already running in $dir"
  exit 0
fi
# Leftovers of an earlier cluster in this folder.
"$(dirname "$0")/slurm-down.sh" "$dir" >/dev/null 2>&1 || true

user=$(id -un)
mkdir -p "$dir/munge" "$dir/state" "$dir/spool" "$dir/log"
chmod 755 "$dir" "$dir/munge"            # munged refuses a socket folder others cannot enter
if [ ! -s "$dir/munge/munge.key" ]; then
  dd if=/dev/urandom of="$dir/munge/munge.key" bs=1024 count=1 status=none
fi
chmod 400 "$dir/munge/munge.key"
socket=$dir/munge/munge.socket

setsid munged --foreground --socket="$socket" --key-file="$dir/munge/munge.key" \
  --pid-file="$dir/munge/munged.pidfile" --seed-file="$dir/munge/munge.seed" \
  --log-file="$dir/log/munged.log" >"$dir/log/munged.out" 2>&1 </dev/null &
echo $! >"$dir/munged.pid"
for _ in $(seq 50); do [ -S "$socket" ] && break; sleep 0.1; done
[ -S "$socket" ] || { echo "slurm-up: munged did not start; see $dir/log/munged.*" >&2; cat "$dir/log/munged.out" >&2; exit 1; }

hw=$(slurmd -C | head -1 | sed 's/^NodeName=[^ ]* //; s/ UpTime=.*//')
cat >"$conf" <<CONF
# Written by scripts/ci/slurm-up.sh: a private single-node cluster on loopback.
ClusterName=gendataset-ci
SlurmctldHost=localhost
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=$user
SlurmdUser=$user
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pidfile
SlurmdPidFile=$dir/slurmd.pidfile
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
JobCompType=jobcomp/none
AccountingStorageType=accounting_storage/none
ReturnToService=2
MailProg=/bin/true
SchedulerParameters=batch_sched_delay=0
MinJobAge=300
NodeName=localnode NodeHostname=localhost NodeAddr=127.0.0.1 $hw State=UNKNOWN
PartitionName=debug Nodes=localnode Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$conf
echo "export SLURM_CONF=$conf" >"$dir/env"

setsid slurmctld -D -f "$conf" >"$dir/log/slurmctld.out" 2>&1 </dev/null &
echo $! >"$dir/slurmctld.pid"
setsid slurmd -D -N localnode -f "$conf" >"$dir/log/slurmd.out" 2>&1 </dev/null &
echo $! >"$dir/slurmd.pid"

state=
for _ in $(seq 300); do
  state=$(sinfo -h -o %T 2>/dev/null | head -1 || true)
  [ "$state" = idle ] && break
  alive "$dir/slurmctld.pid" || break
  alive "$dir/slurmd.pid" || break
  sleep 0.1
done
if [ "$state" != idle ]; then
  echo "slurm-up: the node did not become idle (state: ${state:-none}); logs in $dir/log" >&2
  tail -n 20 "$dir"/log/*.log "$dir"/log/*.out >&2 || true
  exit 1
fi
echo "slurm-up: cluster idle in $dir (SLURM_CONF=$conf; pids munged $(cat "$dir/munged.pid"), slurmctld $(cat "$dir/slurmctld.pid"), slurmd $(cat "$dir/slurmd.pid"))"
