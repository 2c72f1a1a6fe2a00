#!/usr/bin/env bash
# Peer agreement over several start states: the bench's 514-ball attritor bed (bench_dem)
# settled from N jittered lattices, each state run in milltwin and in LIGGGHTS (Debian's
# `liggghts`) with the same contact model (hertz, tangential history; milltwin's rolling
# model chosen, LIGGGHTS's cdt), the vial as primitive walls and the impeller as a coarse
# STL written here, turning with fix move/mesh. Prints each engine's impeller power with
# its standard error over blocks and states, and their difference. (bench/dem_liggghts.sh
# compares the twin's own deck, `milltwin dem export --liggghts`, from one state.)
#
# Usage: bench/dem_liggghts_states.sh [--no-scaling] [--run-ms T] [--rolling-model own|relative]
#                              [--mu-r X] [--states N] [--blocks N]   (figures: docs/dem.md)
#   --rolling-model  milltwin's ball–ball rolling torque (LIGGGHTS runs cdt, the relative
#                    form, either way); --mu-r: rolling friction in both (default 0.05);
#   --states N       N start states (bench_dem --seed 1..N), each settled and run in both;
#   --blocks N       each run cut into N blocks: the impeller power's mean ± standard error
#                    over all blocks of all states, for each engine, and their difference.
# Env:   BUILD_DIR (default build-dem), LIGGGHTS (default liggghts)
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/liggghts_deck.sh
root=$(pwd)
build=${BUILD_DIR:-build-dem}
lig=${LIGGGHTS:-liggghts}
scaling=1
run_ms=50
rolling=own
mu_r=0.05
states=1
blocks=1
while [ $# -gt 0 ]; do
  case "$1" in
    --no-scaling) scaling=0 ;;
    --run-ms) run_ms=$2; shift ;;
    --rolling-model) rolling=$2; shift ;;
    --mu-r) mu_r=$2; shift ;;
    --states) states=$2; shift ;;
    --blocks) blocks=$2; shift ;;
    *) echo "usage: $0 [--no-scaling] [--run-ms T] [--rolling-model own|relative] [--mu-r X] [--states N] [--blocks N]" >&2; exit 2 ;;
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

if [ "$scaling" = 1 ]; then
  "$bench"
fi

top=$(mktemp -d)
[ -n "${KEEP:-}" ] && echo "# work dir kept: $top" || trap 'rm -rf "$top"' EXIT
settle_ms=50
echo "# same bed in both engines: settled ${settle_ms} ms in milltwin, then ${run_ms} ms measured in each, one core;" \
     "rolling friction ${mu_r}: milltwin ${rolling}, LIGGGHTS cdt; ${states} start state(s), ${blocks} block(s) each"
extra=()
[ "$blocks" -gt 1 ] && extra=(--blocks "$blocks")
for state in $(seq 1 "$states"); do
work="$top/state$state"
mkdir -p "$work"
"$bench" --export "$work" --threads 1 --settle-ms "$settle_ms" --run-ms "$run_ms" --rolling-model "$rolling" \
  --mu-r "$mu_r" --seed "$state" "${extra[@]}" | tee "$work/ours.txt"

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
$(liggghts_steel_bed_preamble "$mu_r")
fix vial all wall/gran model hertz tangential history rolling_friction cdt primitive type 1 zcylinder 0.0508 0.0 0.0
fix floor all wall/gran model hertz tangential history rolling_friction cdt primitive type 1 zplane 0.0
fix lid all wall/gran model hertz tangential history rolling_friction cdt primitive type 1 zplane 0.125
fix imp all mesh/surface/stress file impeller.stl type 1 reference_point 0.0 0.0 0.0
fix impwall all wall/gran model hertz tangential history rolling_friction cdt mesh n_meshes 1 meshes imp
fix turn all move/mesh mesh imp rotate origin 0.0 0.0 0.0 axis 0.0 0.0 1.0 period 0.15
fix integr all nve/sphere
# torque of the balls on the impeller about z, averaged over the run
fix tz all ave/time 1 ${steps} ${steps} f_imp[6]
fix tzb all ave/time 1 $(( steps / blocks )) $(( steps / blocks )) f_imp[6] file torque_blocks.txt
thermo_style custom step atoms f_imp[6]
thermo 5000
run ${steps}
print "impeller_torque_mean_Nm \$(f_tz)"
EOF
(cd "$work" && "$lig" -in in.attritor -log log.liggghts > out.txt 2>&1) || {
  echo "LIGGGHTS failed; its last lines:"; tail -20 "$work/out.txt"; exit 1; }

