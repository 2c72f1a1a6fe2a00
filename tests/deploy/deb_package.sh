#!/usr/bin/env bash
# Builds the .deb with cpack from BUILD_DIR (its milltwin and milltwind already built),
# lists it (dpkg -c), unpacks it into a scratch root (dpkg-deb -x) and checks the tree:
# the files are where docs/install.md says, the binaries run from there (--version, the
# bundled bursts found next to the binary, the packaged config valid), the sysusers.d
# entry creates the user, and systemd-analyze verifies the units and rates them <= 4.
# Usage: deb_package.sh BUILD_DIR SOURCE_DIR VERSION
set -euo pipefail
build=$1 src=$2 version=$3
fail() { echo "FAIL: $*" >&2; exit 1; }
for t in cpack dpkg dpkg-deb; do command -v "$t" >/dev/null || { echo "SKIP: $t not installed"; exit 77; }; done
tmp=$(mktemp -d /tmp/milltwin-deb.XXXXXX)
trap 'rm -rf "$tmp"' EXIT

(cd "$build" && cpack -G DEB -B "$tmp/pkg" >"$tmp/cpack.log" 2>&1) || { cat "$tmp/cpack.log"; fail "cpack"; }
deb="$tmp/pkg/milltwin_${version}_amd64.deb"
[ -f "$deb" ] || { ls -l "$tmp/pkg"; fail "no $deb"; }
echo "built $(basename "$deb"): $(stat -c %s "$deb") bytes"

dpkg-deb -f "$deb" Package Version Architecture Depends
[ "$(dpkg-deb -f "$deb" Package)" = milltwin ] || fail "Package"
[ "$(dpkg-deb -f "$deb" Version)" = "$version" ] || fail "Version"
[ "$(dpkg-deb -f "$deb" Architecture)" = amd64 ] || fail "Architecture"
dpkg-deb -f "$deb" Depends | grep 'libsqlite3' >/dev/null || fail "Depends lacks the shared libraries"
dpkg-deb --ctrl-tarfile "$deb" | tar -t | grep 'conffiles' >/dev/null || fail "no conffiles"

dpkg -c "$deb" >"$tmp/list"
for f in ./usr/bin/milltwin ./usr/bin/milltwind \
         ./lib/systemd/system/milltwind.service ./lib/systemd/system/milltwind@.service \
         ./usr/lib/sysusers.d/milltwin.conf ./etc/milltwin/milltwind.toml ./etc/milltwin/milltwin.toml \
         ./usr/share/milltwin/mills/attritor-responsive-400rpm.toml ./usr/share/milltwin/experiments/attritor-400rpm.toml \
         ./usr/share/milltwin/data/bursts/almgo-400rpm/almgo_400rpm_t1.00h.csv \
         ./usr/share/milltwin/prometheus/milltwin.rules.yml ./usr/share/doc/milltwin/science.md; do
  grep -q " $f\$" "$tmp/list" || fail "dpkg -c: $f missing"
done
grep -q '^-rwxr-xr-x root/root .* ./usr/bin/milltwind$' "$tmp/list" || fail "milltwind not an executable owned by root"
if grep -F -e "$src" -e "$build" "$tmp/list"; then fail "a build path in the package"; fi

root="$tmp/root"
dpkg-deb -x "$deb" "$root"
bin="$root/usr/bin"
"$bin/milltwind" --version | grep -x "milltwind $version" >/dev/null || fail "milltwind --version"
"$bin/milltwin" --version | grep -x "milltwin $version" >/dev/null || fail "milltwin --version"
if strings "$bin/milltwin" | grep -F "$src/" >/dev/null; then fail "the source path is compiled into milltwin"; fi

# The bundled bursts next to the installed binary (no source tree, another folder).
(cd "$tmp" && env -u MILLTWIN_DATA_DIR "$bin/milltwin" replay --json --db "$tmp/replay.db" >"$tmp/replay.json") \
  || fail "milltwin replay (bundled) from the unpacked tree"
grep -q "\"file\":\"$root/usr/share/milltwin/data/bursts/" "$tmp/replay.json" || fail "replay did not read the share folder"

# The packaged settings, with its absolute /usr/share and /var/lib paths moved into the scratch root.
sed -e "s|/usr/share/milltwin|$root/usr/share/milltwin|" -e "s|/var/lib/milltwin|$tmp|" \
  "$root/etc/milltwin/milltwind.toml" >"$tmp/milltwind.toml"
(cd / && "$bin/milltwind" --check-config --config "$tmp/milltwind.toml") || fail "packaged milltwind.toml"

if command -v systemd-sysusers >/dev/null; then
  mkdir -p "$root/etc"
  systemd-sysusers --root="$root" "$root/usr/lib/sysusers.d/milltwin.conf"
  grep -q '^milltwin:x:[0-9]*:[0-9]*:.*:/var/lib/milltwin:/usr/sbin/nologin$' "$root/etc/passwd" \
    || fail "sysusers: no milltwin user in $root/etc/passwd"
  echo "sysusers: $(grep '^milltwin:' "$root/etc/passwd")"
fi

if command -v systemd-analyze >/dev/null; then
  units="$root/lib/systemd/system"
  # verify --root resolves everything inside the root: give it the host's own units
  # (sysinit.target, network-online.target, ...) and /bin/kill (ExecReload) beside ours.
  cp -rn /lib/systemd/system/. "$units/"
  mkdir -p "$root/bin" && cp /bin/kill "$root/bin/kill"
  cp "$units/milltwind@.service" "$units/milltwind@mill2.service"  # an instance of the template
  for u in milltwind.service milltwind@mill2.service; do
    out=$(systemd-analyze verify --root="$root" "$units/$u" 2>&1) || { echo "$out"; fail "systemd-analyze verify $u"; }
    [ -z "$out" ] || { echo "$out"; fail "systemd-analyze verify $u printed warnings"; }
    score=$(systemd-analyze security --offline=yes --root="$root" "$units/$u" 2>&1 | sed -n 's/.*Overall exposure level for .*: \([0-9.]*\) .*/\1/p')
    echo "$u: verified; systemd-analyze security exposure $score"
    [ -n "$score" ] && awk -v s="$score" 'BEGIN { exit !(s <= 4.0) }' || fail "$u exposure $score > 4"
  done
fi
echo PASS
