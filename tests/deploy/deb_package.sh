#!/usr/bin/env bash
# Builds the .deb with debhelper (debian/, through scripts/deb.sh) from BUILD_DIR's
# binaries (its milltwin and milltwind already built: no compiling here), and checks it:
# lintian reports no error; the control fields; the listing (dpkg -c) holds the files
# docs/install.md names, man pages included; unpacked into a scratch root (dpkg-deb -x)
# the binaries run from there (--version, --help naming no source path, the bundled bursts
# found next to the binary, the packaged settings and the example valid as installed);
# the sysusers.d entry creates the user; systemd-analyze verifies the units and rates them
# <= 4; and, in a private mount namespace, purge leaves no enablement link behind.
# `cmake --install --prefix DIR` writes inside DIR only.
# Usage: deb_package.sh BUILD_DIR SOURCE_DIR VERSION
set -euo pipefail
build=$1 src=$2 version=$3
fail() { echo "FAIL: $*" >&2; exit 1; }
for t in dpkg dpkg-deb dpkg-buildpackage dh help2man lintian; do
  command -v "$t" >/dev/null || { echo "SKIP: $t not installed (scripts/deps.sh installs it)"; exit 77; }
done
tmp=$(mktemp -d /tmp/milltwin-deb.XXXXXX)
trap 'rm -rf "$tmp"' EXIT

"$src/scripts/deb.sh" "$tmp/pkg" "$build" >"$tmp/deb.log" 2>&1 || { cat "$tmp/deb.log"; fail "scripts/deb.sh (lintian errors or a failed build)"; }
grep '^lintian: ' "$tmp/deb.log"
grep -q '^lintian: 0 errors' "$tmp/deb.log" || fail "lintian errors"
grep -E '^[EW]: ' "$tmp/deb.log" || true
deb="$tmp/pkg/milltwin_${version}_amd64.deb"
[ -f "$deb" ] || { ls -l "$tmp/pkg"; fail "no $deb"; }
echo "built $(basename "$deb"): $(stat -c %s "$deb") bytes"

dpkg-deb -f "$deb" Package Version Architecture Depends
[ "$(dpkg-deb -f "$deb" Package)" = milltwin ] || fail "Package"
[ "$(dpkg-deb -f "$deb" Version)" = "$version" ] || fail "Version"
[ "$(dpkg-deb -f "$deb" Architecture)" = amd64 ] || fail "Architecture"
dpkg-deb -f "$deb" Depends | grep 'libsqlite3' >/dev/null || fail "Depends lacks the shared libraries"
dpkg-deb -f "$deb" Depends | grep 'systemd-sysusers' >/dev/null || fail "Depends lacks sysusers (dh_installsysusers)"
dpkg-deb -f "$deb" Maintainer | grep -v '@localhost' >/dev/null || fail "Maintainer on localhost"
dpkg-deb --ctrl-tarfile "$deb" | tar -t | grep 'conffiles' >/dev/null || fail "no conffiles"

dpkg -c "$deb" >"$tmp/list"
for f in ./usr/bin/milltwin ./usr/bin/milltwind \
         ./lib/systemd/system/milltwind.service ./lib/systemd/system/milltwind@.service \
         ./usr/lib/sysusers.d/milltwin.conf ./etc/milltwin/milltwind.toml ./etc/milltwin/milltwin.toml \
         ./usr/share/milltwin/mills/attritor-responsive-400rpm.toml ./usr/share/milltwin/experiments/attritor-400rpm.toml \
         ./usr/share/milltwin/data/bursts/almgo-400rpm/almgo_400rpm_t1.00h.csv \
         ./usr/share/milltwin/prometheus/milltwin.rules.yml ./usr/share/doc/milltwin/science.md.gz \
         ./usr/share/doc/milltwin/copyright ./usr/share/doc/milltwin/changelog.gz \
         ./usr/share/man/man1/milltwind.1.gz ./usr/share/man/man1/milltwin.1.gz \
         ./usr/share/milltwin/examples/milltwind-simulate.toml; do
  grep -q " $f\$" "$tmp/list" || fail "dpkg -c: $f missing"
done
grep -q '^-rwxr-xr-x root/root .* ./usr/bin/milltwind$' "$tmp/list" || fail "milltwind not an executable owned by root"
if grep -F -e "$src" -e "$build" "$tmp/list"; then fail "a build path in the package"; fi

