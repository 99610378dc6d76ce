#!/bin/sh
# The SocketCAN session inside the VM (busybox sh; started by /init, output on the console).
#
#   session.sh OUT_DIR
#
# 1. loads the CAN modules and makes vcan0;
# 2. runs the socketcan transport's gtests for real (host: they skip) plus tests/vm's
#    interface-down tests;
# 3. runs boomdamp-sim serve (the plant as CAN node) and boomdampd on socketcan:vcan0 while
#    candump records the bus (-L format), and walks a fixed timeline: damping on, a tip shake
#    and its decay, cansend frames with a broken CRC and with a stale counter,
#    acknowledgements, vcan0 down and up again, and finally the sensors gone (the sim stopped).
#
# Every action is preceded by a marker frame on the bus, id 0x7F0 (not in the DBC; both nodes'
# kernel filters drop it), data = one step code, so the host finds the action's time in the
# candump log on the same clock as every other frame, and replays the operator's requests at those
# times. The timeline is in seconds since the sim started (the shake in shake.toml is 1.5..5.5 s).
#
# This script decides nothing about pass/fail of the checks: it collects, the host
# (check_session.py) judges. It only stops early when the VM itself is broken (no CAN, no vcan0),
# and its exit status is non-zero when a step it could not do was skipped.
set -eu
# shellcheck disable=SC3040 # busybox ash has pipefail
set -o pipefail

out=$1
g=/boomdamp/guest
a=/boomdamp/assets
problems=0

cs() { awk '{ printf "%d", $1 * 100 }' /proc/uptime; }  # uptime, centiseconds
log() { echo "BOOMDAMP-VM: $*"; echo "$(cs) $*" >>"$out/session.log"; }
problem() { log "PROBLEM: $*"; problems=$((problems + 1)); }
die() { log "FATAL: $*"; exit 1; }

# wait_for SECONDS WHAT COMMAND...: polls COMMAND every 50 ms.
wait_for() {
  limit=$(( $(cs) + $1 * 100 )); what=$2; shift 2
  while ! "$@" >/dev/null 2>&1; do
    if [ "$(cs)" -ge "$limit" ]; then problem "timed out waiting for $what"; return 1; fi
    sleep 0.05
  done
}
# at T: sleeps until T s after the sim started (t_sim0, centiseconds).
at() {
  target=$(awk -v t0="$t_sim0" -v t="$1" 'BEGIN { printf "%d", t0 + t * 100 }')
  now=$(cs)
  if [ "$now" -gt "$((target + 50))" ]; then
    log "timeline: $1 s reached $(( (now - target) * 10 )) ms late"
  fi
  while [ "$(cs)" -lt "$target" ]; do sleep 0.02; done
}
mark() { cansend vcan0 "7F0#$1"; log "mark $1: $2"; }
events_with() { [ "$(grep -c "$1" "$out/events.jsonl" 2>/dev/null || true)" -ge "$2" ]; }
# One CYL_STATE frame as sent by the sim: the data bytes in hex.
capture_cyl_state() {
  line=$(candump -L -n 1 -T 2000 vcan0,100:7FF) || return 1
  [ -n "$line" ] || return 1
  echo "${line##*#}"
}

# ---- 1. CAN in the kernel ------------------------------------------------------------------------
while read -r m; do
  insmod "/modules/$m.ko" || die "insmod $m.ko failed"
done </modules/order
log "modules loaded: $(tr '\n' ' ' </modules/order)"
# busybox's ip (an applet: busybox sh prefers its applets) passes "type vcan" to the kernel as
# the link kind, which is all that is needed.
ip link set lo up
ip link add dev vcan0 type vcan || die "ip link add dev vcan0 type vcan failed"
ip link set vcan0 up || die "ip link set vcan0 up failed"
ip link show vcan0 >"$out/vcan0.txt"
# ARPHRD_CAN = 280
[ "$(cat /sys/class/net/vcan0/type)" = 280 ] || die "vcan0 is not a CAN interface"

# ---- 2. transport tests --------------------------------------------------------------------------
bus_filter='SocketCan.BadInterface*:SocketCanKernel.*:Vcan.*'
boomdamp_bus_tests --gtest_filter="$bus_filter" --gtest_list_tests >"$out/bus-tests.list"
rc=0
timeout 120 boomdamp_bus_tests --gtest_filter="$bus_filter" >"$out/bus-tests.txt" 2>&1 || rc=$?
passed=$(grep -c '^\[       OK \]' "$out/bus-tests.txt" || true)
log "boomdamp_bus_tests ($bus_filter): exit $rc, $passed passed"
boomdamp_vm_tests --gtest_list_tests >"$out/vm-tests.list"
rc=0
timeout 120 boomdamp_vm_tests >"$out/vm-tests.txt" 2>&1 || rc=$?
log "boomdamp_vm_tests: exit $rc, $(grep -c '^\[       OK \]' "$out/vm-tests.txt" || true) passed"
ip link show vcan0 | grep -q 'UP' || die "vcan0 is not up after the transport tests"

# ---- 3. sim + daemon on socketcan:vcan0 ---------------------------------------------------------
# The daemon's own default config, unchanged: under QEMU's icount clock (run-vm.sh) the loop
# keeps 500 Hz without overruns, so nothing needs loosening.
config=$a/config/boomdampd.toml
cpu_at_start=$(head -n 1 /proc/stat)
# -l rather than -L: the same candump -L lines, but into a buffered file; -L on stdout flushes
# after every frame, a write(2) per frame, which costs much under TCG. -D: keep going
# through the vcan0-down step.
mkdir -p /tmp/candump
(cd /tmp/candump && exec candump -l -D vcan0 2>"$out/candump.err") &
candump_pid=$!
sleep 0.2
boomdamp-sim serve --plant "$a/plants/default.toml" --bus socketcan:vcan0 \
  --scenario "$g/shake.toml" --log "$out/sim.csv" --status-json "$out/sim-status.json" \
  2>"$out/sim.err" &
