#!/usr/bin/env bash
# Single-node Slurm cluster on localhost, for testing `stride ablate --slurm`.
# Installs the Debian packages slurm-wlm and munge if missing; runs munged, slurmctld
# and slurmd as root without systemd. Config, state and logs live in
# $SLURM_CLUSTER_DIR (default /tmp/stride-slurm); /etc/slurm/slurm.conf is symlinked
# there when free, else callers need `export SLURM_CONF=$SLURM_CLUSTER_DIR/slurm.conf`.
# Usage: scripts/slurm-cluster.sh start|stop|status  (stop cancels jobs, wipes job state)
set -euo pipefail

DIR="${SLURM_CLUSTER_DIR:-/tmp/stride-slurm}"
CONF="$DIR/slurm.conf"
NODE="$(hostname -s)"
export SLURM_CONF="$CONF"

log() { echo "slurm-cluster: $*" >&2; }

alive() { # pidfile -> true if that process is running
  [[ -s "$1" ]] && kill -0 "$(cat "$1")" 2>/dev/null
}

install_pkgs() {
  command -v sbatch >/dev/null && command -v slurmctld >/dev/null &&
    command -v slurmd >/dev/null && command -v munged >/dev/null && return 0
  local apt=(env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge)
  log "installing slurm-wlm munge"
  "${apt[@]}" >/dev/null || { apt-get update -qq && "${apt[@]}" >/dev/null; }
}

write_conf() {
  local cpus mem
  cpus="$(nproc)"
  # ~90% of MemTotal: slurmd drains the node if RealMemory exceeds what it detects.
  mem="$(awk '/^MemTotal:/ {print int($2 / 1024 * 0.9)}' /proc/meminfo)"
  mkdir -p "$DIR"/{state,spool,log,run}
  cat >"$CONF.tmp" <<EOF
ClusterName=stride
SlurmctldHost=$NODE(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
# cred_expire also delays a requeued job's restart (default 120 s); keep tests fast.
AuthInfo=socket=$DIR/run/munge.socket,cred_expire=10
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/run/slurmctld.pid
SlurmdPidFile=$DIR/run/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
# No cgroup plugins: cgroups are partial or read-only in containers/sandboxes.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
# Backfill every 2 s (default 30) so jobs whose BeginTime passed start promptly.
SchedulerParameters=bf_interval=2
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
NodeName=$NODE NodeAddr=127.0.0.1 NodeHostname=$NODE CPUs=$cpus RealMemory=$mem
PartitionName=debug Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF
  if [[ -f "$CONF" ]] && ! cmp -s "$CONF.tmp" "$CONF" && alive "$DIR/run/slurmctld.pid"; then
    log "slurm.conf changed while running; run 'stop' then 'start' to apply it"
  fi
  mv "$CONF.tmp" "$CONF"
}

dump_logs() {
  for f in "$DIR"/log/*.log; do
    [[ -f "$f" ]] && { echo "==== $f"; tail -n 40 "$f"; }
  done >&2
}

start() {
  install_pkgs
  write_conf
  if ! alive "$DIR/run/munged.pid"; then
    if [[ ! -s "$DIR/munge.key" ]]; then
      mungekey --create --keyfile="$DIR/munge.key" 2>/dev/null ||
        dd if=/dev/urandom of="$DIR/munge.key" bs=1024 count=1 status=none
    fi
    chmod 0400 "$DIR/munge.key"
    # --force: accept running as root and a key below world-writable /tmp.
    munged --force --key-file="$DIR/munge.key" --socket="$DIR/run/munge.socket" \
      --pid-file="$DIR/run/munged.pid" --log-file="$DIR/log/munged.log" \
      --seed-file="$DIR/run/munged.seed" || { dump_logs; exit 1; }
  fi
  alive "$DIR/run/slurmctld.pid" || slurmctld -f "$CONF" || { dump_logs; exit 1; }
  alive "$DIR/run/slurmd.pid" || slurmd -f "$CONF" -N "$NODE" || { dump_logs; exit 1; }
  local state="" i
  for ((i = 0; i < 60; i++)); do
    state="$(sinfo -h -n "$NODE" -o %T 2>/dev/null || true)"
    case "$state" in
      idle | mixed | allocated | completing) break ;;
      # A node left down/drained by an earlier run: ask for it back.
      down* | drain*) scontrol update nodename="$NODE" state=resume 2>/dev/null || true ;;
    esac
    # Fail fast if a daemon died (e.g. port 6817/6818 already taken).
    if ((i >= 3)) && ! { alive "$DIR/run/slurmctld.pid" && alive "$DIR/run/slurmd.pid"; }; then
      state="daemon exited"; break
    fi
    sleep 1
  done
  if [[ ! "$state" =~ ^(idle|mixed|allocated|completing)$ ]]; then
    log "node $NODE not ready (state: '${state:-none}'); run '$0 stop' to clean up"
    dump_logs
    exit 1
  fi
  log "node $NODE is $state"
  # Let callers without SLURM_CONF reach this cluster too, unless a real config exists.
  if [[ ! -e /etc/slurm/slurm.conf || -L /etc/slurm/slurm.conf ]]; then
    mkdir -p /etc/slurm && ln -sfn "$CONF" /etc/slurm/slurm.conf
  fi
  echo "export SLURM_CONF=$CONF"
}

stop_pid() { # pidfile name: TERM, wait up to 10s, then KILL
  local f="$DIR/run/$1.pid" pid i
  alive "$f" || { rm -f "$f"; return 0; }
  pid="$(cat "$f")"
  kill "$pid" 2>/dev/null || true
  for ((i = 0; i < 20; i++)); do kill -0 "$pid" 2>/dev/null || break; sleep 0.5; done
  if kill -0 "$pid" 2>/dev/null; then kill -9 "$pid" 2>/dev/null || true; fi
  rm -f "$f"
}

stop() {
  local i
  if alive "$DIR/run/slurmctld.pid"; then
    # Cancel jobs first so no slurmstepd or job processes outlive the daemons.
    scancel --full --quiet --partition=debug 2>/dev/null || true
    for ((i = 0; i < 20; i++)); do
      [[ -z "$(squeue -h -o %i 2>/dev/null)" ]] && break
      sleep 0.5
    done
  fi
  stop_pid slurmd
  stop_pid slurmctld
  stop_pid munged
  # Fresh job state on the next start; keep config, key and logs.
  rm -rf "$DIR/state" "$DIR/spool"
  log "stopped"
}

status() {
  sinfo
  squeue
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  status) status ;;
  *) echo "usage: $0 start|stop|status" >&2; exit 2 ;;
esac
