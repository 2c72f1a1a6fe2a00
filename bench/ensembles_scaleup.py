#!/usr/bin/env python3
"""The scale-up table from finished ensembles (bench/ensembles.sh's OUT/*.json), without
running the twins again: copies configs/experiments/*.toml to OUT/experiments-MODEL/, each
with `twin.result` = the ensemble's JSON of its mill under that rolling model instead of
`twin.config` (and the coated vial area the config would have given, from the mill file),
then `milltwin scaleup --cross OUT/experiments-MODEL` reads them (E_d ± the ensemble's
quoted standard error, docs/scaleup.md).
Usage: bench/ensembles_scaleup.py OUT own|relative"""
import math, os, re, sys, tomllib

out, model = sys.argv[1], sys.argv[2]
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
exp_dir = os.path.join(root, "configs", "experiments")
dest = os.path.join(os.path.abspath(out), "experiments-" + model)
os.makedirs(dest, exist_ok=True)

def coated_area_mm2(mill):
    # as twin::coated_vial_area_m2: attritor wall + bottom, planetary wall, shaker wall + both ends
    v = mill.get("vial", {})
    d, h = v.get("diameter_mm", 101.6), v.get("height_mm", 92.5)
    kind = mill.get("mill", {}).get("kind", "attritor")
    wall = math.pi * d * h
    end = math.pi * (d / 2) ** 2
    return wall + {"attritor": end, "planetary": 0.0, "shaker": 2 * end}[kind]

for f in sorted(os.listdir(exp_dir)):
    if not f.endswith(".toml"):
        continue
    text = open(os.path.join(exp_dir, f)).read()
    m = re.search(r'^config\s*=\s*"([^"]+)"', text, re.M)
    mill_path = os.path.normpath(os.path.join(exp_dir, m.group(1)))
    result = os.path.join(os.path.abspath(out), os.path.basename(mill_path)[:-5] + "-" + model + ".json")
    if not os.path.exists(result):
        print("missing", result, file=sys.stderr)
        continue
    mill = tomllib.load(open(mill_path, "rb"))
    text = text.replace(m.group(0), 'result = "%s"' % result)
    if "coated_vial_area_mm2" not in text and "[coating]" in text:
        text = text.replace("[coating]", "[coating]\ncoated_vial_area_mm2 = %.6g" % coated_area_mm2(mill), 1)
    open(os.path.join(dest, f), "w").write(text)
print(dest)
