"""Closed-loop matches the EKF gate refused, with the filter's and the match's error and
whether the `mm_ins` track lay on the map's coverage then; and per walk the share of the
track off the coverage and the error on / off it.

Usage: python3 gated_cover.py OUT [OUT ...]   (OUT as given to the `walk_diag` example:
reads OUT.events.csv and OUT.track.csv). Used in docs/results.md, "Reaching back into the
covered area".
"""
import bisect
import collections
import csv
import math
import sys


def main(outs):
    for out in outs:
        track = collections.defaultdict(list)
        for row in csv.DictReader(open(out + ".track.csv")):
            track[row["log"]].append(row)
        for log, rows in track.items():
            off = [r for r in rows if r["cov"] == "0"]
            on = [r for r in rows if r["cov"] == "1"]
            truth_on = sum(1 for r in rows if not math.isnan(float(r["mh"])))

            def mean(rs):
                return sum(float(r["err"]) for r in rs) / len(rs) if rs else float("nan")

            print(f"{out} {log}: track off coverage {len(off) / len(rows):.2f} "
                  f"(truth on it {truth_on / len(rows):.2f}); error on {mean(on):.2f} m, "
                  f"off {mean(off):.2f} m")
        for e in csv.DictReader(open(out + ".events.csv")):
            if e["solution"] != "MmIns" or e["gated"] != "1":
                continue
            rows = track[e["log"]]
            times = [float(r["t_s"]) for r in rows]
            i = min(bisect.bisect_left(times, float(e["t_s"])), len(rows) - 1)
            print(f"  gated {e['log']} t {e['t_s']}: filter {e['pred_err_m']} m off, "
                  f"match {e['match_err_m']} m off, track covered {rows[i]['cov']}")


if __name__ == "__main__":
    main(sys.argv[1:])
