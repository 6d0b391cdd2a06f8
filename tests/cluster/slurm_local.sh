#!/usr/bin/env bash
# A single-node Slurm with accounting, for trying and testing rfl's Slurm launcher.
#
#   tests/cluster/slurm_local.sh start    start munged, mariadbd, slurmdbd, slurmctld, slurmd
#   tests/cluster/slurm_local.sh stop     cancel this cluster's jobs, stop the daemons
#   tests/cluster/slurm_local.sh status   exit 0 when every daemon runs and the node is up
#   tests/cluster/slurm_local.sh env      print `export SLURM_CONF=...` (eval it in a shell)
#   tests/cluster/slurm_local.sh clean    stop, then remove the state folder
#
# For a Debian machine (slurm-wlm, slurmdbd, munge, mariadb-server installed) where the user
# is root and nothing starts services (no systemd): every daemon runs as root, is started
# here by hand and keeps all its files (config, keys, database, logs, spool, pid files) under
# one folder, $RFL_SLURM_DIR (default: ${TMPDIR:-/tmp}/rfl-slurm). Nothing under /etc is
# touched: the Slurm commands find this cluster through SLURM_CONF. Every command is
# idempotent: `start` starts only what is not running, `stop` only what is.
#
# The cluster: one node (this host, CPUs=2, RealMemory below the machine's), partition
# `debug` (the default; preemptible: jobs there are requeued, after a 5 s grace time, when a
# job of partition `urgent` needs their CPUs; no user signal is sent at preemption) and
# partition `urgent`. A requeued job waits AuthInfo's cred_expire before it may start again:
# $RFL_SLURM_CRED_EXPIRE_S, 10 s by default here (Slurm's default is 120 s).
set -euo pipefail

STATE="${RFL_SLURM_DIR:-${TMPDIR:-/tmp}/rfl-slurm}"
PORT_BASE="${RFL_SLURM_PORT_BASE:-16817}"  # slurmctld; +1 slurmd, +2 slurmdbd, +3 mariadbd
# How long a requeued job is held before it may start again (Slurm's default: 120 s).
CRED_EXPIRE_S="${RFL_SLURM_CRED_EXPIRE_S:-10}"
CLUSTER=rfl
NODE="$(hostname -s)"
CTLD_PORT=$PORT_BASE
SLURMD_PORT=$((PORT_BASE + 1))
DBD_PORT=$((PORT_BASE + 2))
DB_PORT=$((PORT_BASE + 3))
MUNGE_SOCKET="$STATE/munge/munge.socket.2"
DB_SOCKET="$STATE/mysql/mysqld.sock"
export SLURM_CONF="$STATE/etc/slurm.conf"  # slurmdbd reads slurmdbd.conf beside it

log() { echo "[slurm_local] $*" >&2; }
die() {
    log "error: $*"
    exit 1
}

pid_alive() { # pidfile
    [[ -s "$1" ]] && kill -0 "$(cat "$1")" 2>/dev/null
}

wait_for() { # seconds description command...
    local seconds=$1 what=$2
    shift 2
    local deadline=$((SECONDS + seconds))
    until "$@" >/dev/null 2>&1; do
        ((SECONDS < deadline)) || die "$what did not come up in ${seconds}s (logs: $STATE/log)"
        sleep 0.5
    done
}

