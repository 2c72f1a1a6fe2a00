#!/usr/bin/env python3
"""docs/scaleup.md's tables from `milltwin scaleup --cross ... --dose-model all --json`.

Reads one or more JSON outputs, each labelled (LABEL=FILE: e.g. own=cross-own.json), and
prints, in Markdown:
  1. per experiment: E_d, screened and plastic power (± the quoted standard error, seeds),
     the source's E_d and the twin's over it, per label;
  2. per dose model and label: the leave-one-out worst error and RMS log error (± over the
     Monte Carlo draws), then each experiment's predicted / measured ratio.
Usage: bench/scaleup_tables.py LABEL=FILE [LABEL=FILE...]"""
import json, sys


def g(x, d=3):
    return "%.*g" % (d, x)


def pm(u, d=3):
    return "%s ± %s" % (g(u["value"], d), g(u["sigma"], 2))


runs = []
for arg in sys.argv[1:]:
    if "=" not in arg:
        sys.exit(__doc__)
    label, path = arg.split("=", 1)
    runs.append((label, json.load(open(path))))
if not runs:
    sys.exit(__doc__)

print("Experiments (normalisation: %s):\n" % ", ".join("%s %s" % (l, j["normalisation"]) for l, j in runs))
print("| experiment | run | E_d W | screened W | elastic–plastic twin: E_d W | its plastic W | seeds (twin, elastic–plastic) | source's E_d W | twin / source |")
print("|---|---|---|---|---|---|---|---|---|")
for i, e in enumerate(runs[0][1]["experiments"]):
    for label, j in runs:
        x = j["experiments"][i]
        p = x["powers"]
        plastic = pm(p["plastic_W"]) if p.get("plastic_W") else "—"
        ep = pm(p["plastic_twin_dissipated_W"]) if p.get("plastic_twin_dissipated_W") else "—"
        src = x.get("source_dissipated_W")
        ratio = x.get("twin_over_source")
        print("| %s | %s | %s | %s | %s | %s | %d%s, %d%s | %s | %s |" % (
            x["name"], label, pm(p["dissipated_W"]), pm(p["screened_W"]), ep, plastic,
            x["seeds"], "" if x["converged"] else " (not converged)",
            p.get("plastic_seeds", 0), "" if p.get("plastic_converged", True) else " (not converged)",
            g(src) if src else "—", g(ratio) if ratio else "—"))

print("\nDose models, leave-one-out:\n")
names = [e["name"] for e in runs[0][1]["experiments"]]
print("| dose model | run | worst error | RMS log error | " + " | ".join(names) + " |")
print("|---|---|---|---|" + "---|" * len(names))
for k, m in enumerate(runs[0][1]["dose_models"]):
    for label, j in runs:
        d = j["dose_models"][k]
        if "error" in d:
            print("| %s | %s | not made: %s |" % (d["name"], label, d["error"]) + " |" * (len(names) + 1))
            continue
        by = {c["name"]: c for c in d["per_experiment"]}
        cells = []
        for n in names:
            c = by.get(n)
            cells.append("%s ± %s" % (g(c["ratio"]), g(c["ratio_sigma"], 2)) if c else "—")
        extra = " (E_min %s J)" % g(d["threshold_J"], 2) if "threshold_J" in d else ""
        print("| %s%s | %s | %.0f ± %.0f %% | %.2f ± %.2f | %s |" % (
            d["name"], extra, label, 100 * d["loo_worst_error"], 100 * d["loo_worst_error_sigma"],
            d["loo_rms_log_error"], d["loo_rms_log_error_sigma"], " | ".join(cells)))
