"""How the IPIN closed loop drifts between accepted fixes: along-track (step length /
scale) against cross-track (heading) (docs/results.md, "IPIN drift between fixes").

python3 drift.py TAG_wd [TAG2_wd]   reads TAG_wd_ipin{1..4}.track.csv (`walk_diag` on the 4
IPIN cv folds, as `tail_run.sh` runs it) and TAG_ipin{1..4}.csv (`disc_run.sh`'s
`disc_diag` rows, for the fix times: accepted or voted); logs in $IPIN_DIR.

At every landmark after a walk's first, the error of `mm_ins` (and of the INS) is taken
at the landmark's time (as the evaluation scores it). Between consecutive landmarks with
no accepted `MmIns` fix between them ("free" intervals), the filter's displacement d_est
is compared with the truth's d_true (both chords): its length ratio (scale) and its
direction error (heading). The landmark error's growth since the last fix, Δe = e - e0
(e0: the error right after the fix, the truth interpolated there), is attributed by
re-adding the free intervals' increments with the heading error removed (d_est turned
onto d_true: the scale part) or with the length error removed (d_est scaled to |d_true|:
the heading part). Printed per fold: the landmarks by distance since the last fix (bins),
their mean |e|, mean |Δe| and the RMS of its along / cross-track components (in the
truth's direction at the landmark), the scale-only and heading-only growths, and the
free intervals' length-weighted scale and heading error (mean, SD) per walk.
With WD2 also the same landmarks of WD2 side by side (mean |e|). DRIFT_CHORDS=1 also
lists every walk's free chords in time order (length, scale, heading error, the INS's
heading error, distance since the fix; a stand shows as a chord of length 0).
"""
import bisect
import re
import csv
import math
import os
import sys

from ipin_common import landmarks, tracks, Track, wrap_deg, truth_distance_m

BINS = [0, 5, 10, 20, 30, 50, 1e9]


def load(wd, r):
    tr = tracks(f"{wd}_ipin{r}.track.csv")
    ev = {}
    # the fixes: accepted closed-loop attempts and refused-vote fixes (`disc_diag`'s
    # rows, DISC_TAG_ipinR.csv; walk_diag's events do not mark the vote's fixes)
    disc = os.environ.get("DISC", wd[:-3] if wd.endswith("_wd") else wd)
    for e in csv.DictReader(open(f"{disc}_ipin{r}.csv")):
        if e["accepted"] == "1" or e["voted"] == "1":
            ev.setdefault(e["log"], []).append(float(e["t_s"]))
    return tr, ev


def rot(v, a):
    c, s = math.cos(a), math.sin(a)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


