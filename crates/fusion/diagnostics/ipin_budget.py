"""Error budget of the IPIN closed loop over the 4 cv folds (docs/results.md, `### An
error budget of the IPIN folds (session 18, branch ipin18)`).

python3 ipin_budget.py TAG   reads $DISC_DIR/TAG_wd_ipin{1..4}.track.csv (`walk_diag`) and
$DISC_DIR/TAG_ipin{1..4}.csv (`disc_diag`, for the fix times: accepted or voted), as
`tail_run.sh` / `disc_run.sh` write them; logs in $IPIN_DIR.

Every scored landmark (a walk's landmarks after its first, as `magloc eval` scores them)
gets the `mm_ins` error there, its along- / cross-track parts (the truth's direction
previous → next landmark), the walked distance since the last fix, the error right after
that fix (e0) and the growth since it split into heading and step-length parts (as
drift.py), the filter's track-direction error over the last 3 m walked, and a class:

  start      no fix yet since the walk's start
  stand      the walk's turn-around stand lies between the last fix and the landmark
             (the stand's own two landmarks: `stand_in` is the first, scored before the
             turn; a landmark counts as `stand` from the second on)
  tail       after the walk's last fix, > 10 m since it (not `stand`)
  gap        > 10 m since the last fix, with a later fix to come (a rejection stretch)
  reacq      <= 10 m after a fix that ended a gap of > 15 m without one
  track      <= 10 m after a fix in a chain

Printed: per class the landmarks, mean / p75 error, the share above 1.2 m and above the
pooled p75, the excess over 1.2 m (sum of max(e - 1.2, 0)), the pooled p75 with that
class's landmarks left out and with them capped at 1.2 m; per walk the same excess; the
along / cross RMS; the heading / scale parts. BUDGET_ROWS=1 lists every landmark.
"""
import bisect
import csv
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ipin_common import landmarks, tracks, Track, stand_index, p75, truth_distance_m  # noqa: E402

GOAL = 1.2


