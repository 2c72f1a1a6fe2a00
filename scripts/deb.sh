#!/usr/bin/env bash
# Builds milltwin's Debian package with debhelper (debian/) and runs lintian on it.
# Usage: scripts/deb.sh OUT_DIR [PREBUILT_BUILD_DIR]
#   OUT_DIR: gets milltwin_<version>_<arch>.deb (and milltwin-dbgsym_… when compiled here),
#            lintian.txt, and src/ (the copy of the source tree it was built from).
#   PREBUILT_BUILD_DIR: package the binaries of that CMake build instead of compiling
#            (fast; those binaries carry no debug info, so no dbgsym package).
# Without PREBUILT it compiles milltwin and milltwind with dpkg-buildflags (RelWithDebInfo):
# about as long as `cmake --build --target milltwin milltwind` from nothing.
# Exit status: 0 when lintian reports no error; 1 otherwise.
set -euo pipefail
out=$(realpath -m "$1")
prebuilt=${2:+$(realpath "$2")}
src=$(cd "$(dirname "$0")/.." && pwd)
for t in dpkg-buildpackage dh help2man lintian; do
  command -v "$t" >/dev/null || { echo "deb.sh: $t is not installed (scripts/deps.sh installs it)" >&2; exit 77; }
done
rm -rf "$out/src" && mkdir -p "$out/src"
# The tracked and the new (not ignored) files: what a commit of this tree would hold
# (outside git: the tree without build folders).
if git -C "$src" rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  (cd "$src" && git ls-files -co --exclude-standard -z | xargs -0 cp --parents -t "$out/src")
else
  tar -C "$src" --exclude='./build*' --exclude='./obj-*' --exclude='./out' -cf - . | tar -C "$out/src" -xf -
fi
cd "$out/src"
MILLTWIN_PREBUILT=$prebuilt MILLTWIN_DEB_DESTDIR=$out \
  dpkg-buildpackage -b -us -uc --no-sign >"$out/build.log" 2>&1 || { tail -40 "$out/build.log"; exit 1; }
deb=$(ls "$out"/milltwin_*.deb)
echo "built $deb ($(stat -c %s "$deb") bytes)"
ls "$out"/milltwin-dbgsym_*.*deb 2>/dev/null | sed 's/^/built /' || true
# --fail-on none: count the tags here, whatever lintian's own exit policy
lintian --fail-on none --info "$out"/milltwin*.*deb >"$out/lintian.txt" 2>&1 || true
errors=$(grep -c '^E: ' "$out/lintian.txt" || true)
warnings=$(grep -c '^W: ' "$out/lintian.txt" || true)
cat "$out/lintian.txt"
echo "lintian: $errors errors, $warnings warnings"
[ "$errors" -eq 0 ]
