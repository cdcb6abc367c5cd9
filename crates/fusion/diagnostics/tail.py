"""What the IPIN walks' long stretches without an accepted closed-loop fix are made of
(docs/results.md, "The IPIN tails without a fix").

python3 tail.py TAG [WD]   reads $DISC_DIR/TAG_ipin{1..4}.csv (`disc_run.sh TAG`: one row
per closed-loop attempt with the navigator's candidate and its truth error),
WD_ipin{1..4}.track.csv (`walk_diag` on the same folds and config, default
$DISC_DIR/TAG_wd; for the truth distance walked and the landmark errors) and, when there,
$DISC_DIR/TAG_oracle_ipin{1..4}.csv (`tail_diag`; `tail_run.sh TAG` writes both); logs
in $IPIN_DIR.

Stretches: from the walk's start or an accepted fix to the next accepted fix ("inner")
or to the walk's end ("tail"); kept when the truth walks >= MIN_M (15 m) in them. Every
attempt in them is classed as
- `gated good/bad`: the matcher accepted, the EKF gate refused (candidate within / beyond
  1.5 m of the truth);
- `cover`: TooFewCoveredPoints;
- `refused good: REASON`: refused by the matcher with a candidate within 1.5 m;
- `refused mid`: 1.5-3 m off; `refused bad, filter far / near`: more than 3 m off, the
  filter more / less than 3 m off (the GN basin, or the map's own minimum elsewhere);
and the distance walked with no attempt (gaps between attempts of more than 2 m of truth)
as `no attempt: stand` (the gap holds a stand: the truth still for 5 s) or `no attempt:
other`. With TAIL_ROWS=1 also every tail's attempts in time order.
"""
import bisect
import csv
import math
import os
import sys

from ipin_common import landmarks, tracks, Track

GOOD_M = 1.5
BAD_M = 3.0
MIN_M = float(os.environ.get("TAIL_MIN_M", "15"))
GAP_M = 2.0


def attempt_class(a):
    ce, fe = float(a["cand_err"]), float(a["filt_err"])
    if a["gated"] == "1":
        return "gated good" if ce <= GOOD_M else "gated bad"
    if a["reason"] == "TooFewCoveredPoints":
        return "cover"
    if ce <= GOOD_M:
        return "refused good: " + a["reason"]
    if ce <= BAD_M:
        return "refused mid"
    return "refused bad, filter far" if fe > BAD_M else "refused bad, filter near"


def oracle_classes(a, o):
    """The `tail_diag` columns of a refused / gated attempt, as counted classes."""
    out = ["refused or gated"]
    fe = float(a["filt_err"])
    out.append("filter > 3 m off" if fe > BAD_M else "filter <= 3 m off")
    out.append("at truth: " + ("accepted" if o["truth_reason"] == "-" else "refused"))
    out.append("at truth turned: " + ("accepted" if o["truth_rot_reason"] == "-" else "refused"))
    n = int(o["wide_accepted"])
    if n == 0:
        out.append("wide: none accepted")
    else:
        good = float(o["wide_err"]) <= GOOD_M
        unique = float(o["wide_rival_ratio"]) >= 1.5
        out.append("wide: best %s, %s" % ("good" if good else "bad", "unique" if unique else "rival"))
    return out


