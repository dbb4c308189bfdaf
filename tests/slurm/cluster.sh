#!/usr/bin/env bash
# A throwaway one-node SLURM cluster on localhost, for tests: no cgroups, no accounting.
#   source tests/slurm/cluster.sh; slurm_start DIR; ...; slurm_stop
# Starts munged (as the munge user), slurmctld and slurmd; stops exactly what it started,
# by PID. Every wait has a time limit.

slurm_install() {
  command -v slurmctld >/dev/null && command -v munged >/dev/null && return 0
  if [ "$(id -u)" -ne 0 ]; then
    echo "slurm test: needs slurm-wlm and munge; run as root: apt-get install -y --no-install-recommends slurm-wlm munge" >&2
    return 1
  fi
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null 2>&1 || {
    apt-get update -qq >/dev/null 2>&1
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
  }
}

slurm_start() {
  SLURM_DIR=$(mkdir -p "$1" && cd "$1" && pwd)
  mkdir -p "$SLURM_DIR"/{state,spool,log}
  chmod 0755 "$SLURM_DIR"
  # munge: its own socket and PID file in the scratch folder, as the munge user.
  mkdir -p "$SLURM_DIR/munge" /run/munge
  chown munge:munge "$SLURM_DIR/munge" /run/munge
  chmod 0755 "$SLURM_DIR/munge"
  [ -f /etc/munge/munge.key ] || { runuser -u munge -- /usr/sbin/mungekey --create >/dev/null 2>&1 || true; }
  runuser -u munge -- /usr/sbin/munged --pid-file="$SLURM_DIR/munge/munged.pid" \
    --socket=/run/munge/munge.socket.2 --force >/dev/null 2>&1 || { echo "slurm test: munged did not start" >&2; return 1; }
  local node
  node=$(slurmd -C | head -n 1 | sed 's/ UpTime.*//')
  local name=${node#NodeName=}; name=${name%% *}
  cat > "$SLURM_DIR/slurm.conf" <<CONF
ClusterName=percolatest
SlurmctldHost=localhost
SlurmUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
ReturnToService=2
EnforcePartLimits=ALL
MailProg=/bin/true
StateSaveLocation=$SLURM_DIR/state
SlurmdSpoolDir=$SLURM_DIR/spool
SlurmctldPidFile=$SLURM_DIR/slurmctld.pid
SlurmdPidFile=$SLURM_DIR/slurmd.pid
SlurmctldLogFile=$SLURM_DIR/log/slurmctld.log
SlurmdLogFile=$SLURM_DIR/log/slurmd.log
SlurmctldPort=6917
SlurmdPort=6918
$node NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=test Nodes=$name Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF="$SLURM_DIR/slurm.conf"
  slurmctld -f "$SLURM_CONF" || { echo "slurm test: slurmctld did not start" >&2; return 1; }
  slurmd -f "$SLURM_CONF" || { echo "slurm test: slurmd did not start" >&2; return 1; }
  local t=0
  until sinfo -h -o '%t' 2>/dev/null | grep -qx 'idle'; do
    sleep 1; t=$((t + 1))
    if [ $t -ge 60 ]; then echo "slurm test: the node did not become idle in 60 s" >&2; sinfo >&2; return 1; fi
  done
}

slurm_stop() {
  [ -n "${SLURM_DIR:-}" ] || return 0
  local f pid
  for f in "$SLURM_DIR/slurmd.pid" "$SLURM_DIR/slurmctld.pid" "$SLURM_DIR/munge/munged.pid"; do
    [ -f "$f" ] || continue
    pid=$(cat "$f")
    kill "$pid" 2>/dev/null || continue
    for _ in $(seq 1 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
  done
}
