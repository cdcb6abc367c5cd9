"""mm_ins error at the landmarks of IPIN walks, before and after the turn-around stand,
per walk and pooled, for one or more `walk_diag` track CSVs of the same walks; then
p75 and max over all landmarks (the first, the start, left out).

python3 ipin_halves.py TRACK.csv [TRACK2.csv ...]"""
import sys
from ipin_common import landmarks, tracks, Track, stand_index

runs = [tracks(p) for p in sys.argv[1:]]
pooled = [[[], []] for _ in runs]
print("walk | per CSV: mm_ins mean before / after / all ; INS before / after (m)")
for log in sorted(runs[0]):
    posi = landmarks(log)
    k = stand_index(posi)
    s = f"{log.replace('IPIN2023_T3_Training', ''):27s}"
    for j, run in enumerate(runs):
        t = Track(run[log], posi)
        e = [t.value(p[0], "err") for p in posi[1:]]
        ie = [t.value(p[0], "ins_err") for p in posi[1:]]
        b, a = e[:k], e[k:]
        m = lambda v: sum(v) / len(v)
        s += f" | {m(b):5.2f} {m(a):5.2f} {m(e):5.2f} ; {m(ie[:k]):5.2f} {m(ie[k:]):5.2f}"
        pooled[j][0] += b
        pooled[j][1] += a
    print(s)
for j, (b, a) in enumerate(pooled):
    v = sorted(b + a)
    print(f"{sys.argv[1 + j]}: before {sum(b) / len(b):.2f} (n {len(b)}), after {sum(a) / len(a):.2f} (n {len(a)}), all {sum(v) / len(v):.2f}, p75 {v[int(0.75 * (len(v) - 1))]:.2f}, max {v[-1]:.2f}")
