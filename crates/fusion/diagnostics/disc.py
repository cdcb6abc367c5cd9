"""Discriminators of the closed loop's refused candidates: per feature of the
`disc_diag` example's rows (refused attempts whose candidate is not TooFewCoveredPoints),
its distribution over the candidates within 1.5 m of the truth ("good") and those more
than 3 m off ("bad"), per set, and the share of each kept by a threshold.

python3 disc.py TAG   (reads /tmp/disc/TAG_ipin{1..4}.csv, TAG_ilcF{1,2}_{0..4}.csv as
written by disc_run.sh; DISC_DIR overrides /tmp/disc). Used in docs/results.md,
"A discriminator for refused matches".
"""
import csv
import glob
import math
import os
import sys

D = os.environ.get("DISC_DIR", "/tmp/disc")
GOOD, BAD = 1.5, 3.0


def rows(tag, pat):
    out = []
    for p in sorted(glob.glob(f"{D}/{tag}_{pat}.csv")):
        for r in csv.DictReader(open(p)):
            r["fold"] = os.path.basename(p)
            out.append(r)
    return out


def f(r, k):
    try:
        return float(r[k])
    except ValueError:
        return float("nan")


def q(v, p):
    v = sorted(x for x in v if math.isfinite(x))
    if not v:
        return float("nan")
    return v[min(int(p * (len(v) - 1) + 0.5), len(v) - 1)]


FEATS = ["expl", "pstd", "rms", "runner_up", "sigma_m", "contrast_15", "contrast_3",
         "shape_contrast_3", "level_ut", "filter_ratio", "turn_deg"]
FIT = ("PoorFit", "FlatProfile", "NotConverged")
# Candidate filters: share of the good / bad refused fit-statistic candidates kept.
FILTERS = {
    "contrast_3 <= 0.25": lambda r: f(r, "contrast_3") <= 0.25,
    "shape_contrast_3 <= 0.25": lambda r: f(r, "shape_contrast_3") <= 0.25,
    "|turn| <= 2 deg": lambda r: abs(f(r, "turn_deg")) <= 2,
    "sigma <= 0.1 m": lambda r: f(r, "sigma_m") <= 0.1,
    "|turn| <= 2 & sigma <= 0.1": lambda r: abs(f(r, "turn_deg")) <= 2 and f(r, "sigma_m") <= 0.1,
    "+ contrast_3 <= 0.25": lambda r: abs(f(r, "turn_deg")) <= 2 and f(r, "sigma_m") <= 0.1
    and f(r, "contrast_3") <= 0.25,
}


def main(tag):
    sets = {"IPIN": rows(tag, "ipin*"), "ILC F1": rows(tag, "ilcF1_*"),
            "ILC F2": rows(tag, "ilcF2_*")}
    for name, rs in sets.items():
        ref = [r for r in rs if r["accepted"] == "0" and r["gated"] == "0"
               and r["reason"] not in ("TooFewCoveredPoints", "TooFewPoints", "-")]
        good = [r for r in ref if f(r, "cand_err") < GOOD]
        bad = [r for r in ref if f(r, "cand_err") > BAD]
        acc = [r for r in rs if r["accepted"] == "1"]
        accbad = [r for r in acc if f(r, "cand_err") > BAD]
        print(f"== {name}: attempts {len(rs)}, accepted {len(acc)} (> 3 m {len(accbad)}), "
              f"refused with a candidate {len(ref)}: good {len(good)}, bad {len(bad)}")
        reasons = sorted(set(r["reason"] for r in ref))
        for rs_ in reasons:
            g = sum(1 for r in good if r["reason"] == rs_)
            b = sum(1 for r in bad if r["reason"] == rs_)
            print(f"   {rs_:<20} good {g:4d} bad {b:4d}")
        print(f"   {'feature':<18} {'good p10/p50/p90':>26}   {'bad p10/p50/p90':>26}")
        for k in FEATS:
            gv = [f(r, k) for r in good]
            bv = [f(r, k) for r in bad]
            print(f"   {k:<18} {q(gv,.1):8.3f} {q(gv,.5):8.3f} {q(gv,.9):8.3f}   "
                  f"{q(bv,.1):8.3f} {q(bv,.5):8.3f} {q(bv,.9):8.3f}")
        fg = [r for r in good if r["reason"] in FIT]
        fb = [r for r in bad if r["reason"] in FIT]
        print(f"   fit-statistic refusals (PoorFit, FlatProfile, NotConverged): good {len(fg)}, "
              f"bad {len(fb)}; share kept by")
        for k, keep in FILTERS.items():
            kg = sum(1 for r in fg if keep(r))
            kb = sum(1 for r in fb if keep(r))
            print(f"     {k:<28} good {kg:4d} ({kg / max(len(fg), 1):.2f})  "
                  f"bad {kb:4d} ({kb / max(len(fb), 1):.2f})")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "def")
