#!/usr/bin/env bash
# The README's Slurm job array, run for real on a one-node Slurm cluster of its own.
#
# Installs slurm-wlm and munge with apt if they are missing, starts munged, slurmctld and
# slurmd in a temporary folder (their own slurm.conf, state, spool, munge key and socket, on
# free ports of 127.0.0.1), submits the job array and the merge exactly as the README's
# "Past one machine: shards" writes them (taken from README.md between the `slurm-job-array`
# and `slurm-submit` markers), and checks that the merged folder is, byte for byte, a
# single-machine `rig sweep` of the same file. Then the failure cases, on the cluster:
#   * one array task cancelled (`scancel`): `rig sweep merge` exits 2 naming the missing shard;
#   * that shard alone rerun (`sbatch --array=K`): the merge completes, the same bytes;
#   * a shard folder of another sweep file, or of another build, is refused (exit 2).
# Stops the daemons it started, by pid, however it ends. Needs root (as CI runs it) and
# target/release/rig (CI builds it before). Usage: tests/cluster/slurm.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
repo=$PWD
rig=target/release/rig
timeout=${SLURM_TEST_TIMEOUT:-600} # seconds to wait for one batch of jobs
started=$(date +%s)

say() { printf 'slurm.sh: %s\n' "$*"; }
fail() {
  printf 'slurm.sh: FAILED: %s\n' "$*" >&2
  exit 1
}

[[ $(id -u) -eq 0 ]] || fail "run as root (slurmd starts the jobs as their user, here root)"
[[ -x $rig ]] || fail "$rig is missing: cargo build --release -p hilrig"

# --- Slurm and munge, from Debian -------------------------------------------------------------
missing=()
for tool in slurmctld slurmd sbatch; do
  command -v "$tool" >/dev/null || missing=(slurm-wlm)
