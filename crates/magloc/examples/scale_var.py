#!/usr/bin/env python3
"""The walkers' step-length scale along the walks, from `scale_var`'s CSVs.

python3 scale_var.py BASELINE_M FILE.csv [FILE.csv ..]: per walk, the walk is cut into
consecutive baselines of BASELINE_M of truth path (truth interpolated every 0.25 s); on
each, ratio = truth path / PDR path (the PDR alone, `Pdr::propagated_m`). Per file: the
walks' mean ratio (spread across walks), the within-walk sd of the ratio, the sd of
successive differences / sqrt 2 (the part that is baseline-to-baseline noise), the lag-1
autocorrelation of the ratios within a walk, and the within-walk sd of a 3-baseline moving
mean (the slow part). With sparse truth (ILC, IPIN: the CSV's `mark` rows) baselines
start and end at truth marks only (no interpolated truth at their ends). Baselines with less than 0.3 BASELINE_M of PDR path are skipped.
"""
import csv
import math
import sys
from collections import defaultdict


def sd(v):
    if len(v) < 2:
        return float("nan")
    m = sum(v) / len(v)
    return math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1))


def main():
    base = float(sys.argv[1])
    for fn in sys.argv[2:]:
        walks = defaultdict(list)
        with open(fn) as f:
            for r in csv.DictReader(f):
                walks[r["log"]].append((float(r["pdr_path_m"]), float(r["tx"]), float(r["ty"]),
                                         r.get("mark", "0") == "1"))
        means, within, diffs, acs, slow, n_all = [], [], [], [], [], 0
        for rows in walks.values():
            rat = []
            sparse = any(r[3] for r in rows)
            if sparse:  # start at the first mark
                while rows and not rows[0][3]:
                    rows = rows[1:]
            if not rows:
                continue
            tp, p0, last = 0.0, rows[0][0], rows[0]
            for p, x, y, mk in rows[1:]:
                tp += math.hypot(x - last[1], y - last[2])
                last = (p, x, y)
                if tp >= base and (mk or not sparse):
                    dp = p - p0
                    if dp > 0.3 * base:
                        rat.append(tp / dp)
                    tp, p0 = 0.0, p
            if len(rat) < 4:
                continue
            n_all += len(rat)
            m = sum(rat) / len(rat)
            means.append(m)
            within.append(sd(rat))
            d = [b - a for a, b in zip(rat, rat[1:])]
            diffs.append(math.sqrt(sum(x * x for x in d) / len(d) / 2))
            c = [x - m for x in rat]
            den = sum(x * x for x in c)
            acs.append(sum(a * b for a, b in zip(c, c[1:])) / den if den > 0 else 0)
            mv = [sum(rat[i:i + 3]) / 3 for i in range(len(rat) - 2)]
            slow.append(sd(mv))
        k = len(means)
        med = lambda v: sorted(v)[len(v) // 2]
        print(f"{fn}: {k} walks, {n_all} baselines of {base} m; mean ratio {sum(means)/k:.3f} "
              f"(sd across walks {sd(means):.3f}); within-walk sd mean {sum(within)/k:.3f} "
              f"(median {med(within):.3f}); successive-diff sd/sqrt2 {sum(diffs)/k:.3f}; "
              f"lag-1 autocorr mean {sum(acs)/k:+.2f} (median {med(acs):+.2f}); "
              f"3-baseline moving-mean sd {sum(slow)/k:.3f}")


main()
