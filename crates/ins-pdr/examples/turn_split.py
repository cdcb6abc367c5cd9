#!/usr/bin/env python3
"""Split the INS heading error jump across the IPIN turn-around stands (session 17).

Input: the output of `real_diag` run with `FEED_MAG=1 MAG_TRACE=1` and its CSV, per log:
`DIR/NAME.out` and `DIR/NAME.csv` (see docs/results.md, `### The heading across the
turn-arounds (session 17, branch turn17)`). `python3 turn_split.py DIR [DIR2]`.

Per stand (two truth marks < 0.5 m and > 10 s apart): the last step `tL` before it and
the first `tF` after it (the longest step gap there). The INS heading error `e(t)`
moves the n-frame field direction by the same angle wherever the phone is at one place;
so, with windows
  W1 = [tL-3, tL-1] (the last steps before the stand, the phone within about 1 m),
  W2 = [tL+2, tL+3] (stand_mag's reference window),
  W3 = [tF-1.5, tF-0.5] (stand_mag's end window),
  W4 = [tF+1, tF+3] (the first steps after),
the field direction's changes W1->W2 ("before"), W2->W3 ("stand"), W3->W4 ("after")
split the change of the heading error (valid as long as the field is the same at the
places: the horizontal magnitude and the vertical component are printed too). The
body heading's change over each part is the gyro's turn (INS heading, before any
correction inside the part). The track jump (segment before vs after, truth) closes it.
"""
import math
import sys
from pathlib import Path

# wrap_deg and circ_mean_deg are shared with the IPIN diagnostics (crates/fusion/diagnostics).
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "fusion" / "diagnostics"))
from ipin_common import circ_mean_deg, wrap_deg  # noqa: E402


def load(out, csv):
    truth, mag, jump, sm = [], [], None, []
    for line in open(out):
        f = line.split()
        if line.startswith("truth "):
            # truth  6 t 6803.42 ( 38.5 s) truth [ -12.12, -3.42] ins [...]
            t = float(f[3])
            xy = line.split("truth [")[1].split("]")[0].split(",")
            truth.append((t, float(xy[0]), float(xy[1])))
        elif line.startswith("MAGN "):
            mag.append((float(f[2]), float(f[4]), float(f[6]), float(f[8])))
        elif line.startswith("JUMP "):
            jump = float(line.split("jump")[-1].strip().rstrip("°"))
            jb = float(line.split("direction error before")[1].split("°")[0])
        elif line.startswith("STANDMAG "):
            sm.append(line)
    rows = []
    with open(csv) as fh:
        next(fh)
        for line in fh:
            v = line.split(",")
            rows.append((float(v[0]), math.degrees(float(v[6])), int(v[10]), float(v[1]), float(v[2])))
    return truth, mag, jump, rows, sm


def heading_at(rows, t0, t1):
    """Mean INS heading over [t0, t1] (circular), deg."""
    return circ_mean_deg([r[1] for r in rows if t0 <= r[0] <= t1])


def unwrapped_turn(rows, t0, t1):
    tot, last = 0.0, None
    for r in rows:
        if t0 <= r[0] <= t1:
            if last is not None:
                tot += wrap_deg(r[1] - last)
            last = r[1]
    return tot


def field(mag, t0, t1):
    w = [m for m in mag if t0 <= m[0] <= t1]
    if len(w) < 5:
        return None
    return (
        circ_mean_deg([m[1] for m in w]),
        sum(m[2] for m in w) / len(w),
        sum(m[3] for m in w) / len(w),
    )


def analyse(d, name):
    truth, mag, jump, rows, sm = load(d / f"{name}.out", d / f"{name}.csv")
    res = []
    for i in range(len(truth) - 1):
        a, b = truth[i], truth[i + 1]
        if math.hypot(b[1] - a[1], b[2] - a[2]) >= 0.5 or b[0] - a[0] <= 10.0:
            continue
        steps = [r[0] for r in rows if r[2] == 1 and a[0] - 8 <= r[0] <= b[0] + 8]
        gaps = [(steps[k + 1] - steps[k], steps[k], steps[k + 1]) for k in range(len(steps) - 1)]
        _, tL, tF = max(gaps)
        W = [(tL - 3, tL - 1), (tL + 2, tL + 3), (tF - 1.5, tF - 0.5), (tF + 1, tF + 3)]
        fs = [field(mag, *w) for w in W]
        hs = [heading_at(rows, *w) for w in W]
        parts = []
        for k in range(3):
            if fs[k] and fs[k + 1]:
                de = wrap_deg(fs[k + 1][0] - fs[k][0])
                dh = max(abs(fs[k + 1][1] - fs[k][1]), abs(fs[k + 1][2] - fs[k][2]))
            else:
                de, dh = float("nan"), float("nan")
            turn = unwrapped_turn(rows, W[k][0], W[k + 1][1])
            parts.append((de, dh, turn))
        # Steps in the turn: how many accepted steps within 4 s before tL / after tF.
        res.append(dict(name=name, t=a[0], tL=tL, tF=tF, jump=jump, parts=parts,
                        arrive=tL - a[0], leave=tF - b[0],
                        total_turn=unwrapped_turn(rows, tL - 3, tF + 3), sm=sm))
    return res


