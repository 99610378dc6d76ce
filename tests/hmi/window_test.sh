#!/usr/bin/env bash
# boomdamp-hmi in a real GLFW window under Xvfb: the window's own read-back (glReadPixels of the
# back buffer) and an X screenshot of the screen (xwd -root) both match the scene's golden.
#   window_test.sh HMI GOLDEN_CHECK GOLDEN_DIR OUT_DIR
set -euo pipefail
hmi=$1 check=$2 goldens=$3 out=$4
mkdir -p "$out"
for tool in Xvfb xwd; do
  command -v "$tool" >/dev/null || { echo "FAIL: $tool missing (scripts/deps installs xvfb x11-apps)"; exit 1; }
done
# A display number of our own: the first free one from 90 on.
display=90
while [ -e "/tmp/.X11-unix/X$display" ] || [ -e "/tmp/.X$display-lock" ]; do display=$((display + 1)); done
Xvfb ":$display" -screen 0 1280x800x24 -nolisten tcp >"$out/xvfb.log" 2>&1 &
xvfb=$!
hmi_pid=
cleanup() {
  [ -n "$hmi_pid" ] && kill "$hmi_pid" 2>/dev/null || true
  kill "$xvfb" 2>/dev/null || true
  wait 2>/dev/null || true
}
trap cleanup EXIT
for _ in $(seq 100); do [ -e "/tmp/.X11-unix/X$display" ] && break; sleep 0.05; done
export DISPLAY=":$display"

# 1. The window reads back its own frame.
"$hmi" --scene damping --snapshot "$out/window.png" --frames 3 -v 2>&1 | tee "$out/window.log"
grep -q llvmpipe "$out/window.log" || { echo "FAIL: the window was not rendered by llvmpipe"; exit 1; }
env -u BOOMDAMP_UPDATE_GOLDENS "$check" --scene damping --golden "$goldens/damping.png" --out-dir "$out/window" --actual "$out/window.png"

# 2. The screen shows it: the window stays up while xwd dumps the root window (no window manager,
# so the window sits at 0,0 without decorations).
"$hmi" --scene damping &
hmi_pid=$!
ok=
for _ in $(seq 60); do
  sleep 0.25
  xwd -root -silent -out "$out/screen.xwd"
  # Shown once the golden matches; until then the window may not be mapped or drawn yet.
  if env -u BOOMDAMP_UPDATE_GOLDENS "$check" --scene damping --golden "$goldens/damping.png" --out-dir "$out/screen" \
       --actual "$out/screen.xwd" >"$out/screen.log" 2>&1; then ok=1; break; fi
done
cat "$out/screen.log"
[ -n "$ok" ] || { echo "FAIL: the screen never showed the scene"; exit 1; }
kill -0 "$hmi_pid" || { echo "FAIL: the window closed by itself"; exit 1; }
echo "window test passed"
