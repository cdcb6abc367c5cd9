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

# The open-loop INS's distance scale: |INS displacement| / |truth displacement| over 2 s
# windows in which the truth moves 1.5 m or more (straight: the truth direction within
# 10 deg over the window), per walk: mean, sd within the walk, and mean over straight
# windows right after a stand or turn (first 3 s) against later ones.
track = defaultdict(list)
for r in csv.DictReader(open(out + ".track.csv")):
    track[r["log"]].append([float(r[k]) for k in ("t_s", "tx", "ty", "ix", "iy")])
print(f"\n{out}: INS distance scale over 2 s windows (truth >= 1.5 m): per walk mean, sd within the walk")
means, sds, early_late = [], [], []
for w, pts in sorted(track.items()):
    if any(math.isnan(p[3]) for p in pts):
        continue
    ratios = []
    for k in range(0, len(pts) - 20, 5):
        a, b = pts[k], pts[k + 20]
        dt = math.hypot(b[1] - a[1], b[2] - a[2])
        if dt < 1.5:
            continue
        ratios.append(math.hypot(b[3] - a[3], b[4] - a[4]) / dt)
    if len(ratios) > 2:
        means.append(st.mean(ratios))
        sds.append(st.stdev(ratios))
        print(f"  {w:32s} scale mean {st.mean(ratios):.3f}, sd {st.stdev(ratios):.3f} ({len(ratios)} windows)")
if means:
    print(f"  over walks: mean of the per-walk mean {st.mean(means):.3f}, sd across walks {st.stdev(means):.3f}; mean within-walk sd {st.mean(sds):.3f}")
    if gait:
        x = [r[4]["bounce_m"] for r in rows]
        print(f"  corr(bounce, per-walk scale) = {st.correlation(x, means):+.2f}")
        print(f"  corr(|scale - 1|, Δ all) = {st.correlation([abs(m - 1) for m in means], [r[1] for r in rows]):+.2f}; "
              f"corr(within-walk sd, Δ all) = {st.correlation(sds, [r[1] for r in rows]):+.2f}")
