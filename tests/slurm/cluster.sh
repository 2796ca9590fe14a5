#!/usr/bin/env bash
# A throw-away one-node Slurm cluster in a folder, for tests/it/slurm.rs (and by hand).
#
#   cluster.sh start DIR [OWNER_PID]   start munged, slurmctld and slurmd with everything under
#                                      DIR (a new or empty folder); wait until the node is idle;
#                                      print the path of slurm.conf (point SLURM_CONF at it).
#                                      With OWNER_PID, a watchdog stops the cluster once that
#                                      process is gone (a test killed before its cleanup ran).
#   cluster.sh stop DIR                cancel the cluster's jobs, stop its daemons by pid and
#                                      kill any process still tied to it; safe to repeat.
#   cluster.sh run DIR -- CMD [ARG...] start, run CMD with SLURM_CONF set, stop on exit.
#
# A failed start stops what it had started and prints the daemons' logs. Needs root (slurmd
# runs jobs as their user), and Debian's slurmctld, slurmd, slurm-client and munge packages.
# No systemd, no cgroups (proctrack/linuxproc, task/none), no accounting database; the ports
# are two free ones, so several clusters can run side by side.
set -euo pipefail
# The daemons live in sbin, which a non-login root shell may lack on its PATH.
PATH=$PATH:/usr/sbin:/sbin
SELF=$(cd "$(dirname "$0")" && pwd -P)/$(basename "$0")
# A signal ends the script through its EXIT trap (the cleanup of a failed start, of `run`).
trap 'exit 130' INT
trap 'exit 143' TERM

# How long the stages may take [s]; every wait in this script is bounded by one of these.
START_TIMEOUT=${SLURM_TEST_START_TIMEOUT:-60}
STOP_TIMEOUT=${SLURM_TEST_STOP_TIMEOUT:-20}
# Seconds between SIGTERM and SIGKILL when a job is cancelled or requeued.
KILL_WAIT=${SLURM_TEST_KILL_WAIT:-5}
# Seconds a requeued job waits before it may start again (Slurm's default: 120).
CRED_EXPIRE=${SLURM_TEST_CRED_EXPIRE:-10}

die() {
  echo "cluster.sh: $*" >&2
  exit 1
}