sim_pid=$!
capture_cyl_state >/dev/null || die "no CYL_STATE from the sim within 2 s"
t_sim0=$(cs)  # its loop runs: the timeline below is (within a tick or two) the sim's clock
log "sim started (pid $sim_pid)"
boomdampd --config "$config" --bus socketcan:vcan0 --no-rt --engage \
  --socket /tmp/boomdampd.sock --no-store \
  --events "$out/events.jsonl" --telemetry "$out/telemetry.csv" \
  --status-json "$out/daemon-status.json" 2>"$out/daemon.err" &
daemon_pid=$!
log "daemon started (pid $daemon_pid, config $config)"
mark 01 "daemon started"
wait_for 5 "damping on (--engage)" events_with '"to":"damping"' 1 && log "damping on"

# Shake 1.5..5.5 s (shake.toml); the force decays until 8 s, then the faults. Each injection
# copies a CYL_STATE frame the sim has just sent and puts it back on the bus at once, so the
# copy is only a few periods old: it can never come out in sequence by chance (that takes an
# age of 15 periods mod 16), and its values are current, so only the fault under test fires.
at 8.0
mark 10 "5 x a fresh CYL_STATE copy with its CRC inverted"
data=$(capture_cyl_state) || { problem "no CYL_STATE to corrupt"; data=0000000000000000; }
b0=$(echo "$data" | cut -c1-2)
bad=$(printf '%02X' $(( 0x$b0 ^ 0xFF )))$(echo "$data" | cut -c3-)
for _ in 1 2 3 4 5; do cansend vcan0 "100#$bad"; done
mark 11 "CRC injection done ($bad)"
wait_for 2 "cyl_state_bad_checksum" events_with '"fault":"cyl_state_bad_checksum"' 1 &&
  log "daemon reported cyl_state_bad_checksum"

# The error budget forgets the errors after 1 s, the cause must then be gone 0.5 s: ack after 2 s.
at 10.0
mark 20 "SIGUSR1 (ack)"
kill -USR1 "$daemon_pid"
at 10.5
mark 21 "SIGUSR1 (damping on)"
kill -USR1 "$daemon_pid"
wait_for 2 "damping on again" events_with '"to":"damping"' 2 && log "damping on again"

at 11.0
mark 30 "5 x a fresh CYL_STATE copy, unchanged: stale counter, CRC right"
data=$(capture_cyl_state) || { problem "no CYL_STATE to repeat"; data=0000000000000000; }
for _ in 1 2 3 4 5; do cansend vcan0 "100#$data"; done
mark 31 "stale-counter injection done ($data)"
wait_for 2 "cyl_state_bad_counter" events_with '"fault":"cyl_state_bad_counter"' 1 &&
  log "daemon reported cyl_state_bad_counter"

at 13.0
mark 40 "SIGUSR1 (ack)"
kill -USR1 "$daemon_pid"
at 13.5
mark 41 "SIGUSR1 (damping on)"
kill -USR1 "$daemon_pid"
wait_for 2 "damping on a third time" events_with '"to":"damping"' 3 && log "damping on again"

at 14.0
mark 50 "ip link set vcan0 down for 1 s"
ip link set vcan0 down
sleep 1
ip link set vcan0 up
mark 51 "vcan0 up again"
kill -0 "$daemon_pid" 2>/dev/null || problem "the daemon died while vcan0 was down"
kill -0 "$sim_pid" 2>/dev/null || problem "the sim died while vcan0 was down"

at 16.0
# Damping resumed by itself after vcan0 came back (a HOLD, issue 19): the ack and the damping_on
# that a FAULT would have needed are sent anyway and must change nothing.
mark 60 "SIGUSR1 (ack)"
kill -USR1 "$daemon_pid"
at 16.5
mark 61 "SIGUSR1 (damping on)"
kill -USR1 "$daemon_pid"
wait_for 2 "damping on a fourth time" events_with '"to":"damping"' 4 && log "damping on (resumed)"

at 17.5
# CPU used so far (clock ticks of 1/100 s of the guest's clock): how much of its vCPU the session
# takes.
for p in "$sim_pid" "$daemon_pid" "$candump_pid"; do
  log "cpu pid $p $(cat /proc/$p/comm): $(awk '{ print "user", $14, "system", $15 }' /proc/$p/stat)"
done
log "cpu all: $(head -n 1 /proc/stat) (at start: $cpu_at_start)"
mark 70 "SIGTERM to the sim: the sensors and the valve go silent"
kill -TERM "$sim_pid"
rc=0
wait "$sim_pid" || rc=$?
log "sim exited $rc"
[ "$rc" -eq 0 ] || problem "the sim exited $rc"
wait_for 2 "cyl_state_timeout" events_with '"fault":"cyl_state_timeout"' 2 &&
  log "daemon reported cyl_state_timeout"

at 18.5
mark 7F "end: SIGTERM to the daemon"
kill -0 "$daemon_pid" 2>/dev/null || problem "the daemon is not running at the end"
kill -TERM "$daemon_pid"
rc=0
wait "$daemon_pid" || rc=$?
log "daemon exited $rc"
[ "$rc" -eq 0 ] || problem "the daemon exited $rc"
sleep 0.2
kill -TERM "$candump_pid"
rc=0
wait "$candump_pid" || rc=$?
cp /tmp/candump/candump-*.log "$out/candump.log" || problem "candump wrote no log"
log "candump exited $rc, $(wc -l <"$out/candump.log") lines"
log "session done, $problems problem(s)"
[ "$problems" -eq 0 ]
