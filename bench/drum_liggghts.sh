#!/usr/bin/env bash
# A jam-free scene both engines represent exactly with primitive walls: a rotating drum
# (bench_drum: a horizontal cylinder of radius R turning about its own axis x, two fixed
# end plates, steel balls of 9.5 mm, 1 us steps; LIGGGHTS: `xcylinder ... shear y W` and two
# `xplane`s). For each fill seed, bench_drum fills the drum and lets the bed flow for
# --settle-ms with the drum turning, writes that state (bed.data), runs --spinup-ms unmeasured
# and then --run-ms in --blocks blocks; LIGGGHTS (Debian's `liggghts`, one rank) runs the same
# spans from the same state. Prints each engine's drum power (the drum's work on the balls per
# second) per seed and pooled, ± its standard error, their difference in combined standard
# errors, and milltwin's dissipated power (LIGGGHTS books no dissipation: its power less the
# change of the bed's mechanical energy over the span stands in).
#
# LIGGGHTS's spinning cylinder moves its wall at the ball's centre with the speed W r_centre
# (fix wall/gran: v_wall = W x r_centre), milltwin's at the contact point with W R; the deck
# turns LIGGGHTS's cylinder at W = w R / (R - r_ball) so the wall meets a ball with the same
# speed in both (--no-speed-match: W = w). Its ycylinder's spin has a sign error upstream
# (the radial offsets swapped), hence the axis x.
#
# Usage: bench/drum_liggghts.sh [--seeds N] [--balls N] [--rpm W] [--settle-ms T] [--spinup-ms T]
#          [--run-ms T] [--blocks N] [--mu-r X] [--no-speed-match] [--lig-torsion]   (figures: docs/dem.md)
#   --mu-r X   rolling friction (default 0: with X > 0 the ball–wall forms differ, milltwin's
#              torque follows the ball's spin relative to the drum's, LIGGGHTS's the ball's own)
#   --lig-torsion  LIGGGHTS's cdt keeps the torque's part along the contact normal
#              (`torsionTorque on`), as milltwin's rolling torque does; by default cdt drops it
# Env:   BUILD_DIR (default build-dem), LIGGGHTS (default liggghts), NICE (default 0), KEEP=1
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/liggghts_deck.sh
build=${BUILD_DIR:-build-dem}
lig=${LIGGGHTS:-liggghts}
seeds=3
balls=200
rpm=60
settle_ms=1000
spinup_ms=100
run_ms=1000
blocks=10
mu_r=0
match=1
torsion=
while [ $# -gt 0 ]; do
  case "$1" in
    --seeds) seeds=$2; shift ;;
    --balls) balls=$2; shift ;;
    --rpm) rpm=$2; shift ;;
    --settle-ms) settle_ms=$2; shift ;;
    --spinup-ms) spinup_ms=$2; shift ;;
    --run-ms) run_ms=$2; shift ;;
    --blocks) blocks=$2; shift ;;
    --mu-r) mu_r=$2; shift ;;
    --no-speed-match) match=0 ;;
    --lig-torsion) torsion=" torsionTorque on" ;;
    *) echo "usage: $0 [--seeds N] [--balls N] [--rpm W] [--settle-ms T] [--spinup-ms T] [--run-ms T] [--blocks N]" \
            "[--mu-r X] [--no-speed-match] [--lig-torsion]" >&2; exit 2 ;;
  esac
  shift
done
scripts/deps.sh
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j2 --target bench_drum >/dev/null
drum="$build/bin/bench_drum"
nice_=(nice -n "${NICE:-0}")
command -v "$lig" >/dev/null 2>&1 || { echo "LIGGGHTS not installed (apt-get install -y liggghts)" >&2; exit 1; }
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_mpi_yield_when_idle=1

top=$(mktemp -d)
[ -n "${KEEP:-}" ] && echo "# work dir kept: $top" || trap 'rm -rf "$top"' EXIT
R=0.05 L=0.05 a=0.00475
# the mill file's contact values; G = E / (2 (1 + nu)) in both (LIGGGHTS derives it so)
params=(--balls "$balls" --rpm "$rpm" --radius-mm 50 --length-mm 50 --mu-r "$mu_r" --rolling-model relative
        --restitution 0.6 --friction 0.3 --shear-modulus-GPa 78.125 --threads 1)
read -r omega wlig <<<"$(python3 -c "
import math; w = $rpm * 2 * math.pi / 60
print(w, w * $R / ($R - $a) if $match else w)")"
spin_steps=$(( spinup_ms * 1000 )) steps=$(( run_ms * 1000 ))
block=$(( steps / blocks ))
echo "# load before the run: $(uptime)"
echo "# drum R ${R} m, length ${L} m, $balls balls of 9.5 mm, $rpm rpm; each seed: ${settle_ms} ms of flow in milltwin," \
     "then ${spinup_ms} ms unmeasured and ${run_ms} ms in $blocks blocks in each engine, one core; mu_r $mu_r;" \
     "LIGGGHTS spin $wlig rad/s (drum $omega rad/s)${torsion:+; LIGGGHTS cdt with$torsion}"
for seed in $(seq 1 "$seeds"); do
  work="$top/seed$seed"
  mkdir -p "$work"
  cat > "$work/in.drum" <<EOF
