#!/usr/bin/env python3
"""Where MM/INS's start error comes from, on a `bgap_diag` output (standard library only).

usage: start_diag.py OUT   (OUT as given to the bgap_diag example: reads OUT.track.csv
and OUT.events.csv)

1. per walk, the first 60 s split at the first accepted closed-loop fix: MM/INS and PF
   RMS before / after it, after 60 s, and the MM/INS (= INS) error at the first fix;
2. the mean-square gap MS(MM/INS) - MS(PF) split by time (first 60 s / later) and by
   MM/INS error (> 1 m or not); accepted fixes > 1 m off and refused fixes < 0.8 m off
   while the prediction was > 1.2 m off, per minute;
3. the same gap split by "the truth stood still (< 5 cm in 0.5 s) within the last 5 s",
   and how far the INS and the MM/INS output move during the stands.

Used in `docs/results.md`, `### The start's gap to the PF on building A`.
"""
import csv
import math
import sys
from collections import defaultdict

OUT = sys.argv[1]
W = defaultdict(list)
for r in csv.DictReader(open(OUT + ".track.csv")):
    W[r["log"]].append([float(r[k]) for k in ("t_s", "tx", "ty", "mx", "my", "px", "py", "ix", "iy")])
EV = defaultdict(list)
for r in csv.DictReader(open(OUT + ".events.csv")):
    EV[r["log"]].append((float(r["t_s"]), r["accepted"] == "1",
                         math.hypot(float(r["x"]) - float(r["tx"]), float(r["y"]) - float(r["ty"])),
                         math.hypot(float(r["px"]) - float(r["tx"]), float(r["py"]) - float(r["ty"]))))
N = sum(len(v) for v in W.values())


def ms(v):
    return sum(x * x for x in v) / len(v) if v else float("nan")


def errs(r):
    return math.hypot(r[3] - r[1], r[4] - r[2]), math.hypot(r[5] - r[1], r[6] - r[2])


print("## 1. per walk (t from the walk's first truth instant)")
print("walk t_fix1_s refused_before | MM PF before fix1 | MM PF fix1..60s | MM PF after 60s | err@fix1_m")
pooled = [[[], []], [[], []], [[], []]]
for log, rows in sorted(W.items()):
    t0 = rows[0][0]
    acc = [t for t, a, _, _ in EV[log] if a]
    tf = acc[0] if acc else 1e9
    nrej = sum(1 for t, a, _, _ in EV[log] if not a and t < tf)
    seg = [[r for r in rows if r[0] < min(tf, t0 + 60)],
           [r for r in rows if tf <= r[0] < t0 + 60],
           [r for r in rows if r[0] >= t0 + 60]]
    cols = " | ".join("%.3f %.3f" % (math.sqrt(ms([errs(r)[0] for r in s])), math.sqrt(ms([errs(r)[1] for r in s]))) for s in seg)
    for p, sg in zip(pooled, seg):
        p[0] += [errs(r)[0] for r in sg]
        p[1] += [errs(r)[1] for r in sg]
    k = max(i for i, r in enumerate(rows) if r[0] < tf)
    print("%s %5.1f %2d | %s | %.2f" % (log[5:8], tf - t0, nrej, cols, errs(rows[k])[0]))

for name, (m, q) in zip(("before fix1", "fix1..60 s", "after 60 s"), pooled):
    print("  pooled %-11s time %.3f MM/INS %.3f PF %.3f gap %+.4f m^2"
          % (name, len(m) / N, math.sqrt(ms(m)), math.sqrt(ms(q)), (sum(x * x for x in m) - sum(x * x for x in q)) / N))
print("## 2. gap by time and MM/INS error (m^2, share of all instants)")
gap = defaultdict(float)
cnt = defaultdict(int)
bad = defaultdict(int)
ref = defaultdict(int)
dur = defaultdict(float)
for log, rows in W.items():
    t0 = rows[0][0]
    for r in rows:
        me, pe = errs(r)
        key = ("first 60 s" if r[0] < t0 + 60 else "later") + (", MM/INS > 1 m" if me > 1 else ", MM/INS <= 1 m")
        gap[key] += me * me - pe * pe
        cnt[key] += 1
    for t, a, me, pe in EV[log]:
        k = "first 60 s" if t < t0 + 60 else "later"
        bad[k] += a and me > 1
        ref[k] += (not a) and me < 0.8 and pe > 1.2
    dur["first 60 s"] += min(60, rows[-1][0] - t0)
    dur["later"] += max(0, rows[-1][0] - t0 - 60)
for k in sorted(gap):
    print("  %-28s time %.3f gap %+.4f" % (k, cnt[k] / N, gap[k] / N))
for k in ("first 60 s", "later"):
    print("  %s: accepted fixes > 1 m off %d (%.2f/min); refused good fixes %d (%.2f/min)"
          % (k, bad[k], bad[k] / dur[k] * 60, ref[k], ref[k] / dur[k] * 60))

print("## 3. gap by stands (m^2, share of all instants)")
gap.clear()
cnt.clear()
stands = defaultdict(list)
for log, rows in W.items():
    t0 = rows[0][0]
    last = -1e9
    for k, r in enumerate(rows):
        if k >= 5 and r[0] - t0 > 1 and math.hypot(r[1] - rows[k - 5][1], r[2] - rows[k - 5][2]) < 0.05:
            last = r[0]
        me, pe = errs(r)
        key = ("first 60 s" if r[0] < t0 + 60 else "later") + (", stood <= 5 s ago" if r[0] - last < 5 else ", walking")
        gap[key] += me * me - pe * pe
        cnt[key] += 1
    k = 0
    while k < len(rows) - 10:
        still = all(math.hypot(rows[j][1] - rows[k][1], rows[j][2] - rows[k][2]) < 0.05 for j in range(k, k + 10))
        if still and rows[k][0] - t0 > 1:
            j = k
            while j < len(rows) - 1 and math.hypot(rows[j + 1][1] - rows[k][1], rows[j + 1][2] - rows[k][2]) < 0.05:
                j += 1
            stands["first 60 s" if rows[k][0] < t0 + 60 else "later"].append(
                (rows[j][0] - rows[k][0], math.hypot(rows[j][7] - rows[k][7], rows[j][8] - rows[k][8]),
                 math.hypot(rows[j][3] - rows[k][3], rows[j][4] - rows[k][4])))
            k = j + 1
        else:
            k += 1
for k in sorted(gap):
    print("  %-28s time %.3f gap %+.4f" % (k, cnt[k] / N, gap[k] / N))
for k in ("first 60 s", "later"):
    s = stands[k]
    print("  %s: %d stands of %.1f s mean; INS moves %.2f m mean (max %.2f), MM/INS output %.2f (max %.2f)"
          % (k, len(s), sum(x[0] for x in s) / len(s), sum(x[1] for x in s) / len(s), max(x[1] for x in s),
             sum(x[2] for x in s) / len(s), max(x[2] for x in s)))
