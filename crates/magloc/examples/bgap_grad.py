#!/usr/bin/env python3
"""Direction of the field's detail in a synthetic building: RMS of the east (x) and north
(y) derivatives of |B|, m_h and m_v at phone height (1.2 m), from the committed field
model (`field.json.gz`: dipoles and rods, the formula of `building.json`), at random
points of the floor plate at least 1 m from its edges and 0.9 m from every column (a
vertical rod; walls not excluded); RMS and median of the absolute derivative. The direction with the weaker derivatives is the one a match (or a particle
filter) observes less.

usage: bgap_grad.py FIXTURES BUILDING [POINTS]
"""
import gzip
import json
import math
import random
import sys

fix, b = sys.argv[1], sys.argv[2]
n = int(sys.argv[3]) if len(sys.argv) > 3 else 300
field = json.load(gzip.open(f"{fix}/{b}/field.json.gz", "rt"))
bj = json.load(open(f"{fix}/{b}/building.json"))
earth = bj["earth_field_enu_ut"]
dip = [(d["pos_m"], d["moment_am2"]) for d in field["dipoles"]]
rods = [(r["from_m"], r["to_m"], r["moment_per_m_a"]) for r in field["rods"]]


def B(p):
    out = list(earth)
    for s, m in dip:
        r = [p[i] - s[i] for i in range(3)]
        r2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2]
        if r2 < 1e-6:
            continue
        rn = math.sqrt(r2)
        mr = m[0] * r[0] + m[1] * r[1] + m[2] * r[2]
        for i in range(3):
            out[i] += 0.1 * (3 * mr * r[i] / rn ** 5 - m[i] / rn ** 3)
    for a, c, q in rods:
        for s, sign in ((c, 1.0), (a, -1.0)):
            r = [p[i] - s[i] for i in range(3)]
            rn = math.sqrt(r[0] ** 2 + r[1] ** 2 + r[2] ** 2)
            for i in range(3):
                out[i] += sign * 0.1 * q * r[i] / rn ** 3
    return out


def chans(v):
    h = math.hypot(v[0], v[1])
    return [math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2), h, abs(v[2])]


ext = bj["extent"]
rng = random.Random(1)
cols = [a[:2] for a, c, q in rods if abs(a[0] - c[0]) < 1e-6 and abs(a[1] - c[1]) < 1e-6]
sx, sy = [[], [], []], [[], [], []]
d = 0.05
k = 0
while k < n:
    x = rng.uniform(ext["min_m"][0] + 1, ext["max_m"][0] - 1)
    y = rng.uniform(ext["min_m"][1] + 1, ext["max_m"][1] - 1)
    if any(math.hypot(x - c[0], y - c[1]) < 0.9 for c in cols):
        continue
    k += 1
    cx = [(a - c) / (2 * d) for a, c in zip(chans(B([x + d, y, 1.2])), chans(B([x - d, y, 1.2])))]
    cy = [(a - c) / (2 * d) for a, c in zip(chans(B([x, y + d, 1.2])), chans(B([x, y - d, 1.2])))]
    for i in range(3):
        sx[i].append(abs(cx[i]))
        sy[i].append(abs(cy[i]))
rms = lambda v: math.sqrt(sum(x * x for x in v) / len(v))
med = lambda v: sorted(v)[len(v) // 2]
print(f"{b}: {n} points, {len(cols)} columns; d/dx (east) / d/dy (north) uT/m, RMS (median |.|): " + ", ".join(
    f"{name} {rms(sx[i]):.2f} / {rms(sy[i]):.2f} ({med(sx[i]):.2f} / {med(sy[i]):.2f})" for i, name in enumerate(["|B|", "m_h", "m_v"])))
