#!/usr/bin/env bash
# Sample rate against a peer that spoils every 7th answer (tests/daemon/raw_peer.py):
# a bad frame on an intact link is discarded and the link kept (resynchronised), versus
# a spoiled frame that can only end in a timeout and a reconnect (MBAP length too long).
# Usage: bench/faulty_peer.sh [SECONDS]   (default 10; figures: docs/daemon.md)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-10}"
cmake --build build -j2 --target milltwind >/dev/null
dir=$(mktemp -d)
trap 'kill $peer $daemon 2>/dev/null || true; wait 2>/dev/null || true; rm -rf "$dir"' EXIT
printf '%-14s %10s %10s %12s %11s\n' mode rate_Hz samples bad_answers reconnects
for mode in none bytecount length_long; do
  port=$((20000 + RANDOM % 20000)); http=$((port + 1))
  python3 tests/daemon/raw_peer.py $port $mode 7 "$dir/stats" >"$dir/peer.log" 2>&1 & peer=$!
  until [ -s "$dir/stats" ]; do sleep 0.1; done
  printf '[source]\nreconnect_max_s = 0.4\n' >"$dir/c.toml"
  build/bin/milltwind --config "$dir/c.toml" --source modbus-tcp://127.0.0.1:$port --db "$dir/$mode.db" \
    --http 127.0.0.1:$http >"$dir/daemon.log" 2>&1 & daemon=$!
  metric() { curl -s "127.0.0.1:$http/metrics" | awk -v n="$1" '$1 == n { print $2 }'; }
  until [ -n "$(metric milltwin_samples_total 2>/dev/null)" ]; do sleep 0.2; done
  s0=$(metric milltwin_samples_total); t0=$(date +%s.%N)
  sleep "$seconds"
  s1=$(metric milltwin_samples_total); t1=$(date +%s.%N)
  printf '%-14s %10.1f %10d %12d %11d\n' $mode "$(awk -v a="$s0" -v b="$s1" -v t="$t0" -v u="$t1" 'BEGIN { print (b - a) / (u - t) }')" "$s1" \
    "$(metric milltwin_bad_answers_total)" "$(metric milltwin_reconnects_total)"
  kill $daemon $peer; wait $daemon $peer 2>/dev/null || true
  rm -f "$dir/stats"
done
