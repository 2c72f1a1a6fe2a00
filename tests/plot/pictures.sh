#!/usr/bin/env bash
# The pictures users get, made by the commands users run, then checked:
#   pictures.sh MILLTWIN SOURCE_DIR WORK_DIR PYTHON
# a small attritor twin (dem run --out: plots and ParaView files), replay --plot of two
# bundled bursts and one with a gap cut into it, trend --plot of their batch.
set -euo pipefail
mt=$1 src=$2 work=$3 py=$4
here=$(cd "$(dirname "$0")" && pwd)
rm -rf "$work"
mkdir -p "$work/bad"

# the checker itself catches what it is for: ticks cut into fifths of the range, a blank picture
cat >"$work/bad/fifths.svg" <<'SVG'
<svg xmlns="http://www.w3.org/2000/svg" width="200" height="100"><rect width="100%" height="100%" fill="black"/>
<g><text class="tick x" data-value="0.3008">0.3008</text><text class="tick x" data-value="0.4406">0.4406</text>
<text class="tick x" data-value="0.5804">0.5804</text><text class="tick y" data-value="0">0</text>
<text class="tick y" data-value="16520">1.652e+04</text></g>
<text class="axis-label x">time, s</text><text class="axis-label y">power, W</text></svg>
SVG
printf '<svg xmlns="http://www.w3.org/2000/svg" width="200" height="100"><rect width="100%%" height="100%%" fill="white"/></svg>\n' \
  >"$work/bad/blank.svg"
for f in fifths blank; do
  if "$py" "$here/check_svg.py" "$work/bad/$f.svg" --png-dir "$work/bad" >"$work/bad/$f.log"; then
    echo "check_svg.py passed the bad picture $f.svg"; exit 1
  fi
done
grep -q "tick step" "$work/bad/fifths.log" && grep -q "almost blank" "$work/bad/blank.log"

"$mt" dem run "$src/configs/mills/attritor-400rpm-0.45kg.toml" --no-restart --threads 1 \
  --set balls.count=30 --set fill.height_mm=100 --set fill.settle_min_s=0.08 --set fill.settle_max_s=0.12 \
  --set run.spinup_s=0.02 --set run.window_s=0.01 --out "$work/twin" >"$work/twin.log"
"$py" "$here/check_svg.py" "$work/twin" --min-files 6 --png-dir "$work/png/twin" \
  --contains "events_by_force.svg=screening threshold 1000 N" \
  --contains "events_by_force.svg=share of the dissipated energy" \
  --contains "dissipated_power.svg=window means" \
  --contains "cumulative_energy_by_force.svg=screening threshold"
# 1 + 5 windows + spin-up end: 7 snapshots; the vial and the turning impeller
"$py" "$here/check_vtk.py" "$work/twin/snapshot.pvd" --balls 30 --bodies 2 --moving-body 1 --min-times 7
# and it catches a damaged file: one ball's bytes cut out of a snapshot
cp -r "$work/twin" "$work/bad/twin"
"$py" - "$work/bad/twin/snapshot_3.vtp" <<'PY'
import sys
p = sys.argv[1]; d = open(p, "rb").read(); at = d.index(b"_", d.index(b"<AppendedData")) + 1
open(p, "wb").write(d[:at + 8] + d[at + 12:])
PY
if "$py" "$here/check_vtk.py" "$work/bad/twin/snapshot.pvd" --balls 30 --bodies 2 >"$work/bad/vtk.log"; then
  echo "check_vtk.py passed a damaged snapshot"; exit 1
fi
grep -q "snapshot_3.vtp" "$work/bad/vtk.log"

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
