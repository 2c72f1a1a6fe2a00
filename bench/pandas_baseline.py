#!/usr/bin/env python3
"""The pandas + numpy script an engineer would write for the same job as
`milltwin replay` without the store: read each bundled burst, rolling mean/std
(1 s = 1000 rows), per-channel mean/std/min/max, FFT period (Hann, rfft,
parabolic peak on log magnitude, >= 0.5 Hz), the torque-speed law and the
correlation. Prints samples/s, for bench/run.sh to compare with milltwin."""
import glob
import os
import sys
import time

import numpy as np
import pandas as pd


def period(x, dt):
    x = x - x.mean()
    n = len(x)
    spec = np.abs(np.fft.rfft(x * np.hanning(n)))
    f = np.arange(len(spec)) / (n * dt)
    spec[f < 0.5] = 0
    k = int(np.argmax(spec))
    if 0 < k < len(spec) - 1:
        a, b, c = np.log(spec[k - 1 : k + 2])
        k = k + 0.5 * (a - c) / (a - 2 * b + c)
    return n * dt / k


def analyse(path):
    df = pd.read_csv(path)
    dt = float(np.median(np.diff(df["time_s"].to_numpy())))
    out = {}
    for ch in ("rpm", "torque_Nm", "power_W"):
        s = df[ch]
        r = s.rolling(1000)
        out[ch] = (s.mean(), s.std(), s.min(), s.max(), period(s.to_numpy(), dt), r.mean().iloc[-1], r.std().iloc[-1])
    slope, intercept = np.polyfit(df["rpm"], df["torque_Nm"], 1)
    corr = df["rpm"].corr(df["torque_Nm"])
    return len(df), out, slope, intercept, corr


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "data", "bursts")
    files = sorted(glob.glob(os.path.join(root, "*", "*.csv")))
    analyse(files[0])  # warm-up: imports, caches
    rounds, samples = 5, 0
    t0 = time.perf_counter()
    for _ in range(rounds):
        for f in files:
            samples += analyse(f)[0]
    dt = time.perf_counter() - t0
    print(f"pandas_baseline samples_per_second={samples / dt:.0f} files={len(files)} rounds={rounds} seconds={dt:.3f}")


if __name__ == "__main__":
    main()
