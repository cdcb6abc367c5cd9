#!/usr/bin/env python3
"""The field's direction as a check of match candidates: statistics of the `dir_disc`
example's rows (docs/results.md, `### The field's direction as a check of match
candidates`).

usage: dir_disc.py TAG [DIR]   (reads DIR/TAG_ipin*.csv, TAG_ilcF1_*.csv, TAG_ilcF2_*.csv;
DIR defaults to /tmp/dirdisc)

Good = candidate within 1.5 m of the truth, bad = more than 3 m off. "Fit" refusals are
PoorFit, FlatProfile, NotConverged (the ones the refused vote may use).
"""
import csv
import glob
import math
import sys

tag = sys.argv[1]
root = sys.argv[2] if len(sys.argv) > 2 else "/tmp/dirdisc"
SETS = [("IPIN", "ipin*"), ("ILC F1", "ilcF1_*"), ("ILC F2", "ilcF2_*")]
FIT = {"PoorFit", "FlatProfile", "NotConverged"}


def rows(pattern):
    out = []
    for p in sorted(glob.glob(f"{root}/{tag}_{pattern}.csv")):
        with open(p) as f:
            for r in csv.DictReader(f):
                out.append(r)
    return out


def fl(r, k):
    try:
        v = float(r[k])
    except ValueError:
        return math.nan
    return v


def q(v, p):
    v = sorted(x for x in v if not math.isnan(x))
    if not v:
        return math.nan
    return v[round((len(v) - 1) * p)]


def qs(v):
    return " / ".join(f"{q(v, p):.1f}" for p in (0.1, 0.25, 0.5, 0.75, 0.9))


def sharp(r):
    return abs(fl(r, "turn_deg")) <= 2.0 and fl(r, "sigma_m") <= 0.1


print(f"# {tag}: p10 / p25 / p50 / p75 / p90, degrees")
for name, pat in SETS:
    rs = [r for r in rows(pat) if r["reason"] != "TooFewCoveredPoints"]
    for label, sel in [
        ("accepted", lambda r: r["accepted"] == "1"),
        ("refused (fit)", lambda r: r["accepted"] == "0" and r["reason"] in FIT),
        ("refused (other)", lambda r: r["accepted"] == "0" and r["reason"] not in FIT),
    ]:
        sub = [r for r in rs if sel(r) and fl(r, "cand_n") > 0]
        good = [r for r in sub if fl(r, "cand_err") < 1.5]
        bad = [r for r in sub if fl(r, "cand_err") > 3.0]
        print(f"\n## {name}, {label}: good {len(good)} / bad {len(bad)}")
        for k in ("cand_med", "cand_wmean", "cand_spread", "cand_mean", "cand_cov", "truth_med", "filt_med"):
            print(f"  {k:12s} good {qs([fl(r, k) for r in good])}   bad {qs([fl(r, k) for r in bad])}")
    # Thresholds on the fit refusals: good / bad kept (count and share).
    fit = [r for r in rs if r["accepted"] == "0" and r["reason"] in FIT and fl(r, "cand_n") > 0]
    for flt, fsel in [("all", lambda r: True), ("sharp (|turn| <= 2, sigma <= 0.1)", sharp)]:
        sub = [r for r in fit if fsel(r)]
        good = [r for r in sub if fl(r, "cand_err") < 1.5]
        bad = [r for r in sub if fl(r, "cand_err") > 3.0]
        print(f"\n  {name} fit refusals, {flt}: good {len(good)} / bad {len(bad)}; kept by")
        for key in ("cand_med", "cand_wmean"):
            for t in (5, 8, 10, 12, 15, 20):
                g = sum(1 for r in good if fl(r, key) <= t and fl(r, "cand_cov") >= 0.8)
                b = sum(1 for r in bad if fl(r, key) <= t and fl(r, "cand_cov") >= 0.8)
                print(
                    f"    {key} <= {t:2d}, cov >= 0.8: good {g} ({g / max(len(good), 1):.2f})"
                    f" / bad {b} ({b / max(len(bad), 1):.2f})"
                )


def auc(good, bad):
    """P(a good candidate's value < a bad one's), ties half."""
    g = sorted(x for x in good if not math.isnan(x))
    b = sorted(x for x in bad if not math.isnan(x))
    if not g or not b:
        return math.nan
    s = 0.0
    for x in g:
        lo = sum(1 for y in b if y > x)
        eq = sum(1 for y in b if y == x)
        s += lo + 0.5 * eq
    return s / (len(g) * len(b))


