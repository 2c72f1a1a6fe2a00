#!/usr/bin/env bash
# Installs the Debian packages milltwin builds and tests with, only those missing.
# Usage: scripts/deps.sh   (as root, or with sudo available)
set -euo pipefail
packages=(
  build-essential cmake ccache pkg-config
  libeigen3-dev libfftw3-dev libsqlite3-dev sqlite3 libssl-dev
  libboost-dev libmodbus-dev libsystemd-dev mbpoll curl
  chromium librsvg2-bin python3-pymodbus python3-serial python3-serial-asyncio socat
  libtomlplusplus-dev libcli11-dev nlohmann-json3-dev libnlopt-dev
  libgtest-dev libbenchmark-dev
  prometheus systemd
  debhelper lintian help2man dpkg-dev
  liggghts munge openmpi-bin slurm-wlm
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
echo "milltwin: installing missing Debian packages: ${missing[*]}" >&2
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
