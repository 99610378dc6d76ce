#!/usr/bin/env bash
# Boots the test VM built by build-image.sh and brings its files back.
#
#   tests/vm/run-vm.sh IMAGE_DIR OUT_DIR
#
# QEMU (TCG: no KVM needed, none used), 1 vCPU, 512 MB, no network, no disk: the initramfs is
# the whole system and the serial console is the only way out. The console goes to
# OUT_DIR/console.log (and, without the base64 blocks, to stdout); every file the guest sends is
# checked against the size and sha256 in its marker and written to OUT_DIR/files/.
#
# Exit status 0 only if the guest printed its result line with "session exit 0" and every file
# arrived intact. QEMU's own exit status is not a verdict (poweroff -f makes it 0 whatever happened
# inside); a QEMU that does not finish within VM_TIMEOUT_S (default 120) is killed.
set -euo pipefail

die() { echo "run-vm: $*" >&2; exit 1; }
[ $# -eq 2 ] || die "usage: $0 IMAGE_DIR OUT_DIR"
image=$1
out=$2
timeout_s=${VM_TIMEOUT_S:-120}
for f in vmlinuz initramfs.cpio; do
  [ -s "$image/$f" ] || die "$image/$f missing (build-image.sh)"
done
command -v qemu-system-x86_64 >/dev/null || die "qemu-system-x86_64 not found (scripts/deps)"
python3=${BOOMDAMP_PYTHON3:-/usr/bin/python3}
rm -rf "$out" && mkdir -p "$out/files"

# Time inside the VM is QEMU's instruction counter, not the host's clock (-icount shift=0: one
# instruction = 1 ns, a 1 GIPS CPU; sleep=off: idle time is skipped, not waited for). On real
# time, TCG on a shared 2-core host stalls the guest for ms at random: with 2 vCPUs (MTTCG) and
# the daemon at 500 Hz we measured wake-up latencies of 4-13 ms at p99, thousands of overruns and
# constant 10 ms sensor timeouts, whatever the guest did (tsc clocksource, mitigations=off, the
# daemon with SCHED_FIFO). On the instruction clock a host stall stops guest time too: the loop
# keeps 500 Hz with no overrun (wake-up p99 ~0.1 ms), the session takes the same guest time on
# any host, only the wall time changes. icount needs single-threaded TCG, and the 6.1 kernel
# hangs bringing up a second CPU under icount: hence one vCPU, which has room to spare (the whole
# session takes ~15 % of it).
# tsc=reliable clocksource=tsc: the TSC (vDSO clock_gettime) instead of the emulated HPET (a trap
# per clock read). mitigations=off: no page-table isolation, whose CR3 switches flush TCG's
# TLB on every system call.
start_ns=$(date +%s%N)
set +e
timeout --kill-after=5 "$timeout_s" qemu-system-x86_64 \
  -nodefaults -no-user-config -accel tcg -icount shift=0,sleep=off -smp 1 -m 512 \
  -net none -display none -serial stdio -no-reboot \
  -kernel "$image/vmlinuz" -initrd "$image/initramfs.cpio" \
  -append "console=ttyS0 panic=-1 quiet tsc=reliable clocksource=tsc mitigations=off" \
  </dev/null 2>"$out/qemu.err" |
  tee "$out/console.log" | tr -d '\r' | grep --line-buffered -v '^[A-Za-z0-9+/=]\{20,\}$'
qemu_rc=${PIPESTATUS[0]}
set -e
elapsed_ms=$(( ($(date +%s%N) - start_ns) / 1000000 ))
printf 'run-vm: QEMU ran %d.%01d s\n' $((elapsed_ms / 1000)) $((elapsed_ms % 1000 / 100))
echo "$elapsed_ms" >"$out/vm-ms.txt"
if [ "$qemu_rc" -ne 0 ]; then
  cat "$out/qemu.err" >&2
  [ "$qemu_rc" -eq 124 ] && die "QEMU did not finish within $timeout_s s (VM_TIMEOUT_S)"
  die "QEMU failed (exit $qemu_rc)"
fi

# Unpack the files: base64 between the markers, gunzip, then size and sha256 as announced.
"$python3" - "$out/console.log" "$out/files" <<'EOF'
import base64, gzip, hashlib, os, re, sys
console, dest = sys.argv[1], sys.argv[2]
begin = re.compile(r"^BOOMDAMP-FILE-BEGIN (\S+) (\d+) ([0-9a-f]{64})$")
bad, current, chunks, ok = [], None, [], 0
for raw in open(console, "rb").read().decode("ascii", "replace").splitlines():
    line = raw.strip("\r")
    m = begin.match(line)
    if m:
        current, chunks = m.groups(), []
        continue
    if current is None:
        continue
    if line == f"BOOMDAMP-FILE-END {current[0]}":
        name, size, digest = current
        current = None
        try:
            data = gzip.decompress(base64.b64decode("".join(chunks), validate=True))
        except Exception as e:  # noqa: BLE001 - any decoding error means a damaged transfer
            bad.append(f"{name}: cannot decode ({e})")
            continue
        if len(data) != int(size) or hashlib.sha256(data).hexdigest() != digest:
            bad.append(f"{name}: {len(data)} bytes / sha256 differ from what the guest announced")
            continue
        if "/" in name or name.startswith("."):
            bad.append(f"{name}: not a plain file name")
            continue
        with open(os.path.join(dest, name), "wb") as f:
            f.write(data)
        ok += 1
        continue
    chunks.append(line)
if current is not None:
    bad.append(f"{current[0]}: no end marker (transfer cut short)")
for b in bad:
    print(f"run-vm: FAIL: file {b}", file=sys.stderr)
print(f"run-vm: {ok} files from the guest")
sys.exit(1 if bad else 0)
EOF

result=$(tr -d '\r' <"$out/console.log" | grep '^BOOMDAMP-VM-RESULT: ' | tail -n 1 || true)
[ -n "$result" ] ||
  die "the guest printed no result line (crashed or cut short): see $out/console.log"
case "$result" in
  "BOOMDAMP-VM-RESULT: session exit 0 "*) echo "run-vm: ${result#BOOMDAMP-VM-RESULT: }" ;;
  *) die "guest: ${result#BOOMDAMP-VM-RESULT: }" ;;
esac
