#!/usr/bin/env python3
"""What the ILC INS (and MM/INS) error is made of (issue 6).

Input: the JSON lines of `cargo run --release -p magloc --example ilc_heading -- DATA OUT`
(every cross-validation test walk of ILC F1/F2: truth, tracks at the truth instants,
tracks every 0.1 s). Per walk and solution (ins, mm_ins):
  - mean error as evaluated (truth points after the first);
  - the best rotation about the start point (angle, residual mean error);
  - the best rotation + scale about the start point (angle, scale, residual mean error),
    and the best scale alone;
  - the angle between the truth-derived initial heading (first truth point to the first
    one >= 1 m away, as the pipeline does) and the walker's walking direction over the
    first 5 / 10 m of truth (chord from the start to the truth point at that arc length,
    interpolated), and the track's own direction over the same time span against it.
Prints the distributions (p25 / p50 / p75) per floor and pooled, point-weighted and
walk means of the errors before / after. Python stdlib only.

usage: crates/magloc/examples/ilc_heading.py TRACKS.jsonl [--long 50] [--csv OUT.csv]
       [--offsets PREFIX]   (writes PREFIX-rot.csv, PREFIX-early.csv: oracle start turns)
"""
import cmath
import json
import math
import sys


def wrap_deg(a):
    return (a + 180.0) % 360.0 - 180.0


# Arc length of truth the early rotation is fitted on, metres.
EARLY_M = 15.0


def pct(xs, p):
    xs = sorted(xs)
    if not xs:
        return float("nan")
    r = p / 100 * (len(xs) - 1)
    lo = int(math.floor(r))
    hi = min(lo + 1, len(xs) - 1)
    w = r - lo
    return xs[lo] * (1 - w) + xs[hi] * w


def mean(xs):
    return sum(xs) / len(xs) if xs else float("nan")


def mean_err(c, pairs):
    """Mean |c * a - b| over pairs of complex (a = track - start, b = truth - start)."""
    return mean([abs(c * a - b) for a, b in pairs])


def best_rotation(pairs):
    """Angle (rad) minimising the mean error of the rotated track: grid then refine."""
    best = (float("inf"), 0.0)
    for k in range(720):
        th = math.radians(k * 0.5 - 180.0)
        e = mean_err(cmath.exp(1j * th), pairs)
        if e < best[0]:
            best = (e, th)
    e0, th0 = best
    step = math.radians(0.25)
    while step > 1e-5:
        improved = False
        for th in (th0 - step, th0 + step):
            e = mean_err(cmath.exp(1j * th), pairs)
            if e < e0:
                e0, th0, improved = e, th, True
        if not improved:
            step /= 2
    return th0, e0


def best_rotation_scale(pairs, th_init):
    """(angle, scale, mean error) minimising the mean error: coordinate descent from the
    best rotation (scale 1) and from the least-squares complex factor."""
    starts = [(th_init, 1.0)]
    num = sum(a.conjugate() * b for a, b in pairs)
    den = sum(abs(a) ** 2 for a, _ in pairs)
    if den > 0 and abs(num) > 0:
        c = num / den
        starts.append((cmath.phase(c), abs(c)))
    best = None
    for th, s in starts:
        s = min(max(s, 0.3), 3.0)
        e = mean_err(s * cmath.exp(1j * th), pairs)
        dth, ds = math.radians(2.0), 0.05
        while dth > 1e-5 or ds > 1e-5:
            improved = False
            for nth, ns in ((th - dth, s), (th + dth, s), (th, s - ds), (th, s + ds)):
                if ns <= 0.05:
                    continue
                ne = mean_err(ns * cmath.exp(1j * nth), pairs)
                if ne < e:
                    th, s, e, improved = nth, ns, ne, True
            if not improved:
                dth /= 2
                ds /= 2
        if best is None or e < best[2]:
            best = (th, s, e)
    return best


def point_at_arc(truth, d_m):
    """(t, x, y) on the truth polyline at arc length d_m (None if shorter)."""
    acc = 0.0
    for (t0, x0, y0), (t1, x1, y1) in zip(truth, truth[1:]):
        seg = math.hypot(x1 - x0, y1 - y0)
        if seg > 0 and acc + seg >= d_m:
            w = (d_m - acc) / seg
            return (t0 + w * (t1 - t0), x0 + w * (x1 - x0), y0 + w * (y1 - y0))
        acc += seg
    return None


def pos_at(track, t):
    """Linear interpolation of a dense [t, x, y, ...] track at t."""
    if not track or t < track[0][0] or t > track[-1][0]:
        return None
    lo, hi = 0, len(track) - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if track[mid][0] <= t:
            lo = mid
        else:
            hi = mid
    a, b = track[lo], track[hi]
    dt = b[0] - a[0]
    w = (t - a[0]) / dt if dt > 0 else 0.0
    return (a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2]))


