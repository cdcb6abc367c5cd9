#!/usr/bin/env python3
"""The closed loop's heading error across the IPIN turn-around stands (session 17).

`python3 turn_closed.py OUT_r1.csv OUT_r2.csv ...` on `drift_diag` outputs (one per IPIN
fold: `drift_diag gsd OUT_rK --survey <the other reps> --test <rep K>`). A stand is a
truth position held > 10 s; the walk in / out are the truth's straight runs before and
after it. Per stand: the mean of (filter heading − truth direction) over the walk in
(its start + 0.5 s to the arrival − 2.5 s, before the turn) and over the walk out (the
departure + 1.5 s to its end − 0.5 s): its change is the heading error's jump (the phone's
offset in the hand taken as constant); also the heading sigma after the stand and the
fixes accepted over the walk out.
"""
import csv
import math
import statistics as st
import sys
from pathlib import Path

# wrap_deg and circ_mean_deg are shared with the IPIN diagnostics (crates/fusion/diagnostics).
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "fusion" / "diagnostics"))
from ipin_common import circ_mean_deg, wrap_deg  # noqa: E402


rows = {}
for p in sys.argv[1:]:
    for r in csv.DictReader(open(p)):
        rows.setdefault(r["log"], []).append(
            (float(r["t_s"]), float(r["hdg_deg"]), float(r["hdg_sd_deg"]), float(r["tx"]), float(r["ty"]), int(r["fixes"])))
jumps = []
for log, v in sorted(rows.items()):
    # Runs of a constant truth position.
    k = 0
    while k < len(v):
        j = k
        while j + 1 < len(v) and math.hypot(v[j + 1][3] - v[k][3], v[j + 1][4] - v[k][4]) < 0.01:
            j += 1
        if v[j][0] - v[k][0] > 10.0 and k > 0 and j + 1 < len(v):
            t_arr, t_dep = v[k][0], v[j][0]
            # Straight runs: the truth's direction within 2° of the one next to the stand.
            def run(idx, step):
                d0 = None
                i = idx
                while 0 < i < len(v) - 1:
                    a, b = v[i], v[i + step]
                    if math.hypot(b[3] - a[3], b[4] - a[4]) < 1e-6:
                        i += step
                        continue
                    d = math.degrees(math.atan2((b[4] - a[4]) * step, (b[3] - a[3]) * step))
                    if d0 is None:
                        d0 = d
                    elif abs(wrap_deg(d - d0)) > 2.0:
                        break
                    i += step
                return i, d0
            i_in, d_in = run(k - 1, -1)
            i_out, d_out = run(j + 1, 1)
            t_in0, t_out1 = v[i_in][0], v[i_out][0]
            w_in = [x for x in v if t_in0 + 0.5 <= x[0] <= t_arr - 2.5]
            w_out = [x for x in v if t_dep + 1.5 <= x[0] <= t_out1 - 0.5]
            if len(w_in) >= 4 and len(w_out) >= 4 and d_in is not None and d_out is not None:
                e_in = circ_mean_deg([wrap_deg(x[1] - d_in) for x in w_in])
                e_out = circ_mean_deg([wrap_deg(x[1] - d_out) for x in w_out])
                sd_after = w_out[0][2]
                fixes = w_out[-1][5] - w_out[0][5]
                jumps.append((log, wrap_deg(e_out - e_in), sd_after, fixes, e_in, e_out))
                print(f"{log[19:-4]:28} heading error walk in {e_in:6.1f} walk out {e_out:6.1f} jump {wrap_deg(e_out - e_in):6.1f}° "
                      f"(sigma after {sd_after:4.1f}°, fixes over the walk out {fixes})")
        k = j + 1
j = [x[1] for x in jumps]
print(f"CLOSED n {len(j)}: heading jump mean {st.mean(j):.2f} median {st.median(j):.2f} rms {math.sqrt(sum(x * x for x in j) / len(j)):.2f}; "
      f"|error| walk in {st.mean(abs(x[4]) for x in jumps):.1f} walk out {st.mean(abs(x[5]) for x in jumps):.1f}; "
      f"sigma after mean {st.mean(x[2] for x in jumps):.2f}°")