need_tools() {
    local tool missing=()
    for tool in munged mungekey mariadbd mariadb-install-db mariadb slurmdbd slurmctld slurmd \
        sacctmgr sinfo scontrol; do
        command -v "$tool" >/dev/null || missing+=("$tool")
    done
    ((${#missing[@]} == 0)) || die "not installed: ${missing[*]} (apt-get install slurm-wlm slurmdbd munge mariadb-server)"
    [[ $(id -u) == 0 ]] || die "run as root (every daemon runs as root here)"
}

write_configs() {
    mkdir -p "$STATE"/{etc,munge,mysql,log,run,spool/ctld,spool/d}
    chmod 700 "$STATE/munge"
    local mem_mb
    mem_mb=$(awk '/^MemTotal:/ {print int($2 / 1024)}' /proc/meminfo)
    mem_mb=$((mem_mb > 2048 ? mem_mb - 1024 : mem_mb / 2)) # below the machine's
    cat >"$STATE/etc/slurm.conf" <<EOF
# Written by tests/cluster/slurm_local.sh (rewritten at each start).
ClusterName=$CLUSTER
SlurmctldHost=$NODE(127.0.0.1)
SlurmctldPort=$CTLD_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
# cred_expire: also how long a requeued job is held PENDING (BeginTime); default 120 s.
AuthInfo=socket=$MUNGE_SOCKET,cred_expire=$CRED_EXPIRE_S
StateSaveLocation=$STATE/spool/ctld
SlurmdSpoolDir=$STATE/spool/d
SlurmctldPidFile=$STATE/run/slurmctld.pid
SlurmdPidFile=$STATE/run/slurmd.pid
SlurmctldLogFile=$STATE/log/slurmctld.log
SlurmdLogFile=$STATE/log/slurmd.log
SlurmdParameters=config_overrides
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=2,bf_interval=2
MpiDefault=none
ReturnToService=2
# Finished jobs stay known to slurmctld (and so to scontrol) for a day.
MinJobAge=86400
KillWait=5
InactiveLimit=0
MailProg=/bin/true
JobRequeue=1
AccountingStorageType=accounting_storage/slurmdbd
AccountingStorageHost=127.0.0.1
AccountingStoragePort=$DBD_PORT
# The munge socket for connections to slurmdbd (AuthInfo's is for the other daemons).
AccountingStoragePass=$MUNGE_SOCKET
JobAcctGatherType=jobacct_gather/linux
JobAcctGatherFrequency=30
JobCompType=jobcomp/none
PreemptType=preempt/partition_prio
PreemptMode=REQUEUE
NodeName=$NODE NodeAddr=127.0.0.1 CPUs=2 RealMemory=$mem_mb State=UNKNOWN
PartitionName=debug Nodes=$NODE Default=YES MaxTime=INFINITE State=UP PriorityTier=1 PreemptMode=REQUEUE GraceTime=5
PartitionName=urgent Nodes=$NODE MaxTime=INFINITE State=UP PriorityTier=10
EOF
    cat >"$STATE/etc/slurmdbd.conf" <<EOF
AuthType=auth/munge
AuthInfo=socket=$MUNGE_SOCKET
DbdHost=localhost
DbdAddr=127.0.0.1
DbdPort=$DBD_PORT
SlurmUser=root
LogFile=$STATE/log/slurmdbd.log
PidFile=$STATE/run/slurmdbd.pid
StorageType=accounting_storage/mysql
StorageHost=127.0.0.1
StoragePort=$DB_PORT
StorageUser=slurm
StoragePass=slurm
StorageLoc=slurm_acct_db
EOF
    chmod 600 "$STATE/etc/slurmdbd.conf"
}

start_munge() {
    pid_alive "$STATE/run/munged.pid" && return
    [[ -s "$STATE/munge/munge.key" ]] || mungekey --create --keyfile="$STATE/munge/munge.key"
    chmod 400 "$STATE/munge/munge.key"
    munged --force --key-file="$STATE/munge/munge.key" --socket="$MUNGE_SOCKET" \
        --pid-file="$STATE/run/munged.pid" --log-file="$STATE/log/munged.log" \
        --seed-file="$STATE/munge/munged.seed"
    wait_for 20 munged test -S "$MUNGE_SOCKET"
}

db() { mariadb --no-defaults --socket="$DB_SOCKET" -uroot "$@"; }

start_mariadb() {
    pid_alive "$STATE/run/mariadbd.pid" && return
    if [[ ! -d "$STATE/mysql/mysql" ]]; then
        mariadb-install-db --no-defaults --user=root --datadir="$STATE/mysql" \
            --auth-root-authentication-method=socket --skip-test-db \
            >"$STATE/log/mariadb-install.log" 2>&1 ||
            die "mariadb-install-db failed (log: $STATE/log/mariadb-install.log)"
    fi
    setsid mariadbd --no-defaults --user=root --datadir="$STATE/mysql" --socket="$DB_SOCKET" \
        --port="$DB_PORT" --bind-address=127.0.0.1 --pid-file="$STATE/run/mariadbd.pid" \
        --log-error="$STATE/log/mariadbd.log" --skip-log-bin --innodb-buffer-pool-size=64M \
        </dev/null >/dev/null 2>&1 &
    wait_for 60 mariadbd db -e "SELECT 1"
    db -e "CREATE USER IF NOT EXISTS 'slurm'@'127.0.0.1' IDENTIFIED BY 'slurm';
           CREATE USER IF NOT EXISTS 'slurm'@'localhost' IDENTIFIED BY 'slurm';
           GRANT ALL ON slurm_acct_db.* TO 'slurm'@'127.0.0.1';
           GRANT ALL ON slurm_acct_db.* TO 'slurm'@'localhost';"
}

start_slurmdbd() {
    pid_alive "$STATE/run/slurmdbd.pid" && return
    slurmdbd
    wait_for 60 slurmdbd sacctmgr -n list cluster
}

add_associations() {
    sacctmgr -n -P list cluster format=cluster | grep -qx "$CLUSTER" ||
        sacctmgr -i add cluster "$CLUSTER" >/dev/null
    sacctmgr -n -P list account format=account | grep -qx "$CLUSTER" ||
        sacctmgr -i add account "$CLUSTER" cluster="$CLUSTER" description=rfl organization=rfl \
            >/dev/null
    local user
    user="$(id -un)"
    sacctmgr -n -P list user format=user | grep -qx "$user" ||
        sacctmgr -i add user "$user" account="$CLUSTER" cluster="$CLUSTER" >/dev/null
}

node_up() { sinfo -h -n "$NODE" -o %T | grep -Eq '^(idle|mixed|allocated|completing)'; }

start_slurm() {
    if ! pid_alive "$STATE/run/slurmctld.pid"; then
        slurmctld
        wait_for 60 slurmctld scontrol ping
    fi
    if ! pid_alive "$STATE/run/slurmd.pid"; then
        slurmd -N "$NODE"
    fi
    wait_for 60 "node $NODE" node_up
}

cmd_start() {
    need_tools
    write_configs
    start_munge
    start_mariadb
    start_slurmdbd
    add_associations
    start_slurm
    log "up: node $NODE ($(sinfo -h -n "$NODE" -o '%T, %c CPUs, %m MB')), state in $STATE"
    log "use it with: export SLURM_CONF=$SLURM_CONF"
}

stop_daemon() { # name
    local pidfile="$STATE/run/$1.pid" pid i
    pid_alive "$pidfile" || return 0
    pid="$(cat "$pidfile")"
    kill "$pid" 2>/dev/null || true
    for ((i = 0; i < 100; i++)); do
        kill -0 "$pid" 2>/dev/null || break
        sleep 0.1
    done
    if kill -0 "$pid" 2>/dev/null; then
        log "$1 (pid $pid) did not stop in 10 s: SIGKILL"
        kill -9 "$pid" 2>/dev/null || true
    fi
    rm -f "$pidfile"
}

cmd_stop() {
    if pid_alive "$STATE/run/slurmctld.pid"; then
        scancel --full --user="$(id -un)" 2>/dev/null || true
        local deadline=$((SECONDS + 30))
        while [[ -n "$(squeue -h -o %i 2>/dev/null)" ]] && ((SECONDS < deadline)); do
            sleep 0.5
        done
    fi
    stop_daemon slurmd
    stop_daemon slurmctld
    stop_daemon slurmdbd
    stop_daemon mariadbd
    stop_daemon munged
    log "stopped (state kept in $STATE)"
}

cmd_status() {
    local name ok=0
    for name in munged mariadbd slurmdbd slurmctld slurmd; do
        if pid_alive "$STATE/run/$name.pid"; then
            echo "$name: running (pid $(cat "$STATE/run/$name.pid"))"
        else
            echo "$name: not running"
            ok=1
        fi
    done
    if ((ok == 0)) && node_up; then
        echo "node $NODE: $(sinfo -h -n "$NODE" -o %T)"
    else
        echo "node $NODE: not up"
        ok=1
    fi
    return $ok
}

case "${1:-}" in
start) cmd_start ;;
stop) cmd_stop ;;
status) cmd_status ;;
env) echo "export SLURM_CONF=$SLURM_CONF" ;;
clean)
    cmd_stop
    rm -rf "$STATE"
    ;;
*)
    echo "usage: $0 start|stop|status|env|clean" >&2
    exit 2
    ;;
esac
