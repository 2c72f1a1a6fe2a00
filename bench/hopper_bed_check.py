#!/usr/bin/env python3
"""Does the bed stay in the hopper? From `milltwin hopper run --out DIR` snapshots
(DIR/snapshot_N.vtp, not the walls' files): per snapshot, the beads above the cylinder's top
and outside the walls, in the hopper's frame (the walls' ramped sines undone), and the bed's
median, 99th-percentile and highest bead height above the outlet's top (docs/hopper.md).
Usage: bench/hopper_bed_check.py F_Hz F2_Hz A1_mm A2_mm RAMP_PERIODS CYLINDER_D_mm CYLINDER_H_mm
       OUTLET_D_mm HALF_ANGLE_deg DIR/snapshot_*.vtp"""
import math, re, struct, sys
F, F2, A1, A2, RP, CD, CH, OD, HA = map(float, sys.argv[1:10])
mm = 1e-3
ro, rc = OD / 2 * mm, CD / 2 * mm
hc = (rc - ro) / math.tan(math.radians(HA)); top = hc + CH * mm
def zw(t):
    s = A1 * mm * math.sin(2 * math.pi * F * t) + A2 * mm * math.sin(2 * math.pi * F2 * t)
    T = RP / F if RP > 0 else 0
    if T > 0 and t < T:
        x = t / T; s *= x**3 * (10 - 15 * x + 6 * x * x)
    return s
for path in sys.argv[10:]:
    b = open(path, 'rb').read()
    t = float(re.search(rb'Name="TimeValue" NumberOfTuples="1" format="ascii">([^<]+)<', b).group(1))
    n = int(re.search(rb'NumberOfPoints="(\d+)"', b).group(1))
    off = int(re.search(rb'Name="Points" NumberOfComponents="3" format="appended" offset="(\d+)"', b).group(1))
    base = b.index(b'<AppendedData encoding="raw">'); base = b.index(b'_', base) + 1
    size = struct.unpack_from('<Q', b, base + off)[0]
    xs = struct.unpack_from('<%dd' % (3 * n), b, base + off + 8)
    d = zw(t); zs = []; above = outside = 0
    for i in range(n):
        x, y, z = xs[3*i], xs[3*i+1], xs[3*i+2] - d
        r = math.hypot(x, y); zs.append(z)
        if z > top: above += 1
        if z >= 0:
            wall = ro + z * math.tan(math.radians(HA)) if z < hc else rc
            if r > wall + 12.5e-6: outside += 1
    zs.sort()
    print(f"{path}: t = {t*1e3:.1f} ms, {n} beads, above the top {above}, outside the walls {outside}, "
          f"height median {zs[n//2]/mm:.2f} mm, 99 % {zs[int(0.99*n)]/mm:.2f} mm, max {zs[-1]/mm:.2f} mm (top {top/mm:.2f} mm)")