print("\n# AUC (P good < bad) on the fit refusals, all / sharp; 'cand - filt' = cand_med - filt_med")
for name, pat in SETS:
    fit = [r for r in rows(pat) if r["accepted"] == "0" and r["reason"] in FIT and fl(r, "cand_n") > 0]
    out = []
    for flt, fsel in [("all", lambda r: True), ("sharp", sharp)]:
        sub = [r for r in fit if fsel(r)]
        good = [r for r in sub if fl(r, "cand_err") < 1.5]
        bad = [r for r in sub if fl(r, "cand_err") > 3.0]
        vals = []
        for key in ("cand_med", "cand_wmean", "cand_spread"):
            vals.append(f"{key} {auc([fl(r, key) for r in good], [fl(r, key) for r in bad]):.2f}")
        dg = [fl(r, "cand_med") - fl(r, "filt_med") for r in good]
        db = [fl(r, "cand_med") - fl(r, "filt_med") for r in bad]
        vals.append(f"cand - filt {auc(dg, db):.2f}")
        out.append(f"{flt}: " + ", ".join(vals))
    print(f"  {name}: " + "; ".join(out))


def wrap_deg(x):
    return (x + 180.0) % 360.0 - 180.0


def with_offsets(rs):
    """Adds to each row `walk_off`: the circular mean of `filt_mean` (the window's mean
    direction residual where the filter has it) over the walk's earlier attempts, a
    causal estimate of the walk's offset (phone yaw, residual hard iron); NaN at first."""
    by_walk = {}
    for r in rs:
        by_walk.setdefault(r["log"], []).append(r)
    for ws in by_walk.values():
        ws.sort(key=lambda r: fl(r, "t_s"))
        s = c = 0.0
        for r in ws:
            r["walk_off"] = math.degrees(math.atan2(s, c)) if s or c else math.nan
            m = fl(r, "filt_mean")
            if not math.isnan(m):
                s += math.sin(math.radians(m))
                c += math.cos(math.radians(m))
    return rs


print(
    "\n# Fit refusals with an offset removed: p25 / p50 / p75 good | bad, AUC; oracle columns"
    "\n# (truth known): cand_omed (per-point, window's own mean at the truth removed),"
    "\n# ideal_med (no measurement noise), |cand_mean - truth_mean|; causal: |cand_mean - walk_off|"
)
for name, pat in SETS:
    rs = with_offsets(rows(pat))
    fit = [r for r in rs if r["accepted"] == "0" and r["reason"] in FIT and fl(r, "cand_n") > 0]
    for flt, fsel in [("all", lambda r: True), ("sharp", sharp)]:
        sub = [r for r in fit if fsel(r)]
        good = [r for r in sub if fl(r, "cand_err") < 1.5]
        bad = [r for r in sub if fl(r, "cand_err") > 3.0]
        feats = {
            "cand_med": lambda r: fl(r, "cand_med"),
            "cand_omed": lambda r: fl(r, "cand_omed"),
            "ideal_med": lambda r: fl(r, "ideal_med"),
            "|mean-truth|": lambda r: abs(wrap_deg(fl(r, "cand_mean") - fl(r, "truth_mean"))),
            "|mean-walk|": lambda r: abs(wrap_deg(fl(r, "cand_mean") - r["walk_off"])),
        }
        print(f"  {name} {flt} (good {len(good)} / bad {len(bad)}):")
        for k, fn in feats.items():
            g = [fn(r) for r in good]
            b = [fn(r) for r in bad]
            pg = "/".join(f"{q(g, p):.1f}" for p in (0.25, 0.5, 0.75))
            pb = "/".join(f"{q(b, p):.1f}" for p in (0.25, 0.5, 0.75))
            print(f"    {k:13s} {pg} | {pb}  AUC {auc(g, b):.2f}")

print("\n# Fit refusals kept by the causal |cand_mean - walk_off| <= T and cand_cov >= 0.8: good / bad")
for name, pat in SETS:
    rs = with_offsets(rows(pat))
    fit = [r for r in rs if r["accepted"] == "0" and r["reason"] in FIT and fl(r, "cand_n") > 0]
    for flt, fsel in [("all", lambda r: True), ("sharp", sharp)]:
        sub = [r for r in fit if fsel(r) and fl(r, "cand_cov") >= 0.8]
        good = [r for r in sub if fl(r, "cand_err") < 1.5]
        bad = [r for r in sub if fl(r, "cand_err") > 3.0]
        cells = []
        for t in (2, 3, 5, 8):
            g = sum(1 for r in good if abs(wrap_deg(fl(r, "cand_mean") - r["walk_off"])) <= t)
            b = sum(1 for r in bad if abs(wrap_deg(fl(r, "cand_mean") - r["walk_off"])) <= t)
            cells.append(f"<= {t}: {g} / {b}")
        print(f"  {name} {flt} ({len(good)} / {len(bad)}): " + "; ".join(cells))