def analyse(w, sol):
    truth = w["truth"]
    at = w[sol + "_at_truth"]
    x0, y0 = truth[0][1], truth[0][2]
    pairs = []
    for (t, x, y), p in list(zip(truth, at))[1:]:
        if p is None:
            continue
        pairs.append((complex(p[0] - x0, p[1] - y0), complex(x - x0, y - y0)))
    if not pairs:
        return None
    e = mean_err(1.0, pairs)
    th, e_rot = best_rotation(pairs)
    th_s, s, e_rs = best_rotation_scale(pairs, th)
    e_scale = min(mean_err(k / 100, pairs) for k in range(50, 201))
    # The rotation fitted on the first 15 m of truth only (the start heading's share).
    early = []
    acc = 0.0
    for (a, b), (_, p) in zip(zip(truth, truth[1:]), list(zip(truth, at))[1:]):
        acc += math.hypot(b[1] - a[1], b[2] - a[2])
        if acc > EARLY_M:
            break
        if p is not None:
            early.append((complex(p[0] - x0, p[1] - y0), complex(b[1] - x0, b[2] - y0)))
    th_early = best_rotation(early)[0] if early else float("nan")
    out = {
        "early_rot_deg": math.degrees(th_early),
        "n": len(pairs),
        "mean": e,
        "rot_deg": math.degrees(th),
        "rot_mean": e_rot,
        "rs_deg": math.degrees(th_s),
        "rs_scale": s,
        "rs_mean": e_rs,
        "sum": e * len(pairs),
        "rot_sum": e_rot * len(pairs),
        "rs_sum": e_rs * len(pairs),
        "scale_sum": e_scale * len(pairs),
    }
    # The track's own direction over the first 5 / 10 m of truth, against the truth's.
    track = w[sol]
    for d in (5.0, 10.0):
        q = point_at_arc(truth, d)
        key = f"trk_dir{int(d)}_deg"
        out[key] = float("nan")
        if q is None:
            continue
        p = pos_at(track, q[0])
        if p is None or math.hypot(p[0] - x0, p[1] - y0) < 1.0:
            continue
        tr = math.atan2(q[2] - y0, q[1] - x0)
        tk = math.atan2(p[1] - y0, p[0] - x0)
        out[key] = wrap_deg(math.degrees(tk - tr))
    return out


def walk_info(w):
    truth = w["truth"]
    x0, y0 = truth[0][1], truth[0][2]
    dist = sum(math.hypot(b[1] - a[1], b[2] - a[2]) for a, b in zip(truth, truth[1:]))
    h0 = w["init_heading_rad"]
    info = {"dist": dist, "n_truth": len(truth)}
    # First waypoint spacing (what the init heading is made of).
    far = next((p for p in truth[1:] if math.hypot(p[1] - x0, p[2] - y0) >= 1.0), None)
    info["init_base_m"] = math.hypot(far[1] - x0, far[2] - y0) if far else float("nan")
    for d in (5.0, 10.0):
        q = point_at_arc(truth, d)
        if q is None or h0 is None:
            info[f"init_vs_dir{int(d)}_deg"] = float("nan")
            continue
        info[f"init_vs_dir{int(d)}_deg"] = wrap_deg(
            math.degrees(h0 - math.atan2(q[2] - y0, q[1] - x0))
        )
    return info


