#!/usr/bin/env bash
# The DEM benchmark: milltwin::dem on the attritor bed (514 balls) and its scaled-up
# versions (bench_dem), then the 514-ball 01HD twin (configs/mills/attritor-400rpm.toml)
# in both engines from the same settled states: milltwin's own run on one thread, and
# LIGGGHTS (Debian's `liggghts`) on the deck `milltwin dem export --liggghts` writes (same
# contact model: hertz, tangential history, rolling friction cdt = the twin's
# contact.rolling_model "relative"; the vial as primitive walls, the impeller as an STL of
# its capsules turned by fix move/mesh), read back by `milltwin dem import`. Prints the
# throughput ratio of the two engines measured in this run on one core, and the drive power
# from both with their standard errors. Also prints milltwin's one- and two-thread figures
# on the same bed (bench_dem, the team forced on), and their ratios to LIGGGHTS's one core.
# The scaled series starts from settled beds cached in $BUILD_DIR/bench-cache.
#
# Peer agreement over several start states (--seeds N): fill seed k = 1..N is settled by
# milltwin and exported, and each state is run by both engines; each engine's mean power is
# printed per seed and pooled, ± its standard error, with the difference in combined
# standard errors, for each of milltwin's rolling models against LIGGGHTS's counterpart:
# "relative" and "own" against cdt (on the states settled under "relative"; "own" has no
# LIGGGHTS form, and milltwin's own run settles its own states), "epsd" against LIGGGHTS's
# epsd (the same law; on the states settled under "epsd"), and with --epsd2 also against
# LIGGGHTS's epsd2 (k_r = k_t R*^2, no dashpot) on those states; and, from
# the 1 ms samples, each engine's median and its power without the jams (samples beyond
# ±1 kW), which tell the bed's bulk from the jams.
#
# Usage: bench/dem_liggghts.sh [--no-scaling] [--no-threads] [--run-ms T] [--spinup-ms T]
#          [--window-ms T] [--seeds N] [--first-seed K] [--rolling-models own,relative,epsd] [--epsd2]
#          [--mu-r X] [--stl-sides N] [--stl-rings N] [--shipped-shear-modulus]   (figures: docs/dem.md, docs/scale.md)
#   --seeds N, --first-seed K: fill seeds K .. K+N-1 (default 1, one seed)
#   --mu-r X       rolling friction of ball–ball and ball–wall contacts in both engines
#                  (default: the mill file's, 0.05)
#   --shipped-shear-modulus  keep the mill file's G = 80 GPa in milltwin (default: G = E/(2(1+nu)),
#                  78.1 GPa, what LIGGGHTS derives, so the two run the same tangential stiffness)
# Env:   BUILD_DIR (default build-dem), LIGGGHTS (default liggghts), MILLTWIN (a built milltwin:
#        skips building; with --no-scaling --no-threads nothing is built), NICE (default 0),
#        KEEP=1 keeps the work dir, SETTLE_CACHE=DIR keeps the settled states between runs
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
build=${BUILD_DIR:-build-dem}
lig=${LIGGGHTS:-liggghts}
scaling=1
threads=1
run_ms=50
spinup_ms=50
window_ms=
seeds=1
first_seed=1
models=relative
mu_r=
stl_sides=12
stl_rings=2
match_g=1
epsd2=0
while [ $# -gt 0 ]; do
  case "$1" in
    --no-scaling) scaling=0 ;;
    --no-threads) threads=0 ;;
    --run-ms) run_ms=$2; shift ;;
    --spinup-ms) spinup_ms=$2; shift ;;
    --window-ms) window_ms=$2; shift ;;
    --seeds) seeds=$2; shift ;;
    --first-seed) first_seed=$2; shift ;;
    --rolling-models) models=$2; shift ;;
    --epsd2) epsd2=1 ;;
    --mu-r) mu_r=$2; shift ;;
    --stl-sides) stl_sides=$2; shift ;;
    --stl-rings) stl_rings=$2; shift ;;
    --shipped-shear-modulus) match_g=0 ;;
    *) echo "usage: $0 [--no-scaling] [--no-threads] [--run-ms T] [--spinup-ms T] [--window-ms T] [--seeds N]" \
            "[--first-seed K] [--rolling-models own,relative,epsd] [--epsd2] [--mu-r X] [--stl-sides N] [--stl-rings N] [--shipped-shear-modulus]" >&2; exit 2 ;;
  esac
  shift