def walk_rows(rows, fixes, posi):
    t = Track(rows, posi)
    # the start (position and heading given from the truth) counts as a fix
    fixes = sorted(fixes + [posi[0][0] + t.offset_s])
    # cumulative truth distance along the track rows
    cum = truth_distance_m(rows)

    def idx(tt):
        return min(bisect.bisect_left(t.t, tt), len(rows) - 1)

    out = []
    lm = [app + t.offset_s for app, _ in posi]
    pts = []
    for tt in lm:
        i = idx(tt)
        r = rows[i]
        pts.append(dict(
            t=tt, i=i,
            p=(float(r["x"]), float(r["y"])), q=(float(r["tx"]), float(r["ty"])),
            ins=(float(r["ix"]), float(r["iy"])), hdg=float(r["hdg_deg"])))
    # scale / heading parts of the growth since the last fix
    acc_s = acc_h = (0.0, 0.0)
    free = []
    for k in range(1, len(pts)):
        a, b = pts[k - 1], pts[k]
        j = bisect.bisect_right(fixes, b["t"])
        lastfix = fixes[j - 1] if j > 0 else None
        fix_between = lastfix is not None and lastfix >= a["t"]
        dt = (b["q"][0] - a["q"][0], b["q"][1] - a["q"][1])
        de = (b["p"][0] - a["p"][0], b["p"][1] - a["p"][1])
        di = (b["ins"][0] - a["ins"][0], b["ins"][1] - a["ins"][1])
        lt, le = math.hypot(*dt), math.hypot(*de)
        if fix_between or lastfix is None:
            acc_s = acc_h = (0.0, 0.0)
            e0 = None
            if lastfix is not None:
                f = rows[idx(lastfix + 0.05)]
                e0 = (float(f["x"]) - float(f["tx"]), float(f["y"]) - float(f["ty"]))
                d0 = cum[idx(lastfix + 0.05)]
        if not fix_between and lastfix is not None and lt > 0.5 and le > 1e-6:
            dth = math.atan2(de[1], de[0]) - math.atan2(dt[1], dt[0])
            dth = (dth + math.pi) % (2 * math.pi) - math.pi
            dthi = math.atan2(di[1], di[0]) - math.atan2(dt[1], dt[0])
            dthi = (dthi + math.pi) % (2 * math.pi) - math.pi
            # scale part: the estimate turned onto the truth's direction
            es = (dt[0] * le / lt - dt[0], dt[1] * le / lt - dt[1])
            # heading part: the estimate's direction at the truth's length
            eh = (de[0] * lt / le - dt[0], de[1] * lt / le - dt[1])
            acc_s = (acc_s[0] + es[0], acc_s[1] + es[1])
            acc_h = (acc_h[0] + eh[0], acc_h[1] + eh[1])
            free.append((lt, le / lt, math.degrees(dth), math.degrees(dthi),
                         math.hypot(*di) / lt, cum[b["i"]] - d0))
        elif not fix_between and lastfix is not None:
            free.append((lt, float("nan"), float("nan"), float("nan"), float("nan"),
                         cum[b["i"]] - d0))
        if lastfix is None:
            continue
        e = (b["p"][0] - b["q"][0], b["p"][1] - b["q"][1])
        ei = (b["ins"][0] - b["q"][0], b["ins"][1] - b["q"][1])
        # truth direction at the landmark: previous to next landmark
        n = pts[min(k + 1, len(pts) - 1)]
        u = (n["q"][0] - a["q"][0], n["q"][1] - a["q"][1])
        lu = math.hypot(*u)
        u = (u[0] / lu, u[1] / lu) if lu > 1e-6 else (1.0, 0.0)
        dlt = cum[b["i"]] - d0 if e0 is not None else float("nan")
        g = (e[0] - e0[0], e[1] - e0[1]) if e0 is not None else (float("nan"),) * 2
        out.append(dict(
            d=dlt, e=math.hypot(*e), ei=math.hypot(*ei), g=math.hypot(*g),
            ga=g[0] * u[0] + g[1] * u[1], gc=-g[0] * u[1] + g[1] * u[0],
            gs=math.hypot(*acc_s), gh=math.hypot(*acc_h), t=b["t"]))
    return out, free


