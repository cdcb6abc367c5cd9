#!/usr/bin/env python3
"""Where MM/INS's gap to the PF comes from, on `bgap_diag` outputs (standard library only).

usage: [BGAP_T_MIN=S] bgap_diag.py OUT [OUT..]   (OUT as given to the bgap_diag example:
reads OUT.track.csv and OUT.events.csv; BGAP_T_MIN keeps only instants S seconds or more
after each walk's start)

Per OUT (pooled over its walks), at every truth instant (10 Hz):
- the walking direction = the truth's displacement from t-0.5 s to t+0.5 s (standing
  when under 0.3 m); errors split into along-track (+ ahead) and cross-track (+ left);
- classes: standing; turning (the truth direction changes by > 20 deg from t-1 s to
  t+1 s); after a turn (0-5 s after a turning instant); straight (the rest);
- the MM/INS distance walked (truth) since the last accepted closed-loop fix;
- per class: share of time, RMS of MM/INS and PF, and the class's share of the mean
  square gap MS(MM/INS) - MS(PF);
- the walking direction against the map's x axis (or BGAP_REF_DEG; the survey lines of
  A and B run along x, B's joists too, A's along y);
- map-frame x / y error RMS;
- accepted matches: their error at the newest point against the track's at that instant.
"""
import csv
import os
import math
import sys
from collections import defaultdict


def rms(x):
    return math.sqrt(sum(v * v for v in x) / len(x)) if x else float("nan")


