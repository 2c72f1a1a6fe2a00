#!/usr/bin/env python3
"""Continue an ensemble of bench/ensembles.sh with more seeds, without re-running its seeds.

A seed's run is the same whichever ensemble ran it (bit for bit, docs/twins.md), so an
ensemble of seeds 1..N and one of seeds N+1..M (`dem run CONFIG --set fill.seed=N+1
--seeds M-N --convergence DIR --json`) are together the ensemble of seeds 1..M. This pools
them as `dem run` pools one ensemble: the mean and standard error over all windows (exact,
from each part's mean, standard error and window count), the between-seed error from the
seed means, the quoted error the larger of the two, converged when it is at most the
target. It writes OUT/NAME.json (the first part's JSON, its `ensemble` object pooled;
`ended_by` names the parts), OUT/NAME.load (the parts' load samples) and
OUT/NAME/convergence.{csv,svg} (the parts' windows in seed order, with the running mean and
error recomputed), so bench/ensembles_table.py reads it like any other.
Usage: bench/ensembles_merge.py OUT NAME PART.json[:CONVERGENCE_DIR[:LOADFILE]]...
  (default CONVERGENCE_DIR: PART without .json; default LOADFILE: PART with .load)"""
import csv, json, math, os, sys


def pool(stats):
    """Pool EnsembleStat objects (mean, sem, windows, per_seed) of disjoint seed sets."""
    n = sum(s["windows"] for s in stats)
    mean = sum(s["mean"] * s["windows"] for s in stats) / n
    # each part's sum of squares about its own mean, from sem = std / sqrt(n), std with n - 1
    ss = sum((s["sem"] ** 2) * s["windows"] * (s["windows"] - 1) + s["windows"] * (s["mean"] - mean) ** 2
             for s in stats)
    sem = math.sqrt(ss / (n - 1)) / math.sqrt(n) if n > 1 else 0.0
    per_seed = [v for s in stats for v in s["per_seed"]]
    k = len(per_seed)
    m = sum(per_seed) / k
    seed_sem = math.sqrt(sum((v - m) ** 2 for v in per_seed) / (k - 1)) / math.sqrt(k) if k > 1 else 0.0
    quoted = max(sem, seed_sem)
    rel = lambda x: x / abs(mean) if mean else 0.0
    return {"mean": mean, "sem": sem, "relative_sem": rel(sem), "seed_sem": seed_sem, "quoted_sem": quoted,
            "quoted_sem_is": "seeds" if seed_sem > sem else "windows", "relative_quoted_sem": rel(quoted),
            "windows": n, "per_seed": per_seed}


def running(values):
    n, mean, m2 = 0, 0.0, 0.0
    for v in values:
        n += 1
        d = v - mean
        mean += d / n
        m2 += d * (v - mean)
        yield mean, (math.sqrt(m2 / (n - 1) / n) if n > 1 else float("nan"))


