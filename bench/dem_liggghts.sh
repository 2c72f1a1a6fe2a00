#!/usr/bin/env bash
# The DEM benchmark: milltwin::dem on the attritor bed (514 balls) and its scaled-up
# versions (bench_dem), then the 514-ball 01HD twin (configs/mills/attritor-400rpm.toml)
# in both engines from the same settled state: milltwin's own run on one thread, and
# LIGGGHTS (Debian's `liggghts`) on the deck `milltwin dem export --liggghts` writes (same
# contact model: hertz, tangential history, rolling friction cdt = the twin's
# contact.rolling_model "relative"; the vial as primitive walls, the impeller as an STL of
# its capsules turned by fix move/mesh), read back by `milltwin dem import`. Prints the
# throughput ratio of the two engines measured in this run on one core, and the drive power
# from both with their standard errors. Also prints milltwin's one- and two-thread figures
# on the same bed (bench_dem, the team forced on), and their ratios to LIGGGHTS's one core.
# The scaled series starts from settled beds cached in $BUILD_DIR/bench-cache.
#
# Usage: bench/dem_liggghts.sh [--no-scaling] [--run-ms T]   (figures: docs/dem.md, docs/scale.md)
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
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j2 --target bench_dem milltwin >/dev/null
bench="$build/bin/bench_dem"
mt="$build/bin/milltwin"

echo "# load before the run: $(uptime)"
if [ "$scaling" = 1 ]; then
  "$bench" --force-parallel --cache "$build/bench-cache"
fi

work=$(mktemp -d)
[ -n "${KEEP:-}" ] && echo "# work dir kept: $work" || trap 'rm -rf "$work"' EXIT
export XDG_CACHE_HOME="$work/cache"
cfg=configs/mills/attritor-400rpm.toml
# 50 ms of spin-up, then the measured span in five windows
win=$(python3 -c "print($run_ms / 5000)")
set_=(--set run.spinup_s=0.05 --set run.windows=5 --set "run.window_s=$win" --set contact.rolling_model=relative)
echo "# the 01HD twin in both engines: settled, 50 ms spin-up, then ${run_ms} ms measured in each, one core"
"$mt" dem export --liggghts "$work/deck" $cfg "${set_[@]}" --stl-sides 12 --stl-rings 2
"$mt" dem run $cfg "${set_[@]}" --threads 1 --json > "$work/ours.json" 2>/dev/null
# one and two threads on the bench's own copy of the bed (settled 50 ms), the team forced on
"$bench" --attritor-only --threads 1,2 --force-parallel --settle-ms 50 --run-ms "$run_ms" | tee "$work/threads.txt"

if ! command -v "$lig" >/dev/null 2>&1; then
  echo "(LIGGGHTS not installed: apt-get install -y liggghts; no ratio)"
  exit 0
fi
(cd "$work/deck" && "$lig" -in in.milltwin > out.txt 2>&1) || {
  echo "LIGGGHTS failed; its last lines:"; tail -20 "$work/deck/out.txt"; exit 1; }
"$mt" dem import --liggghts "$work/deck" --json > "$work/lig.json"
python3 - "$work/ours.json" "$work/lig.json" "$work/threads.txt" <<'PY'
import json, math, re, sys
ours, lig = json.load(open(sys.argv[1])), json.load(open(sys.argv[2]))
threads = open(sys.argv[3]).read()
def bs(d): return d["balls"] * d["steps"] / d["wall_s"]
def sem(d): return d["drive_power_W"]["std"] / math.sqrt(len(d["windows"]))
for name, d in (("milltwin", ours), ("liggghts", lig)):
    print(f"{name:10s} balls={d['balls']}  threads=1  sim={d['sim_time_s']:.4f} s wall={d['wall_s']:.3f} s  "
          f"s_wall_per_s_sim={d['wall_s'] / d['sim_time_s']:.3f}  ball_steps_per_s={bs(d):.4g}  "
          f"drive_power_W={d['drive_power_W']['mean']:.2f} ± {sem(d):.2f}")
print(f"throughput ratio milltwin/LIGGGHTS (one core, same bed, same span): {bs(ours) / bs(lig):.2f}x")
def figure(n):
    m = re.search(r"^attritor .*threads=%d .*ball_steps_per_s=(\S+)" % n, threads, re.M)
    return float(m.group(1)) if m else None
one, two = figure(1), figure(2)
if one and two:
    print(f"bench bed: milltwin 2 threads/1 thread: {two / one:.2f}x; "
          f"2 threads/LIGGGHTS one core: {two / bs(lig):.2f}x")
PY
echo "# load after the run: $(uptime)"