done
command -v munged >/dev/null || missing+=(munge)
if ((${#missing[@]})); then
  say "installing ${missing[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq -o DPkg::Lock::Timeout=600 \
    "${missing[@]}" >/dev/null
fi

# --- The README's scripts ---------------------------------------------------------------------
# The lines of the fenced block that follows `<!-- NAME:` in README.md, up to the closing fence.
readme_block() {
  awk -v name="$1" '
    index($0, "<!-- " name ":") == 1 { marker = 1; next }
    marker && /^```/ && !fence { fence = 1; next }
    fence && /^```/ { exit }
    fence { print }
  ' README.md
}
job_array=$(readme_block slurm-job-array)
submit=$(readme_block slurm-submit)
[[ $job_array == '#!/bin/bash'* ]] || fail "README.md: no job array between the slurm-job-array markers"
[[ $submit == *sbatch* ]] || fail "README.md: no submission between the slurm-submit markers"
shards=$(sed -n 's/^SHARDS=\([0-9]*\)$/\1/p' <<<"$job_array")
[[ -n $shards ]] || fail "README.md's job array sets no SHARDS=N"
sweep_file=$(grep -o 'configs/sweeps/[a-z0-9-]*\.toml' <<<"$job_array" | head -n 1)

# --- A one-node cluster in a temporary folder -------------------------------------------------
work=$(mktemp -d /tmp/hilrig-slurm.XXXXXX)
chmod 711 "$work" # munged wants its socket reachable by all
pids=()
cleanup() {
  local status=$?
  for pid in "${pids[@]}"; do
    kill -TERM "$pid" 2>/dev/null || true
  done
  for pid in "${pids[@]}"; do
    for _ in $(seq 50); do
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.1
    done
    kill -KILL "$pid" 2>/dev/null || true
  done
  if [[ $status -ne 0 ]]; then
    for log in "$work"/*.log; do
      [[ -f $log ]] && { echo "--- $log (last lines)"; tail -n 15 "$log"; }
    done
  fi
  rm -rf "$work"
  exit "$status"
}
trap cleanup EXIT

mkdir -p "$work"/{munge,state,spool,jobs}
mungekey --create --keyfile="$work/munge/munge.key" 2>/dev/null ||
  dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 600 "$work/munge/munge.key"
munged --key-file="$work/munge/munge.key" --socket="$work/munge/munge.socket" \
  --pid-file="$work/munge/munged.pid" --log-file="$work/munged.log" \
  --seed-file="$work/munge/munged.seed" --foreground 2>/dev/null &
pids+=($!)
for _ in $(seq 100); do [[ -S $work/munge/munge.socket ]] && break; sleep 0.1; done
[[ -S $work/munge/munge.socket ]] || fail "munged did not start"

# Two free TCP ports on 127.0.0.1, for slurmctld and slurmd.
read -r ctld_port slurmd_port < <(python3 -c '
import socket
socks = [socket.socket() for _ in range(2)]
for s in socks: s.bind(("127.0.0.1", 0))
print(*(s.getsockname()[1] for s in socks))')
host=$(hostname -s)
cpus=$(nproc)
export SLURM_CONF=$work/slurm.conf
cat >"$SLURM_CONF" <<EOF
ClusterName=hilrig-test
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$work/munge/munge.socket
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/builtin
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
MinJobAge=3600
# The job array asks for 4 CPUs per task, as a cluster node offers; this machine's CPUs are
# shared out as 4 per core (config_overrides: slurmd takes the node as configured here).
SlurmdParameters=config_overrides
NodeName=$host NodeAddr=127.0.0.1 CPUs=$((4 * cpus)) State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -D -i -f "$SLURM_CONF" >/dev/null 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" -N "$host" >/dev/null 2>&1 &
pids+=($!)
for _ in $(seq 300); do
  sinfo -h -o '%T' 2>/dev/null | grep -qE '^(idle|mixed|allocated)' && break
  sleep 0.1
done
sinfo -h -o '%T' | grep -qE '^(idle|mixed|allocated)' || fail "the node did not come up: $(sinfo 2>&1)"
say "cluster up in $(($(date +%s) - started)) s: slurmctld on 127.0.0.1:$ctld_port, $((4 * cpus)) CPUs"

# --- Helpers ----------------------------------------------------------------------------------
# A folder to submit from, as the README's scripts expect: target/ and configs/ at hand.
jobs_dir() {
  local dir=$work/jobs/$1
  mkdir -p "$dir"
  ln -s "$repo/target" "$dir/target"
  ln -s "$repo/configs" "$dir/configs"
  printf '%s\n' "$job_array" >"$dir/sweep.sh"
  echo "$dir"
}

# The state of every job (array tasks one by one) of the job ids given.
states() {
  local id
  for id in "$@"; do
    scontrol -o show job "$id" | grep -o 'JobState=[A-Z_]*' | cut -d= -f2
  done
}

# Waits until none of the jobs given is pending or running.
wait_jobs() {
  local deadline=$(($(date +%s) + timeout))
  while [[ $'\n'$(states "$@")$'\n' =~ $'\n'(PENDING|RUNNING|CONFIGURING|COMPLETING|SUSPENDED)$'\n' ]]; do
    (($(date +%s) < deadline)) || fail "jobs $* still not done after $timeout s: $(squeue 2>&1)"
    sleep 0.5
  done
}

expect_completed() {
  local bad
  bad=$(states "$@" | grep -vx COMPLETED || true)
  [[ -z $bad ]] || fail "jobs $* ended $(states "$@" | sort | uniq -c | tr -s ' \n' ' ')"
}

# The single-machine run to compare with.
t=$(date +%s)
"$rig" sweep "$sweep_file" --out "$work/single" >/dev/null 2>&1
say "single-machine rig sweep $sweep_file: $(($(date +%s) - t)) s"

same_as_single() {
  cmp "$work/single/results.csv" "$1/results.csv" ||
    fail "$1/results.csv differs from the single-machine run's"
  diff -r "$work/single" "$1" >/dev/null || fail "$1 differs from the single-machine run's folder"
}

# --- The README's array and merge, as written -------------------------------------------------
t=$(date +%s)
readme=$(jobs_dir readme)
ids=$(cd "$readme" && bash -euo pipefail -c "$submit"$'\necho "$array"')
merge_job=$(sed -n 1p <<<"$ids")
array_job=$(sed -n 2p <<<"$ids")
[[ $merge_job =~ ^[0-9]+$ && $array_job =~ ^[0-9]+$ ]] || fail "sbatch printed: $ids"
wait_jobs "$array_job" "$merge_job"
expect_completed "$array_job" "$merge_job"
[[ $(states "$array_job" | wc -l) -eq $shards ]] || fail "the array did not run $shards tasks"
same_as_single "$readme/sweep-out/$(basename "$sweep_file" .toml)"
say "README's job array ($shards tasks) and merge: $(($(date +%s) - t)) s, the same bytes as one machine"

# --- A cancelled array task, then only that shard again ---------------------------------------
t=$(date +%s)
cancelled=$((shards / 2))
broken=$(jobs_dir cancelled)
array_job=$(cd "$broken" && sbatch --parsable --hold sweep.sh)
scancel "${array_job}_${cancelled}"
scontrol release "$array_job"
wait_jobs "$array_job"
# A pending task that is cancelled leaves the array; the others ran.
expect_completed "$array_job"
ran=$(scontrol -o show job "$array_job" | grep -o 'ArrayTaskId=[0-9]*' | cut -d= -f2 | sort -n | xargs)
[[ $ran == "$(seq 0 $((shards - 1)) | grep -vx "$cancelled" | xargs)" ]] ||
  fail "the array with task $cancelled cancelled ran the tasks $ran"
status=0
message=$(cd "$broken" && "$rig" sweep merge sweep-shards/*/shard-* --out merged 2>&1 >/dev/null) ||
  status=$?
[[ $status -eq 2 ]] || fail "merge without shard $cancelled exited $status, not 2: $message"
[[ $message == *"shard $cancelled/$shards of this sweep is not among the folders to merge"* ]] ||
  fail "merge without shard $cancelled does not name it: $message"
[[ ! -e $broken/merged ]] || fail "the refused merge left $broken/merged behind"
say "array task $cancelled cancelled: merge exits 2: $message"
rerun=$(cd "$broken" && sbatch --parsable --array="$cancelled" sweep.sh)
wait_jobs "$rerun"
expect_completed "$rerun"
(cd "$broken" && "$rig" sweep merge sweep-shards/*/shard-* --out merged >/dev/null)
same_as_single "$broken/merged"
say "shard $cancelled rerun alone (sbatch --array=$cancelled): the merge completes, the same bytes ($(($(date +%s) - t)) s)"

# --- Shard folders of another sweep file and of another build ---------------------------------
t=$(date +%s)
other=$(jobs_dir other)
# Another sweep file: the same grid, a shorter run.
sed 's/^duration = .*/duration = 3.0/' "$sweep_file" >"$other/other.toml"
sed -i "s|^base = \"\\.\\./|base = \"$repo/configs/|" "$other/other.toml"
# Another build: the same binary with one byte appended (it runs the same, its SHA-256 differs).
cp "$rig" "$other/rig-other"
printf '\0' >>"$other/rig-other"
foreign=$(cd "$other" && sbatch --parsable \
  --wrap "target/release/rig sweep other.toml --shard 0/$shards --out foreign-sweep/shard-0 &&
          ./rig-other sweep $sweep_file --shard 0/$shards --out foreign-build/shard-0")
wait_jobs "$foreign"
expect_completed "$foreign"
shard_dirs() { ls -d "$readme"/sweep-shards/*/shard-* | grep -v '/shard-0$'; }
for kind in sweep build; do
  status=0
  # shellcheck disable=SC2046 # one folder per word
  message=$("$rig" sweep merge "$other/foreign-$kind/shard-0" $(shard_dirs) --out "$other/merged" 2>&1 >/dev/null) ||
    status=$?
  [[ $status -eq 2 ]] || fail "merge with a shard of another $kind exited $status, not 2: $message"
  case $kind in
    sweep) want="is not the sweep of" ;;
    build) want="key \`build\`" ;;
  esac
  [[ $message == *"$want"* ]] || fail "merge with a shard of another $kind: $message"
  say "a shard of another $kind: merge exits 2: $message"
done
say "foreign shards: $(($(date +%s) - t)) s"
say "passed in $(($(date +%s) - started)) s"
