#!/usr/bin/env bash
# The hopper benchmark: milltwin's vibrating hopper and the same hopper in LIGGGHTS
# (Debian's `liggghts`), from the same settled fill, with the same contact model (hertz,
# tangential history, rolling friction cdt: the pair constants of the softened moduli), the
# same step, the walls as an STL of the three shells (tube, cone, cylinder) moved by
# `fix move/mesh wiggle` (the two sines: two wiggles), and the beads below the counting
# plane deleted every 0.5 ms as milltwin's sink removes them. Prints, for each engine, the
# wall time, particle-steps per second and the beads discharged. The deck has no cohesion:
# milltwin runs with both pairs' cohesion off (`--set contact.<pair>.cohesion=none`, before
# any --set given here), so both engines model the same thing.
#
# Usage: bench/hopper_liggghts.sh [CONFIG] [--duration S] [--threads N[,M...]] [--settled FILE]
#        [--set K=V]... [--milltwin-only]
#        (default configs/hopper/zirconia-120Hz.toml, 0.1 s, 1 thread; figures: docs/hopper.md;
#        --threads 1,2: milltwin's discharge once per thread count, one after the other, each
#        line with the load average before and after it and the wall against the first's;
#        --settled: milltwin's settled-fill cache, `hopper run --settled`, so a repeated
#        benchmark does not settle the fill again; --milltwin-only: no LIGGGHTS run)
# Env:   BUILD_DIR (default build), LIGGGHTS (default liggghts), KEEP=1 keeps the work dir
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
lig=${LIGGGHTS:-liggghts}
config=configs/hopper/zirconia-120Hz.toml
duration=0.1
threads=1
sets=(--set contact.particle_particle.cohesion=none --set contact.particle_wall.cohesion=none)
settled=()
milltwin_only=
while [ $# -gt 0 ]; do
  case "$1" in
    --duration) duration=$2; shift ;;
    --threads) threads=$2; shift ;;
    --milltwin-only) milltwin_only=1 ;;
    --set) sets+=(--set "$2"); shift ;;
    --settled) settled=(--settled "$2"); shift ;;
    -*) echo "usage: $0 [CONFIG] [--duration S] [--threads N[,M...]] [--settled FILE] [--set K=V]... [--milltwin-only]" >&2; exit 2 ;;
    *) config=$1 ;;
  esac
  shift
done

if [ ! -x "$build/bin/milltwin" ]; then
  cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DMILLTWIN_BUILD_BENCH=OFF >/dev/null
  cmake --build "$build" -j2 --target milltwin >/dev/null
fi
work=$(mktemp -d)
[ -n "${KEEP:-}" ] && echo "# work dir kept: $work" || trap 'rm -rf "$work"' EXIT

load() { cut -d' ' -f1 /proc/loadavg; }
IFS=, read -r -a thread_list <<<"$threads"
first=
for nt in "${thread_list[@]}"; do
  echo "# milltwin: $config, ${duration} s of discharge, $nt thread(s), load before $(load)"
  # LIGGGHTS's wiggle starts at full amplitude: milltwin's ramp off to match
  "$build/bin/milltwin" hopper run "$config" --set vibration.ramp_periods=0 "${sets[@]}" "${settled[@]}" --duration "$duration" --threads "$nt" --json \
    --export-fill "$work/fill.txt" >"$work/ours-$nt.json"
  [ -z "$first" ] && first=$nt && cp "$work/ours-$nt.json" "$work/ours.json"
  python3 - "$work/ours-$nt.json" "$work/ours-$first.json" "$(load)" <<'PY'
import json, sys
r, r0 = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
wall, wall0 = r['wall_s'] - r['settle_wall_s'], r0['wall_s'] - r0['settle_wall_s']
print(f"milltwin : {r['particles']} beads, {r['threads']} thread(s), {r['steps']} steps of {r['time_step_s']:.3g} s, discharge wall "
      f"{wall:.1f} s ({wall / wall0:.2f} x the first run's), {r['particle_steps_per_s']:.3g} particle-steps/s, "
      f"discharged {r['discharged_fraction'] * r['particles']:.0f}, rate {r['discharge_rate_per_s']['mean']}; load after {sys.argv[3]}")
