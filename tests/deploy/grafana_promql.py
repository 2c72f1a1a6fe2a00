#!/usr/bin/env python3
"""The Grafana dashboard's PromQL: every expression parses (promtool check rules on a
rules file made of them, $mill replaced by a mill name), every milltwin_* selector is
filtered by the `mill` variable, and the dashboard has that variable over Prometheus's
`mill` label. Usage: grafana_promql.py DASHBOARD.json PROMTOOL"""
import json
import re
import subprocess
import sys
import tempfile

dash = json.load(open(sys.argv[1]))
promtool = sys.argv[2]
errors = []

mill = [v for v in dash["templating"]["list"] if v["name"] == "mill"]
if not mill:
    errors.append("no `mill` variable")
elif mill[0]["datasource"]["type"] != "prometheus" or "label_values(" not in mill[0]["definition"] \
        or not mill[0]["definition"].rstrip(")").endswith("mill"):
    errors.append("`mill` is not label_values(…, mill) over Prometheus: " + json.dumps(mill[0]))


def panels(ps):
    for p in ps:
        yield p
        yield from panels(p.get("panels", []))


exprs = [(p["title"], t["expr"]) for p in panels(dash["panels"]) for t in p.get("targets", []) if "expr" in t]
for title, e in exprs:
    # each metric name followed by its selector: {…mill=~"$mill"…}
    for m in re.finditer(r"\b(milltwin_[a-z0-9_]+)(\{[^}]*\})?", e):
        if not m.group(2) or 'mill=~"$mill"' not in m.group(2):
            errors.append(f"{title}: {m.group(1)} is not filtered by mill: {e}")
if len(exprs) < 6:
    errors.append(f"only {len(exprs)} PromQL expressions")

with tempfile.NamedTemporaryFile("w", suffix=".yml", delete=False) as f:
    f.write("groups:\n  - name: grafana\n    rules:\n")
    for k, (title, e) in enumerate(exprs):
        f.write(f"      - record: grafana:expr{k}\n        expr: {json.dumps(e.replace('$mill', 'mill-1'))}\n")
r = subprocess.run([promtool, "check", "rules", f.name], capture_output=True, text=True)
print(r.stdout + r.stderr)
if r.returncode != 0:
    errors.append("promtool check rules failed")

for e in errors:
    print("FAIL:", e)
print(f"{len(exprs)} expressions, {len(errors)} problems")
sys.exit(1 if errors else 0)
