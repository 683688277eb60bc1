#!/usr/bin/env bash
# A single-node Slurm cluster on 127.0.0.1 for the sweep test (no systemd here):
#   source .ci/slurm.sh start   # installs if needed, starts munged, slurmctld, slurmd; exports SLURM_CONF
#   .ci/slurm.sh stop           # stops them by PID
set -euo pipefail
D=${GEARDYN_SLURM_DIR:-/tmp/geardyn-slurm}

start() {
  if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -q
    apt-get install -y -q slurmctld slurmd slurm-client munge
  fi
  mkdir -p "$D"/spool "$D"/state "$D"/log "$D"/run /run/munge /var/log/munge /var/lib/munge
  local host cpus mem
  host=$(hostname -s)
  cpus=$(nproc)
  mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))
  cat > "$D/slurm.conf" <<CONF
ClusterName=geardynci
SlurmctldHost=${host}(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$D/state
SlurmdSpoolDir=$D/spool
SlurmctldPidFile=$D/run/slurmctld.pid
SlurmdPidFile=$D/run/slurmd.pid
SlurmctldLogFile=$D/log/slurmctld.log
SlurmdLogFile=$D/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SlurmctldPort=6817
SlurmdPort=6818
NodeName=${host} NodeAddr=127.0.0.1 CPUs=${cpus} RealMemory=${mem} State=UNKNOWN
PartitionName=debug Nodes=${host} Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF="$D/slurm.conf"
  if [ ! -s /etc/munge/munge.key ]; then
    dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key 2>/dev/null
  fi
  chmod 0400 /etc/munge/munge.key
  munged --force --pid-file="$D/run/munged.pid" --socket=/run/munge/munge.socket.2
  slurmctld -f "$SLURM_CONF"
  slurmd -f "$SLURM_CONF"
  for _ in $(seq 1 60); do
    if sinfo -h -o %T 2>/dev/null | grep -Eq '^(idle|mixed|allocated)'; then
      echo "slurm is up: $(sinfo -h -o '%N %T %c')"
      return 0
    fi
    sleep 1
  done
  echo "slurm did not come up" >&2
  tail -n 30 "$D"/log/*.log >&2 || true
  return 1
}

stop() {
  for p in slurmd slurmctld munged; do
    if [ -f "$D/run/$p.pid" ]; then
      kill "$(cat "$D/run/$p.pid")" 2>/dev/null || true
    fi
  done
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  *) echo "usage: $0 start|stop" >&2; exit 2 ;;
esac