done
[ -z "$window_ms" ] && window_ms=$(python3 -c "print($run_ms / 5)")
windows=$(python3 -c "print(max(1, round($run_ms / $window_ms)))")
nice_=(nice -n "${NICE:-0}")

scripts/deps.sh
bench="$build/bin/bench_dem"
mt=${MILLTWIN:-$build/bin/milltwin}
targets=()
[ "$scaling" = 1 ] || [ "$threads" = 1 ] && targets+=(bench_dem)
[ -z "${MILLTWIN:-}" ] && targets+=(milltwin)
if [ ${#targets[@]} -gt 0 ]; then
  cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
  cmake --build "$build" -j2 --target "${targets[@]}" >/dev/null
fi

echo "# load before the run: $(uptime)"
if [ "$scaling" = 1 ]; then
  "$bench" --force-parallel --cache "$build/bench-cache"
fi

work=$(mktemp -d)
[ -n "${KEEP:-}" ] && echo "# work dir kept: $work" || trap 'rm -rf "$work"' EXIT
export XDG_CACHE_HOME="${SETTLE_CACHE:-$work/cache}"  # milltwin's settled states (SETTLE_CACHE: kept between runs)
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_mpi_yield_when_idle=1
cfg=configs/mills/attritor-400rpm.toml
win=$(python3 -c "print($window_ms / 1000)")
spin=$(python3 -c "print($spinup_ms / 1000)")
common=(--set "run.spinup_s=$spin" --set "run.windows=$windows" --set "run.window_s=$win")
[ -n "$mu_r" ] && common+=(--set "contact.ball_ball.rolling_friction=$mu_r" --set "contact.ball_wall.rolling_friction=$mu_r")
# LIGGGHTS derives G = E / (2 (1 + nu)) (78.125 GPa for steel's 200 GPa, 0.28); milltwin takes
# it as given, so by default it is given the same
[ "$match_g" = 1 ] && common+=(--set "steel.shear_modulus_GPa=78.125")
have_lig=1
command -v "$lig" >/dev/null 2>&1 || { have_lig=0; echo "(LIGGGHTS not installed: apt-get install -y liggghts; milltwin only)"; }
# LIGGGHTS's runs: one per rolling form the models need, each on the states its model settles
forms=()
for model in ${models//,/ }; do
  case "$model" in
    own|relative) f=cdt ;;
    epsd) f=epsd ;;
    *) echo "unknown rolling model $model (own, relative, epsd)" >&2; exit 2 ;;
  esac
  [[ " ${forms[*]} " == *" $f "* ]] || forms+=("$f")
done
[ "$epsd2" = 1 ] && [[ " ${forms[*]} " == *" epsd "* ]] && forms+=(epsd2)
echo "# the 01HD twin in both engines, one core each: fill seeds $first_seed..$(( first_seed + seeds - 1 )), each settled by milltwin" \
     "and exported; ${spinup_ms} ms spin-up, then ${run_ms} ms measured" \
     "in $windows windows; rolling friction ${mu_r:-of the mill file}; milltwin rolling models: $models" \
     "(LIGGGHTS: ${forms[*]}); G matched: $match_g; STL $stl_sides sides, $stl_rings rings"