loop=$(grep -m1 "^Loop time of" "$work/log.liggghts" | awk '{print $4}')
tz=$(grep "^impeller_torque_mean_Nm" "$work/log.liggghts" | tail -1 | awk '{print $2}')
python3 - "$work/ours.txt" "$loop" "$tz" "$steps" "$work/torque_blocks.txt" "$top/blocks.txt" <<'PY'
import sys, re, math
ours = open(sys.argv[1]).read()
loop, tz, steps = float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
omega = 400 * 2 * math.pi / 60
wall_ours = float(re.search(r"wall=\s*(\S+) s", ours).group(1))
power_ours = float(re.search(r"impeller_power_W=(\S+)", ours).group(1))
m = re.search(r"blocks_W=(\S+)", ours)
ours_blocks = [float(v) for v in m.group(1).split(",")] if m else [power_ours]
# LIGGGHTS reports the torque the balls exert on the mesh; the impeller's power on the
# balls is minus that torque times the speed.
power_lig = -tz * omega
lig_blocks = [-float(l.split()[1]) * omega for l in open(sys.argv[5]) if l.strip() and not l.startswith("#")]
if len(ours_blocks) < 2: lig_blocks = [power_lig]
with open(sys.argv[6], "a") as f:
    f.write("milltwin " + " ".join(map(str, ours_blocks)) + "\n")
    f.write("liggghts " + " ".join(map(str, lig_blocks)) + "\n")
lig_bs, ours_bs = 514 * steps / loop, 514 * steps / wall_ours
print(f"liggghts   balls=514    threads=1  sim={steps*1e-6:.4f} s wall={loop:.3f} s  s_wall_per_s_sim={loop/(steps*1e-6):.3f}  "
      f"ball_steps_per_s={lig_bs:.4g}  impeller_power_W={power_lig:.2f}")
print(f"throughput ratio milltwin/LIGGGHTS (one core, same bed, same span): {ours_bs/lig_bs:.2f}x")
print(f"impeller power: milltwin {power_ours:.2f} W, LIGGGHTS {power_lig:.2f} W")
PY
done

# Over all blocks of all states: each engine's mean impeller power ± its standard error
# (blocks' std / sqrt(blocks); blocks of one run are treated as independent), and over the
# states (their means' std / sqrt(states)).
python3 - "$top/blocks.txt" "$rolling" "$mu_r" "$states" <<'PY'
import sys, math
rows = [l.split() for l in open(sys.argv[1])]
def stat(xs):
    n = len(xs); m = sum(xs) / n
    return m, (math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1) / n) if n > 1 else float("nan"))
res = {}
for eng in ("milltwin", "liggghts"):
    runs = [[float(v) for v in r[1:]] for r in rows if r[0] == eng]
    allb = [v for r in runs for v in r]
    res[eng] = (stat(allb), stat([sum(r) / len(r) for r in runs]), len(allb))
for eng, ((m, s), (ms, ss), n) in res.items():
    print(f"{eng:9s} impeller power {m:.2f} ± {s:.2f} W (sem over {n} blocks); over {sys.argv[4]} states {ms:.2f} ± {ss:.2f} W")
(m1, s1), _, _ = res["milltwin"]; (m2, s2), _, _ = res["liggghts"]
d, e = m1 - m2, math.hypot(s1, s2)
print(f"difference milltwin - LIGGGHTS ({sys.argv[2]} vs cdt, mu_r {sys.argv[3]}): {d:.2f} ± {e:.2f} W "
      f"({abs(d) / e if e > 0 else float('nan'):.1f} combined standard errors)")
PY