# bench/drum_liggghts.sh: the drum of bench_drum (seed $seed) in LIGGGHTS
$(liggghts_steel_bed_preamble "$mu_r" "$torsion")
variable w equal $wlig
fix drum all wall/gran model hertz tangential history rolling_friction cdt primitive type 1 xcylinder $R 0.0 0.0 shear y \${w} store_force yes$torsion
fix end0 all wall/gran model hertz tangential history rolling_friction cdt primitive type 1 xplane 0.0$torsion
fix end1 all wall/gran model hertz tangential history rolling_friction cdt primitive type 1 xplane $L$torsion
fix integr all nve/sphere
# the drum's power into the balls: its wall moves with w x r at a ball (r from the axis to the
# centre), so the power is w times the wall forces' torque about the axis taken at the centres
variable tq atom f_force_drum[3]*y-f_force_drum[2]*z
compute tqs all reduce sum v_tq
variable power equal c_tqs*v_w
compute ke all ke
compute erot all erotate/sphere
variable pez atom mass*9.81*z
compute pe all reduce sum v_pez
variable emech equal c_ke+c_erot+c_pe
thermo_style custom step atoms v_power v_emech
thermo 10000
thermo_modify norm no
run $spin_steps
print "emech_start_J \${emech}"
# the power sampled every 10 steps, averaged per block
fix pblocks all ave/time 10 $(( block / 10 )) $block v_power file power_blocks.txt
run $steps
print "emech_end_J \${emech}"
EOF
  "${nice_[@]}" "$drum" --export "$work" --seed "$seed" "${params[@]}" --settle-ms "$settle_ms" \
      --spinup-ms "$spinup_ms" --run-ms "$run_ms" --blocks "$blocks" > "$work/ours.txt"
  (cd "$work" && "${nice_[@]}" mpirun -np 1 "$lig" -in in.drum -log log.liggghts > out.txt 2>&1) || {
    echo "LIGGGHTS failed (seed $seed); its last lines:"; tail -20 "$work/out.txt"; exit 1; }
  echo "# seed $seed done: $(uptime)"
done
python3 - "$top" "$seeds" "$run_ms" <<'PY'
import math, re, sys
top, seeds, run_s = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]) / 1000
def mean_sem(xs):
    n = len(xs); m = sum(xs) / n
    return m, (math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1) / n) if n > 1 else float("nan"))
rows = {"milltwin": [], "liggghts": []}
diss = {"milltwin": [], "liggghts": []}
print("engine    seed  wall_s  s_wall_per_s_sim  drum_power_W (± sem over blocks)  dissipated_W")
for k in range(1, seeds + 1):
    ours = open(f"{top}/seed{k}/ours.txt").read()
    ob = [float(v) for v in re.search(r"blocks_W=(\S+)", ours).group(1).split(",")]
    od = [float(v) for v in re.search(r"dissipated_blocks_W=(\S+)", ours).group(1).split(",")]
    owall = float(re.search(r" wall=(\S+) s", ours).group(1))
    log = open(f"{top}/seed{k}/log.liggghts").read()
    lb = [float(l.split()[1]) for l in open(f"{top}/seed{k}/power_blocks.txt") if l.strip() and not l.startswith("#")]
    loops = [float(v) for v in re.findall(r"^Loop time of (\S+)", log, re.M)]
    e0 = float(re.search(r"^emech_start_J (\S+)", log, re.M).group(1))
    e1 = float(re.search(r"^emech_end_J (\S+)", log, re.M).group(1))
    ld = sum(lb) / len(lb) - (e1 - e0) / run_s  # power less the change of mechanical energy
    for name, b, d, wall in (("milltwin", ob, sum(od) / len(od), owall), ("liggghts", lb, ld, loops[-1])):
        m, e = mean_sem(b)
        rows[name].append(b); diss[name].append(d)
        print(f"{name:8s}  {k:4d}  {wall:6.1f}  {wall / run_s:8.1f}  {m:.4f} ± {e:.4f}  {d:.4f}")
res = {}
for name, rs in rows.items():
    allb = [v for r in rs for v in r]
    (m, e), (ms, es) = mean_sem(allb), mean_sem([sum(r) / len(r) for r in rs])
    dm, de = mean_sem(diss[name])
    res[name] = (m, e, ms, es)
    print(f"{name:8s}  pooled: drum power {m:.4f} ± {e:.4f} W (sem over {len(allb)} blocks of {len(rs)} seeds); "
          f"over the seeds {ms:.4f} ± {es:.4f} W; dissipated {dm:.4f} ± {de:.4f} W")
(m1, e1, ms1, es1), (m2, e2, ms2, es2) = res["milltwin"], res["liggghts"]
d, c = m1 - m2, math.hypot(e1, e2)
d2, c2 = ms1 - ms2, math.hypot(es1, es2)
print(f"drum power milltwin - LIGGGHTS: {d:+.4f} ± {c:.4f} W ({abs(d) / c:.1f} combined sem; blocks), "
      f"{d2:+.4f} ± {c2:.4f} W ({abs(d2) / c2 if c2 > 0 else float('nan'):.1f}; seeds); ratio {m1 / m2:.3f}")
PY
echo "# load after the run: $(uptime)"
