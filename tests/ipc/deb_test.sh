#!/usr/bin/env bash
# Builds the .deb with CPack from the build tree and checks its contents, control data and
# maintainer scripts (dpkg-deb only: the package is not installed on the test machine).
# usage: deb_test.sh BUILD_DIR
set -euo pipefail
build=$1
out=$(mktemp -d /tmp/boomdamp-deb-XXXXXX)
trap 'rm -rf "$out"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

(cd "$out" && cpack -G DEB --config "$build/CPackConfig.cmake" -B "$out" >"$out/cpack.log" 2>&1) ||
  { cat "$out/cpack.log"; fail "cpack -G DEB"; }
deb=$(ls "$out"/boomdamp_*.deb 2>/dev/null | head -1)
[ -n "$deb" ] || { cat "$out/cpack.log"; fail "no boomdamp_*.deb produced"; }
contents=$(dpkg-deb -c "$deb")
for f in ./usr/bin/boomdampd ./usr/bin/boomdampctl ./usr/bin/boomdamp-sim ./etc/boomdamp/boomdampd.toml \
         ./usr/lib/systemd/system/boomdampd.service ./var/lib/boomdamp/; do
  grep -q " $f\$" <<<"$contents" || fail "$f not in the package"
done
if [ -x "$build/bin/boomdamp-hmi" ]; then
  grep -q ' ./usr/bin/boomdamp-hmi$' <<<"$contents" || fail "boomdamp-hmi not in the package"
fi
info=$(dpkg-deb -I "$deb")
grep -q '^ Package: boomdamp$' <<<"$info" || fail "package name"
grep -q '^ Depends:.*libsqlite3' <<<"$info" || fail "Depends lacks libsqlite3: $(grep Depends <<<"$info")"
grep -q '^ Depends:.*passwd' <<<"$info" || fail "Depends lacks passwd"
dpkg-deb -e "$deb" "$out/DEBIAN"
for s in postinst prerm postrm; do
  [ -x "$out/DEBIAN/$s" ] || fail "$s missing or not executable"
  sh -n "$out/DEBIAN/$s" || fail "$s is not valid sh"
done
grep -q 'groupadd --system boomdamp$' "$out/DEBIAN/postinst" || fail "postinst does not create group boomdamp"
grep -q 'groupadd --system boomdamp-tech' "$out/DEBIAN/postinst" || fail "postinst does not create group boomdamp-tech"
grep -q 'useradd --system' "$out/DEBIAN/postinst" || fail "postinst does not create user boomdamp"
grep -qx '/etc/boomdamp/boomdampd.toml' "$out/DEBIAN/conffiles" || fail "config is not a conffile"
[ "$(grep -c boomdampd.toml "$out/DEBIAN/conffiles")" = 1 ] || fail "conffile listed twice"
echo "package ok: $(basename "$deb"), $(du -h "$deb" | cut -f1)"
