#!/usr/bin/env bash
# The evidence behind the shipped contact defaults (docs/dem.md, "Contact models: evidence"):
# E_d of each mill under each rolling model, with the elastic and the elastic-plastic normal
# contact, as fill-seed ensembles on one core each, beside the source's figure.
# Usage: bench/contact_models.sh [--seeds N] [--mills "a b"] [--models "own relative epsd"]
#                                [--yield-GPa P] [--out DIR]
# Prints one row per (mill, rolling model, normal model): mean E_d over the windows of
# every seed, its quoted standard error (relative), the plastic share of E_d (first seed), wall.
# Needs build/bin/milltwin. Long: ~1 min per row for the attritor at 3 seeds.
set -euo pipefail
cd "$(dirname "$0")/.."
seeds=3
mills="attritor-400rpm attritor-responsive-400rpm planetary-350rpm shaker-1054rpm"
models="own relative epsd"
yield=1.07
out=out/contact_models
while [ $# -gt 0 ]; do
  case "$1" in
    --seeds) seeds=$2; shift 2;;
    --mills) mills=$2; shift 2;;
    --models) models=$2; shift 2;;
    --yield-GPa) yield=$2; shift 2;;
    --out) out=$2; shift 2;;
    -h|--help) sed -n 2,9p "$0"; exit 0;;
    *) echo "contact_models.sh: unknown argument $1" >&2; exit 2;;
  esac
done
bin=build/bin/milltwin
[ -x "$bin" ] || { echo "contact_models.sh: build $bin first (cmake --build build --target milltwin)" >&2; exit 1; }
mkdir -p "$out"
echo "# load before: $(cut -d' ' -f1-3 /proc/loadavg); seeds $seeds; thornton p_y = $yield GPa; build $(git rev-parse --short HEAD 2>/dev/null || echo ?)"
printf '%-28s %-9s %-9s %10s %8s %8s %8s\n' mill rolling normal E_d_W sem_% plastic_% wall_s
for mill in $mills; do
  for model in $models; do
    for normal in hertz thornton; do
      sets=(--set "contact.rolling_model=$model")
      if [ "$normal" = thornton ]; then
        for p in ball_ball ball_wall; do
          sets+=(--set "contact.$p.normal_model=thornton" --set "contact.$p.yield_pressure_GPa=$yield")
        done
      fi
      f="$out/$mill.$model.$normal.json"
      t0=$(date +%s.%N)
      "$bin" dem run "configs/mills/$mill.toml" --seeds "$seeds" --threads 1 --json "${sets[@]}" > "$f" 2> "$f.log"
      t1=$(date +%s.%N)
      python3 - "$f" "$mill" "$model" "$normal" "$(echo "$t1 - $t0" | bc)" <<'PY'
import json, sys
f, mill, model, normal, wall = sys.argv[1:6]
j = json.load(open(f))
e = j.get("ensemble")
if e:
    m, rel = e["dissipated_W"]["mean"], e["dissipated_W"]["relative_quoted_sem"]
else:
    m, rel = j["dissipated_W"]["mean"], float("nan")
# the plastic share of the run the JSON's top level describes (one seed)
share = (j.get("plastic_W", {}).get("mean") or 0.0) / j["dissipated_W"]["mean"]
print(f"{mill:28s} {model:9s} {normal:9s} {m:10.2f} {100*rel:8.1f} {100*share:8.1f} {float(wall):8.0f}")
PY
    done
  done
done
echo "# load after: $(cut -d' ' -f1-3 /proc/loadavg)"
