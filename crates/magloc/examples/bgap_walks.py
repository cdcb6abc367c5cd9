#!/usr/bin/env python3
"""Per-walk MM/INS - PF RMS in the first 60 s and after, on `bgap_diag` outputs, and
the per-walk gap against the walker's gait (`extra-manifest.json` of
`cargo xtask fixtures --extra-tests`).

usage: bgap_walks.py OUT MANIFEST   (OUT as given to the bgap_diag example)
"""
import csv
import json
import math
import statistics as st
import sys
from collections import defaultdict

out, manifest = sys.argv[1], sys.argv[2]
walks = defaultdict(list)
for r in csv.DictReader(open(out + ".track.csv")):
    t, tx, ty, mx, my, px, py = (float(r[k]) for k in ("t_s", "tx", "ty", "mx", "my", "px", "py"))
    walks[r["log"]].append((t, math.hypot(mx - tx, my - ty), math.hypot(px - tx, py - ty)))
gait = {g["file"].split("/")[-1]: g["gait"] for g in json.load(open(manifest)).get("gaits", [])}
rms = lambda x: math.sqrt(sum(v * v for v in x) / len(x))
rows = []
for w, pts in sorted(walks.items()):
    t0 = pts[0][0]
    early = [p for p in pts if p[0] - t0 < 60]
    late = [p for p in pts if p[0] - t0 >= 60]
    d = [rms([p[1] for p in s]) - rms([p[2] for p in s]) for s in (pts, early, late)]
    g = gait.get(w, {})
    rows.append((w, *d, g))
print(f"{out}: per-walk RMS MM/INS - PF (PF seed of the run)")
for i, lab in ((1, "all"), (2, "first 60 s"), (3, "after 60 s")):
    x = [r[i] for r in rows]
    print(f"{lab}: mean {st.mean(x):+.3f} ± {st.stdev(x) / math.sqrt(len(x)):.3f} (SE), PF better on {sum(v > 0 for v in x)} of {len(x)}")
if gait:
    default_bounce = 0.04
    feats = {
        "speed_m_s": lambda g: g["speed_m_s"],
        "bounce (step-length K mismatch)": lambda g: g["bounce_m"],
        "|yaw offset| deg": lambda g: abs(math.degrees(g["yaw_offset_rad"])),
        "yaw offset period s": lambda g: g["yaw_offset_period_s"],
        "pitch deg": lambda g: math.degrees(g["base_pitch_rad"]),
    }
    for name, f in feats.items():
        x = [f(r[4]) for r in rows]
        for i, lab in ((1, "Δ all"), (3, "Δ after 60 s")):
            y = [r[i] for r in rows]
            print(f"corr({name}, {lab}) = {st.correlation(x, y):+.2f}")
