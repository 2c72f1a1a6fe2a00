#!/usr/bin/env bash
# The DEM benchmark: milltwin::dem on the attritor bed (514 balls) and its scaled-up
# versions (bench_dem), then the same 514-ball bed in LIGGGHTS (Debian's `liggghts`),
# started from the same state, with the same contact model (hertz, tangential history,
# rolling friction cdt), the vial as primitive walls and the impeller as a coarse STL
# written here, turning with fix move/mesh. Prints our one- and two-thread figures, the
# throughput ratio of the two engines measured in this run (LIGGGHTS on one core against
# ours on one and on two threads), and the impeller power from both. The scaled series
# starts from settled beds cached in $BUILD_DIR/bench-cache (settled once, on first use).
#
# Usage: bench/dem_liggghts.sh [--no-scaling] [--run-ms T]   (figures: docs/dem.md)
# Env:   BUILD_DIR (default build-dem), LIGGGHTS (default liggghts)
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
build=${BUILD_DIR:-build-dem}
lig=${LIGGGHTS:-liggghts}
scaling=1
run_ms=50
while [ $# -gt 0 ]; do
  case "$1" in
    --no-scaling) scaling=0 ;;
    --run-ms) run_ms=$2; shift ;;
    *) echo "usage: $0 [--no-scaling] [--run-ms T]" >&2; exit 2 ;;
  esac
  shift
done

scripts/deps.sh
if ! command -v "$lig" >/dev/null 2>&1 && [ "$lig" = liggghts ]; then
  echo "# installing Debian's liggghts for the comparison" >&2
  sudo_=""; [ "$(id -u)" -ne 0 ] && sudo_=sudo
  DEBIAN_FRONTEND=noninteractive $sudo_ apt-get install -y -qq liggghts >/dev/null || true
fi
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j2 --target bench_dem >/dev/null
bench="$build/bin/bench_dem"

echo "# load before the run: $(uptime)"
if [ "$scaling" = 1 ]; then
  "$bench" --force-parallel --cache "$build/bench-cache"
fi

work=$(mktemp -d)
[ -n "${KEEP:-}" ] && echo "# work dir kept: $work" || trap 'rm -rf "$work"' EXIT
settle_ms=50
echo "# same bed in both engines: settled ${settle_ms} ms in milltwin, then ${run_ms} ms measured in each (milltwin on 1 and 2 threads, LIGGGHTS on one core)"
"$bench" --export "$work" --threads 1,2 --force-parallel --settle-ms "$settle_ms" --run-ms "$run_ms" | tee "$work/ours.txt"

if ! command -v "$lig" >/dev/null 2>&1; then
  echo "(LIGGGHTS not installed: apt-get install -y liggghts; no ratio)"
  exit 0
fi

# The impeller of attritor_bed(514) (dem/src/scenes.cpp): a 25.2 mm shaft from 8 mm up to
# the lid and four 51.9 mm bars of 10.4 mm at 8, 20, 32, 44 mm, alternating x and y, as
# 12-sided prisms with flat ends (~240 triangles, faces not subdivided), turned to the
# angle the impeller had when the state was exported.
python3 - "$work" <<'PY'
import math, sys
work = sys.argv[1]
angle = float(open(f"{work}/impeller_angle.txt").read())
ca, sa = math.cos(angle), math.sin(angle)
tris = []
def prism(a, b, r, sides=12):
    ax = [b[i] - a[i] for i in range(3)]
    L = math.sqrt(sum(c * c for c in ax)); ax = [c / L for c in ax]
    ref = [1.0, 0.0, 0.0] if abs(ax[0]) < 0.9 else [0.0, 1.0, 0.0]
    u = [ax[1]*ref[2]-ax[2]*ref[1], ax[2]*ref[0]-ax[0]*ref[2], ax[0]*ref[1]-ax[1]*ref[0]]
    n = math.sqrt(sum(c * c for c in u)); u = [c / n for c in u]
    v = [ax[1]*u[2]-ax[2]*u[1], ax[2]*u[0]-ax[0]*u[2], ax[0]*u[1]-ax[1]*u[0]]
    ring = lambda p: [[p[i] + r * (math.cos(2*math.pi*k/sides)*u[i] + math.sin(2*math.pi*k/sides)*v[i]) for i in range(3)] for k in range(sides)]
    ra, rb = ring(a), ring(b)
    for k in range(sides):
        k2 = (k + 1) % sides
        tris.append((ra[k], ra[k2], rb[k2])); tris.append((ra[k], rb[k2], rb[k]))
        tris.append((a, ra[k2], ra[k])); tris.append((b, rb[k], rb[k2]))
H = 0.125
prism([0, 0, 0.008], [0, 0, H], 0.0126)
for k, z in enumerate([0.008, 0.020, 0.032, 0.044]):
    L = 0.02595
    if k % 2 == 0: prism([-L, 0, z], [L, 0, z], 0.0052)
    else: prism([0, -L, z], [0, L, z], 0.0052)
