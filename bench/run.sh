#!/usr/bin/env bash
# Replay benchmark: milltwin's throughputs and, when python3-pandas is installed,
# the same work in a pandas + numpy script, as a ratio measured in this run.
# Usage: bench/run.sh   (figures: docs/benchmarks.md)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" --target bench_replay
out=$(mktemp)
build/bin/bench_replay --benchmark_min_time=1 --benchmark_format=console --benchmark_out="$out" --benchmark_out_format=json
if /usr/bin/python3 -c 'import pandas, numpy' 2>/dev/null; then
  line=$(/usr/bin/python3 bench/pandas_baseline.py)
  echo "$line"
  /usr/bin/python3 - "$out" "$line" <<'PY'
import json, sys
runs = {b["name"]: b for b in json.load(open(sys.argv[1]))["benchmarks"]}
pandas = float(sys.argv[2].split("samples_per_second=")[1].split()[0])
ours = runs["BM_ParseIndicators"]["items_per_second"]
print(f"parse + indicators: milltwin {ours/1e6:.2f} M samples/s, pandas+numpy {pandas/1e6:.3f} M samples/s, ratio {ours/pandas:.1f}x")
PY
else
  echo "(python3-pandas not installed: no pandas comparison; apt-get install python3-pandas)"
fi
rm -f "$out"