def ang(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def walk(rows, fixes, posi, fold, log):
    t = Track(rows, posi)
    ts = t.t
    lm = [app + t.offset_s for app, _ in posi]
    ks = stand_index(posi)
    stand_t = lm[ks + 1] if ks is not None else None
    fixes = sorted(fixes)
    cum = truth_distance_m(rows)

    def idx(tt):
        return min(bisect.bisect_left(ts, tt), len(rows) - 1)

    def pos(i):
        r = rows[i]
        return (float(r["x"]), float(r["y"])), (float(r["tx"]), float(r["ty"]))

    out = []
    for k in range(1, len(lm)):
        tt = lm[k]
        i = idx(tt)
        p, q = pos(i)
        e = (p[0] - q[0], p[1] - q[1])
        a = lm[k - 1]
        n = lm[min(k + 1, len(lm) - 1)]
        qa, qn = pos(idx(a))[1], pos(idx(n))[1]
        u = (qn[0] - qa[0], qn[1] - qa[1])
        lu = math.hypot(*u)
        u = (u[0] / lu, u[1] / lu) if lu > 1e-6 else (1.0, 0.0)
        along = e[0] * u[0] + e[1] * u[1]
        cross = -e[0] * u[1] + e[1] * u[0]
        j = bisect.bisect_right(fixes, tt)
        lastfix = fixes[j - 1] if j > 0 else None
        nextfix = fixes[j] if j < len(fixes) else None
        since = cum[i] - cum[idx(lastfix)] if lastfix is not None else cum[i]
        # gap before the last fix: walked from the fix before it
        gap_before = None
        if lastfix is not None:
            prev = fixes[j - 2] if j > 1 else None
            gap_before = cum[idx(lastfix)] - (cum[idx(prev)] if prev is not None else 0.0)
        if lastfix is None:
            cls = "start"
        elif stand_t is not None and lastfix < stand_t - 0.5 and tt >= stand_t - 0.5:
            cls = "stand"
        elif since > 10.0 and nextfix is None:
            cls = "tail"
        elif since > 10.0:
            cls = "gap"
        elif gap_before is not None and gap_before > 15.0:
            cls = "reacq"
        else:
            cls = "track"
        # error right after the last fix (or the start) and the growth since
        t0 = lastfix if lastfix is not None else lm[0]
        p0, q0 = pos(idx(t0 + 0.05))
        e0 = (p0[0] - q0[0], p0[1] - q0[1])
        g = (e[0] - e0[0], e[1] - e0[1])
        # filter's track direction error over the last 3 m walked
        i3 = bisect.bisect_left(cum, cum[i] - 3.0)
        hd = float("nan")
        if cum[i] - cum[i3] > 2.0:
            pa, qa3 = pos(i3)
            dp = (p[0] - pa[0], p[1] - pa[1])
            dq = (q[0] - qa3[0], q[1] - qa3[1])
            if math.hypot(*dp) > 0.5:
                hd = math.degrees(ang(math.atan2(dp[1], dp[0]) - math.atan2(dq[1], dq[0])))
        # heading / scale parts of the growth: landmark chords since t0 with no fix between
        gs = gh = (0.0, 0.0)
        for m in range(1, k + 1):
            ta, tb = lm[m - 1], lm[m]
            if tb <= t0:
                continue
            ta = max(ta, t0)
            pa, qa2 = pos(idx(ta))
            pb, qb = pos(idx(tb))
            dt = (qb[0] - qa2[0], qb[1] - qa2[1])
            de = (pb[0] - pa[0], pb[1] - pa[1])
            lt, le = math.hypot(*dt), math.hypot(*de)
            if lt < 0.3 or le < 1e-6:
                gh = (gh[0] + de[0] - dt[0], gh[1] + de[1] - dt[1])
                continue
            gs = (gs[0] + dt[0] * le / lt - dt[0], gs[1] + dt[1] * le / lt - dt[1])
            gh = (gh[0] + de[0] * lt / le - dt[0], gh[1] + de[1] * lt / le - dt[1])
        out.append(dict(
            fold=fold, log=log, k=k, e=math.hypot(*e), along=along, cross=cross,
            cls=cls, since=since, e0=math.hypot(*e0), g=math.hypot(*g),
            gs=math.hypot(*gs), gh=math.hypot(*gh), hd=hd,
            ins=float(rows[i]["ins_err"]), stand_in=(ks is not None and k == ks),
            # counterfactual errors: without the scale part / the heading part of the
            # growth since the fix, without the fix's own error e0 (= the growth alone),
            # without the along-track / cross-track component
            e_noscale=math.hypot(e[0] - gs[0], e[1] - gs[1]),
            e_nohead=math.hypot(e[0] - gh[0], e[1] - gh[1]),
            e_noe0=math.hypot(*g), e_noalong=abs(cross), e_nocross=abs(along)))
    return out


def summary(name, rs, allv, p):
    v = [r["e"] for r in rs]
    if not v:
        return
    rest = [r["e"] for r in allv if r not in rs]
    capped = rest + [min(x, GOAL) for x in v]
    exc = sum(max(x - GOAL, 0) for x in v)
    tot = sum(max(r["e"] - GOAL, 0) for r in allv)
    ra = math.sqrt(sum(r["along"] ** 2 for r in rs) / len(rs))
    rc = math.sqrt(sum(r["cross"] ** 2 for r in rs) / len(rs))
    print(f"| {name} | {len(v)} | {sum(v) / len(v):.2f} / {p75(v):.2f} | "
          f"{sum(x > GOAL for x in v)} / {sum(x > p for x in v)} | {exc:.1f} ({100 * exc / tot:.0f} %) | "
          f"{p75(rest):.2f} / {p75(capped):.2f} | {ra:.2f} / {rc:.2f} | "
          f"{sum(r['e0'] for r in rs) / len(v):.2f} | {sum(r['gh'] for r in rs) / len(v):.2f} / "
          f"{sum(r['gs'] for r in rs) / len(v):.2f} |")


def main():
    tag = sys.argv[1]
    d = os.environ.get("DISC_DIR", "/tmp/disc")
    allv = []
    for r in range(1, 5):
        tr = tracks(f"{d}/{tag}_wd_ipin{r}.track.csv")
        fx = {}
        for e in csv.DictReader(open(f"{d}/{tag}_ipin{r}.csv")):
            if e["accepted"] == "1" or e["voted"] == "1":
                fx.setdefault(e["log"], []).append(float(e["t_s"]))
        for log, rows in tr.items():
            allv += walk(rows, fx.get(log, []), landmarks(log), r, log)
    v = [x["e"] for x in allv]
    p = p75(v)
    fp = [p75([x["e"] for x in allv if x["fold"] == r]) for r in range(1, 5)]
    print(f"mean of the folds' p75 (cv's figure): {sum(fp) / 4:.2f}")
    print(f"{len(v)} landmarks, mean {sum(v) / len(v):.2f}, p75 {p:.2f} m; "
          f"> {GOAL} m: {sum(x > GOAL for x in v)}; excess over {GOAL} m "
          f"{sum(max(x - GOAL, 0) for x in v):.1f} m")
    for r in range(1, 5):
        w = [x["e"] for x in allv if x["fold"] == r]
        print(f"  fold rep {r}: mean {sum(w) / len(w):.2f} p75 {p75(w):.2f} (n {len(w)})")
    print()
    print("Counterfactuals (each landmark's error with one part removed; cv's p75 is the mean of the folds' p75):")
    print("| error | mean | pooled p75 | mean of fold p75 | > 1.2 m |")
    print("|---|---|---|---|---|")
    for key, name in [("e", "as is"), ("e_noscale", "without the step-length (scale) part of the growth since the fix"),
                      ("e_nohead", "without the heading part of the growth since the fix"),
                      ("e_noe0", "without the error left right after the fix (e0)"),
                      ("e_noalong", "cross-track only"), ("e_nocross", "along-track only")]:
        w = [x[key] for x in allv]
        fp = [p75([x[key] for x in allv if x["fold"] == r]) for r in range(1, 5)]
        print(f"| {name} | {sum(w) / len(w):.2f} | {p75(w):.2f} | {sum(fp) / 4:.2f} | {sum(y > GOAL for y in w)} |")
    for c in ["start", "stand", "track", "gap"]:
        for key, name in [("e_noscale", "no scale part"), ("e_nohead", "no heading part")]:
            w = [x[key] if x["cls"] == c else x["e"] for x in allv]
            fp = [p75([(x[key] if x["cls"] == c else x["e"]) for x in allv if x["fold"] == r]) for r in range(1, 5)]
            print(f"| {c} only, {name} | {sum(w) / len(w):.2f} | {p75(w):.2f} | {sum(fp) / 4:.2f} | {sum(y > GOAL for y in w)} |")
    print()
    print("| class | n | mean / p75 | > 1.2 / > p75 | excess over 1.2 m (share) | pooled p75 without / capped | RMS along / cross | e0 after fix | growth heading / scale part |")
    print("|---|---|---|---|---|---|---|---|---|")
    for c in ["start", "track", "reacq", "gap", "stand", "tail"]:
        summary(c, [x for x in allv if x["cls"] == c], allv, p)
    summary("all", allv, allv, p)
    print()
    print("stand landmarks by order after the stand (no fix since the stand):")
    for c in ["stand"]:
        rs = [x for x in allv if x["cls"] == c]
        hd = [abs(x["hd"]) for x in rs if not math.isnan(x["hd"])]
        hd2 = [abs(x["hd"]) for x in allv if x["cls"] == "track" and not math.isnan(x["hd"])]
        print(f"  |track-direction error| over the last 3 m: stand {sum(hd) / len(hd):.1f} deg, track {sum(hd2) / len(hd2):.1f} deg")
    print()
    print("| walk | landmarks | mean | > 1.2 | excess over 1.2 m by class |")
    print("|---|---|---|---|---|")
    walks = {}
    for x in allv:
        walks.setdefault((x["fold"], x["log"]), []).append(x)
    tot = sum(max(x["e"] - GOAL, 0) for x in allv)
    for (f, log), rs in sorted(walks.items(), key=lambda kv: -sum(max(x["e"] - GOAL, 0) for x in kv[1])):
        exc = {}
        for x in rs:
            exc[x["cls"]] = exc.get(x["cls"], 0) + max(x["e"] - GOAL, 0)
        s = ", ".join(f"{c} {v:.1f}" for c, v in sorted(exc.items(), key=lambda kv: -kv[1]) if v > 0.05)
        print(f"| rep {f} {log[20:27]} | {len(rs)} | {sum(x['e'] for x in rs) / len(rs):.2f} | "
              f"{sum(x['e'] > GOAL for x in rs)} | {sum(max(x['e'] - GOAL, 0) for x in rs):.1f} "
              f"({100 * sum(max(x['e'] - GOAL, 0) for x in rs) / tot:.0f} %): {s} |")
    if os.environ.get("BUDGET_ROWS"):
        print()
        print("fold log k class e along cross since e0 g heading_part scale_part hd_deg ins")
        for x in allv:
            print(f"{x['fold']} {x['log'][20:27]} {x['k']:2d} {x['cls'] + ('*' if x['stand_in'] else ''):6s} "
                  f"{x['e']:5.2f} {x['along']:+5.2f} {x['cross']:+5.2f} {x['since']:5.1f} {x['e0']:4.2f} "
                  f"{x['g']:4.2f} {x['gh']:4.2f} {x['gs']:4.2f} {x['hd']:+6.1f} {x['ins']:5.2f}")


if __name__ == "__main__":
    main()
