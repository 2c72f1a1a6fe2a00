#!/usr/bin/env python3
"""The synthetic discharge rates of configs/calibration/hopper-zirconia-synthetic.toml.

Runs the twin (`milltwin hopper run`) on the reduced hopper at the published coefficients
(the file's own values) at the experiment's three vibrations, on one fill or the mean of
several (--seeds N: fills seed .. seed+N-1), and prints the [[measurement]] tables to paste
into the experiment file: rate_per_s is the quasi-steady mean (over the fills), rate_std_per_s
the assumed 10 % of it. SYNTHETIC: made by the model, not measured. Also prints each run's
spilled count, which must be 0 for the rates to be a discharge, and with --json FILE writes
every run's figures (beads out, rate, jam) for the pattern table of docs/hopper.md.

Usage: bench/hopper_synthetic.py [--milltwin build/bin/milltwin] [--config FILE]
                                 [--settled FILE | --settled-dir DIR] [--seed N] [--seeds N]
                                 [--duration S] [--threads N] [--set KEY=VALUE ...] [--json FILE]
"""
import argparse, json, os, subprocess, sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VIBRATIONS = [(120, 0.31, 130, 0.093), (240, 0.16, 250, 0.048), (500, 0.10, 510, 0.03)]

ap = argparse.ArgumentParser()
ap.add_argument("--milltwin", default=os.path.join(ROOT, "build/bin/milltwin"))
ap.add_argument("--config", default=os.path.join(ROOT, "configs/hopper/zirconia-reduced.toml"))
ap.add_argument("--settled", default="", help="settled-fill cache (one settle for the three; one seed only)")
ap.add_argument("--settled-dir", default="", help="a settled-fill cache per seed: DIR/seed-N.fill")
ap.add_argument("--seed", type=int, default=1)
ap.add_argument("--seeds", type=int, default=1, help="fills per rate: seeds seed .. seed+N-1, rates averaged")
ap.add_argument("--set", action="append", default=[], help="KEY=VALUE passed to hopper run (repeatable)")
ap.add_argument("--json", default="", help="write every run's figures here")
ap.add_argument("--duration", type=float, default=0)
ap.add_argument("--threads", type=int, default=1)
a = ap.parse_args()

if a.settled and a.seeds > 1:
    sys.exit("hopper_synthetic.py: --settled holds one fill; use --settled-dir with --seeds")
if a.settled_dir:
    os.makedirs(a.settled_dir, exist_ok=True)
runs = []
for f, amp, f2, amp2 in VIBRATIONS:
    rates = []
    for seed in range(a.seed, a.seed + a.seeds):
        cmd = [a.milltwin, "hopper", "run", a.config, "--json", "--threads", str(a.threads),
               "--set", f"vibration.frequency_Hz={f}", "--set", f"vibration.amplitude_mm={amp}",
               "--set", f"vibration.frequency2_Hz={f2}", "--set", f"vibration.amplitude2_mm={amp2}",
               "--set", f"run.seed={seed}"]
        for kv in a.set:
            cmd += ["--set", kv]
        if a.settled:
            cmd += ["--settled", a.settled]
        elif a.settled_dir:
            cmd += ["--settled", os.path.join(a.settled_dir, f"seed-{seed}.fill")]
        if a.duration > 0:
            cmd += ["--duration", str(a.duration)]
        r = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
        rate = r["discharge_rate_per_s"]["mean"] or 0.0
        out = round(r["discharged_fraction"] * r["particles"])
        rates.append(rate)
        runs.append({"frequency_Hz": f, "seed": seed, "discharged": out, "particles": r["particles"],
                     "sim_time_s": r["sim_time_s"], "rate_per_s": rate, "spilled": r["spilled"],
                     "jammed": r["jammed"], "jammed_after_s": r.get("jammed_after_s"), "wall_s": r["wall_s"]})
        print(f"# {f} Hz, seed {seed}: {out} of {r['particles']} beads out in {r['sim_time_s']:.3f} s, "
              f"rate {rate:.0f}/s, spilled {r['spilled']}, jammed {str(r['jammed']).lower()}, "
              f"wall {r['wall_s']:.0f} s", file=sys.stderr, flush=True)
        if a.json:
            with open(a.json, "w") as fh:
                json.dump(runs, fh, indent=1)
    rate = sum(rates) / len(rates)
    print(f"[[measurement]]\nfrequency_Hz = {f}\namplitude_mm = {amp}\nfrequency2_Hz = {f2}\n"
          f"amplitude2_mm = {amp2}\nrate_per_s = {rate:.6g}\nrate_std_per_s = {0.1 * rate:.3g}\n", flush=True)
