#!/usr/bin/env bash
# The twins' figures (docs/twins.md): runs every shipped mill (configs/mills/*.toml) with
# `milltwin dem run --threads N --json` and prints one Markdown table row per mill:
# balls, wall s per simulated s, dissipated / screened / drive W, per gram of powder, the
# impeller's speed range, the 1 ms coefficient of variation and the share of the
# dissipation in events above the screening force.
# Usage: bench/twins.sh [THREADS (default 2)] [CONFIG...]    (settled states are cached)
set -euo pipefail
cd "$(dirname "$0")/.."
threads=${1:-2}
shift || true
configs=("$@")
[ ${#configs[@]} -gt 0 ] || configs=(configs/mills/*.toml)
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" --target milltwin >/dev/null
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg); $(nproc) CPUs; threads=$threads"
echo "| config | balls | wall s per sim s | dissipated W | screened W | drive W | dissipated / screened W per g | impeller rpm (min–max) | 1 ms CV | share > threshold |"
echo "|---|---|---|---|---|---|---|---|---|---|"
row=$(mktemp)
trap 'rm -f "$row"' EXIT
cat >"$row" <<'PY'
import json, sys
j = json.load(sys.stdin)
d, s, p = j["dissipated_W"], j["screened_W"], j["drive_power_W"]
g = j["powder_mass_g"]
per_g = "%.3g / %.3g" % (d["mean"] / g, s["mean"] / g) if g > 0 else "no powder"
imp = j.get("impeller")
rpm = "%.1f (%.0f–%.0f)" % (imp["rpm_mean"], imp["rpm_min"], imp["rpm_max"]) if imp else "–"
cv = j["dissipated_1ms_std_W"] / d["mean"] if d["mean"] > 0 else 0
print("| `%s` | %d | %.1f | %.4g ± %.2g | %.4g ± %.2g | %.4g | %s | %s | %.2f | %.3f |" % (
    j["config"], j["balls"], j["wall_s"] / j["sim_time_s"], d["mean"], d["std"], s["mean"], s["std"], p["mean"],
    per_g, rpm, cv, j["events"]["dissipated_above_threshold_fraction"]))
PY
for c in "${configs[@]}"; do
  build/bin/milltwin dem run "$c" --threads "$threads" --json 2>/dev/null | /usr/bin/python3 "$row"
done