# A TCP port on which nothing listens, with the next one free as well.
free_port_pair() {
  local p
  for ((p = 20000 + RANDOM % 20000; p < 60000; p += 2)); do
    if ! (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null &&
      ! (exec 3<>"/dev/tcp/127.0.0.1/$((p + 1))") 2>/dev/null; then
      echo "$p"
      return 0
    fi
  done
  return 1
}

# Whether the process runs (a zombie, which kill -0 would count, does not).
alive() {
  local stat
  stat=$(cat "/proc/$1/stat" 2>/dev/null) || return 1
  stat=${stat##*) } # the fields after "(comm)": state, ppid, ...
  [ "${stat%% *}" != Z ]
}

# Sends SIGTERM to the pids, waits for them up to TIMEOUT s, then SIGKILLs what is left.
terminate() {
  local timeout=$1 pid deadline left
  shift
  [ $# -gt 0 ] || return 0
  deadline=$((SECONDS + timeout))
  kill -TERM "$@" 2>/dev/null || true
  while :; do
    left=()
    for pid in "$@"; do
      if alive "$pid"; then left+=("$pid"); fi
    done
    [ ${#left[@]} -gt 0 ] || return 0
    [ "$SECONDS" -lt "$deadline" ] || break
    sleep 0.2
  done
  echo "cluster.sh: SIGKILL to ${left[*]}" >&2
  kill -KILL "${left[@]}" 2>/dev/null || true
  # SIGKILL cannot be refused; give the kernel a moment to end them.
  local tries running
  for ((tries = 0; tries < 10; tries++)); do
    running=0
    for pid in "${left[@]}"; do
      if alive "$pid"; then running=1; fi
    done
    [ "$running" -eq 1 ] || return 0
    sleep 0.2
  done
}

# The pids of this (sub)shell and its ancestors, never killed by the sweep in `stop`.
ancestors() {
  local pid=$BASHPID stat
  while [ "$pid" -gt 1 ]; do
    echo "$pid"
    stat=$(cat "/proc/$pid/stat" 2>/dev/null) || break
    stat=${stat##*) } # the fields after "(comm)": state, ppid, ...
    stat=${stat#* }
    pid=${stat%% *}
  done
}

# Processes tied to the cluster in DIR: those with a file or their working folder in DIR (the
# daemons, slurmstepd with its log), started with RAILFAULT_SLURM_DIR=DIR (the daemons), or the
# jobs' own (SLURM_JOB_ID, and SLURM_CONF exported by the submitting shell).
tied_pids() {
  local dir=$1 self pid jobs
  self=" $(ancestors | tr '\n' ' ') "
  {
    find /proc/[0-9]*/cwd /proc/[0-9]*/fd -maxdepth 1 \( -lname "$dir" -o -lname "$dir/*" \) \
      2>/dev/null || true
    grep -lzxF "RAILFAULT_SLURM_DIR=$dir" /proc/[0-9]*/environ 2>/dev/null || true
    mapfile -t jobs < <(grep -lzxF "SLURM_CONF=$dir/slurm.conf" /proc/[0-9]*/environ 2>/dev/null)
    if [ ${#jobs[@]} -gt 0 ]; then grep -lz '^SLURM_JOB_ID=' "${jobs[@]}" 2>/dev/null || true; fi
  } | cut -d/ -f3 | sort -un | while read -r pid; do
    if [[ $self != *" $pid "* ]] && alive "$pid"; then echo "$pid"; fi
  done
}

stop() {
  local dir=$1 pids=() pid name ids watchdog
  [ -d "$dir" ] || return 0
  dir=$(cd "$dir" && pwd -P)
  cd / # not a process with its working folder in DIR itself
  if [ -f "$dir/watchdog.pid" ]; then
    watchdog=$(cat "$dir/watchdog.pid")
    # The watchdog ends by running `stop` (as its child, or in its place by exec).
    if [ "$watchdog" != "$$" ] && [ "$watchdog" != "$PPID" ]; then
      kill -TERM "$watchdog" 2>/dev/null || true
    fi
    rm -f "$dir/watchdog.pid"
  fi
  if [ -f "$dir/slurm.conf" ] && [ -f "$dir/slurmctld.pid" ] && alive "$(cat "$dir/slurmctld.pid")"; then
    # Cancel every job, then give the steps KillWait and a margin to go.
    export SLURM_CONF=$dir/slurm.conf
    ids=$(timeout 10 squeue -h -o %A 2>/dev/null | sort -u | tr '\n' ' ') || ids=
    if [ -n "${ids// /}" ]; then
      # shellcheck disable=SC2086 # one word per job id
      timeout 10 scancel $ids 2>/dev/null || true
      local deadline=$((SECONDS + KILL_WAIT + STOP_TIMEOUT))
      while [ "$SECONDS" -lt "$deadline" ] &&
        [ -n "$(timeout 10 squeue -h -o %A 2>/dev/null)" ]; do
        sleep 0.5
      done
    fi
    unset SLURM_CONF
  fi
  for name in slurmd slurmctld munged; do
    if [ -f "$dir/$name.pid" ]; then
      pid=$(cat "$dir/$name.pid")
      if alive "$pid"; then pids+=("$pid"); fi
    fi
  done
  terminate "$STOP_TIMEOUT" "${pids[@]}"
  rm -f "$dir/slurmd.pid" "$dir/slurmctld.pid" "$dir/munged.pid"
  # Whatever outlived its daemon (a slurmstepd, a job's process), found by its open files and
  # environment, by pid.
  mapfile -t pids < <(tied_pids "$dir")
  if [ ${#pids[@]} -gt 0 ]; then
    echo "cluster.sh: stopping leftover processes ${pids[*]}" >&2
    terminate 5 "${pids[@]}"
  fi
}

show_logs() {
  local dir=$1 f
  for f in "$dir"/log/*.log; do
    [ -f "$f" ] || continue
    echo "---- $f (last 30 lines)" >&2
    tail -n 30 "$f" >&2
  done
}

# Starts a daemon in the foreground (it stays our child, so $! is its pid), output to its log.
spawn() {
  local name=$1
  shift
  (cd "$DIR" && RAILFAULT_SLURM_DIR=$DIR exec "$@" </dev/null >>"$DIR/log/$name.out" 2>&1) &
  echo $! >"$DIR/$name.pid"
}

# Fails, naming the daemon, if one of the started daemons has exited.
check_alive() {
  local name
  for name in munged slurmctld slurmd; do
    if [ -f "$DIR/$name.pid" ] && ! alive "$(cat "$DIR/$name.pid")"; then
      die "$name exited during start-up"
    fi
  done
}

start() {
  DIR=$1
  local owner=${2:-} bin node cpus port deadline state
  [ "$(id -u)" -eq 0 ] || die "must run as root (slurmd runs the jobs as their user)"
  for bin in munged slurmctld slurmd sbatch squeue sinfo scontrol scancel; do
    command -v "$bin" >/dev/null 2>&1 ||
      die "$bin not found (apt-get install slurmctld slurmd slurm-client munge)"
  done
  mkdir -p "$DIR"
  DIR=$(cd "$DIR" && pwd -P)
  [ -z "$(ls -A "$DIR")" ] || die "$DIR is not empty"
  # From here on, a failure stops whatever has been started.
  trap 'if [ $? -ne 0 ]; then show_logs "$DIR"; stop "$DIR"; fi' EXIT
  chmod 0700 "$DIR"
  mkdir -p "$DIR"/{munge,state,spool,log}
  chmod 0700 "$DIR/munge"

  dd if=/dev/urandom of="$DIR/munge/munge.key" bs=1024 count=1 status=none
  chmod 0400 "$DIR/munge/munge.key"
  spawn munged munged --foreground --force \
    --key-file="$DIR/munge/munge.key" --socket="$DIR/munge/munge.socket" \
    --pid-file="$DIR/munge/munged.pid" --seed-file="$DIR/munge/munged.seed" \
    --log-file="$DIR/log/munged.log"
  deadline=$((SECONDS + START_TIMEOUT))
  until [ -S "$DIR/munge/munge.socket" ]; do
    check_alive
    [ "$SECONDS" -lt "$deadline" ] || die "munged did not create its socket in ${START_TIMEOUT} s"
    sleep 0.1
  done

  node=$(uname -n)
  node=${node%%.*} # the short host name, which slurmctld expects in SlurmctldHost
  cpus=$(nproc)
  port=$(free_port_pair) || die "no free TCP port pair"
  cat >"$DIR/slurm.conf" <<EOF
# Written by tests/slurm/cluster.sh: a one-node cluster under $DIR.
ClusterName=railfault-test
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$DIR/munge/munge.socket,cred_expire=$CRED_EXPIRE
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/log/slurmctld.pidfile
SlurmdPidFile=$DIR/log/slurmd.pidfile
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SwitchType=switch/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=2,bf_interval=2
# Only jobs submitted with --requeue may be requeued.
JobRequeue=0
SlurmdParameters=config_overrides
ReturnToService=2
MailProg=/bin/true
KillWait=$KILL_WAIT
MinJobAge=600
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus State=UNKNOWN
PartitionName=debug Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
  export SLURM_CONF=$DIR/slurm.conf
  spawn slurmctld slurmctld -D -i -f "$SLURM_CONF"
  spawn slurmd slurmd -D -f "$SLURM_CONF" -N "$node"

  deadline=$((SECONDS + START_TIMEOUT))
  while :; do
    check_alive
    state=$(timeout 5 sinfo -h -n "$node" -o %T 2>/dev/null) || state=
    [ "$state" = idle ] && break
    [ "$SECONDS" -lt "$deadline" ] ||
      die "node $node not idle after ${START_TIMEOUT} s (state: ${state:-no answer})"
    sleep 0.2
  done

  if [ -n "$owner" ]; then
    # Detached from our output, so that a caller reading it is not held up by the watchdog.
    (
      while alive "$owner" && [ -f "$DIR/slurmctld.pid" ]; do sleep 1; done
      bash "$SELF" stop "$DIR"
    ) </dev/null >>"$DIR/log/watchdog.out" 2>&1 &
    echo $! >"$DIR/watchdog.pid"
  fi
  trap - EXIT
  echo "$SLURM_CONF"
}

case ${1:-} in
start)
  [ $# -ge 2 ] || die "usage: cluster.sh start DIR [OWNER_PID]"
  start "$2" "${3:-}"
  ;;
stop)
  [ $# -eq 2 ] || die "usage: cluster.sh stop DIR"
  stop "$2"
  ;;
run)
  if [ $# -lt 4 ] || [ "$3" != -- ]; then die "usage: cluster.sh run DIR -- CMD [ARG...]"; fi
  dir=$2
  shift 3
  conf=$(start "$dir")
  dir=$(cd "$dir" && pwd -P)
  trap 'stop "$dir"' EXIT
  # In the background, so that a signal to this script is handled at once (and passed on).
  SLURM_CONF=$conf "$@" &
  child=$!
  trap 'kill -TERM "$child" 2>/dev/null; exit 130' INT
  trap 'kill -TERM "$child" 2>/dev/null; exit 143' TERM
  rc=0
  wait "$child" || rc=$?
  exit "$rc"
  ;;
*)
  die "usage: cluster.sh start DIR [OWNER_PID] | stop DIR | run DIR -- CMD [ARG...]"
  ;;
esac