root="$tmp/root"
dpkg-deb -x "$deb" "$root"
bin="$root/usr/bin"
"$bin/milltwind" --version | grep -x "milltwind $version" >/dev/null || fail "milltwind --version"
"$bin/milltwin" --version | grep -x "milltwin $version" >/dev/null || fail "milltwin --version"
# --help (and so the man page made from it) names no repository path such as docs/daemon.md
for b in milltwind milltwin; do
  if "$bin/$b" --help | grep -E '(^|[^/a-z])docs/'; then fail "$b --help points at a repository path"; fi
done
zcat "$root/usr/share/man/man1/milltwind.1.gz" | grep -qF 'check\-config' || fail "the man page lacks --help's options"
# (debug builds name their source files in the debug info: look for the data folder only)
if strings "$bin/milltwin" | grep -F "$src/data" >/dev/null; then fail "the source data path is compiled into milltwin"; fi

# The bundled bursts next to the installed binary (no source tree, another folder).
(cd "$tmp" && env -u MILLTWIN_DATA_DIR "$bin/milltwin" replay --json --db "$tmp/replay.db" >"$tmp/replay.json") \
  || fail "milltwin replay (bundled) from the unpacked tree"
grep -q "\"file\":\"$root/usr/share/milltwin/data/bursts/" "$tmp/replay.json" || fail "replay did not read the share folder"

# The packaged settings, with its absolute /usr/share and /var/lib paths moved into the scratch root.
sed -e "s|/usr/share/milltwin|$root/usr/share/milltwin|" -e "s|/var/lib/milltwin|$tmp|" \
  "$root/etc/milltwin/milltwind.toml" >"$tmp/milltwind.toml"
(cd / && "$bin/milltwind" --check-config --config "$tmp/milltwind.toml") || fail "packaged milltwind.toml"
# The example as installed, not edited: its twin path is relative to the file.
(cd / && "$bin/milltwind" --check-config --config "$root/usr/share/milltwin/examples/milltwind-simulate.toml") \
  || fail "the packaged example milltwind-simulate.toml fails its own --check-config"

# `cmake --install --prefix DIR` stays inside DIR (no /etc, /lib, /usr written).
cmake --install "$build" --prefix "$tmp/prefix" >"$tmp/install.log" 2>&1 || { cat "$tmp/install.log"; fail "cmake --install"; }
grep -E '^-- (Installing|Up-to-date): ' "$tmp/install.log" >"$tmp/installed" || fail "cmake --install listed nothing"
if grep -v -E "^-- (Installing|Up-to-date): $tmp/prefix/" "$tmp/installed"; then fail "cmake --install wrote outside the prefix"; fi
echo "cmake --install: $(wc -l <"$tmp/installed") files, all under the prefix"
for f in bin/milltwind etc/milltwin/milltwind.toml lib/systemd/system/milltwind.service lib/sysusers.d/milltwin.conf; do
  [ -e "$tmp/prefix/$f" ] || fail "cmake --install: $f not under the prefix"
done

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
# Purge: in a private mount namespace (tmpfs over the unit, link and state folders), enable
# the unit and a template instance as an admin does, remove the unit files as dpkg does,
# run the package's own postrm: no link may be left, dangling or not.
if unshare -m true 2>/dev/null; then
  dpkg-deb -e "$deb" "$tmp/ctl"
  cp "$root/lib/systemd/system/milltwind.service" "$root/lib/systemd/system/milltwind@.service" "$tmp/"
  unshare -m bash -euo pipefail -c '
    for d in /etc/systemd/system /lib/systemd/system /var/lib/systemd/deb-systemd-helper-enabled; do
      mount -t tmpfs none "$d"
    done
    cp '"$tmp"'/milltwind.service '"$tmp"'/milltwind@.service /lib/systemd/system/
    systemctl enable milltwind.service milltwind@mill2.service 2>&1
    echo "enabled: $(find /etc/systemd/system -type l | sort | tr "
" " ")"
    [ -n "$(find /etc/systemd/system -type l -name "milltwind@mill2.service")" ]
    rm /lib/systemd/system/milltwind.service /lib/systemd/system/milltwind@.service
    export DPKG_MAINTSCRIPT_PACKAGE=milltwin DPKG_MAINTSCRIPT_NAME=postrm
    sh '"$tmp"'/ctl/postrm remove
    sh '"$tmp"'/ctl/postrm purge
    left=$(find /etc/systemd/system /var/lib/systemd/deb-systemd-helper-enabled -type l -o -type f | grep milltwind || true)
    [ -z "$left" ] || { echo "left after purge: $left"; exit 1; }
    echo "purge: no link left"
  ' || fail "purge left a link"
else
  echo "purge check skipped: no private mount namespace here (unshare -m needs CAP_SYS_ADMIN)"
fi
echo PASS
