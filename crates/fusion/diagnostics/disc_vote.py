"""Offline vote over refused candidates, on the `disc_diag` rows of the defaults' runs
(the fixes do not feed back): per set the attempts at which K of the fit-statistic
refusals (PoorFit, FlatProfile, NotConverged) passing a candidate filter, within the last
N attempts and within A m of the newest one's correction (all within A of their mean),
the oldest at least S attempts back, would give a fix; counted: fires, fires with the
candidate within 1.5 m of the truth ("g") and more than 3 m off ("b"), and those that
would move the filter more than 1 m closer to ("+") or farther from ("-") the truth.
A fix or an accepted match clears the votes (as `Navigator` does).

python3 disc_vote.py TAG   (reads /tmp/disc/TAG_*.csv as disc.py; DISC_DIR overrides).
Used in docs/results.md, "A discriminator for refused matches".
"""
import collections
import csv
import glob
import math
import os
import sys

D = os.environ.get("DISC_DIR", "/tmp/disc")
FIT = ("PoorFit", "FlatProfile", "NotConverged")


def f(r, k):
    try:
        return float(r[k])
    except ValueError:
        return float("nan")


def walks(tag, pat):
    out = collections.OrderedDict()
    for p in sorted(glob.glob(f"{D}/{tag}_{pat}.csv")):
        for r in csv.DictReader(open(p)):
            out.setdefault((p, r["log"]), []).append(r)
    return out


def agree(cs, a):
    n = len(cs)
    mx = sum(c[0] for c in cs) / n
    my = sum(c[1] for c in cs) / n
    return all(math.hypot(c[0] - mx, c[1] - my) <= a for c in cs)


def fires(ws, k, n, s, a, keep):
    out = []
    for v in ws.values():
        pend = []
        for i, r in enumerate(v):
            if r["accepted"] == "1":
                pend = []
                continue
            pend = [p for p in pend if i - p[0] < n]
            if not (r["gated"] == "0" and r["reason"] in FIT and keep(r)):
                continue
            c = (f(r, "corr_x"), f(r, "corr_y"))
            pend.append((i, c))
            near = [p for p in pend if math.hypot(p[1][0] - c[0], p[1][1] - c[1]) <= a]
            if len(near) >= k and i - near[0][0] >= s and agree([p[1] for p in near], a):
                out.append((f(r, "cand_err"), f(r, "filt_err")))
                pend = []
    return out


FILTERS = {
    "none": lambda r: True,
    "contrast_3 <= 0.25": lambda r: f(r, "contrast_3") <= 0.25,
    "|turn| <= 2, sigma <= 0.1": lambda r: abs(f(r, "turn_deg")) <= 2 and f(r, "sigma_m") <= 0.1,
    "both": lambda r: abs(f(r, "turn_deg")) <= 2 and f(r, "sigma_m") <= 0.1
    and f(r, "contrast_3") <= 0.25,
}


def main(tag):
    sets = {"IPIN": walks(tag, "ipin*"), "ILC F1": walks(tag, "ilcF1_*"),
            "ILC F2": walks(tag, "ilcF2_*")}
    print("filter                      K  N  S |" + "|".join(
        f" {s:<6} fires  g  b  +  - " for s in sets))
    for name, keep in FILTERS.items():
        for k, n, s in [(3, 15, 7), (4, 15, 7), (4, 15, 10)]:
            line = f"{name:<27} {k} {n:2d} {s:2d} |"
            for w in sets.values():
                fz = fires(w, k, n, s, 1.0, keep)
                g = sum(1 for e, _ in fz if e < 1.5)
                b = sum(1 for e, _ in fz if e > 3)
                imp = sum(1 for e, fe in fz if e < fe - 1)
                wor = sum(1 for e, fe in fz if e > fe + 1)
                line += f"        {len(fz):4d} {g:3d} {b:2d} {imp:2d} {wor:2d} |"
            print(line)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "def")