rot = lambda p: (ca*p[0] - sa*p[1], sa*p[0] + ca*p[1], p[2])
with open(f"{work}/impeller.stl", "w") as f:
    f.write("solid impeller\n")
    for t in tris:
        p = [rot(q) for q in t]
        e1 = [p[1][i]-p[0][i] for i in range(3)]; e2 = [p[2][i]-p[0][i] for i in range(3)]
        nn = [e1[1]*e2[2]-e1[2]*e2[1], e1[2]*e2[0]-e1[0]*e2[2], e1[0]*e2[1]-e1[1]*e2[0]]
        m = math.sqrt(sum(c*c for c in nn)) or 1.0
        f.write("facet normal %g %g %g\n outer loop\n" % tuple(c/m for c in nn))
        for q in p: f.write("  vertex %.9g %.9g %.9g\n" % q)
        f.write(" endloop\nendfacet\n")
    f.write("endsolid impeller\n")
print(f"# impeller STL: {len(tris)} triangles", file=sys.stderr)
PY

steps=$(( run_ms * 1000 ))
cat > "$work/in.attritor" <<EOF
# The attritor bed of bench_dem (514 balls of 9.5 mm, 101.6 mm vial, 400 rpm), 1 us steps.
atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
hard_particles yes
read_data bed.data
neighbor 0.0005 bin
neigh_modify delay 0
fix m1 all property/global youngsModulus peratomtype 2.0e11
fix m2 all property/global poissonsRatio peratomtype 0.28
fix m3 all property/global coefficientRestitution peratomtypepair 1 0.6
fix m4 all property/global coefficientFriction peratomtypepair 1 0.3
fix m5 all property/global coefficientRollingFriction peratomtypepair 1 0.05
pair_style gran model hertz tangential history rolling_friction cdt
pair_coeff * *
timestep 1.0e-6
fix gravi all gravity 9.81 vector 0.0 0.0 -1.0
fix vial all wall/gran model hertz tangential history rolling_friction cdt primitive type 1 zcylinder 0.0508 0.0 0.0
fix floor all wall/gran model hertz tangential history rolling_friction cdt primitive type 1 zplane 0.0
fix lid all wall/gran model hertz tangential history rolling_friction cdt primitive type 1 zplane 0.125
fix imp all mesh/surface/stress file impeller.stl type 1 reference_point 0.0 0.0 0.0
fix impwall all wall/gran model hertz tangential history rolling_friction cdt mesh n_meshes 1 meshes imp
fix turn all move/mesh mesh imp rotate origin 0.0 0.0 0.0 axis 0.0 0.0 1.0 period 0.15
fix integr all nve/sphere
# torque of the balls on the impeller about z, averaged over the run
fix tz all ave/time 1 ${steps} ${steps} f_imp[6]
thermo_style custom step atoms f_imp[6]
thermo 5000
run ${steps}
print "impeller_torque_mean_Nm \$(f_tz)"
EOF
(cd "$work" && "$lig" -in in.attritor -log log.liggghts > out.txt 2>&1) || {
  echo "LIGGGHTS failed; its last lines:"; tail -20 "$work/out.txt"; exit 1; }

loop=$(grep -m1 "^Loop time of" "$work/log.liggghts" | awk '{print $4}')
tz=$(grep "^impeller_torque_mean_Nm" "$work/log.liggghts" | tail -1 | awk '{print $2}')
python3 - "$work/ours.txt" "$loop" "$tz" "$steps" <<'PY'
import sys, re, math
ours = open(sys.argv[1]).read()
loop, tz, steps = float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
def figure(threads, key):
    m = re.search(r"^milltwin .*threads=%d .*%s=(\S+)" % (threads, key), ours, re.M)
    return float(m.group(1)) if m else None
ball_steps = figure(1, "ball_steps_per_s")
ball_steps_2 = figure(2, "ball_steps_per_s")
power_ours = figure(1, "impeller_power_W")
omega = 400 * 2 * math.pi / 60
lig_bs = 514 * steps / loop
# LIGGGHTS reports the torque the balls exert on the mesh; the impeller's power on the
# balls is minus that torque times the speed.
power_lig = -tz * omega
print(f"liggghts   balls=514    threads=1  sim={steps*1e-6:.4f} s wall={loop:.3f} s  s_wall_per_s_sim={loop/(steps*1e-6):.3f}  "
      f"ball_steps_per_s={lig_bs:.4g}  impeller_power_W={power_lig:.2f}")
print(f"throughput ratio milltwin/LIGGGHTS (one core, same bed, same span): {ball_steps/lig_bs:.2f}x")
if ball_steps_2:
    print(f"throughput ratio milltwin on 2 threads/LIGGGHTS on one core: {ball_steps_2/lig_bs:.2f}x; "
          f"milltwin 2 threads/1 thread: {ball_steps_2/ball_steps:.2f}x")
print(f"impeller power: milltwin {power_ours:.2f} W, LIGGGHTS {power_lig:.2f} W")
PY
echo "# load after the run: $(uptime)"