for seed in $(seq "$first_seed" $(( first_seed + seeds - 1 ))); do
  s=(--set "fill.seed=$seed")
  lig_pids=()
  for f in "${forms[@]}"; do
    deck="$work/deck-$f-$seed"
    state_model=relative; [ "$f" = cdt ] || state_model=epsd
    "${nice_[@]}" "$mt" dem export --liggghts "$deck" $cfg "${common[@]}" "${s[@]}" --set "contact.rolling_model=$state_model" \
      --liggghts-rolling "$f" --threads 1 --stl-sides "$stl_sides" --stl-rings "$stl_rings" >/dev/null 2>&1
  done
  # LIGGGHTS one form at a time beside milltwin's runs: never more simulations than the two cores
  if [ "$have_lig" = 1 ]; then
    ( for f in "${forms[@]}"; do
        (cd "$work/deck-$f-$seed" && "${nice_[@]}" mpirun -np 1 "$lig" -in in.milltwin > out.txt 2>&1) ||
          { echo "LIGGGHTS $f failed (seed $seed); its last lines:"; tail -20 "$work/deck-$f-$seed/out.txt"; exit 1; }
      done ) &
    lig_pids+=($!)
  fi
  for model in ${models//,/ }; do
    "${nice_[@]}" "$mt" dem run $cfg "${common[@]}" "${s[@]}" --set "contact.rolling_model=$model" --threads 1 --json --series \
      > "$work/ours-$model-$seed.json" 2>/dev/null
  done
  for p in "${lig_pids[@]}"; do wait "$p" || exit 1; done
  if [ "$have_lig" = 1 ]; then
    for f in "${forms[@]}"; do "$mt" dem import --liggghts "$work/deck-$f-$seed" --json > "$work/lig-$f-$seed.json"; done
  fi
  echo "# seed $seed done: $(uptime)"
done
if [ "$threads" = 1 ]; then
  # one and two threads on the bench's own copy of the bed (settled 50 ms), the team forced on
  "$bench" --attritor-only --threads 1,2 --force-parallel --settle-ms 50 --run-ms "$run_ms" > "$work/threads.txt"
  cat "$work/threads.txt"
fi
python3 - "$work" "$seeds" "$models" "$have_lig" "$first_seed" "${forms[*]}" <<'PY'
import json, math, os, re, sys
work, seeds, models, have_lig = sys.argv[1], int(sys.argv[2]), sys.argv[3].split(","), sys.argv[4] == "1"
first = int(sys.argv[5])
forms = sys.argv[6].split()
counterpart = {"own": "cdt", "relative": "cdt", "epsd": "epsd"}
seed_ids = range(first, first + seeds)
def load(p): return json.load(open(p)) if os.path.exists(p) else None
def bs(d): return d["balls"] * d["steps"] / d["wall_s"] if "steps" in d else None
def windows(d): return [w["drive_power_W"] for w in d["windows"]]
def mean_sem(xs):
    n = len(xs); m = sum(xs) / n
    return m, (math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1) / n) if n > 1 else float("nan"))
runs = {m: [load(f"{work}/ours-{m}-{k}.json") for k in seed_ids] for m in models}
if have_lig:
    for f in forms: runs[f"liggghts-{f}"] = [load(f"{work}/lig-{f}-{k}.json") for k in seed_ids]
# The 1 ms samples of the measuring time: milltwin's --series, LIGGGHTS's series_1ms.txt
# (rows: the step ending the sample, then the power) after the spin-up.
def samples(name, k, d):
    if not name.startswith("liggghts-"):
        return d.get("series", {}).get("motor_power_W", [])
    deck = f"{work}/deck-{name[len('liggghts-'):]}-{k}"
    meta = json.load(open(f"{deck}/milltwin-export.json"))
    rows = [l.split() for l in open(f"{deck}/series_1ms.txt") if l.strip() and not l.startswith("#")]
    return [float(r[1]) for r in rows if int(r[0]) > meta["spinup_steps"]]
