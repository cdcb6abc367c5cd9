#!/usr/bin/env python3
"""rf_walks.py BASE.json OTHER.json [PERTURBATION]: per-walk MM/INS differences (other
minus base) of two `xtask real-faults --json` reports, per set: walks better / worse by
more than 0.1 m, the largest changes, and the false accepts."""
import json, sys

base, other = (json.load(open(p)) for p in sys.argv[1:3])
pert = sys.argv[3] if len(sys.argv) > 3 else None


def walks(rep):
    out = {}
    for row in rep["rows"]:
        if pert and row["perturbation"] != pert or row["perturbation"] == "none":
            continue
        for f in row["stats"]["folds"]:
            for w in f["walks"]:
                out[(row["set"], f["fold"], w["log"])] = w
    return out


b, o = walks(base), walks(other)
for s in sorted({k[0] for k in b}):
    keys = [k for k in b if k[0] == s and k in o]
    d = [(o[k]["mm_ins_mean_m"] - b[k]["mm_ins_mean_m"], k) for k in keys]
    better = sum(1 for x, _ in d if x < -0.1)
    worse = sum(1 for x, _ in d if x > 0.1)
    fa_b = sum(b[k]["mm_ins_false_accepts"] for k in keys)
    fa_o = sum(o[k]["mm_ins_false_accepts"] for k in keys)
    mean = sum(x for x, _ in d) / max(len(d), 1)
    print(f"{s}: {len(d)} walks, mean Δ {mean:+.3f} m, better {better} / worse {worse} (> 0.1 m), false accepts {fa_b} -> {fa_o}")
    for x, k in sorted(d)[:3] + sorted(d)[-3:]:
        if abs(x) > 0.1:
            print(f"   {k[1]} {k[2]}: {b[k]['mm_ins_mean_m']:.2f} -> {o[k]['mm_ins_mean_m']:.2f}")
