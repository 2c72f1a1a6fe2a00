#!/usr/bin/env bash
# Daemon benchmark: sustained Modbus TCP polling over loopback (milltwind reading
# milltwin simulate) at the default 1 ms period, and sample-to-stored-row latency.
# Usage: bench/daemon.sh [SECONDS]   (default 30; figures: docs/daemon.md)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-30}"
scripts/deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" --target milltwin milltwind >/dev/null
dir=$(mktemp -d)
trap 'kill $sim $daemon 2>/dev/null || true; wait 2>/dev/null || true; rm -rf "$dir"' EXIT
port=$((20000 + RANDOM % 20000)); http=$((port + 1))
build/bin/milltwin simulate --modbus-tcp 127.0.0.1:$port --from data/bursts/almgo-400rpm/almgo_400rpm_t1.00h.csv \
  >"$dir/sim.log" 2>&1 & sim=$!
sleep 0.5
build/bin/milltwind --source modbus-tcp://127.0.0.1:$port --db "$dir/bench.db" --http 127.0.0.1:$http \
  >"$dir/daemon.log" 2>&1 & daemon=$!
metric() { curl -s "127.0.0.1:$http/metrics" | awk -v n="$1" '$1 == n { print $2 }'; }
until [ -n "$(metric milltwin_samples_total 2>/dev/null)" ]; do sleep 0.2; done
start_samples=$(metric milltwin_samples_total); start_missed=$(metric milltwin_missed_polls_total); t0=$(date +%s.%N)
# the jitter histogram's buckets at the start, to take the run's own polls (end - start)
buckets() { awk -F'[{}",= ]+' '$1 == "milltwin_poll_jitter_seconds_bucket" { for (i = 2; i < NF; i++) if ($i == "le") print $(i + 1), $NF }'; }
curl -s "127.0.0.1:$http/metrics" | buckets >"$dir/buckets0"
: >"$dir/latency"
end=$(( $(date +%s) + seconds ))
while [ "$(date +%s)" -lt "$end" ]; do
  curl -s "127.0.0.1:$http/metrics" | awk '$1 == "milltwin_commit_latency_oldest_seconds" { o = $2 }
    $1 == "milltwin_commit_latency_newest_seconds" { n = $2 } END { print o, n }' >>"$dir/latency"
  sleep 0.25
done
t1=$(date +%s.%N); m=$(curl -s "127.0.0.1:$http/metrics")
get() { echo "$m" | awk -v n="$1" '$1 == n { print $2 }'; }
kill -TERM $daemon; wait $daemon || true
echo "$m" | buckets >"$dir/buckets1"
# quantile q of the run's polls from the bucket deltas, linear inside a bucket (as
# Prometheus's histogram_quantile does); above the last finite bound: that bound
quantile() { paste "$dir/buckets0" "$dir/buckets1" | awk -v q="$1" '{ le[NR] = $1; c[NR] = $4 - $2 }
  END { total = c[NR]; want = q * total; lo = 0; prev = 0
        for (i = 1; i <= NR; i++) { if (c[i] >= want) { if (le[i] == "+Inf") { print lo; exit }
            print lo + (le[i] - lo) * (want - prev) / (c[i] - prev > 0 ? c[i] - prev : 1); exit }
          lo = le[i]; prev = c[i] } }'; }
awk -v s0="$start_samples" -v s1="$(get milltwin_samples_total)" -v m0="$start_missed" -v m1="$(get milltwin_missed_polls_total)" \
    -v t0="$t0" -v t1="$t1" -v p50="$(quantile 0.5)" -v p99="$(quantile 0.99)" \
    -v mx="$(get milltwin_poll_jitter_max_seconds)" -v drop="$(get milltwin_samples_dropped_total)" 'BEGIN {
  n = s1 - s0; dt = t1 - t0
  printf "polling: %d samples in %.1f s = %.1f samples/s (period 1 ms); missed polls %d (%.2f %%); dropped %d\n", n, dt, n / dt, m1 - m0, 100 * (m1 - m0) / (n + m1 - m0), drop
  printf "jitter (this run, from the histogram): p50 %.0f us, p99 %.0f us; max since start %.0f us\n", p50 * 1e6, p99 * 1e6, mx * 1e6 }'
sort -n -k1 "$dir/latency" | awk '{ o[NR] = $1 } END { printf "sample -> stored row, oldest sample of a commit: p50 %.1f ms, p99 %.1f ms (%d commits sampled)\n", 1e3 * o[int(NR * 0.5) + 1], 1e3 * o[int(NR * 0.99) + 1], NR }'
sort -n -k2 "$dir/latency" | awk '{ n[NR] = $2 } END { printf "sample -> stored row, newest sample of a commit: p50 %.1f ms, p99 %.1f ms\n", 1e3 * n[int(NR * 0.5) + 1], 1e3 * n[int(NR * 0.99) + 1] }'
