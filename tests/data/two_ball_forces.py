#!/usr/bin/env python3
"""Writes two_ball_forces.csv: the contact law of docs/science.md section 3 (Hertz-Mindlin
with restitution damping, Coulomb limit, constant directional rolling torque, the engine's
default "own" rolling model) evaluated in closed form for a few two-ball geometries of
steel balls (E 200 GPa, G 80 GPa, nu 0.28, 7800 kg/m3; restitution 0.6, static friction
0.3, rolling friction 0.05), with no tangential history; and rows for each further
sub-model, named MODEL:case (relative and epsd rolling, thornton with p_y 1.07 GPa, jkr with
gamma 5 J/m2; docs/dem.md). test_golden.cpp checks the engine against it. Run: python3 tests/data/two_ball_forces.py > tests/data/two_ball_forces.csv"""
import math

E, G, NU, RHO = 200e9, 80e9, 0.28, 7800.0
REST, MU, MU_R = 0.6, 0.3, 0.05
Y = 1.0 / (2.0 * (1.0 - NU * NU) / E)
GS = 1.0 / (2.0 * (2.0 - NU) / G)
BETA = math.log(REST) / math.sqrt(math.log(REST) ** 2 + math.pi ** 2)

def add(a, b): return [a[i] + b[i] for i in range(3)]
def sub(a, b): return [a[i] - b[i] for i in range(3)]
def mul(a, s): return [a[i] * s for i in range(3)]
def dot(a, b): return sum(a[i] * b[i] for i in range(3))
def norm(a): return math.sqrt(dot(a, a))
def cross(a, b): return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]

P_Y, GAMMA, ETA_R = 1.07e9, 5.0, 0.3

def jkr(reff, d):
    """JKR's attached branch at overlap d: force, contact radius, Coulomb load."""
    c = math.sqrt(2 * math.pi * GAMMA / Y)
    x = (2 * reff * max(d, 0)) ** 0.25 + (2 * reff * c) ** (1 / 3)
    for _ in range(200):
        f, fp = x ** 4 / reff - c * x - d, 4 * x ** 3 / reff - c
        x = x - f / fp
    a = x * x
    fn = 4 * Y * a ** 3 / (3 * reff) - math.sqrt(8 * math.pi * GAMMA * Y * a ** 3)
    return fn, a, max(0.0, fn + 3 * math.pi * GAMMA * reff)

def law(r1, r2, p2, v1, w1, v2, w2, model="own"):
    dist = norm(p2)
    n = mul(p2, 1.0 / dist)
    d = r1 + r2 - dist
    assert d > 0
    m1, m2 = RHO * 4 / 3 * math.pi * r1 ** 3, RHO * 4 / 3 * math.pi * r2 ** 3
    reff, meff = r1 * r2 / (r1 + r2), m1 * m2 / (m1 + m2)
    a = math.sqrt(reff * d)
    fh = 4.0 / 3.0 * Y * a * d
    load = fh
    if model == "thornton":  # the first loading: the largest overlap is this one
        dy = reff * (math.pi * P_Y / (2 * Y)) ** 2
        if d > dy:
            fh = 4.0 / 3.0 * Y * math.sqrt(reff * dy) * dy + math.pi * P_Y * reff * (d - dy)
            load = fh
    elif model == "jkr":
        fh, a, load = jkr(reff, d)
    sn, st = 2 * Y * a, 8 * GS * a
    cn = -2 * math.sqrt(5 / 6) * BETA * math.sqrt(sn * meff)
    ct = -2 * math.sqrt(5 / 6) * BETA * math.sqrt(st * meff)
    u = add(sub(v1, v2), cross(add(mul(w1, r1), mul(w2, r2)), n))
    vn = dot(u, n)
    vt = sub(u, mul(n, vn))
    ft = mul(vt, -ct)
    sliding = norm(ft) > MU * load
    if sliding:
        ft = mul(ft, MU * load / norm(ft))
    f1 = add(add(mul(n, -fh), mul(n, -cn * vn)), ft)
    def roll(w, r):
        return [0.0, 0.0, 0.0] if norm(w) == 0 else mul(w, -MU_R * load * r / norm(w))
    if model == "relative":
        ra = roll(sub(w1, w2), reff)
        rb = mul(ra, -1.0)
    elif model == "epsd":  # no spring yet: the dashpot alone, capped at mu_r R* F_n
        wr = sub(w1, w2)
        wroll = sub(wr, mul(n, dot(wr, n)))
        i1, i2 = 0.4 * m1 * r1 * r1, 0.4 * m2 * r2 * r2
        j1, j2 = i1 + m1 * r1 * r1, i2 + m2 * r2 * r2
        ir = j1 * j2 / (j1 + j2)
        kr = 2.25 * (load / d) * MU_R * MU_R * reff * reff
        ra = mul(wroll, -ETA_R * 2 * math.sqrt(ir * kr))
        cap = MU_R * reff * load
        if norm(ra) > cap:
            ra = mul(ra, cap / norm(ra))
        rb = mul(ra, -1.0)
    else:
        ra, rb = roll(w1, r1), roll(w2, r2)
    t1 = add(cross(mul(n, r1), ft), ra)
    t2 = add(cross(mul(n, r2), ft), rb)
    return f1, t1, t2, sliding

