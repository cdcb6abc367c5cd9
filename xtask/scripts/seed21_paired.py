#!/usr/bin/env python3
"""Paired per-fold differences of two `xtask real-faults --json` outputs (docs/results.md,
`### Step sigma from the survey walks (session 21, branch seed21)`).

seed21_paired.py BASE.json OTHER.json: per set and perturbation, the MM/INS mean of each,
OTHER − BASE ± the SE of the per-fold paired differences, and the false accepts.
"""
import json, math, sys

def rows(p):
    return {(r["set"], r["perturbation"]): r for r in json.load(open(p))["rows"]}

a, b = rows(sys.argv[1]), rows(sys.argv[2])
for k in a:
    if k not in b:
        continue
    sa, sb = a[k]["stats"], b[k]["stats"]
    fa, fb = sa["fold_mm_ins_mean_m"], sb["fold_mm_ins_mean_m"]
    d = [y - x for x, y in zip(fa, fb)]
    m = sum(d) / len(d)
    se = math.sqrt(sum((x - m) ** 2 for x in d) / (len(d) - 1) / len(d)) if len(d) > 1 else 0
    fal = lambda s: s.get("false_accepts", s.get("mm_ins_false_accepts", "?"))
    print(f"{k[0]:<7} {k[1]:<12} {sa['mm_ins_mean_m']:.2f} -> {sb['mm_ins_mean_m']:.2f}  "
          f"{m:+.2f} ± {se:.2f}  FA {fal(sa)} -> {fal(sb)}")