def median(xs):
    xs = sorted(xs); n = len(xs)
    return (xs[n // 2] + xs[(n - 1) // 2]) / 2
print("engine/model        seed  sim_s   wall_s  s_wall_per_s_sim  power_W (mean ± sem over windows)")
for name, rs in runs.items():
    for k, d in zip(seed_ids, rs):
        m, e = mean_sem(windows(d))
        print(f"{name:18s}  {k:4d}  {d['sim_time_s']:.3f}  {d['wall_s']:7.1f}  {d['wall_s'] / d['sim_time_s']:8.1f}  "
              f"{m:8.2f} ± {e:.2f}")
pooled = {}
for name, rs in runs.items():
    allw = [w for d in rs for w in windows(d)]
    per_seed = [mean_sem(windows(d))[0] for d in rs]
    pooled[name] = (mean_sem(allw), mean_sem(per_seed), len(allw))
    (m, e), (ms, es), n = pooled[name]
    print(f"{name:18s}  pooled: {m:.2f} ± {e:.2f} W (sem over {n} windows of {len(rs)} seeds); "
          f"over the seeds {ms:.2f} ± {es:.2f} W")
# Jams: the bulk of the 1 ms samples against their tail. The median per seed (mean ± sem over
# the seeds), the samples' 10th and 90th percentiles, the share of the energy in samples
# beyond ±1 kW (balls wedged between the impeller and the vial), and the mean power of the
# samples within ±1 kW (mean ± sem over the seeds).
print("1 ms samples: median (mean ± sem over seeds), p10, p90, min, max, share of |P| > 1 kW in the energy, "
      "power without those samples")
for name, rs in runs.items():
    per = [samples(name, k, d) for k, d in zip(seed_ids, rs)]
    if not all(per):
        print(f"{name:18s}  (no 1 ms series)"); continue
    meds = [median(p) for p in per]
    allp = sorted(v for p in per for v in p); n = len(allp)
    mm, me = mean_sem(meds)
    jam = sum(v for v in allp if abs(v) > 1000) / sum(allp)
    # the mean power without the jams: the energy of the samples within ±1 kW over the whole span
    cm, ce = mean_sem([sum(v for v in p if abs(v) <= 1000) / len(p) for p in per])
    print(f"{name:18s}  median {mm:.2f} ± {me:.2f} W (per seed {', '.join(f'{x:.1f}' for x in meds)}); "
          f"p10 {allp[n // 10]:.1f}, p90 {allp[9 * n // 10]:.1f}, min {allp[0]:.0f}, max {allp[-1]:.0f} W; "
          f"|P| > 1 kW: {jam:.0%} of the energy; power without them {cm:.2f} ± {ce:.2f} W")
if have_lig:
    pairs = [(m, counterpart[m]) for m in models] + [("epsd", "epsd2")] * ("epsd2" in forms)
    for m, f in pairs:
        (ml, el), (msl, esl), _ = pooled[f"liggghts-{f}"]
        (mo, eo), (mso, eso), _ = pooled[m]
        d, c = mo - ml, math.hypot(eo, el)
        d2, c2 = mso - msl, math.hypot(eso, esl)
        print(f"milltwin {m} - LIGGGHTS {f}: {d:+.2f} ± {c:.2f} W ({abs(d) / c:.1f} combined sem; windows), "
              f"{d2:+.2f} ± {c2:.2f} W ({abs(d2) / c2 if c2 > 0 else float('nan'):.1f}; seeds)")
    ours, lig = runs[models[0]][0], runs[f"liggghts-{counterpart[models[0]]}"][0]
    if bs(ours) and bs(lig):
        print(f"throughput ratio milltwin/LIGGGHTS (one core, seed 1, same span): {bs(ours) / bs(lig):.2f}x")
    tp = os.path.join(work, "threads.txt")
    if os.path.exists(tp):
        threads = open(tp).read()
        def figure(n):
            mm = re.search(r"^attritor .*threads=%d .*ball_steps_per_s=(\S+)" % n, threads, re.M)
            return float(mm.group(1)) if mm else None
        one, two = figure(1), figure(2)
        if one and two and bs(lig):
            print(f"bench bed: milltwin 2 threads/1 thread: {two / one:.2f}x; "
                  f"2 threads/LIGGGHTS one core: {two / bs(lig):.2f}x")
PY
echo "# load after the run: $(uptime)"
