"""Closed-loop fixes against the landmark errors of IPIN walks: per walk the MM/INS match
attempts (accepted, accepted within 1.5 m of the truth, accepted where the filter was
already within 1.5 m, refused by the EKF gate though within 1.5 m), and per landmark the
error, its along- / cross-track parts (against the truth's direction from the previous
landmark), the time and distance since the last accepted fix, and the error of the
filter just before that fix.

python3 ipin_fixes.py OUT [OUT ...]   (OUT as given to the `walk_diag` example: reads
OUT.events.csv and OUT.track.csv; logs in $IPIN_DIR). With IPIN_FIXES_ROWS=1 also prints
every landmark. Used in docs/results.md, "Why more correct matches don't help the closed
loop".
"""
import bisect
import csv
import math
import os
import sys

from ipin_common import landmarks, tracks, Track

GOOD_M = 1.5


def p75(v):
    v = sorted(v)
    if not v:
        return float("nan")
    # linear interpolation as numpy's default
    k = 0.75 * (len(v) - 1)
    i = int(k)
    return v[i] + (v[min(i + 1, len(v) - 1)] - v[i]) * (k - i)


def main(outs):
    rows_out = os.environ.get("IPIN_FIXES_ROWS") == "1"
    for out in outs:
        tr = tracks(out + ".track.csv")
        ev = {}
        for e in csv.DictReader(open(out + ".events.csv")):
            if e["solution"] == "MmIns":
                ev.setdefault(e["log"], []).append(e)
        all_err = []
        print(f"== {out}")
        print("walk     att acc good acc|filt<1.5 gated gated|good rejGood | lm  mean  p75  n>2 | >2 m: along cross  since_s since_m")
        for log, rows in tr.items():
            es = ev.get(log, [])
            acc = [e for e in es if e["accepted"] == "1"]
            good = [e for e in acc if float(e["match_err_m"]) < GOOD_M]
            filt_ok = [e for e in acc if float(e["pred_err_m"]) < GOOD_M]
            gated = [e for e in es if e["gated"] == "1"]
            gated_good = [e for e in gated if float(e["match_err_m"]) < GOOD_M]
            rej_good = [e for e in es if e["accepted"] == "0" and e["gated"] == "0"
                        and float(e["match_err_m"]) < GOOD_M]
            posi = landmarks(log)
            t = Track(rows, posi)
            acc_t = sorted(float(e["t_s"]) for e in acc)
            # cumulative truth distance along the track rows
            cum = [0.0]
            for a, b in zip(rows, rows[1:]):
                cum.append(cum[-1] + math.hypot(float(b["tx"]) - float(a["tx"]),
                                                float(b["ty"]) - float(a["ty"])))
            lm = []
            for k, (app_t, _) in enumerate(posi):
                if k == 0:  # the start, as `fusion::metrics::track_errors`
                    continue
                tt = app_t + t.offset_s
                i = min(bisect.bisect_left(t.t, tt), len(rows) - 1)
                r = rows[i]
                ex, ey = float(r["x"]) - float(r["tx"]), float(r["y"]) - float(r["ty"])
                # truth direction: from the previous landmark (the next for the first)
                px, py = t.at(posi[k - 1][0], "tx", "ty")
                dx, dy = float(r["tx"]) - px, float(r["ty"]) - py
                n = math.hypot(dx, dy)
                if n < 0.5:  # stand: the segment before that
                    j2 = max(k - 2, 0)
                    qx, qy = t.at(posi[j2][0], "tx", "ty")
                    dx, dy = px - qx, py - qy
                    n = math.hypot(dx, dy) or 1.0
                along = (ex * dx + ey * dy) / n
                cross = (-ex * dy + ey * dx) / n
                a = bisect.bisect_right(acc_t, tt)
                if a > 0:
                    since_s = tt - acc_t[a - 1]
                    ia = min(bisect.bisect_left(t.t, acc_t[a - 1]), len(rows) - 1)
                    since_m = cum[i] - cum[ia]
                else:
                    since_s, since_m = tt - t.t[0], cum[i]
                lm.append((k + 1, math.hypot(ex, ey), along, cross, since_s, since_m, tt))
            errs = [l[1] for l in lm]
            all_err += errs
            big = [l for l in lm if l[1] > 2.0]

            def m(v):
                return sum(v) / len(v) if v else float("nan")

            name = log.split("Trial")[1][:2] if "Trial" in log else log[:8]
            print(f"Trial{name} {len(es):4d} {len(acc):3d} {len(good):4d} {len(filt_ok):12d} {len(gated):5d} "
                  f"{len(gated_good):10d} {len(rej_good):7d} | {len(lm):2d} {m(errs):5.2f} {p75(errs):4.2f} {len(big):4d} | "
                  f"{m([abs(l[2]) for l in big]):11.2f} {m([abs(l[3]) for l in big]):5.2f} "
                  f"{m([l[4] for l in big]):8.1f} {m([l[5] for l in big]):7.1f}")
            if rows_out:
                # landmarks and attempts in time order
                items = [(l[6], "lm", l) for l in lm] + [(float(e["t_s"]), "ev", e) for e in es]
                for tt, kind, x in sorted(items, key=lambda z: z[0]):
                    if kind == "lm":
                        print(f"    {tt - t.t[0]:6.1f} LM {x[0]:2d} err {x[1]:5.2f} along {x[2]:6.2f} "
                              f"cross {x[3]:6.2f} since {x[4]:6.1f} s {x[5]:6.1f} m")
                    else:
                        tag = "ACC" if x["accepted"] == "1" else ("GATE" if x["gated"] == "1" else x["reason"])
                        print(f"    {tt - t.t[0]:6.1f}    {tag:16s} filter {float(x['pred_err_m']):5.2f} "
                              f"match {float(x['match_err_m']):5.2f} resid {x['residual_ut']}")
        print(f"all landmarks {len(all_err)}: mean {sum(all_err) / len(all_err):.2f} p75 {p75(all_err):.2f} "
              f">2 m {sum(1 for e in all_err if e > 2.0)}")


if __name__ == "__main__":
    main(sys.argv[1:])
