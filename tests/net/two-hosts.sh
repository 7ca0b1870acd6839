#!/usr/bin/env bash
# The rig across two "hosts" on one machine: the controller on host B, the plant and the
# recorder on host A, joined over zenoh by a rig-bridge on each.
#
# Each host is a network namespace with a mount namespace of its own, in which /dev/shm and
# iceoryx2's /tmp/iceoryx2 are private tmpfs mounts: the hosts share no shared memory, only the
# veth pair between them (10.77.0.1 on A, 10.77.0.2 on B). What it checks:
#   * bad input: a bad endpoint, an endpoint of no interface, a bad zenoh configuration file:
#     one line, exit 2;
#   * lockstep: the recording is identical to a local run's on every deterministic channel
#     (`rig compare`), and nothing of B's appears in A's shared memory or the other way round;
#   * realtime at 1 kHz across the veth pair and locally: misses and state-to-command figures
#     (printed; no wall-clock assertion);
#   * a slow link (tests/net/relay.py: 1 ms delay, 5 % loss): misses and late commands counted,
#     the watchdog faults, rig-bridge ends with an error naming the link and the latency, the
#     recording is finished;
#   * the link cut (`ip link set ... down`) in realtime at 1 kHz: the drives fault at zero torque
#     within the watchdog's 10 cycles, and the run ends naming the remote controller;
#   * the controller back within --peer-timeout (host B's controller and bridge restarted; and,
#     as section `link-back`, the link restored): the drives are enabled again and its commands
#     applied to the end;
#   * your controller on host B: examples/python/pd.py and examples/c/pd.c, unchanged, in
#     lockstep: bit-identical on /plant/state and /controller/command to the built-in pd's local
#     run (needs the hilrig Python package, pip install ./bindings/python, and cc).
# Removes its namespaces, veths and processes however it ends. Needs root, ip, unshare,
# nsenter, python3 with the `mcap` package, and the release binaries (CI builds them before).
# Usage: tests/net/two-hosts.sh [SECTION...]  (bad-input lockstep realtime slow cut takeover
# link-back external; all without arguments)
set -euo pipefail
sections=" ${*:-bad-input lockstep realtime slow cut takeover link-back external} "
want() { [[ $sections == *" $1 "* ]]; }
cd "$(dirname "$0")/../.."
bin=$PWD/target/release
config_src=$PWD/configs/paper/rfpt-disturbed.toml
repo=$PWD
id=$$
nsa=hilrig-a-$id nsb=hilrig-b-$id
veth_a=hra$id veth_b=hrb$id
addr_a=10.77.0.1 addr_b=10.77.0.2
port=7447
work=$(mktemp -d /var/tmp/hilrig-two-hosts.XXXXXX)
holders=()
pids=()

say() { printf 'two-hosts.sh: %s\n' "$*"; }
fail() {
  printf 'two-hosts.sh: FAILED: %s\n' "$*" >&2
  exit 1
}

