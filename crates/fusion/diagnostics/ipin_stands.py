"""The turn-around stand of every IPIN walk in a `walk_diag` track CSV: the truth's turn
(direction of the segment after the stand minus the one before), the jump of the INS's
and of mm_ins's direction error across it, and the error of the raw gyro's rotation
about the vertical (zero bias) from mid-segment to mid-segment; then mean and RMS.

python3 ipin_stands.py TRACK.csv"""
import math, sys, bisect
from ipin_common import landmarks, tracks, Track, stand_index, vertical_rotation, wrap_deg

print("log                        stand_s truth_turn ins_jump mm_ins_jump raw_gyro_err")
acc = {"ins": [], "mm_ins": [], "raw": []}
for log, rows in sorted(tracks(sys.argv[1]).items()):
    posi = landmarks(log)
    k = stand_index(posi)
    if k is None or k < 1 or k + 2 >= len(posi):
        continue
    t = Track(rows, posi)
    a0, a1, b0, b1 = posi[k - 1][0], posi[k][0], posi[k + 1][0], posi[k + 2][0]
    jump = {}
    hb, _ = t.direction_deg(a0, a1, "tx", "ty")
    ha, _ = t.direction_deg(b0, b1, "tx", "ty")
    for name, kx, ky in (("ins", "ix", "iy"), ("mm_ins", "x", "y")):
        before, _ = t.direction_deg(a0, a1, kx, ky)
        after, _ = t.direction_deg(b0, b1, kx, ky)
        jump[name] = wrap_deg(wrap_deg(after - ha) - wrap_deg(before - hb))
    gt, gc = vertical_rotation(log)
    rot = lambda x: gc[min(bisect.bisect_left(gt, x), len(gc) - 1)]
    raw = wrap_deg(rot((b0 + b1) / 2) - rot((a0 + a1) / 2) - wrap_deg(ha - hb))
    jump["raw"] = raw
    for n in acc:
        acc[n].append(jump[n])
    print(f"{log.replace('IPIN2023_T3_Training', ''):27s} {b0 - a1:6.1f} {wrap_deg(ha - hb):9.1f} {jump['ins']:8.1f} {jump['mm_ins']:10.1f} {raw:11.1f}")
for n, v in acc.items():
    if v:
        print(f"{n}: mean {sum(v) / len(v):.1f}, RMS {math.sqrt(sum(x * x for x in v) / len(v)):.1f} deg over {len(v)} stands")