def main():
    d = Path(sys.argv[1])
    names = sorted(p.stem for p in d.glob("*.out"))
    allr = []
    print(f"{'log':24} {'jump':>6} | {'fld_bef':>7} {'dμT':>4} {'gyro':>7} | {'fld_std':>7} {'dμT':>4} {'gyro':>6} | {'fld_aft':>7} {'dμT':>4} {'gyro':>7} | {'sum':>6} {'turn':>7} tL-mark tF-mark")
    for n in names:
        for r in analyse(d, n):
            allr.append(r)
            p = r["parts"]
            s = sum(x[0] for x in p)
            print(f"{n:24} {r['jump']:6.1f} | {p[0][0]:7.1f} {p[0][1]:4.1f} {p[0][2]:7.1f} | {p[1][0]:7.1f} {p[1][1]:4.1f} {p[1][2]:6.1f} | {p[2][0]:7.1f} {p[2][1]:4.1f} {p[2][2]:7.1f} | {s:6.1f} {r['total_turn']:7.1f} {r['arrive']:6.1f} {r['leave']:6.1f}")
    def stats(v):
        v = [x for x in v if not math.isnan(x)]
        n = len(v)
        m = sum(v) / n
        rms = math.sqrt(sum(x * x for x in v) / n)
        return f"mean {m:6.2f} rms {rms:6.2f} n {n}"
    print("jump        ", stats([r["jump"] for r in allr]))
    for k, nm in enumerate(["before", "stand", "after"]):
        print(f"field {nm:6}", stats([r["parts"][k][0] for r in allr]))
        ok = [r["parts"][k][0] for r in allr if r["parts"][k][1] <= 3.0]
        print(f"  |dfield|<=3", stats(ok))
    print("field sum   ", stats([sum(x[0] for x in r["parts"]) for r in allr]))
    print("jump - sum  ", stats([r["jump"] - sum(x[0] for x in r["parts"]) for r in allr]))
    # Scale factor: the field's heading error change over the turn against the turn.
    import statistics
    for k, nm in enumerate(["before", "stand", "after"]):
        xs = [r["parts"][k][2] for r in allr if not math.isnan(r["parts"][k][0])]
        ys = [r["parts"][k][0] for r in allr if not math.isnan(r["parts"][k][0])]
        if len(xs) > 2:
            mx, my = statistics.mean(xs), statistics.mean(ys)
            sxx = sum((x - mx) ** 2 for x in xs)
            sxy = sum((x - mx) * (y - my) for x, y in zip(xs, ys))
            print(f"slope field-change vs gyro turn ({nm}): {sxy / sxx:.4f} intercept {my - sxy / sxx * mx:.2f}")
    xs = [r["total_turn"] for r in allr]
    ys = [sum(x[0] for x in r["parts"]) for r in allr]
    mx, my = statistics.mean(xs), statistics.mean(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    sxy = sum((x - mx) * (y - my) for x, y in zip(xs, ys))
    print(f"slope field sum vs total turn: {sxy / sxx:.4f} intercept {my - sxy / sxx * mx:.2f}")
    ys = [r["jump"] for r in allr]
    my = statistics.mean(ys)
    sxy = sum((x - mx) * (y - my) for x, y in zip(xs, ys))
    print(f"slope jump vs total turn: {sxy / sxx:.4f} intercept {my - sxy / sxx * mx:.2f}")


main()


def extra():
    """Correlation of the walk-in field change with the jump the stand does not explain,
    and the turn's timing against the last step (`TURN_SPLIT_EXTRA=1`)."""
    import os
    if not os.environ.get("TURN_SPLIT_EXTRA"):
        return
    d = Path(sys.argv[1])
    names = sorted(p.stem for p in d.glob("*.out"))
    bad = {"Trial01_repetition01", "Trial01_repetition03"}
    for w1 in [(-3, -1), (-2, -1), (-1.5, -0.5), (-4, -2), (-5, -3)]:
        xs, ys, rs = [], [], []
        for n in names:
            if n in bad:
                continue
            truth, mag, jump, rows, sm = load(d / f"{n}.out", d / f"{n}.csv")
            for r in analyse(d, n):
                tL, tF = r["tL"], r["tF"]
                f1 = field(mag, tL + w1[0], tL + w1[1])
                f2 = field(mag, tL + 2, tL + 3)
                f3 = field(mag, tF - 1.5, tF - 0.5)
                if not (f1 and f2 and f3):
                    continue
                dmu = max(abs(f2[1] - f1[1]), abs(f2[2] - f1[2]))
                if dmu > 3.0:
                    continue
                fb = wrap_deg(f2[0] - f1[0])
                fst = wrap_deg(f3[0] - f2[0])
                xs.append(fb)
                ys.append(r["jump"] - fst)
                rs.append((n, round(fb, 1), round(r["jump"] - fst, 1), round(dmu, 1)))
        n_ = len(xs)
        mx, my = sum(xs) / n_, sum(ys) / n_
        sxx = sum((x - mx) ** 2 for x in xs)
        syy = sum((y - my) ** 2 for y in ys)
        sxy = sum((x - mx) * (y - my) for x, y in zip(xs, ys))
        res_before = math.sqrt(sum(y * y for y in ys) / n_)
        res_after = math.sqrt(sum((y - x) ** 2 for x, y in zip(xs, ys)) / n_)
        print(f"W1 {w1}: n {n_} corr {sxy / math.sqrt(sxx * syy):.2f} slope {sxy / sxx:.2f} "
              f"rms(jump - stand) {res_before:.1f} -> minus walk-in field {res_after:.1f}; mean {my:.1f} -> {my - mx:.1f}")
        if w1 == (-3, -1):
            for x in rs:
                print("   ", x)
    # Turn timing.
    for n in names:
        truth, mag, jump, rows, sm = load(d / f"{n}.out", d / f"{n}.csv")
        for r in analyse(d, n):
            tL = r["tL"]
            tot = unwrapped_turn(rows, tL - 6, tL + 6)
            acc, last, t50, t10, t90 = 0.0, None, None, None, None
            for row in rows:
                if tL - 6 <= row[0] <= tL + 6:
                    if last is not None:
                        acc += wrap_deg(row[1] - last)
                    last = row[1]
                    if t10 is None and abs(acc) >= 0.1 * abs(tot):
                        t10 = row[0] - tL
                    if t50 is None and abs(acc) >= 0.5 * abs(tot):
                        t50 = row[0] - tL
                    if t90 is None and abs(acc) >= 0.9 * abs(tot):
                        t90 = row[0] - tL
            print(f"TURN {n} turn {tot:7.1f} over tL±6 s: 10/50/90 % at {t10:5.1f} {t50:5.1f} {t90:5.1f} s from the last step")


extra()


def track_split():
    """The same split from the INS heading against the truth segment's direction
    (`TURN_SPLIT_TRACK=1`): heading − segment direction = phone offset + heading error
    while the walker walks the segment, so its change from the walk in (mean, and the
    last second before the turn starts) to the walk out (first steps, mean) splits the
    jump into: walk in, turn + stand, walk out; the stand's own part is the field's."""
    import os
    if not os.environ.get("TURN_SPLIT_TRACK"):
        return
    d = Path(sys.argv[1])
    names = sorted(p.stem for p in d.glob("*.out"))
    acc = []
    print(f"{'log':24} {'jump':>6} {'in->pre':>7} {'turn+stand':>10} {'post->out':>9} {'fld stand':>9} {'turn':>6}  turn start/end - tL (s)")
    for n in names:
        truth, mag, jump, rows, sm = load(d / f"{n}.out", d / f"{n}.csv")
        for r in analyse(d, n):
            i = next(k for k, x in enumerate(truth) if x[0] == r["t"])
            if i < 1 or i + 2 >= len(truth):
                continue
            a, b, c, e = truth[i - 1], truth[i], truth[i + 1], truth[i + 2]
            din = math.degrees(math.atan2(b[2] - a[2], b[1] - a[1]))
            dout = math.degrees(math.atan2(e[2] - c[2], e[1] - c[1]))
            tL, tF = r["tL"], r["tF"]
            # Turn start: 10 % of the turn over tL ± 6 s.
            tot = unwrapped_turn(rows, tL - 6, tL + 6)
            s_, last, t10, t90 = 0.0, None, None, None
            for row in rows:
                if tL - 6 <= row[0] <= tL + 6:
                    if last is not None:
                        s_ += wrap_deg(row[1] - last)
                    last = row[1]
                    if t10 is None and abs(s_) >= 0.1 * abs(tot):
                        t10 = row[0]
                    if t90 is None and abs(s_) >= 0.9 * abs(tot):
                        t90 = row[0]
            def off(t0, t1, dseg):
                return wrap_deg(heading_at(rows, t0, t1) - dseg)
            e_in = off(a[0] + 0.5, min(b[0], t10) - 0.5, din)
            e_pre = off(t10 - 1.5, t10 - 0.5, din)
            e_post = off(tF + 1.5, tF + 2.5, dout)
            e_out = off(c[0] + 1.5, e[0] - 0.5, dout)
            fs = field(mag, tL + 2, tL + 3)
            fe = field(mag, tF - 1.5, tF - 0.5)
            fst = wrap_deg(fe[0] - fs[0]) if fs and fe else float("nan")
            corr = sum(float(x.split("turn")[1].split("°")[0]) for x in sm
                       if tL < float(x.split()[2]) <= tF + 0.5)
            parts = (wrap_deg(e_pre - e_in), wrap_deg(e_post - e_pre), wrap_deg(e_out - e_post))
            acc.append((n, jump, wrap_deg(e_out - e_in), parts, fst + corr, r["total_turn"]))
            print(f"{n:24} {jump:6.1f} {parts[0]:7.1f} {parts[1]:10.1f} {parts[2]:9.1f} {fst + corr:9.1f} {parts[1] - fst - corr:6.1f}  {t10 - tL:5.1f} {t90 - tL:5.1f}   (heading jump {wrap_deg(e_out - e_in):6.1f})")
    import statistics as st
    found = [x for x in acc if abs(x[5]) > 90]
    for nm, v in [("turn found", found), ("CCW", [x for x in found if x[5] > 0]),
                  ("CW", [x for x in found if x[5] < 0])]:
        f = lambda g: f"{st.mean(g(x) for x in v):6.2f} (median {st.median(g(x) for x in v):6.2f})"
        print(f"SPLIT {nm} n {len(v)}: track jump {f(lambda x: x[1])} = stand {f(lambda x: x[4])} "
              f"+ turn {f(lambda x: x[2] - x[4])} + track-heading {f(lambda x: x[1] - x[2])}")
    good = [x for x in acc if x[0] not in ("Trial01_repetition01", "Trial01_repetition03")]
    for nm, v in [("all", acc), ("hard iron ok", good)]:
        k = len(v)
        m = lambda f: sum(f(x) for x in v) / k
        r = lambda f: math.sqrt(sum(f(x) ** 2 for x in v) / k)
        print(f"{nm} n {k}: jump {m(lambda x: x[1]):.2f} (rms {r(lambda x: x[1]):.1f}); heading jump {m(lambda x: x[2]):.2f}; "
              f"walk in {m(lambda x: x[3][0]):.2f} (rms {r(lambda x: x[3][0]):.1f}); turn+stand {m(lambda x: x[3][1]):.2f} (rms {r(lambda x: x[3][1]):.1f}); "
              f"of which the stand (field, after its correction) {m(lambda x: x[4]):.2f} (rms {r(lambda x: x[4]):.1f}), the turn {m(lambda x: x[3][1] - x[4]):.2f} (rms {r(lambda x: x[3][1] - x[4]):.1f}); "
              f"walk out {m(lambda x: x[3][2]):.2f} (rms {r(lambda x: x[3][2]):.1f})")


track_split()


def turn_field():
    """`TURN_SPLIT_TURNFIELD=1`: the field direction across the turn on the spot itself
    (1 s before its 5 % point against 1 s after its 95 % point) against the gyro's turn,
    by turn direction, and the INS roll / pitch change from the walk in to the walk out;
    `TURN_SPLIT_CORNERS=1`: the jumps by turn direction and the corners' slope."""
    import os
    import statistics as st
    d = Path(sys.argv[1])
    names = sorted(p.stem for p in d.glob("*.out"))
    bad = ("Trial01_repetition01", "Trial01_repetition03")
    if os.environ.get("TURN_SPLIT_TURNFIELD"):
        res = []
        for n in names:
            truth, mag, jump, rows, sm = load(d / f"{n}.out", d / f"{n}.csv")
            for r in analyse(d, n):
                tL = r["tL"]
                tot = unwrapped_turn(rows, tL - 6, tL + 6)
                acc, last, t05, t95 = 0.0, None, None, None
                for row in rows:
                    if tL - 6 <= row[0] <= tL + 6:
                        if last is not None:
                            acc += wrap_deg(row[1] - last)
                        last = row[1]
                        if t05 is None and abs(acc) >= 0.05 * abs(tot):
                            t05 = row[0]
                        if t95 is None and abs(acc) >= 0.95 * abs(tot):
                            t95 = row[0]
                f0, f1 = field(mag, t05 - 1.0, t05), field(mag, t95, t95 + 1.0)
                if not (f0 and f1):
                    continue
                turn = unwrapped_turn(rows, t05 - 0.5, t95 + 0.5)
                dmu = max(abs(f1[1] - f0[1]), abs(f1[2] - f0[2]))
                res.append((n, turn, wrap_deg(f1[0] - f0[0]), dmu))
                print(f"TURNFIELD {n:24} turn {turn:7.1f} field change {wrap_deg(f1[0] - f0[0]):6.1f} dμT {dmu:4.1f}")
        for gate in [99, 3, 1.5]:
            r = [x for x in res if x[3] <= gate and abs(x[1]) > 120 and x[0] not in bad]
            xs, ys = [x[1] for x in r], [x[2] for x in r]
            if len(r) < 3:
                continue
            mx, my = st.mean(xs), st.mean(ys)
            sxx = sum((x - mx) ** 2 for x in xs)
            b = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx
            e = [y - (my + b * (x - mx)) for x, y in zip(xs, ys)]
            se = math.sqrt(sum(v * v for v in e) / (len(r) - 2) / sxx)
            print(f"TURNFIELD gate {gate} µT: n {len(r)} slope {b:.4f} ± {se:.4f} intercept {my - b * mx:.2f}")
        out = []
        for n in names:
            full = []
            with open(d / f"{n}.csv") as fh:
                next(fh)
                for line in fh:
                    v = line.split(",")
                    full.append((float(v[0]), math.degrees(float(v[7])), math.degrees(float(v[8]))))
            truth = load(d / f"{n}.out", d / f"{n}.csv")[0]
            for r in analyse(d, n):
                i = next(k for k, x in enumerate(truth) if x[0] == r["t"])
                a, b, c, e = truth[i - 1], truth[i], truth[i + 1], truth[i + 2]
                def m(t0, t1, k):
                    w = [x[k] for x in full if t0 <= x[0] <= t1]
                    return sum(w) / len(w)
                out.append((m(c[0] + 1.5, e[0] - 0.5, 1) - m(a[0] + 0.5, b[0] - 1.5, 1),
                            m(c[0] + 1.5, e[0] - 0.5, 2) - m(a[0] + 0.5, b[0] - 1.5, 2)))
        print(f"TILT walk out - walk in: median roll {st.median(x[0] for x in out):.1f} pitch {st.median(x[1] for x in out):.1f}")
    if os.environ.get("TURN_SPLIT_CORNERS"):
        ccw, cw, corners = [], [], []
        for n in names:
            for line in open(d / f"{n}.out"):
                if line.startswith("JUMP "):
                    t = float(line.split("over the stand")[1].split("°")[0])
                    j = float(line.split("jump")[-1].strip().rstrip("°"))
                    (ccw if t > 90 else cw if t < -90 else []).append(j)
                elif line.startswith("CORNER "):
                    f = line.replace("°", "").split()
                    corners.append((float(f[5]), float(f[-1])))
        se = lambda v: st.stdev(v) / math.sqrt(len(v))
        print(f"JUMPS CCW n {len(ccw)} mean {st.mean(ccw):.2f} ± {se(ccw):.2f}; CW n {len(cw)} mean {st.mean(cw):.2f} ± {se(cw):.2f}; "
              f"common {(st.mean(ccw) + st.mean(cw)) / 2:.2f}, scale {(st.mean(ccw) - st.mean(cw)) / 360:.4f}")
        xs, ys = [c[0] for c in corners], [c[1] for c in corners]
        mx, my = st.mean(xs), st.mean(ys)
        b = sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)
        print(f"CORNERS n {len(corners)} slope {b:.4f} intercept {my - b * mx:.2f}")


turn_field()
