#!/usr/bin/env bash
# Builds the QEMU image for the SocketCAN test: a Debian kernel and an initramfs with busybox, the
# kernel's CAN modules, can-utils' candump and cansend, boomdamp's binaries and the guest scripts.
#
#   tests/vm/build-image.sh BUILD_DIR OUT_DIR
#
# Writes OUT_DIR/vmlinuz and OUT_DIR/initramfs.cpio (uncompressed: under TCG unpacking a gzip
# costs more boot time than loading a few more MB).
#
# The kernel is Debian's generic linux-image-*-amd64 (the -cloud- flavour has CONFIG_CAN unset),
# the version that the linux-image-amd64 metapackage points at. Its .deb is downloaded once into
# the cache (BOOMDAMP_VM_CACHE, default ~/.cache/boomdamp-vm), never installed: only vmlinuz and
# the modules can, can-raw, can-dev and vcan are unpacked. Everything else comes from the host's
# Debian packages (busybox-static, can-utils: scripts/deps; busybox's ip makes the vcan link)
# and from BUILD_DIR/bin.
set -euo pipefail

die() { echo "build-image: $*" >&2; exit 1; }
[ $# -eq 2 ] || die "usage: $0 BUILD_DIR OUT_DIR"
build_dir=$(cd "$1" && pwd) || die "no build dir $1"
out_dir=$2
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
cache=${BOOMDAMP_VM_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/boomdamp-vm}

for tool in busybox candump cansend ldd strip dpkg-deb apt-cache apt-get xz; do
  command -v "$tool" >/dev/null || die "$tool not found (scripts/deps installs what is needed)"
done
busybox=$(command -v busybox)
# Debian's busybox-static: a dynamically linked busybox would need its libraries in the image too.
if ldd "$busybox" >/dev/null 2>&1; then
  die "$busybox is dynamically linked; install busybox-static"
fi
for bin in boomdampd boomdamp-sim boomdamp_bus_tests boomdamp_vm_tests; do
  [ -x "$build_dir/bin/$bin" ] || die "$build_dir/bin/$bin missing (build first)"
done

sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"

# ---- the kernel package --------------------------------------------------------------------------
kernel_package() {
  apt-cache depends linux-image-amd64 2>/dev/null |
    awk '$1 == "Depends:" && $2 ~ /^linux-image-[0-9].*-amd64$/ { print $2; exit }'
}
mkdir -p "$cache"
pkg=$(kernel_package)
if [ -z "$pkg" ]; then
  echo "build-image: linux-image-amd64 unknown to apt, running apt-get update" >&2
  $sudo apt-get update -qq >&2 || echo "build-image: apt-get update failed" >&2
  pkg=$(kernel_package)
fi
if [ -z "$pkg" ]; then
  # Offline, but a kernel from an earlier run is here: use it rather than fail.
  # shellcheck disable=SC2012 # newest first; the names are Debian package file names
  cached=$(ls -t "$cache"/linux-image-*-amd64_*.deb 2>/dev/null | head -n 1 || true)
  [ -n "$cached" ] || die "cannot find the kernel package behind linux-image-amd64 (no apt lists?)"
  pkg=$(basename "$cached" | cut -d_ -f1)
  echo "build-image: apt does not know linux-image-amd64; using the cached $pkg" >&2
fi
case "$pkg" in *-cloud-*) die "$pkg is the cloud flavour, which has no CAN" ;; esac
# shellcheck disable=SC2012
deb=$(ls -t "$cache/${pkg}"_*.deb 2>/dev/null | head -n 1 || true)
if [ -z "$deb" ]; then
  echo "build-image: downloading $pkg into $cache" >&2
  # Into a temporary name first, so an interrupted download is never mistaken for a cached one.
  tmp_dl=$(mktemp -d "$cache/download.XXXXXX")
  if ! (cd "$tmp_dl" && apt-get download -q -o APT::Sandbox::User=root "$pkg" >&2); then
    echo "build-image: download failed, trying again after apt-get update" >&2
    $sudo apt-get update -qq >&2 || true
    (cd "$tmp_dl" && apt-get download -q -o APT::Sandbox::User=root "$pkg" >&2) ||
      { rm -rf "$tmp_dl"; die "apt-get download $pkg failed"; }
  fi
  mv "$tmp_dl"/*.deb "$cache/" && rm -rf "$tmp_dl"
  # shellcheck disable=SC2012
  deb=$(ls -t "$cache/${pkg}"_*.deb | head -n 1)
  # Older kernels of this cache are of no use any more.
  find "$cache" -maxdepth 1 -name 'linux-image-*.deb' ! -name "$(basename "$deb")" -delete
  find "$cache" -maxdepth 1 -type d -name 'linux-image-*' ! -name "$(basename "$deb" .deb)" \
    -exec rm -rf {} +
fi

# Unpack vmlinuz and the four modules, once per .deb.
kdir="$cache/$(basename "$deb" .deb)"
if [ ! -f "$kdir/.complete" ]; then
  rm -rf "$kdir" && mkdir -p "$kdir.tmp"
  dpkg-deb --fsys-tarfile "$deb" |
    tar -x -C "$kdir.tmp" --wildcards './boot/vmlinuz-*' \
      './lib/modules/*/kernel/net/can/can.ko*' './lib/modules/*/kernel/net/can/can-raw.ko*' \
      './lib/modules/*/kernel/drivers/net/can/dev/can-dev.ko*' \
      './lib/modules/*/kernel/drivers/net/can/vcan.ko*' ||
    die "unpacking $deb failed"
  find "$kdir.tmp" -name '*.ko.xz' -exec xz -d {} +
  find "$kdir.tmp" -name '*.ko.zst' -exec zstd -q -d --rm {} +
  touch "$kdir.tmp/.complete"
  mv "$kdir.tmp" "$kdir"
fi
vmlinuz=$(find "$kdir/boot" -name 'vmlinuz-*' | head -n 1)
[ -s "$vmlinuz" ] || die "no vmlinuz in $deb"

# Load order: each module after the modules its modinfo "depends=" names (the .deb has no
# modules.dep: depmod makes it at install time).
declare -A module_path=()
for name in can-dev vcan can can-raw; do
  path=$(find "$kdir/lib/modules" -name "$name.ko" | head -n 1)
  [ -n "$path" ] || die "$pkg has no $name.ko (CONFIG_CAN unset in this kernel?)"
  module_path[$name]=$path
done
module_depends() { tr '\0' '\n' <"$1" | sed -n 's/^depends=//p' | head -n 1 | tr ',' ' '; }
order=()
declare -A placed=()
for _ in 1 2 3 4; do
  for name in can-dev vcan can can-raw; do
    [ -n "${placed[$name]:-}" ] && continue
    ready=1
    for dep in $(module_depends "${module_path[$name]}"); do
      dep=${dep//_/-}
      [ -n "${module_path[$dep]:-}" ] || die "$name.ko depends on $dep, which is not in the image"
      [ -n "${placed[$dep]:-}" ] || ready=0
    done
    if [ $ready -eq 1 ]; then order+=("$name"); placed[$name]=1; fi
  done
done
[ ${#order[@]} -eq 4 ] || die "cannot order the CAN modules (dependency cycle?)"

# ---- the initramfs -------------------------------------------------------------------------------
rm -rf "$out_dir/root" && mkdir -p "$out_dir/root"
out_dir=$(cd "$out_dir" && pwd)
r=$out_dir/root
mkdir -p "$r"/{bin,sbin,dev,proc,sys,tmp,run,etc,lib64,lib/x86_64-linux-gnu,modules} \
  "$r"/opt/host/bin "$r"/boomdamp/{bin,guest,assets}
cp "$busybox" "$r/bin/busybox"
for applet in $("$busybox" --list); do
  [ "$applet" = busybox ] || ln -sf busybox "$r/bin/$applet"
done
for name in "${order[@]}"; do cp "${module_path[$name]}" "$r/modules/"; done
printf '%s\n' "${order[@]}" >"$r/modules/order"

# Host programs and boomdamp's, with every shared library ldd lists at the path ldd gives (the
# loader's default search path covers /lib/x86_64-linux-gnu).
copy_libs() {
  local lib
  for lib in $(ldd "$1" | awk '/=> \// { print $3 } /^\t\/lib/ { print $1 }'); do
    [ -e "$r$lib" ] || { mkdir -p "$r$(dirname "$lib")"; cp -L "$lib" "$r$lib"; }
  done
}
for tool in candump cansend; do
  cp -L "$(command -v "$tool")" "$r/opt/host/bin/$tool"
  copy_libs "$(command -v "$tool")"
done
for bin in boomdampd boomdamp-sim boomdamp_bus_tests boomdamp_vm_tests; do
  # Debug info is most of their size; symbols stay for backtraces.
  strip --strip-debug -o "$r/boomdamp/bin/$bin" "$build_dir/bin/$bin"
  copy_libs "$build_dir/bin/$bin"
done
[ -e "$r/lib64/ld-linux-x86-64.so.2" ] || die "the loader did not make it into the image"
cp -r "$root/assets/." "$r/boomdamp/assets/"
cp "$here"/guest/*.sh "$here"/guest/*.toml "$r/boomdamp/guest/"
cp "$here/guest/init" "$r/init"
chmod 755 "$r/init" "$r/boomdamp/guest/session.sh"
cp "$vmlinuz" "$out_dir/vmlinuz"
printf '%s\n' "kernel=$pkg ($(basename "$deb"))" "modules=${order[*]}" >"$out_dir/image-info.txt"

(cd "$r" && find . -mindepth 1 | LC_ALL=C sort | "$busybox" cpio -o -H newc 2>/dev/null) \
  >"$out_dir/initramfs.cpio"
size=$(du -h "$out_dir/initramfs.cpio" | cut -f1)
echo "build-image: $pkg, modules ${order[*]}, initramfs $size"
