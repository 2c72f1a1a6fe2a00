#!/usr/bin/env bash
# Converged ensembles of the shipped mills (docs/twins.md's figure table): for each
# CONFIG[:MAX_WALL_S] runs
#   milltwin dem run CONFIG [--set contact.rolling_model=relative] --target-sem F
#     --max-seeds N --max-wall W --threads T --json --convergence OUT/NAME
# under `nice -n 10`, writing OUT/NAME.json (the run's JSON), OUT/NAME/convergence.{csv,svg}
# and OUT/NAME.load (the 1-minute load average, sampled every 10 s while it ran). NAME is
# the file's stem and the rolling model. Then bench/ensembles_table.py OUT prints the table.
# Usage: bench/ensembles.sh OUT own|relative CONFIG[:MAX_WALL_S]...
#   env: TARGET_SEM (0.05), MAX_SEEDS (16), THREADS (2), MAX_WALL (default W, 300), MILLTWIN (build/bin/milltwin),
#   ENSEMBLE_ARGS (more dem run arguments, split at spaces: e.g. "--executor local", so that each
#   seed's result is cached in ~/.cache/milltwin/runs/ and a re-run with more seeds runs only the new ones)
set -euo pipefail
cd "$(dirname "$0")/.."
out=$1 model=$2
shift 2
mkdir -p "$out"
bin=${MILLTWIN:-build/bin/milltwin}
for item in "$@"; do
  cfg=${item%%:*}
  wall=${MAX_WALL:-300}
  [ "$item" != "$cfg" ] && wall=${item##*:}
  name=$(basename "$cfg" .toml)-$model
  set_args=()
  [ "$model" = own ] || set_args=(--set "contact.rolling_model=$model")
  read -r -a extra_args <<<"${ENSEMBLE_ARGS:-}"
  load="$out/$name.load"
  : >"$load"
  (while true; do cut -d' ' -f1 /proc/loadavg >>"$load"; sleep 10; done) &
  sampler=$!
  t0=$(date +%s)
  echo "$(date -u +%H:%M:%S) $name: max-wall $wall s, load $(cut -d' ' -f1-3 /proc/loadavg)" >&2
  rc=0
  nice -n 10 "$bin" dem run "$cfg" "${set_args[@]}" --target-sem "${TARGET_SEM:-0.05}" \
    --max-seeds "${MAX_SEEDS:-16}" --max-wall "$wall" --threads "${THREADS:-2}" "${extra_args[@]}" --json \
    --convergence "$out/$name" >"$out/$name.json" 2>"$out/$name.err" || rc=$?
  kill "$sampler" 2>/dev/null || true
  wait "$sampler" 2>/dev/null || true
  echo "$(date -u +%H:%M:%S) $name: exit $rc after $(( $(date +%s) - t0 )) s, load $(cut -d' ' -f1-3 /proc/loadavg)" >&2
done