def analyse(out):
    walks = defaultdict(list)
    for r in csv.DictReader(open(out + ".track.csv")):
        walks[r["log"]].append([float(r[k]) for k in ("t_s", "tx", "ty", "mx", "my", "px", "py")])
    fixes = defaultdict(list)
    match = []
    for r in csv.DictReader(open(out + ".events.csv")):
        if r["accepted"] == "1":
            fixes[r["log"]].append(float(r["t_s"]))
            e = math.hypot(float(r["x"]) - float(r["tx"]), float(r["y"]) - float(r["ty"]))
            ep = math.hypot(float(r["px"]) - float(r["tx"]), float(r["py"]) - float(r["ty"]))
            ex, ey = float(r["x"]) - float(r["tx"]), float(r["y"]) - float(r["ty"])
            match.append((e, ep, r["log"], float(r["t_s"]), ex, ey))
    rows = []  # (walk, class, dist since fix, m_along, m_cross, p_along, p_cross, m_err, p_err)
    for w, pts in walks.items():
        n = len(pts)
        t = [p[0] for p in pts]
        # cumulative truth distance
        cum = [0.0]
        for k in range(1, n):
            cum.append(cum[-1] + math.hypot(pts[k][1] - pts[k - 1][1], pts[k][2] - pts[k - 1][2]))
        fx = sorted(fixes[w])
        fi = 0
        last_fix_d = None
        dirs = [None] * n
        for k in range(n):
            a, b = max(0, k - 5), min(n - 1, k + 5)
            dx, dy = pts[b][1] - pts[a][1], pts[b][2] - pts[a][2]
            if math.hypot(dx, dy) >= 0.3:
                dirs[k] = math.atan2(dy, dx)
        turning = [False] * n
        for k in range(n):
            a, b = max(0, k - 10), min(n - 1, k + 10)
            if dirs[a] is not None and dirs[b] is not None:
                d = abs((dirs[b] - dirs[a] + math.pi) % (2 * math.pi) - math.pi)
                turning[k] = d > math.radians(20)
        last_turn = -1e9
        for k in range(n):
            while fi < len(fx) and fx[fi] <= t[k]:
                # distance at the fix time
                j = min(range(max(0, k - 20), k + 1), key=lambda j: abs(t[j] - fx[fi]))
                last_fix_d = cum[j]
                fi += 1
            ds = cum[k] - last_fix_d if last_fix_d is not None else None
            if turning[k]:
                last_turn = t[k]
            if dirs[k] is None:
                cls = "standing"
            elif turning[k]:
                cls = "turning"
            elif t[k] - last_turn <= 5.0:
                cls = "after turn (0-5 s)"
            else:
                cls = "straight"
            _, tx, ty, mx, my, px, py = pts[k]
            if dirs[k] is not None:
                ux, uy = math.cos(dirs[k]), math.sin(dirs[k])
                ma, mc = (mx - tx) * ux + (my - ty) * uy, -(mx - tx) * uy + (my - ty) * ux
                pa, pc = (px - tx) * ux + (py - ty) * uy, -(px - tx) * uy + (py - ty) * ux
            else:
                ma = mc = pa = pc = None
            rows.append((w, cls, ds, ma, mc, pa, pc, math.hypot(mx - tx, my - ty), math.hypot(px - tx, py - ty), t[k] - t[0], dirs[k],
                         mx - tx, my - ty, px - tx, py - ty))
    t_min = float(os.environ.get("BGAP_T_MIN", "0"))
    rows = [r for r in rows if r[9] >= t_min]
    N = len(rows)
    ms_gap = sum(r[7] ** 2 - r[8] ** 2 for r in rows) / N
    print(f"## {out}: {len(walks)} walks, {N} truth instants; RMS MM/INS {rms([r[7] for r in rows]):.3f}, PF {rms([r[8] for r in rows]):.3f}, MS gap {ms_gap:+.4f} m²")
    moving = [r for r in rows if r[3] is not None]
    print(f"map frame: x (east) / y (north) RMS MM/INS {rms([r[11] for r in rows]):.3f} / {rms([r[12] for r in rows]):.3f}, "
          f"PF {rms([r[13] for r in rows]):.3f} / {rms([r[14] for r in rows]):.3f}")
    print(f"moving: along-track RMS MM/INS {rms([r[3] for r in moving]):.3f} / PF {rms([r[5] for r in moving]):.3f}; "
          f"cross-track MM/INS {rms([r[4] for r in moving]):.3f} / PF {rms([r[6] for r in moving]):.3f}; "
          f"mean along MM/INS {sum(r[3] for r in moving) / len(moving):+.3f} / PF {sum(r[5] for r in moving) / len(moving):+.3f}; "
          f"mean cross MM/INS {sum(r[4] for r in moving) / len(moving):+.3f} / PF {sum(r[6] for r in moving) / len(moving):+.3f}")
    ms_parts = {
        "along": sum(r[3] ** 2 - r[5] ** 2 for r in moving) / N,
        "cross": sum(r[4] ** 2 - r[6] ** 2 for r in moving) / N,
        "standing": sum(r[7] ** 2 - r[8] ** 2 for r in rows if r[3] is None) / N,
    }
    print("share of the MS gap: " + ", ".join(f"{k} {100 * v / ms_gap:.0f} %" for k, v in ms_parts.items()))

    def table(title, key, order):
        print(f"\n| {title} | time % | MM/INS RMS | PF RMS | MM/INS along / cross | PF along / cross | share of MS gap |")
        print("|---|---|---|---|---|---|---|")
        groups = defaultdict(list)
        for r in rows:
            groups[key(r)].append(r)
        for g in order:
            rs = groups.get(g, [])
            if not rs:
                continue
            mv = [r for r in rs if r[3] is not None]
            gap = sum(r[7] ** 2 - r[8] ** 2 for r in rs) / N
            print(f"| {g} | {100 * len(rs) / N:.1f} | {rms([r[7] for r in rs]):.3f} | {rms([r[8] for r in rs]):.3f} | "
                  f"{rms([r[3] for r in mv]):.3f} / {rms([r[4] for r in mv]):.3f} | {rms([r[5] for r in mv]):.3f} / {rms([r[6] for r in mv]):.3f} | {100 * gap / ms_gap:.0f} % |")

    table("motion", lambda r: r[1], ["straight", "turning", "after turn (0-5 s)", "standing"])

    def dbin(r):
        if r[2] is None:
            return "before the first fix"
        for lo, hi in [(0, 0.5), (0.5, 1), (1, 2), (2, 5)]:
            if r[2] < hi:
                return f"{lo}-{hi} m"
        return "> 5 m"

    table("distance since the last fix", dbin, ["before the first fix", "0-0.5 m", "0.5-1 m", "1-2 m", "2-5 m", "> 5 m"])

    ref_deg = float(os.environ.get("BGAP_REF_DEG", "0"))

    def abin(r):
        if r[10] is None:
            return "standing"
        a = abs((math.degrees(r[10]) - ref_deg + 90) % 180 - 90)
        return "along x (< 30 deg)" if a < 30 else ("oblique (30-60 deg)" if a < 60 else "along y (> 60 deg)")

    table("walking direction from the x axis", abin, ["along x (< 30 deg)", "oblique (30-60 deg)", "along y (> 60 deg)", "standing"])

    def tbin(r):
        for lo, hi in ((0, 15), (15, 30), (30, 60)):
            if r[9] < hi:
                return f"{lo}-{hi} s"
        return ">= 60 s"

    table("time since the walk start", tbin, ["0-15 s", "15-30 s", "30-60 s", ">= 60 s"])
    cls_at = defaultdict(dict)
    for r in rows:
        cls_at[r[0]][round(r[9] + walks[r[0]][0][0], 1)] = (r[1], r[7], r[10], r[3], r[4])
    by = defaultdict(list)
    m_along, m_cross, t_along, t_cross = [], [], [], []
    for e, ep, w, tm, ex, ey in match:
        c = None
        for dt in (0.0, 0.1, -0.1, 0.05, -0.05):
            c = cls_at[w].get(round(tm + dt, 1))
            if c:
                break
        if c:
            by[c[0]].append((e, ep, c[1]))
            if c[2] is not None:
                ux, uy = math.cos(c[2]), math.sin(c[2])
                m_along.append(ex * ux + ey * uy)
                m_cross.append(-ex * uy + ey * ux)
                t_along.append(c[3])
                t_cross.append(c[4])
    if by:
        print("\n| accepted matches, motion at the newest point | n | match error RMS (p50) | predicted RMS | MM/INS output there RMS |")
        print("|---|---|---|---|---|")
        for g in ["straight", "turning", "after turn (0-5 s)", "standing"]:
            m = by.get(g, [])
            if m:
                med = sorted(x[0] for x in m)[len(m) // 2]
                print(f"| {g} | {len(m)} | {rms([x[0] for x in m]):.3f} ({med:.3f}) | {rms([x[1] for x in m]):.3f} | {rms([x[2] for x in m]):.3f} |")
    if m_along:
        print(f"\naccepted matches while moving: {len(m_along)}; match error along / cross RMS {rms(m_along):.3f} / {rms(m_cross):.3f}, "
              f"the MM/INS output at the same instants {rms(t_along):.3f} / {rms(t_cross):.3f}")
    if match:
        print(f"\naccepted closed-loop matches: {len(match)}; error RMS {rms([m[0] for m in match]):.3f} (median "
              f"{sorted(m[0] for m in match)[len(match) // 2]:.3f}), the predicted point's (track before the fix) {rms([m[1] for m in match]):.3f}; "
              f"match better than the prediction {100 * sum(m[0] < m[1] for m in match) / len(match):.0f} %")
    print()


for o in sys.argv[1:]:
    analyse(o)