def main():
    wds = sys.argv[1:]
    allrows = {w: [] for w in wds}
    walks = []
    for r in (1, 2, 3, 4):
        for w in wds:
            tr, ev = load(w, r)
            for log, rows in sorted(tr.items()):
                posi = landmarks(log)
                o, free = walk_rows(rows, ev.get(log, []), posi)
                for x in o:
                    x["fold"] = r
                    x["log"] = log
                allrows[w] += o
                if w == wds[0]:
                    walks.append((r, log, free, o))
    base = allrows[wds[0]]
    print(f"landmarks scored after a walk's first fix: {len(base)}")
    hdr = "bin m      n  |e|   |Δe|  rms along rms cross  |scale part| |heading part|  INS |e|"
    if len(wds) > 1:
        hdr += "  " + "  ".join(f"|e| {w.split('/')[-1]}" for w in wds[1:])
    for fold in (None, 1, 2, 3, 4):
        print(f"\n== fold {fold or 'all'} ==\n{hdr}")
        for lo, hi in zip(BINS, BINS[1:]):
            sel = [i for i, x in enumerate(base) if lo <= x["d"] < hi and (fold is None or x["fold"] == fold)]
            if not sel:
                continue
            xs = [base[i] for i in sel]
            n = len(xs)
            m = lambda k: sum(x[k] for x in xs) / n
            rm = lambda k: math.sqrt(sum(x[k] ** 2 for x in xs) / n)
            line = (f"{lo:3.0f}-{hi if hi < 1e8 else 999:<4.0f} {n:4d} {m('e'):5.2f} {m('g'):5.2f}  "
                    f"{rm('ga'):8.2f} {rm('gc'):9.2f}  {m('gs'):10.2f} {m('gh'):13.2f}  {m('ei'):7.2f}")
            for w in wds[1:]:
                # same walk and landmark time
                idx = {(x["log"], round(x["t"], 2)): x for x in allrows[w]}
                v = [idx[(x["log"], round(x["t"], 2))]["e"] for x in xs if (x["log"], round(x["t"], 2)) in idx]
                line += f"  {sum(v) / max(len(v), 1):6.2f}"
            print(line)
    if os.environ.get("DRIFT_CHORDS"):
        for r, log, free, o in walks:
            print(f"rep{r} {log}")
            for f in free:
                print("   len %.1f scale %.3f hdg %+.1f ins %+.1f dist %.1f" % (f[0], f[1], f[2], f[3], f[5]))
    print("\nfree intervals by distance since the last fix (at the interval's end):"
          " n, length m, length-weighted scale, heading err mean / RMS deg; INS heading err mean")
    fr = [f for _, _, free, _ in walks for f in free if not math.isnan(f[1])]
    for lo, hi in zip(BINS, BINS[1:]):
        xs = [f for f in fr if lo <= f[5] < hi]
        W = sum(f[0] for f in xs)
        if not xs:
            continue
        print(f"{lo:3.0f}-{hi if hi < 1e8 else 999:<4.0f} {len(xs):4d} {W:6.1f} "
              f"{sum(f[0] * f[1] for f in xs) / W:6.3f} {sum(f[0] * f[2] for f in xs) / W:+6.1f} "
              f"{math.sqrt(sum(f[0] * f[2] ** 2 for f in xs) / W):5.1f} {sum(f[0] * f[3] for f in xs) / W:+6.1f}")
    print("\nper walk: free intervals (no fix between the landmarks), length-weighted:"
          " scale (mean, SD), heading err deg (mean, SD); INS over the same intervals;"
          " landmarks after the walk's last fix: n, mean |e|")
    for r, log, free, o in walks:
        fr = [f for f in free if not math.isnan(f[1])]
        W = sum(f[0] for f in fr)
        if W == 0:
            continue
        ms = sum(f[0] * f[1] for f in fr) / W
        ss = math.sqrt(sum(f[0] * (f[1] - ms) ** 2 for f in fr) / W)
        mh = sum(f[0] * f[2] for f in fr) / W
        sh = math.sqrt(sum(f[0] * (f[2] - mh) ** 2 for f in fr) / W)
        mi = sum(f[0] * f[3] for f in fr) / W
        msi = sum(f[0] * f[4] for f in fr) / W
        tail = [x for x in o if x["d"] == x["d"]]
        name = re.search(r'Trial(\d+)', log).group(1)
        print(f"rep{r} T{name}  free {W:6.1f} m  scale {ms:5.3f} ± {ss:5.3f}  "
              f"hdg {mh:+6.1f} ± {sh:5.1f}°   INS scale {msi:5.3f} hdg {mi:+6.1f}°  "
              f"|e| {sum(x['e'] for x in tail) / max(len(tail), 1):5.2f}")


if __name__ == "__main__":
    main()