def svg(path, title, rows, seed_means, e, target):
    """Two panels as dem run's convergence.svg: E_d over the windows, and over the seeds."""
    W, H, L, R, T, B = 760, 300, 70, 20, 40, 45

    def panel(y0, heading, xs, xlabel, series, notes, band=None):
        ymax = max(max(ys) for _, ys, _, _ in series) * 1.05
        if band:
            ymax = max(ymax, max(band[2]) * 1.05)
        x0, x1 = min(xs), max(xs)
        if x1 == x0:
            x1 = x0 + 1
        X = lambda x: L + (x - x0) / (x1 - x0) * (W - L - R)
        Y = lambda y: y0 + T + (1 - y / ymax) * (H - T - B)
        out = ['<text x="%d" y="%d" font-size="14" font-weight="bold">%s</text>' % (L, y0 + 18, heading)]
        out.append('<rect x="%d" y="%d" width="%d" height="%d" fill="none" stroke="#333"/>' % (L, y0 + T, W - L - R, H - T - B))
        for i in range(6):
            y = ymax * i / 5
            out.append('<text x="%d" y="%.1f" font-size="10" text-anchor="end">%.3g</text>' % (L - 4, Y(y) + 3, y))
            xv = x0 + (x1 - x0) * i / 5
            out.append('<text x="%.1f" y="%d" font-size="10" text-anchor="middle">%.3g</text>' % (X(xv), y0 + H - B + 14, xv))
        out.append('<text x="%d" y="%d" font-size="11" text-anchor="middle">%s</text>' % ((L + W - R) // 2, y0 + H - 8, xlabel))
        out.append('<text x="14" y="%d" font-size="11" transform="rotate(-90 14 %d)" text-anchor="middle">E_d, W</text>'
                   % (y0 + H // 2, y0 + H // 2))
        if band:
            bx, lo, hi, colour = band
            pts = ["%.1f,%.1f" % (X(x), Y(y)) for x, y in zip(bx, hi)] + ["%.1f,%.1f" % (X(x), Y(y)) for x, y in zip(bx[::-1], lo[::-1])]
            out.append('<polygon points="%s" fill="%s" fill-opacity="0.25" stroke="none"/>' % (" ".join(pts), colour))
        for sx, ys, colour, kind in series:
            if kind == "points":
                out += ['<circle cx="%.1f" cy="%.1f" r="2" fill="%s"/>' % (X(x), Y(y), colour) for x, y in zip(sx, ys)]
            elif kind == "hline":
                out.append('<line x1="%d" x2="%d" y1="%.1f" y2="%.1f" stroke="%s" stroke-dasharray="5,4"/>' % (L, W - R, Y(ys[0]), Y(ys[0]), colour))
            else:
                out.append('<polyline points="%s" fill="none" stroke="%s" stroke-width="2"/>' % (" ".join("%.1f,%.1f" % (X(x), Y(y)) for x, y in zip(sx, ys)), colour))
        for i, n in enumerate(notes):
            out.append('<text x="%d" y="%d" font-size="11">%s</text>' % (L + 8, y0 + T + 16 + 14 * i, n))
        return out

    t, mean, lo, hi, bt = [], [], [], [], []
    so_far = 0.0
    for (dur, v), (m, s) in zip(rows, running([v for _, v in rows])):
        so_far += dur
        t.append(so_far)
        mean.append(m)
        if not math.isnan(s):
            bt.append(so_far); lo.append(m - s); hi.append(m + s)
    d = e["dissipated_W"]
    notes1 = ["%d seeds: %.4g W ± %.2g (%.1f %%, windows), ± %.2g (%.1f %%, seeds)" % (
        e["seeds"], d["mean"], d["sem"], 100 * d["relative_sem"], d["seed_sem"], 100 * d["seed_sem"] / d["mean"]),
        "ended by %s, target %s" % (e["ended_by"], "met" if e["converged"] else "NOT met")]
    body = panel(0, "E_d over the windows, seed after seed", t, "measured time so far (all seeds), s",
                 [(t, [v for _, v in rows], "#999999", "points"), (t, mean, "#d55e00", "line")], notes1,
                 band=(bt, lo, hi, "#d55e00"))
    k = list(range(1, len(seed_means) + 1))
    sm = [m for m, _ in running(seed_means)]
    ss = [s for _, s in running(seed_means)]
    kb = [x for x, s in zip(k, ss) if not math.isnan(s)]
    body += panel(H, "E_d per seed and over the seeds", [0.5] + k + [len(k) + 0.5], "seeds",
                  [(k, seed_means, "#000000", "points"), (k, sm, "#0072b2", "line"),
                   ([0], [d["mean"] * (1 - target)], "#009e73", "hline"), ([0], [d["mean"] * (1 + target)], "#009e73", "hline")],
                  ["over the seeds: %.4g ± %.2g W (%.1f %%); dashed: ± %.0f %% target band" % (
                      sm[-1], ss[-1], 100 * ss[-1] / sm[-1], 100 * target)],
                  band=(kb, [m - s for m, s in zip(sm, ss) if not math.isnan(s)], [m + s for m, s in zip(sm, ss) if not math.isnan(s)], "#0072b2"))
    with open(path, "w") as f:
        f.write('<svg xmlns="http://www.w3.org/2000/svg" width="%d" height="%d" font-family="sans-serif">\n' % (W, 2 * H + 30))
        f.write('<rect width="100%" height="100%" fill="white"/>\n')
        f.write('<text x="%d" y="%d" font-size="15" font-weight="bold">%s</text>\n' % (L, 2 * H + 22, title))
        f.write("\n".join(body) + "\n</svg>\n")


def main():
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    out, name, parts = sys.argv[1], sys.argv[2], sys.argv[3:]
    jsons, dirs, loads = [], [], []
    for p in parts:
        f = p.split(":")
        jsons.append(json.load(open(f[0])))
        dirs.append(f[1] if len(f) > 1 else f[0][:-5])
        loads.append(f[2] if len(f) > 2 else f[0][:-5] + ".load")
    es = [j["ensemble"] for j in jsons]
    seeds = [v for e in es for v in e["seed_values"]]
    if len(set(seeds)) != len(seeds):
        sys.exit("ensembles_merge: the parts share seeds: %s" % seeds)
    if len({j["config"] for j in jsons}) != 1:
        sys.exit("ensembles_merge: the parts are different mills")
    target = es[0]["target_sem"] or 0.05
    merged = dict(es[0])
    for key in ("dissipated_W", "screened_W", "motor_power_W"):
        merged[key] = pool([e[key] for e in es])
    merged["seeds"] = len(seeds)
    merged["seed_values"] = seeds
    merged["target_sem"] = target
    merged["converged"] = merged["dissipated_W"]["mean"] > 0 and merged["dissipated_W"]["relative_quoted_sem"] <= target
    merged["ended_by"] = "merged " + "+".join(str(e["seeds"]) for e in es)
    merged["wall_s"] = sum(e["wall_s"] for e in es)
    top = dict(jsons[0])
    top["ensemble"] = merged
    os.makedirs(os.path.join(out, name), exist_ok=True)
    json.dump(top, open(os.path.join(out, name + ".json"), "w"), indent=1)
    with open(os.path.join(out, name + ".load"), "w") as f:
        for l in loads:
            if os.path.exists(l):
                f.write(open(l).read())
    rows, lines = [], ["seed,window,t0_s,t1_s,dissipated_W,running_mean_W,running_sem_W"]
    for d in dirs:
        for r in csv.DictReader(open(os.path.join(d, "convergence.csv"))):
            rows.append(r)
    if len(rows) != merged["dissipated_W"]["windows"]:
        sys.exit("ensembles_merge: %d windows in the CSVs, %d in the JSONs" % (len(rows), merged["dissipated_W"]["windows"]))
    for r, (m, s) in zip(rows, running([float(r["dissipated_W"]) for r in rows])):
        lines.append("%s,%s,%s,%s,%s,%.9g,%.9g" % (r["seed"], r["window"], r["t0_s"], r["t1_s"], r["dissipated_W"], m, s))
    open(os.path.join(out, name, "convergence.csv"), "w").write("\n".join(lines) + "\n")
    svg(os.path.join(out, name, "convergence.svg"), "%s (%s): convergence of E_d, %s" % (jsons[0]["config"], name, merged["ended_by"]),
        [(float(r["t1_s"]) - float(r["t0_s"]), float(r["dissipated_W"])) for r in rows], merged["dissipated_W"]["per_seed"],
        merged, target)
    d = merged["dissipated_W"]
    print("%s: %d seeds, E_d %.4g ± %.2g W (%.1f %%, %s), converged %s" % (
        name, merged["seeds"], d["mean"], d["quoted_sem"], 100 * d["relative_quoted_sem"], d["quoted_sem_is"],
        merged["converged"]))


main()
