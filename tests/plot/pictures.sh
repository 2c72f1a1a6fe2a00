#!/usr/bin/env bash
# The pictures users get, made by the commands users run, then checked:
#   pictures.sh MILLTWIN SOURCE_DIR WORK_DIR PYTHON
# a small attritor twin (dem run --out: plots and ParaView files), replay --plot of two
# bundled bursts and one with a gap cut into it, trend --plot of their batch.
set -euo pipefail
mt=$1 src=$2 work=$3 py=$4
here=$(cd "$(dirname "$0")" && pwd)
rm -rf "$work"
mkdir -p "$work"

"$mt" dem run "$src/configs/mills/attritor-400rpm-0.45kg.toml" --no-restart --threads 2 \
  --set balls.count=30 --set fill.height_mm=100 --set fill.settle_min_s=0.08 \
  --set run.spinup_s=0.02 --set run.window_s=0.01 --out "$work/twin" >"$work/twin.log"
"$py" "$here/check_svg.py" "$work/twin" --min-files 6 --png-dir "$work/png/twin" \
  --contains "events_by_force.svg=screening threshold 1000 N" \
  --contains "events_by_force.svg=share of the dissipated energy" \
  --contains "dissipated_power.svg=window means" \
  --contains "cumulative_energy_by_force.svg=screening threshold"
# 1 + 5 windows + spin-up end: 7 snapshots; the vial and the turning impeller
"$py" "$here/check_vtk.py" "$work/twin/snapshot.pvd" --balls 30 --bodies 2 --moving-body 1 --min-times 7

bursts="$src/data/bursts/almgo-400rpm"
sed '3001,3200d' "$bursts/almgo_400rpm_t1.50h.csv" >"$work/almgo_gappy_t1.75h.csv"
"$mt" replay --quiet --db "$work/replay.db" --batch almgo --plot "$work/replay" \
  "$bursts/almgo_400rpm_t0.25h.csv" "$bursts/almgo_400rpm_t1.00h.csv" "$work/almgo_gappy_t1.75h.csv" >"$work/replay.log"
"$py" "$here/check_svg.py" "$work/replay" --min-files 9 --png-dir "$work/png/replay" \
  --contains "almgo_gappy_t1.75h_channels.svg=gaps (no samples)" \
  --contains "almgo_gappy_t1.75h_channels.svg=class=\"span\"" \
  --contains "almgo_400rpm_t1.00h_spectrum.svg=detected period" \
  --contains "almgo_400rpm_t1.00h_torque_speed.svg=least squares: torque ="
"$mt" trend --db "$work/replay.db" --batch almgo --plot "$work/trend.svg" >"$work/trend.log"
"$py" "$here/check_svg.py" "$work/trend.svg" --png-dir "$work/png/trend" \
  --contains "trend.svg=confidence band" --contains "trend.svg=least-squares trend"
echo "pictures: all checked; PNGs under $work/png"
