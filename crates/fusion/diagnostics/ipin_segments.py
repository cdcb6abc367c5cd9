"""Per segment between consecutive landmarks of one IPIN walk: the truth's direction and
length, and per track (mm_ins of each `walk_diag` track CSV, then the INS of the first)
the direction error, length ratio and the error at the segment's end.

python3 ipin_segments.py LOG TRACK.csv [TRACK2.csv ...]"""
import math, sys
from ipin_common import landmarks, tracks, Track, wrap_deg

log = sys.argv[1]
posi = landmarks(log)
ts = [Track(tracks(p)[log], posi) for p in sys.argv[2:]]
cols = [(t, "x", "y") for t in ts] + [(ts[0], "ix", "iy")]
print("segment  dt_s  truth_m truth_deg | per track: direction error deg, length ratio, end error m")
for k in range(len(posi) - 1):
    a, b = posi[k][0], posi[k + 1][0]
    h, L = ts[0].direction_deg(a, b, "tx", "ty")
    B = ts[0].at(b, "tx", "ty")
    s = f"{k + 1:2d}-{k + 2:2d} {b - a:6.1f} {L:6.2f} {h:7.1f} |"
    for t, kx, ky in cols:
        hh, l = t.direction_deg(a, b, kx, ky)
        q = t.at(b, kx, ky)
        e = math.hypot(q[0] - B[0], q[1] - B[1])
        if L > 0.5:
            s += f" {wrap_deg(hh - h):6.1f} {l / L:5.2f} {e:5.2f} |"
        else:
            s += f"    nan   nan {e:5.2f} |"
    print(s)
