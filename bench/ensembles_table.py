#!/usr/bin/env python3
"""The ensembles' table (docs/twins.md) from bench/ensembles.sh's OUT/*.json and *.load.

± is the quoted standard error: the larger of the pooled one (all windows' std /
sqrt(windows)) and the between-seed one (seed means' std / sqrt(seeds)); which one is
marked w (windows) or s (seeds). "seeds for 5 %" extrapolates the quoted error as
1/sqrt(seeds): seeds x (relative error / 0.05)^2.
Usage: bench/ensembles_table.py OUT [OUT...]"""
import glob, json, math, os, sys

def g2(x):
    # two significant digits, without an exponent
    return "%.0f" % float("%.2g" % x) if abs(x) >= 10 else "%.2g" % x

def pm(s, key="quoted_sem"):
    return "%.4g ± %s" % (s["mean"], g2(s[key]))

def ensembles():
    """(path, JSON, rolling model) of every ensemble result in the folders given."""
    for out in sys.argv[1:]:
        for path in sorted(glob.glob(os.path.join(out, "*.json"))):
            try:
                j = json.load(open(path))
            except Exception:
                continue
            if "ensemble" in j:
                yield path, j, os.path.basename(path)[:-5].rsplit("-", 1)[1]

rows = []
for path, j, model in ensembles():
        e = j["ensemble"]
        loads = [float(x) for x in open(path[:-5] + ".load").read().split()] if os.path.exists(path[:-5] + ".load") else []
        d = e["dissipated_W"]
        rel = d["relative_quoted_sem"]
        target = e["target_sem"] or 0.05
        need = e["seeds"] if e["converged"] else math.ceil(e["seeds"] * (rel / target) ** 2)
        measured = sum(w["t1_s"] - w["t0_s"] for w in j["windows"])
        spin = j["sim_time_s"] - measured
        rows.append("| `%s` | %s | %d (%s) | %.2g + %.2g | %s (%.1f %%, %s) | %s | %.1f / %.1f | %s | %s | %s | %d | %.0f | %s |" % (
            j["config"], model, e["seeds"], e["ended_by"], spin, measured, pm(d), 100 * rel,
            "s" if d["quoted_sem_is"] == "seeds" else "w", "yes" if e["converged"] else "**no**",
            100 * d["relative_sem"], 100 * d["seed_sem"] / d["mean"] if d["mean"] else 0,
            pm(e["screened_W"]), pm(e["motor_power_W"]), "%.4g–%.4g" % (min(d["per_seed"]), max(d["per_seed"])),
            need, e["wall_s"],
            "%.1f–%.1f" % (min(loads), max(loads)) if loads else "?"))
print("| config | rolling | seeds (ended by) | sim s per seed (spin-up + measured) | E_d W (rel., from) | conv. | sem % windows / seeds | screened W | motor power W | per-seed E_d W (min–max) | seeds for 5 % | wall s | load (1 min) |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
for r in rows:
    print(r)

# seed 1's run of each ensemble (the JSON's top level): what one trajectory looks like
print()
print("| config | rolling | balls | E_d W (seed 1) | screened W | motor W | impeller rpm (min–max) | 1 ms CV | share > threshold | lateral stop/damper W |")
print("|---|---|---|---|---|---|---|---|---|---|")
for path, j, model in ensembles():
        d = j["dissipated_W"]
        imp = j.get("impeller")
        rpm = "%.1f (%.0f–%.0f)" % (imp["rpm_mean"], imp["rpm_min"], imp["rpm_max"]) if imp else "–"
        cv = j["dissipated_1ms_std_W"] / d["mean"] if d["mean"] > 0 else 0
        print("| `%s` | %s | %d | %.4g | %.4g | %.4g | %s | %.2f | %.3f | %.3g |" % (
            j["config"], model, j["balls"], d["mean"], j["screened_W"]["mean"],
            j["motor_power_W"]["mean"], rpm, cv, j["events"]["dissipated_above_threshold_fraction"],
            j["damper_W"]["mean"]))
