#!/usr/bin/env python3
"""Do the matcher's covariance axes predict the accepted matches' errors? (branch aniso,
`### Anisotropic match noise` in docs/results.md)

usage: aniso_eig.py CSV.. (the per-match CSVs of the `bgap_cov` example: log, t_s, error
ex / ey, matcher covariance cxx / cxy / cyy)

Per file: the matcher's axis ratio sqrt(λ_max / λ_min) (quartiles, p90), the RMS error
along its weak (major) and strong (minor) axis, and the same binned by that ratio.
"""
import csv
import math
import statistics as st
import sys

for path in sys.argv[1:]:
    rows = []
    for r in csv.DictReader(open(path)):
        ex, ey, a, c, d = (float(r[k]) for k in ("ex", "ey", "cxx", "cxy", "cyy"))
        m, q = (a + d) / 2, math.sqrt((a - d) ** 2 / 4 + c * c)
        hi, lo = m + q, max(m - q, 1e-12)
        th = 0.5 * math.atan2(2 * c, a - d)
        vx, vy = math.cos(th), math.sin(th)
        rows.append((math.sqrt(hi / lo), (ex * vx + ey * vy) ** 2, (-ex * vy + ey * vx) ** 2))
    rat = sorted(r[0] for r in rows)
    q = lambda p: rat[int(p * (len(rat) - 1))]
    weak = math.sqrt(st.mean(r[1] for r in rows))
    strong = math.sqrt(st.mean(r[2] for r in rows))
    print(f"{path}: {len(rows)} matches; matcher axis ratio p25 / median / p75 / p90 "
          f"{q(0.25):.2f} / {q(0.5):.2f} / {q(0.75):.2f} / {q(0.9):.2f}; error RMS weak / strong axis {weak:.3f} / {strong:.3f} m")
    bins = {}
    for r in rows:
        bins.setdefault(min(math.floor(r[0] * 2) / 2, 4.0), []).append(r)
    for k in sorted(bins):
        b = bins[k]
        w, s = math.sqrt(st.mean(r[1] for r in b)), math.sqrt(st.mean(r[2] for r in b))
        print(f"  ratio {k:.1f}{'+' if k == 4.0 else '-' + format(k + 0.5, '.1f')}: {len(b):5d} matches, weak / strong {w:.3f} / {s:.3f} m, ratio {w / s:.2f}")