PY
done

if [ -n "$milltwin_only" ]; then exit 0; fi
if ! command -v "$lig" >/dev/null 2>&1; then
  echo "(LIGGGHTS not installed: apt-get install -y liggghts; no comparison)"
  exit 0
fi

# The scene's keys as milltwin read them (the effective values are in the JSON's config);
# the STL and the LIGGGHTS input from them.
python3 - "$config" "$work" "$duration" "${sets[@]}" <<'PY'
import json, math, sys, tomllib
cfg, work, duration = sys.argv[1], sys.argv[2], float(sys.argv[3])
ours = json.load(open(f"{work}/ours.json"))
c = tomllib.load(open(cfg, "rb"))
for i in range(4, len(sys.argv), 2):  # --set K=V pairs
    k, v = sys.argv[i + 1].split("=", 1)
    t = c
    parts = k.split(".")
    for p in parts[:-1]:
        t = t.setdefault(p, {})
    t[parts[-1]] = tomllib.loads("v = " + v)["v"]
g = lambda t, k, d: c.get(t, {}).get(k, d)
mm = 1e-3
D, H = g("hopper", "cylinder_diameter_mm", 1.6) * mm, g("hopper", "cylinder_height_mm", 4.0) * mm
alpha = math.radians(g("hopper", "cone_half_angle_deg", 30))
Do, Lo = g("hopper", "outlet_diameter_mm", 0.3) * mm, g("hopper", "outlet_length_mm", 0.5) * mm
sink = -Lo - g("hopper", "sink_below_outlet_mm", 0.6) * mm  # milltwin's default
ro, rc = Do / 2, D / 2
hc = (rc - ro) / math.tan(alpha)
scale = g("contact", "youngs_modulus_scale", 1e-4)
Eb, nub, rhob = g("beads", "youngs_modulus_GPa", 200) * 1e9 * scale, g("beads", "poisson_ratio", 0.31), g("beads", "density_kg_m3", 5680)
Ew, nuw = g("wall", "youngs_modulus_GPa", 100) * 1e9 * scale, g("wall", "poisson_ratio", 0.34)
pp = c.get("contact", {}).get("particle_particle", {})
pw = c.get("contact", {}).get("particle_wall", {})
e_pp, mu_pp, mr_pp = pp.get("restitution", 0.9), pp.get("static_friction", 0.7), pp.get("rolling_friction", 0.001)
e_pw, mu_pw, mr_pw = pw.get("restitution", 0.9), pw.get("static_friction", 0.01), pw.get("rolling_friction", 0.001)
f1, a1 = g("vibration", "frequency_Hz", 120), g("vibration", "amplitude_mm", 0.31) * mm
f2, a2 = g("vibration", "frequency2_Hz", 0), g("vibration", "amplitude2_mm", 0) * mm
beads = [tuple(map(float, l.split())) for l in open(f"{work}/fill.txt")]
dmin = min(2 * b[3] for b in beads)
G = Eb / (2 * (1 + nub))
t_r = math.pi * dmin / 2 * math.sqrt(rhob / G) / (0.1631 * nub + 0.8766)
run = c.get("run", {})
dt = run.get("time_step_s", 0) or run.get("time_step_fraction", 0.2) * t_r
# the step milltwin used (the same formula; its value is taken so the two cannot drift)
assert abs(dt - ours["time_step_s"]) < 1e-3 * dt, (dt, ours["time_step_s"])
dt = ours["time_step_s"]
skin = run.get("skin_fraction", 0.2) * dmin
# the three shells as one STL (48 segments round)
n = 48
def ring(z, r): return [(r * math.cos(2 * math.pi * k / n), r * math.sin(2 * math.pi * k / n), z) for k in range(n)]
def band(a, b, out):
    for k in range(n):
        p, q, s, t = a[k], a[(k + 1) % n], b[(k + 1) % n], b[k]
        out += [(p, q, s), (p, s, t)]