cleanup() {
  local status=$?
  for p in "${pids[@]}" "${holders[@]}"; do
    kill -TERM "$p" 2>/dev/null || true
  done
  for p in "${pids[@]}" "${holders[@]}"; do
    wait "$p" 2>/dev/null || true
  done
  ip link del "$veth_a" 2>/dev/null || true
  ip netns del "$nsa" 2>/dev/null || true
  ip netns del "$nsb" 2>/dev/null || true
  rm -rf "$work"
  exit "$status"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

[[ $(id -u) -eq 0 ]] || fail "run as root (network namespaces)"
for b in rig rig-plant rig-controller rig-recorder rig-bridge; do
  [[ -x $bin/$b ]] || fail "$bin/$b is missing: cargo build --release --workspace"
done
for tool in ip unshare nsenter python3; do
  command -v "$tool" >/dev/null || fail "$tool is missing"
done
python3 -c 'import mcap' 2>/dev/null || fail "python3 lacks the mcap package (pip install mcap)"
if want external; then
  python3 -c 'import hilrig' 2>/dev/null ||
    fail "section external: python3 lacks the hilrig package (pip install ./bindings/python)"
  command -v cc >/dev/null || fail "section external: cc is missing (it builds examples/c/pd.c)"
  [[ -e $bin/libhilrig.so ]] || fail "section external: $bin/libhilrig.so is missing: cargo build --release --workspace"
fi

# --- Two hosts ---------------------------------------------------------------------------------
ip netns add "$nsa"
ip netns add "$nsb"
ip link add "$veth_a" type veth peer name "$veth_b"
ip link set "$veth_a" netns "$nsa"
ip link set "$veth_b" netns "$nsb"
ip -n "$nsa" addr add "$addr_a/24" dev "$veth_a"
ip -n "$nsb" addr add "$addr_b/24" dev "$veth_b"
for ns in "$nsa" "$nsb"; do
  ip -n "$ns" link set lo up
done
ip -n "$nsa" link set "$veth_a" up
ip -n "$nsb" link set "$veth_b" up

# A host: a process that holds a mount namespace with private /dev/shm and /tmp/iceoryx2.
mkdir -p /tmp/iceoryx2
host() {
  ip netns exec "$1" unshare --mount --propagation private sh -c \
    'mount -t tmpfs -o size=512m hilrig-shm /dev/shm && mount -t tmpfs hilrig-iox2 /tmp/iceoryx2 && touch /dev/shm/.host-ready && exec sleep 100000' &
  holders+=($!)
}
host "$nsa"
holder_a=${holders[0]}
host "$nsb"
holder_b=${holders[1]}
on() { # on A|B COMMAND...: runs COMMAND on that host
  local h=$1
  shift
  local pid=$holder_a
  [[ $h == B ]] && pid=$holder_b
  # In a subshell (`on A ... &`) the subshell becomes the command, so that `$!` is its pid:
  # a signal to it reaches the process, not a shell that would leave it running.
  if [[ $BASHPID != "$$" ]]; then
    exec nsenter -t "$pid" -m -n -- "$@"
  fi
  nsenter -t "$pid" -m -n -- "$@"
}
for h in A B; do
  for _ in $(seq 100); do
    on "$h" test -e /dev/shm/.host-ready && break
    sleep 0.05
  done
  on "$h" test -e /dev/shm/.host-ready || fail "host $h did not come up"
done
[[ $(on A stat -c %d /dev/shm) != $(on B stat -c %d /dev/shm) ]] || fail "A and B share /dev/shm"
[[ $(on A stat -c %d /dev/shm) != $(stat -c %d /dev/shm) ]] || fail "A shares the machine's /dev/shm"
say "hosts A ($addr_a) and B ($addr_b): own network, own /dev/shm and /tmp/iceoryx2"

# A scenario named NAME: the default one (or SOURCE), MODE and DURATION [s] set, and the PERIOD
# [s] if given. scenario MODE DURATION NAME [PERIOD] [SOURCE]
scenario() {
  sed -e "s/^mode = .*/mode = \"$1\"/" -e "s/^duration = .*/duration = $2/" \
    -e "s/^period = .*/period = ${4:-0.001}/" "${5:-$config_src}" >"$work/$3.toml"
  echo "$work/$3.toml"
}

# --- Bad input ---------------------------------------------------------------------------------
if want bad-input; then
  bad_input() { # bad_input WHAT ARGS...: rig-bridge ARGS must exit 2 with one line
    local what=$1
    shift
    local status=0
    on A "$bin/rig-bridge" --side plant --config "$config_src" --namespace bad "$@" >"$work/bad.out" 2>"$work/bad.err" || status=$?
    [[ $status -eq 2 ]] || fail "$what: exit $status, not 2: $(cat "$work/bad.err")"
    [[ $(wc -l <"$work/bad.err") -eq 1 ]] || fail "$what: not one line: $(cat "$work/bad.err")"
    grep -q -e "zenoh" "$work/bad.err" || fail "$what: the error does not name zenoh: $(cat "$work/bad.err")"
    say "$what: exit 2: $(cat "$work/bad.err")"
  }
  bad_input "an endpoint without a protocol" --listen "$addr_a:$port"
  bad_input "an endpoint of another transport" --connect "udp/$addr_b:$port"
  bad_input "an endpoint of no interface of this host" --listen "tcp/10.77.0.9:$port"
  printf '{ mode: "peer", listen: { endpoints: [ 42 ] } }\n' >"$work/bad.json5"
  bad_input "a bad zenoh configuration" --zenoh-config "$work/bad.json5"
  bad_input "a missing zenoh configuration" --zenoh-config "$work/missing.json5"
fi

# --- One run across the hosts ------------------------------------------------------------------
# The controller that start_across starts on B, as the command before its --config and
# --namespace: rig-controller when empty.
controller_cmd=()
# start_across NAME CONFIG [PEER_TIMEOUT] [BRIDGE_A_CONNECT]: starts the bridges, the recorder and
# the plant on A, the controller on B; leaves their pids in pa_* and pb_* variables.
start_across() {
  port=$((port + 2))
  local name=$1 config=$2 timeout=${3:-3} connect=${4:-tcp/$addr_a:$port}
  local controller=("$bin/rig-controller" --peer-timeout "$timeout" --start-timeout 30)
  [[ ${#controller_cmd[@]} -eq 0 ]] || controller=("${controller_cmd[@]}")
  on A "$bin/rig-bridge" --side plant --config "$config" --namespace "$name" --listen "tcp/$addr_a:$port" \
    >"$work/$name.bridge-a.out" 2>"$work/$name.bridge-a.err" &
  pa_bridge=$!
  on B "$bin/rig-bridge" --side controller --config "$config" --namespace "$name" --connect "$connect" \
    >"$work/$name.bridge-b.out" 2>"$work/$name.bridge-b.err" &
  pb_bridge=$!
  on A "$bin/rig-recorder" --config "$config" --namespace "$name" --peer-timeout "$timeout" --start-timeout 30 --output "$work/$name.mcap" \
    >"$work/$name.recorder.out" 2>"$work/$name.recorder.err" &
  pa_recorder=$!
  on B "${controller[@]}" --config "$config" --namespace "$name" \
    >"$work/$name.controller.out" 2>"$work/$name.controller.err" &
  pb_controller=$!
  on A "$bin/rig-plant" --config "$config" --namespace "$name" --peer-timeout "$timeout" --start-timeout 30 \
    >"$work/$name.plant.out" 2>"$work/$name.plant.err" &
  pa_plant=$!
  pids+=("$pa_bridge" "$pb_bridge" "$pa_recorder" "$pb_controller" "$pa_plant")
}
status_of() { # status_of PID: its exit status, in $st (a subshell cannot wait for it)
  st=0
  wait "$1" || st=$?
}
stop_bridges() {
  kill -TERM "$pa_bridge" "$pb_bridge" 2>/dev/null || true
  status_of "$pa_bridge"; bridge_a_status=$st
  status_of "$pb_bridge"; bridge_b_status=$st
}
end_run() { # end_run NAME: waits for the plant, the recorder and the controller (their exit
  # statuses in plant, recorder, controller), stops the bridges, shows every process's messages
  status_of "$pa_plant"; plant=$st
  status_of "$pa_recorder"; recorder=$st
  status_of "$pb_controller"; controller=$st
  stop_bridges
  show "$1"
}
show() { # show NAME: every process's messages
  for f in "$work/$1".*.err; do
    [[ -s $f ]] && sed "s|^|  $(basename "$f" .err): |" "$f"
  done
  return 0
}
# wait_running NAME BYTES: until the recording of run NAME is larger than BYTES (polls the
# recorder's file, which grows a chunk per simulated second). A loaded machine can take seconds
# to start five processes and two zenoh sessions, so it waits up to 60 s, and stops waiting as
# soon as the plant has ended (the run can then never grow).
wait_running() {
  for _ in $(seq 1200); do
    [[ -s $work/$1.mcap ]] && [[ $(stat -c %s "$work/$1.mcap") -gt $2 ]] && return 0
    kill -0 "$pa_plant" 2>/dev/null || { show "$1"; fail "$1: the plant ended before the recording grew past $2 bytes"; }
    sleep 0.05
  done
  show "$1"
  fail "$1: the recording did not grow past $2 bytes in 60 s"
}
ms_since() { echo $((($(date +%s%N) - $1) / 1000000)); }

# --- Lockstep: the same recording as a local run -----------------------------------------------
if want lockstep; then
  lockstep=$(scenario lockstep 2.0 lockstep)
  "$bin/rig" run "$lockstep" --namespace "local-ls-$id" --output "$work/local-lockstep.mcap" >"$work/local-lockstep.out" 2>&1 ||
    { cat "$work/local-lockstep.out"; fail "the local lockstep run failed"; }
  started=$(date +%s%N)
  start_across "ls-$id" "$lockstep"
  status_of "$pa_plant"; plant=$st
  wall_ms=$(ms_since "$started")
  status_of "$pa_recorder"; recorder=$st
  status_of "$pb_controller"; controller=$st
  stop_bridges
  show "ls-$id"
  [[ $plant$recorder$controller == 000 ]] || fail "lockstep across hosts: plant $plant, recorder $recorder, controller $controller"
  "$bin/rig" compare "$work/local-lockstep.mcap" "$work/ls-$id.mcap" >"$work/compare.out" 2>&1 ||
    { cat "$work/compare.out"; fail "lockstep across hosts differs from the local run"; }
  say "lockstep across hosts: identical to the local run on every deterministic channel: $(tail -n 1 "$work/compare.out")"
  say "lockstep across hosts: 2001 ticks in $wall_ms ms from process start to plant exit"
fi

# --- Realtime at 1 kHz: across the veth pair and locally ---------------------------------------
if want realtime; then
  realtime=$(scenario realtime 5.0 realtime)
  "$bin/rig" run "$realtime" --namespace "local-rt-$id" --output "$work/local-realtime.mcap" >"$work/local-realtime.out" 2>&1 ||
    { cat "$work/local-realtime.out"; fail "the local realtime run failed"; }
  start_across "rt-$id" "$realtime"
  # Nothing of one host in the other's shared memory: each host's iceoryx2 nodes, while they run.
  wait_running "rt-$id" 100000
  for h in A B; do
    on "$h" sh -c 'grep -raoh "rig-[a-z-]*" /tmp/iceoryx2 /dev/shm | sort -u' >"$work/shm-$h.txt" 2>&1 || true
  done
  python3 "$repo"/tests/net/check.py shm "$work/shm-A.txt" "$work/shm-B.txt" || fail "shared memory crossed the hosts"
  end_run "rt-$id"
  # Whether the link meets the deadline on this machine is measured, not asserted: either the run
  # completed, or the bridge on A ended it naming the link and its latency.
  if [[ $plant$recorder$controller != 000 ]]; then
    [[ $bridge_a_status -eq 1 ]] && grep -q "link tcp/$addr_a:[0-9]* too slow" "$work/rt-$id.bridge-a.err" ||
      fail "realtime across hosts: plant $plant, recorder $recorder, controller $controller, and no link named"
    say "realtime across hosts: the link missed the deadline on this machine (the bridge ended the run)"
  fi
  python3 "$repo"/tests/net/check.py realtime "$work/local-realtime.mcap" "$work/rt-$id.mcap"
  say "realtime: load average $(cut -d' ' -f1-3 /proc/loadavg) after both runs"
  say "realtime across hosts, the bridge's figures: $(grep -o 'link .*' "$work/rt-$id.bridge-a.err" | tail -n 1)"
  for h in a b; do
    say "realtime across hosts, where the time went: $(grep -o '[a-z]* side: after .*' "$work/rt-$id.bridge-$h.err" | tail -n 1)"
  done
fi

# --- A slow link: 1 ms delay and 5 % loss through a relay on A -----------------------------------
if want slow; then
  slow=$(scenario realtime 5.0 slow)
  # A lost chunk stalls the link for the relay's 10 ms retransmission; a 30 ms watchdog lets the
  # late commands behind a stall at the start be counted before the drives fault.
  printf '\n[drive]\nwatchdog = 0.03\n' >>"$slow"
  on A python3 "$repo"/tests/net/relay.py "$addr_a:$((port + 3))" "$addr_a:$((port + 2))" --delay-ms 1 --loss 0.05 \
    >"$work/relay.out" 2>&1 &
  relay=$!
  pids+=("$relay")
  for _ in $(seq 100); do
    grep -q 'relay.py: ' "$work/relay.out" && break
    sleep 0.05
  done
  start_across "slow-$id" "$slow" 1 "tcp/$addr_a:$((port + 3))"
  status_of "$pa_bridge"; bridge_a_status=$st
  status_of "$pa_plant"; plant=$st
  status_of "$pa_recorder"; recorder=$st
  status_of "$pb_controller"; controller=$st
  kill -TERM "$pb_bridge" 2>/dev/null || true
  status_of "$pb_bridge"
  kill -TERM "$relay" 2>/dev/null || true
  status_of "$relay"
  show "slow-$id"
  sed 's/^/  /' "$work/relay.out"
  [[ $bridge_a_status -eq 1 ]] || fail "slow link: rig-bridge on A exited $bridge_a_status, not 1"
  grep -q "link tcp/$addr_a:[0-9]* too slow: the drives' watchdog faulted.*p99 [0-9]* µs" "$work/slow-$id.bridge-a.err" ||
    fail "slow link: rig-bridge's error does not name the link and the latency"
  [[ $plant -eq 1 && $recorder -eq 1 ]] || fail "slow link: plant $plant, recorder $recorder (1 expected: the controller's bridge went away)"
  grep -q "rig-controller" "$work/slow-$id.plant.err" || fail "slow link: the plant does not name rig-controller"
  python3 "$repo"/tests/net/check.py slow "$work/slow-$id.mcap"
fi

# --- The link cut in realtime at 1 kHz ----------------------------------------------------------
if want cut; then
  cut=$(scenario realtime 20.0 cut)
  start_across "cut-$id" "$cut" 1
  wait_running "cut-$id" 200000
  cut_at=$(date +%s%N)
  ip -n "$nsa" link set "$veth_a" down
  status_of "$pa_plant"; plant=$st
  ended_ms=$(ms_since "$cut_at")
  status_of "$pa_recorder"; recorder=$st
  status_of "$pb_controller"; controller=$st
  ip -n "$nsa" link set "$veth_a" up
  stop_bridges
  show "cut-$id"
  [[ $plant -eq 1 && $recorder -eq 1 ]] || fail "link cut: plant $plant, recorder $recorder, not 1"
  grep -q "rig-controller (pid $pb_controller" "$work/cut-$id.plant.err" ||
    grep -q "rig-controller (pid [0-9]*) stopped responding" "$work/cut-$id.plant.err" ||
    fail "link cut: the plant does not name the remote controller"
  say "link cut: the plant's process ended $ended_ms ms after the cut (--peer-timeout 1 s; measured, not asserted)"
  python3 "$repo"/tests/net/check.py cut "$work/cut-$id.mcap" 1
fi

# --- The controller back within the peer timeout: it takes over -------------------------------
# Two ways back, each within the 3 s peer timeout: the link restored after an outage, and host
# B's controller and bridge killed and started again (a restarted controller host). Either
# way the watchdog faults the drives, and the controller (the same one, or the new one, which
# the plant names as joined) enables them again and its commands are applied to the end.
if want link-back; then
  back=$(scenario realtime 6.0 back)
  start_across "back-$id" "$back" 3
  wait_running "back-$id" 200000
  ip -n "$nsa" link set "$veth_a" down
  sleep 0.5 # the outage
  ip -n "$nsa" link set "$veth_a" up
  end_run "back-$id"
  [[ $plant$recorder$controller == 000 ]] || fail "link restored: plant $plant, recorder $recorder, controller $controller"
  python3 "$repo"/tests/net/check.py back "$work/back-$id.mcap"
fi
if want takeover; then
  again=$(scenario realtime 6.0 again)
  start_across "again-$id" "$again" 3
  wait_running "again-$id" 200000
  kill -KILL "$pb_controller" "$pb_bridge"
  status_of "$pb_controller"
  status_of "$pb_bridge"
  first_controller=$pb_controller
  on B "$bin/rig-bridge" --side controller --config "$again" --namespace "again-$id" --connect "tcp/$addr_a:$port" \
    >>"$work/again-$id.bridge-b.err" 2>&1 &
  pb_bridge=$!
  on B "$bin/rig-controller" --config "$again" --namespace "again-$id" --peer-timeout 3 --start-timeout 30 \
    >"$work/again-$id.controller.out" 2>>"$work/again-$id.controller.err" &
  pb_controller=$!
  pids+=("$pb_bridge" "$pb_controller")
  end_run "again-$id"
  [[ $plant$recorder$controller == 000 ]] || fail "controller host restarted: plant $plant, recorder $recorder, new controller $controller"
  grep -q "joined at tick" "$work/again-$id.plant.err" ||
    fail "controller host restarted: the plant does not name the new controller (pid $pb_controller, was $first_controller) as joined"
  python3 "$repo"/tests/net/check.py back "$work/again-$id.mcap"
fi

# --- Your controller on host B: the Python and the C example, unchanged -------------------------
if want external; then
  pd=$(scenario lockstep 1.0 pd-lockstep 0.001 "$repo/configs/paper/pd.toml")
  "$bin/rig" run "$pd" --namespace "local-pd-$id" --output "$work/local-pd.mcap" >"$work/local-pd.out" 2>&1 ||
    { cat "$work/local-pd.out"; fail "the local run of the built-in pd failed"; }
  cc -std=c99 -O2 -Wall -Wextra -Werror -ffp-contract=off -o "$work/pd" "$repo/examples/c/pd.c" \
    -I"$repo/ffi/include" -L"$bin" -lhilrig -Wl,-rpath,"$bin" || fail "examples/c/pd.c did not build"
  for lang in python c; do
    case $lang in
      python) controller_cmd=(python3 "$repo/examples/python/pd.py") ;;
      c) controller_cmd=("$work/pd") ;;
    esac
    start_across "ext-$lang-$id" "$pd"
    controller_cmd=()
    end_run "ext-$lang-$id"
    [[ $plant$recorder$controller == 000 ]] || fail "your $lang controller on host B: plant $plant, recorder $recorder, controller $controller"
    grep -qh "answered 1001 states" "$work/ext-$lang-$id".controller.* ||
      fail "your $lang controller on host B did not answer the 1001 states"
    "$bin/rig" compare "$work/local-pd.mcap" "$work/ext-$lang-$id.mcap" --channels /plant/state,/controller/command \
      >"$work/compare-$lang.out" 2>&1 ||
      { cat "$work/compare-$lang.out"; fail "your $lang controller on host B differs from the built-in pd's local run"; }
    say "your $lang controller on host B (examples/$lang/pd.*): identical to the built-in pd's local run: $(tr '\n' ' ' <"$work/compare-$lang.out")"
  done
fi

say "passed"
