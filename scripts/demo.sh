#!/usr/bin/env bash
# The main job on its embedded default: installs what is missing, builds, replays
# the bundled sample bursts into a SQLite file and prints their indicators and
# the trends of each batch.   Usage: scripts/demo.sh [DB]   (default: milltwin.db)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/deps.sh
db="${1:-milltwin.db}"
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" --target milltwin
build/bin/milltwin replay --db "$db"
for batch in almgo-400rpm alb4c-400rpm; do
  echo
  build/bin/milltwin trend --db "$db" --batch "$batch"
done
echo
echo "Stored in $db. Read it back, e.g.:"
echo "  sqlite3 -readonly $db 'SELECT batch, milling_time_h, power_mean_W, power_std_W FROM burst_summary'"
