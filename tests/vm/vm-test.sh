#!/usr/bin/env bash
# The SocketCAN test (ctest vm.socketcan): boomdamp's real AF_CAN transport, the daemon and the
# plant simulator on vcan0 inside a QEMU VM, judged on the host.
#
#   tests/vm/vm-test.sh BUILD_DIR WORK_DIR
#
#   1. build-image.sh: Debian's kernel (downloaded once, cached) + a busybox initramfs with the
#      CAN modules, can-utils and BUILD_DIR's binaries;
#   2. run-vm.sh: boots it; guest/session.sh runs the transport gtests and the sim + daemon
#      session with candump recording; the files come back over the serial console;
#   3. check_session.py: decodes the recording with python3-canmatrix, checks the daemon's
#      decisions against the session's timeline, the decay against lockstep and the UDP bus, and
#      replays the recording through the daemon on the host.
# Fails if any step fails. WORK_DIR keeps everything for a post-mortem (console.log, the files).
set -euo pipefail

die() { echo "vm-test: $*" >&2; exit 1; }
[ $# -eq 2 ] || die "usage: $0 BUILD_DIR WORK_DIR"
build_dir=$(cd "$1" && pwd) || die "no build dir $1"
work=$2
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
python3=${BOOMDAMP_PYTHON3:-/usr/bin/python3}
dbc=${BOOMDAMP_CAN_DBC:-$root/assets/can/boomdamp.dbc}
mkdir -p "$work"
work=$(cd "$work" && pwd)

ms() { echo $(( $(date +%s%N) / 1000000 )); }
t_start=$(ms)
"$here/build-image.sh" "$build_dir" "$work/image"
t_image=$(ms)
vm_rc=0
"$here/run-vm.sh" "$work/image" "$work/vm" || vm_rc=$?
t_vm=$(ms)
# A session that reported a problem still sent its files: check them anyway, the details say more
# than the guest's summary. Without the files there is nothing to check.
[ -s "$work/vm/files/candump.log" ] || die "the VM sent no candump log (see $work/vm/console.log)"
check_rc=0
"$python3" -B "$here/check_session.py" --files "$work/vm/files" --bin "$build_dir/bin" \
  --assets "$root/assets" --dbc "$dbc" --scenario "$here/guest/shake.toml" \
  --work "$work/host" || check_rc=$?
t_end=$(ms)

secs() { printf '%d.%d' $(( $1 / 1000 )) $(( $1 % 1000 / 100 )); }
echo "vm-test: image $(secs $((t_image - t_start))) s, VM $(secs $((t_vm - t_image))) s," \
  "host checks and replay $(secs $((t_end - t_vm))) s, total $(secs $((t_end - t_start))) s"
[ "$vm_rc" -eq 0 ] || die "the VM session failed (run-vm.sh exit $vm_rc)"
[ "$check_rc" -eq 0 ] || die "the session's checks failed"
echo "vm-test: PASS"