tris = []
band(ring(-Lo, ro), ring(0, ro), tris)
band(ring(0, ro), ring(hc, rc), tris)
band(ring(hc, rc), ring(hc + H, rc), tris)
with open(f"{work}/hopper.stl", "w") as f:
    f.write("solid hopper\n")
    for a, b, cc in tris:
        f.write(" facet normal 0 0 0\n  outer loop\n")
        for p in (a, b, cc): f.write(f"   vertex {p[0]:.9e} {p[1]:.9e} {p[2]:.9e}\n")
        f.write("  endloop\n endfacet\n")
    f.write("endsolid hopper\n")
lo, hi = sink - 2 * mm, hc + H + 1 * mm
with open(f"{work}/beads.data", "w") as f:
    f.write(f"milltwin settled fill\n\n{len(beads)} atoms\n2 atom types\n\n")
    f.write(f"{-rc - mm} {rc + mm} xlo xhi\n{-rc - mm} {rc + mm} ylo yhi\n{lo} {hi} zlo zhi\n\nAtoms\n\n")
    for i, (x, y, z, r) in enumerate(beads):
        f.write(f"{i + 1} 1 {2 * r:.12e} {rhob} {x:.12e} {y:.12e} {z:.12e}\n")
chunk = max(1, round(5e-4 / dt))
loops = max(1, round(duration / (chunk * dt)))
wig = f"fix vib1 all move/mesh mesh cad wiggle amplitude 0 0 {a1} period {1 / f1}\n"
if a2 > 0: wig += f"fix vib2 all move/mesh mesh cad wiggle amplitude 0 0 {a2} period {1 / f2}\n"
open(f"{work}/in.hopper", "w").write(f"""atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
read_data {work}/beads.data
neighbor {skin} bin
neigh_modify delay 0
fix m1 all property/global youngsModulus peratomtype {Eb} {Ew}
fix m2 all property/global poissonsRatio peratomtype {nub} {nuw}
fix m3 all property/global coefficientRestitution peratomtypepair 2 {e_pp} {e_pw} {e_pw} {e_pw}
fix m4 all property/global coefficientFriction peratomtypepair 2 {mu_pp} {mu_pw} {mu_pw} {mu_pw}
fix m5 all property/global coefficientRollingFriction peratomtypepair 2 {mr_pp} {mr_pw} {mr_pw} {mr_pw}
pair_style gran model hertz tangential history rolling_friction cdt
pair_coeff * *
timestep {dt}
fix gravi all gravity 9.81 vector 0.0 0.0 -1.0
fix cad all mesh/surface file {work}/hopper.stl type 2
fix walls all wall/gran model hertz tangential history rolling_friction cdt mesh n_meshes 1 meshes cad
{wig}fix integr all nve/sphere
region sink block INF INF INF INF INF {sink} units box
variable n equal count(all)
thermo_style custom step atoms
thermo {chunk}
run 0
variable k loop {loops}
label again
run {chunk} pre no post no
delete_atoms region sink
next k
jump SELF again
print "BEADS_LEFT ${{n}}"
""")
# the wall is atom type 2 (brass); LIGGGHTS's wall contact uses the pair's Y* from both
# materials, as milltwin does
open(f"{work}/meta.txt", "w").write(f"{len(beads)} {dt} {loops * chunk}\n")
PY
read nb dt steps <"$work/meta.txt"
echo "# LIGGGHTS: same fill ($nb beads), step $dt s, $steps steps, ${thread_list[0]} thread(s) (OMP_NUM_THREADS), load before $(load)"
start=$(date +%s.%N)
( cd "$work" && OMP_NUM_THREADS=${thread_list[0]} "$lig" -in in.hopper -log log.lammps >out.txt 2>&1 ) || { tail -20 "$work/out.txt"; exit 1; }
end=$(date +%s.%N)
left=$(grep BEADS_LEFT "$work/out.txt" | awk '{print $2}')
python3 - "$nb" "$steps" "$start" "$end" "$left" "$(load)" <<'PY'
import sys
nb, steps, t0, t1, left = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5])
w = t1 - t0
print(f"LIGGGHTS : {nb} beads, {steps} steps, wall {w:.1f} s, ~{(nb + left) / 2 * steps / w:.3g} particle-steps/s "
      f"(mean of the start and end counts), discharged {nb - left}; load after {sys.argv[6]}")
PY