def summary(rows, label, long_m):
    def line(name, vals, fmt="{:7.2f}"):
        vals = [v for v in vals if not math.isnan(v)]
        if not vals:
            return f"  {name:<34} -"
        return (f"  {name:<34} n {len(vals):3d}  p25 " + fmt.format(pct(vals, 25))
                + "  p50 " + fmt.format(pct(vals, 50)) + "  p75 " + fmt.format(pct(vals, 75))
                + "  mean " + fmt.format(mean(vals)))

    print(f"## {label}: {len(rows)} walks")
    print(line("|init heading - dir over 5 m| deg", [abs(r["info"]["init_vs_dir5_deg"]) for r in rows]))
    print(line("|init heading - dir over 10 m| deg", [abs(r["info"]["init_vs_dir10_deg"]) for r in rows]))
    print(line("init baseline m", [r["info"]["init_base_m"] for r in rows]))
    for sol in ("ins", "mm_ins"):
        rs = [r[sol] for r in rows if r[sol]]
        print(f" {sol}:")
        print(line("|best rotation| deg", [abs(r["rot_deg"]) for r in rs]))
        print(line("|best rotation, first 15 m| deg", [abs(r["early_rot_deg"]) for r in rs]))
        print(line("|rot+scale angle| deg", [abs(r["rs_deg"]) for r in rs]))
        print(line("rot+scale scale", [r["rs_scale"] for r in rs], "{:7.3f}"))
        print(line(f"|{sol} dir - truth dir, 5 m| deg", [abs(r["trk_dir5_deg"]) for r in rs]))
        print(line(f"|{sol} dir - truth dir, 10 m| deg", [abs(r["trk_dir10_deg"]) for r in rs]))
        print(line("walk mean error m", [r["mean"] for r in rs]))
        print(line("walk mean after rotation m", [r["rot_mean"] for r in rs]))
        print(line("walk mean after rot+scale m", [r["rs_mean"] for r in rs]))
        n = sum(r["n"] for r in rs)
        for sub, sel in (("all", rs), (f">= {long_m:.0f} m", [r for r, row in zip(rs, rows) if row["info"]["dist"] >= long_m])):
            n = sum(r["n"] for r in sel)
            if n == 0:
                continue
            pe = sum(r["sum"] for r in sel) / n
            pr = sum(r["rot_sum"] for r in sel) / n
            ps = sum(r["rs_sum"] for r in sel) / n
            pc = sum(r["scale_sum"] for r in sel) / n
            print(f"  point-weighted mean ({sub}, {len(sel)} walks): {pe:.2f} m; rotated {pr:.2f} m "
                  f"({pr / pe:.2f} x); scaled {pc:.2f} m ({pc / pe:.2f} x); "
                  f"rot+scale {ps:.2f} m ({ps / pe:.2f} x)")
    # Correlation of the init-heading error with the best rotation of the INS.
    xs, ys = [], []
    for r in rows:
        a = r["info"]["init_vs_dir10_deg"]
        if r["ins"] and not math.isnan(a):
            xs.append(a)
            ys.append(r["ins"]["rot_deg"])
    if len(xs) > 2:
        mx, my = mean(xs), mean(ys)
        cov = sum((x - mx) * (y - my) for x, y in zip(xs, ys))
        vx = sum((x - mx) ** 2 for x in xs)
        vy = sum((y - my) ** 2 for y in ys)
        print(f"  corr(init - dir10, INS best rotation) = {cov / math.sqrt(vx * vy):.2f} "
              f"(slope {cov / vx:.2f})")
    print()


def main():
    args = sys.argv[1:]
    long_m = 50.0
    csv_out = None
    if "--long" in args:
        i = args.index("--long")
        long_m = float(args[i + 1])
        del args[i:i + 2]
    offsets_out = None
    if "--offsets" in args:
        i = args.index("--offsets")
        offsets_out = args[i + 1]
        del args[i:i + 2]
    if "--csv" in args:
        i = args.index("--csv")
        csv_out = args[i + 1]
        del args[i:i + 2]
    rows = []
    with open(args[0]) as f:
        for line in f:
            w = json.loads(line)
            rows.append({
                "floor": w["floor"], "fold": w["fold"], "log": w["log"],
                "info": walk_info(w), "ins": analyse(w, "ins"), "mm_ins": analyse(w, "mm_ins"),
            })
    for floor in ("F1", "F2"):
        summary([r for r in rows if r["floor"] == floor], f"ILC {floor}", long_m)
    summary(rows, "ILC F1+F2", long_m)
    if offsets_out:
        # Oracles for the example's OFFSETS.csv: the INS's best whole-walk and first-15 m
        # rotations.
        for kind, key in (("rot", "rot_deg"), ("early", "early_rot_deg")):
            with open(f"{offsets_out}-{kind}.csv", "w") as f:
                for r in rows:
                    if r["ins"] and not math.isnan(r["ins"][key]):
                        f.write(f'{r["log"]},{r["ins"][key]:.3f}\n')
    if csv_out:
        keys = ["floor", "fold", "log", "dist", "init_vs_dir5_deg", "init_vs_dir10_deg"]
        sk = ["mean", "early_rot_deg", "rot_deg", "rot_mean", "rs_deg", "rs_scale", "rs_mean", "trk_dir5_deg", "trk_dir10_deg"]
        with open(csv_out, "w") as f:
            f.write(",".join(keys + [f"{s}_{k}" for s in ("ins", "mm_ins") for k in sk]) + "\n")
            for r in rows:
                vals = [r["floor"], str(r["fold"]), r["log"], f'{r["info"]["dist"]:.1f}',
                        f'{r["info"]["init_vs_dir5_deg"]:.1f}', f'{r["info"]["init_vs_dir10_deg"]:.1f}']
                for s in ("ins", "mm_ins"):
                    for k in sk:
                        vals.append(f"{r[s][k]:.3f}" if r[s] else "")
                f.write(",".join(vals) + "\n")


if __name__ == "__main__":
    main()
