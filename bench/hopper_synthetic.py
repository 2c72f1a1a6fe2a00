#!/usr/bin/env python3
"""The synthetic discharge rates of configs/calibration/hopper-zirconia-synthetic.toml.

Runs the twin (`milltwin hopper run`) on the reduced hopper at the published coefficients
(the file's own values) at the experiment's three vibrations, one seed, and prints the
[[measurement]] tables to paste into the experiment file: rate_per_s is the quasi-steady
mean, rate_std_per_s the assumed 10 % of it. SYNTHETIC: made by the model, not measured.
Also prints each run's spilled count, which must be 0 for the rates to be a discharge.

Usage: bench/hopper_synthetic.py [--milltwin build/bin/milltwin] [--settled FILE] [--seed N]
                                 [--duration S] [--threads N]
"""
import argparse, json, os, subprocess, sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VIBRATIONS = [(120, 0.31, 130, 0.093), (240, 0.16, 250, 0.048), (500, 0.10, 510, 0.03)]

ap = argparse.ArgumentParser()
ap.add_argument("--milltwin", default=os.path.join(ROOT, "build/bin/milltwin"))
ap.add_argument("--config", default=os.path.join(ROOT, "configs/hopper/zirconia-reduced.toml"))
ap.add_argument("--settled", default="", help="settled-fill cache (one settle for the three)")
ap.add_argument("--seed", type=int, default=1)
ap.add_argument("--duration", type=float, default=0)
ap.add_argument("--threads", type=int, default=1)
a = ap.parse_args()

for f, amp, f2, amp2 in VIBRATIONS:
    cmd = [a.milltwin, "hopper", "run", a.config, "--json", "--threads", str(a.threads),
           "--set", f"vibration.frequency_Hz={f}", "--set", f"vibration.amplitude_mm={amp}",
           "--set", f"vibration.frequency2_Hz={f2}", "--set", f"vibration.amplitude2_mm={amp2}",
           "--set", f"run.seed={a.seed}"]
    if a.settled:
        cmd += ["--settled", a.settled]
    if a.duration > 0:
        cmd += ["--duration", str(a.duration)]
    r = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
    rate = r["discharge_rate_per_s"]["mean"] or 0.0
    print(f"# {f} Hz: {r['discharged_fraction'] * r['particles']:.0f} of {r['particles']} beads out in "
          f"{r['sim_time_s']:.3f} s, spilled {r['spilled']}, jammed {str(r['jammed']).lower()}, "
          f"wall {r['wall_s']:.0f} s", file=sys.stderr)
    print(f"[[measurement]]\nfrequency_Hz = {f}\namplitude_mm = {amp}\nfrequency2_Hz = {f2}\n"
          f"amplitude2_mm = {amp2}\nrate_per_s = {rate:.6g}\nrate_std_per_s = {0.1 * rate:.3g}\n")