def main(tag, wd):
    ddir = os.environ.get("DISC_DIR", "/tmp/disc")
    rows_out = os.environ.get("TAIL_ROWS") == "1"
    tot = {"inner": {}, "tail": {}}
    dist = {"inner": {}, "tail": {}}
    nstr = {"inner": 0, "tail": 0}
    lm_err = {"inner": [], "tail": [], "short": [], "after": []}
    walked = {"inner": 0.0, "tail": 0.0}
    ork = {"inner": {}, "tail": {}}
    per_class = {"inner": {}, "tail": {}}
    for r in range(1, 5):
        att = {}
        orc = {}
        op = f"{ddir}/{tag}_oracle_ipin{r}.csv"
        if os.path.exists(op):
            for o in csv.DictReader(open(op)):
                orc[(o["log"], o["t_s"])] = o
        for a in csv.DictReader(open(f"{ddir}/{tag}_ipin{r}.csv")):
            a["oracle"] = orc.get((a["log"], a["t_s"]))
            att.setdefault(a["log"], []).append(a)
        tr = tracks(f"{wd}_ipin{r}.track.csv")
        for log, rows in tr.items():
            posi = landmarks(log)
            t = Track(rows, posi)
            ts = t.t
            cum = [0.0]
            for p, q in zip(rows, rows[1:]):
                cum.append(cum[-1] + math.hypot(float(q["tx"]) - float(p["tx"]),
                                                float(q["ty"]) - float(p["ty"])))

            def d_at(tt):
                return cum[min(bisect.bisect_left(ts, tt), len(cum) - 1)]

            def still(t0, t1):
                # the truth still for 5 s somewhere in [t0, t1]
                i0, i1 = bisect.bisect_left(ts, t0), min(bisect.bisect_left(ts, t1), len(ts) - 1)
                j = i0
                for i in range(i0, i1 + 1):
                    while cum[i] - cum[j] > 0.2:
                        j += 1
                    if ts[i] - ts[j] >= 5.0:
                        return True
                return False

            es = sorted(att.get(log, []), key=lambda a: float(a["t_s"]))
            fixes = [float(a["t_s"]) for a in es if a["accepted"] == "1"]
            bounds = [ts[0]] + fixes + [ts[-1]]
            lms = [(app + t.offset_s) for app, _ in posi[1:]]
            for k in range(len(bounds) - 1):
                t0, t1 = bounds[k], bounds[k + 1]
                kind = "tail" if k == len(bounds) - 2 else "inner"
                dd = d_at(t1) - d_at(t0)
                in_lm = [x for x in lms if t0 < x <= t1 or (k == 0 and x == t0)]
                errs = [float(rows[min(bisect.bisect_left(ts, x), len(rows) - 1)]["err"]) for x in in_lm]
                if kind == "tail":
                    lm_err["after"] += errs
                if dd < MIN_M:
                    lm_err["short"] += errs
                    continue
                lm_err[kind] += errs
                nstr[kind] += 1
                walked[kind] += dd
                inside = [a for a in es if t0 < float(a["t_s"]) < t1]
                for a in inside:
                    c = attempt_class(a)
                    tot[kind][c] = tot[kind].get(c, 0) + 1
                    o = a["oracle"]
                    if o is not None and a["accepted"] == "0":
                        for oc in oracle_classes(a, o):
                            ork[kind][oc] = ork[kind].get(oc, 0) + 1
                        pc = per_class[kind].setdefault(c, [0, 0, 0])
                        pc[0] += 1
                        pc[1] += o["truth_reason"] == "-"
                        pc[2] += (int(o["wide_accepted"]) > 0 and float(o["wide_err"]) <= GOOD_M
                                  and float(o["wide_rival_ratio"]) >= 1.5)
                # distance without attempts
                marks = [t0] + [float(a["t_s"]) for a in inside] + [t1]
                for u, v in zip(marks, marks[1:]):
                    g = d_at(v) - d_at(u)
                    if g > GAP_M:
                        c = "no attempt: stand" if still(u, v) else "no attempt: other"
                        dist[kind][c] = dist[kind].get(c, 0.0) + g
                if rows_out and kind == "tail":
                    print(f"-- rep {r} {log[21:28]} tail {t0:.1f}-{t1:.1f} s, {dd:.0f} m, "
                          f"{len(in_lm)} landmarks, mean {sum(errs) / max(len(errs), 1):.2f} m")
                    for a in inside:
                        print(f"   {float(a['t_s']) - t0:6.1f} s {d_at(float(a['t_s'])) - d_at(t0):5.1f} m "
                              f"{attempt_class(a):34s} cand {float(a['cand_err']):5.2f} filt {float(a['filt_err']):5.2f} "
                              f"turn {float(a['turn_deg']):6.2f} sig {float(a['sigma_m']):.3f} expl {float(a['expl']):6.2f}")
    for kind in ("inner", "tail"):
        n = sum(tot[kind].values())
        e = lm_err[kind]
        print(f"== {kind}: {nstr[kind]} stretches >= {MIN_M:.0f} m, {walked[kind]:.0f} m walked, "
              f"{n} attempts, {len(e)} landmarks mean {sum(e) / max(len(e), 1):.2f} m")
        for c, v in sorted(tot[kind].items(), key=lambda x: -x[1]):
            print(f"   {c:36s} {v:5d} ({100.0 * v / max(n, 1):4.1f} %)")
        for c, v in sorted(per_class[kind].items(), key=lambda x: -x[1][0]):
            print(f"   per class: {c:34s} {v[0]:5d}, accepted at the truth {v[1]:4d}, "
                  f"wide search right and unique {v[2]:4d}")
        no = ork[kind].get("refused or gated", 0)
        for c, v in sorted(ork[kind].items()):
            print(f"   oracle: {c:28s} {v:5d} ({100.0 * v / max(no, 1):4.1f} % of the refused / gated)")
        for c, v in sorted(dist[kind].items()):
            print(f"   {c:36s} {v:6.0f} m ({100.0 * v / max(walked[kind], 1):4.1f} % of the walked)")
    e = lm_err["short"]
    print(f"== landmarks in stretches < {MIN_M:.0f} m: {len(e)} mean {sum(e) / max(len(e), 1):.2f} m")
    e = lm_err["after"]
    print(f"== landmarks after the walk's last fix (any stretch): {len(e)} mean {sum(e) / max(len(e), 1):.2f} m")


if __name__ == "__main__":
    tag = sys.argv[1]
    wd = sys.argv[2] if len(sys.argv) > 2 else os.environ.get("DISC_DIR", "/tmp/disc") + f"/{tag}_wd"
    main(tag, wd)
