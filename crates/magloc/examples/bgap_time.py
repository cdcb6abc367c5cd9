#!/usr/bin/env python3
"""MM/INS, PF and INS RMS error by time since each walk's first truth instant, on
`bgap_diag` outputs (standard library only).

usage: bgap_time.py OUT.track.csv [OUT2.track.csv ..]

Bins 0-5, 5-10, 10-15, 15-20, 20-30, 30-45, 45-60, 60-90 and >= 90 s, pooled over the
file's walks. Used in docs/results.md, `### Building B's gap in time (session 26)`.
"""
import collections
import csv
import math
import sys

BINS = [0, 5, 10, 15, 20, 30, 45, 60, 90, math.inf]


def main(paths):
    for path in paths:
        by = collections.defaultdict(list)
        with open(path) as f:
            for r in csv.DictReader(f):
                by[r["log"]].append(r)
        agg = collections.defaultdict(lambda: [0, 0.0, 0.0, 0.0])
        for rows in by.values():
            t0 = float(rows[0]["t_s"])
            for r in rows:
                t = float(r["t_s"]) - t0
                b = max(i for i in range(len(BINS) - 1) if t >= BINS[i])
                tx, ty = float(r["tx"]), float(r["ty"])
                a = agg[b]
                a[0] += 1
                for k, (x, y) in enumerate([("mx", "my"), ("px", "py"), ("ix", "iy")]):
                    a[k + 1] += (float(r[x]) - tx) ** 2 + (float(r[y]) - ty) ** 2
        print(f"## {path}\n")
        print("| time since the start, s | instants | MM/INS RMS m | PF RMS m | INS RMS m |")
        print("|---|---|---|---|---|")
        for b in sorted(agg):
            n, em, ep, ei = agg[b]
            hi = "" if BINS[b + 1] == math.inf else str(BINS[b + 1])
            rms = [math.sqrt(v / n) for v in (em, ep, ei)]
            print(f"| {BINS[b]}-{hi} | {n} | {rms[0]:.3f} | {rms[1]:.3f} | {rms[2]:.3f} |")
        print()


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