R = 4.75e-3
s2 = math.sqrt(0.5)
cases = [
    # name, r1, r2, p2, v1, w1, v2, w2, expect sliding
    # Balls that feel a tangential force spin from the start: the own rolling torque is
    # -mu_r F_n R w/|w| at any w != 0, so a ball starting at rest would feel it from the
    # step's second force evaluation on.
    ("normal", R, R, [2 * R - 1e-5, 0, 0], [0.5, 0, 0], [0, 0, 0], [-0.5, 0, 0], [0, 0, 0], False),
    ("oblique", R, 3e-3, mul([s2, 0, s2], R + 3e-3 - 2e-5), [0.2, 0.0, 0.05], [0, 30.0, 0], [0, 0, 0], [4.0, 0, 0], False),
    ("sliding", R, R, [0, 2 * R - 5e-6, 0], [2.0, 0.1, 0.0], [0, 0, 15.0], [0, 0, 0], [0, 0, 15.0], True),
    ("rolling", R, R, [2 * R - 1e-5, 0, 0], [0, 0, 0], [0, 0, 10.0], [0, 0, 0], [0, 0, -10.0], False),
    ("twisting", R, 4e-3, [0, 0, R + 4e-3 - 1e-5], [0, 0, 0.1], [0, 0, 20.0], [0, 0, 0], [0, 0, 5.0], False),
    ("relative:rolling", R, R, [2 * R - 1e-5, 0, 0], [0, 0, 0], [0, 0, 10.0], [0, 0, 0], [0, 0, -10.0], False),
    ("relative:twisting", R, 4e-3, [0, 0, R + 4e-3 - 1e-5], [0, 0, 0.1], [0, 0, 20.0], [0, 0, 0], [0, 0, 5.0], False),
    ("epsd:rolling", R, R, [2 * R - 1e-5, 0, 0], [0, 0, 0], [0, 0, 10.0], [0, 0, 0], [0, 0, -10.0], False),
    ("epsd:slow_rolling", R, R, [2 * R - 1e-5, 0, 0], [0, 0, 0], [0, 1e-3, 2e-3], [0, 0, 0], [0, 0, -1e-3], False),
    ("thornton:normal", R, R, [2 * R - 1e-5, 0, 0], [0.5, 0, 0], [0, 0, 0], [-0.5, 0, 0], [0, 0, 0], False),
    ("thornton:oblique", R, 3e-3, mul([s2, 0, s2], R + 3e-3 - 2e-5), [0.2, 0.0, 0.05], [0, 30.0, 0], [0, 0, 0], [4.0, 0, 0], False),
    ("jkr:light", R, R, [2 * R - 1e-8, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], False),
    ("jkr:normal", R, R, [2 * R - 1e-5, 0, 0], [0.5, 0, 0], [0, 0, 0], [-0.5, 0, 0], [0, 0, 0], False),
]
print("# Two-ball contact forces in closed form (docs/science.md section 3), no tangential history, steel balls.")
print("# Generated by two_ball_forces.py (closed form); ball 1 at the origin; SI units; torques on balls 1 and 2.")
print("name,r1_m,r2_m,x2_m,y2_m,z2_m,v1x,v1y,v1z,w1x,w1y,w1z,v2x,v2y,v2z,w2x,w2y,w2z,"
      "f1x_N,f1y_N,f1z_N,t1x_Nm,t1y_Nm,t1z_Nm,t2x_Nm,t2y_Nm,t2z_Nm,rel_tol")
for name, r1, r2, p2, v1, w1, v2, w2, want_sliding in cases:
    f1, t1, t2, sliding = law(r1, r2, p2, v1, w1, v2, w2, name.split(":")[0] if ":" in name else "own")
    assert sliding == want_sliding, name
    vals = [r1, r2] + p2 + v1 + w1 + v2 + w2 + f1 + t1 + t2 + [1e-6]
    print(name + "," + ",".join("%.17g" % x for x in vals))
