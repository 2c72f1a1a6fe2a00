#!/usr/bin/env bash
# Figures of docs/scale.md: wall time per simulated second of the 1400 cc attritor in
# milltwin (1, 2 threads) and LIGGGHTS (mpirun -np 1, 2) from the same settled state, and
# the 514-ball 01HD attritor's drive power in both engines with each run's standard error.
# A benchmark: prints figures, asserts nothing. Load averages are printed with the figures
# (ratios mean something only within one run of this script).
#
# Usage: bench/scale.sh [--timing-ms T] [--spinup-s S] [--windows N] [--window-s W] [--power-only]
# Env:   BUILD_DIR (default build), KEEP=1 keeps the work folder
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
timing_ms=10
spinup=0.05 windows=4 window=0.025
power_only=0
while [ $# -gt 0 ]; do
  case "$1" in
    --timing-ms) timing_ms=$2; shift ;;
    --spinup-s) spinup=$2; shift ;;
    --windows) windows=$2; shift ;;
    --window-s) window=$2; shift ;;
    --power-only) power_only=1 ;;
    *) echo "usage: $0 [--timing-ms T] [--spinup-s S] [--windows N] [--window-s W] [--power-only]" >&2; exit 2 ;;
  esac
  shift
done
mt="$build/bin/milltwin"
[ -x "$mt" ] || cmake --build "$build" -j2 --target milltwin >/dev/null
work=$(mktemp -d)
[ -n "${KEEP:-}" ] && echo "# work dir kept: $work" || trap 'rm -rf "$work"' EXIT
export XDG_CACHE_HOME="$work/cache"
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_mpi_yield_when_idle=1
field() { python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(eval(sys.argv[2]))" "$@"; }
echo "# $(date -u +%FT%TZ) $(nproc) cores; load: $(cut -d' ' -f1-3 /proc/loadavg)"

# 1. wall per simulated second, 1400 cc, T ms after 2 ms of spin-up
if [ "$power_only" = 0 ]; then
cfg=configs/mills/attritor-1400cc-400rpm.toml
half=$(python3 -c "print($timing_ms / 2000)")
set_t="--set run.spinup_s=0.002 --set run.windows=2 --set run.window_s=$half"
"$mt" dem export --liggghts "$work/t" $cfg $set_t --stl-sides 12 --stl-rings 2 >/dev/null 2>&1
echo "engine     ranks/threads  balls  simulated_s  wall_s  wall_s_per_sim_s  load_1min"
for n in 1 2; do
  "$mt" dem run $cfg $set_t --threads $n --json > "$work/t$n.json" 2>/dev/null
  echo "milltwin   $n              $(field "$work/t$n.json" "d['balls'],d['sim_time_s'],round(d['wall_s'],2),round(d['wall_s']/d['sim_time_s'],1)" | tr -d '(),')  $(cut -d' ' -f1 /proc/loadavg)"
done
for n in 1 2; do
  rm -rf "$work/t$n"; cp -r "$work/t" "$work/t$n"
  (cd "$work/t$n" && mpirun -np $n --oversubscribe liggghts -in in.milltwin > out.txt 2>&1)
  "$mt" dem import --liggghts "$work/t$n" --json > "$work/l$n.json"
  echo "liggghts   $n              $(field "$work/l$n.json" "d['balls'],d['sim_time_s'],round(d['wall_s'],2),round(d['wall_s_per_sim_s'],1)" | tr -d '(),')  $(cut -d' ' -f1 /proc/loadavg)"
done
fi

# 2. drive power of the 514-ball attritor, same settled state, both engines
cfg=configs/mills/attritor-400rpm.toml
set_p="--set run.spinup_s=$spinup --set run.windows=$windows --set run.window_s=$window"
"$mt" dem export --liggghts "$work/p" $cfg $set_p --stl-sides 12 --stl-rings 2 >/dev/null 2>&1
"$mt" dem run $cfg $set_p --set contact.rolling_model=relative --threads 1 --json > "$work/p_rel.json" 2>/dev/null
"$mt" dem run $cfg $set_p --threads 1 --json > "$work/p_own.json" 2>/dev/null
(cd "$work/p" && mpirun -np 1 liggghts -in in.milltwin > out.txt 2>&1)
"$mt" dem import --liggghts "$work/p" --json > "$work/p_lig.json"
echo "# drive power, 514 balls, spin-up $spinup s, $windows windows of $window s (mean ± standard error over the windows)"
for k in rel own; do
  echo "milltwin rolling_model=$( [ $k = rel ] && echo relative || echo own ): $(field "$work/p_$k.json" "'%.4g ± %.2g W (window std %.3g)' % (d['drive_power_W']['mean'], d['drive_power_W']['std']/len(d['windows'])**0.5, d['drive_power_W']['std'])")"
done
echo "liggghts (cdt, $(field "$work/p/milltwin-export.json" "d['stl']['triangles']") triangles): $(field "$work/p_lig.json" "'%.4g ± %.2g W (window std %.3g)' % (d['drive_power_W']['mean'], d['drive_power_W']['sem'], d['drive_power_W']['std'])")"
echo "# windows (W): milltwin relative $(field "$work/p_rel.json" "[round(w['drive_power_W'],2) for w in d['windows']]"); liggghts $(field "$work/p_lig.json" "[round(w['drive_power_W'],2) for w in d['windows']]")"
echo "# end $(date -u +%FT%TZ); load: $(cut -d' ' -f1-3 /proc/loadavg)"
