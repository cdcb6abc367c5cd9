#!/usr/bin/env python3
"""Errors of `magloc locate --all-solutions` at an ILC log's waypoints.

usage: ilc_walk_errors.py LOG.txt TRACK.csv

TRACK.csv from `magloc locate --map M --out TRACK.csv --all-solutions LOG.txt` (started at
the first waypoint, as `eval` does). The log's clock is taken from its first waypoint,
which is where the track starts. One line per waypoint: the truth, the INS and the
closed loop (MM/INS) positions nearest in time, their errors and the closed loop's heading
(degrees from east, counter-clockwise). Used in docs/results.md, session 22.
"""
import csv
import math
import sys


def main():
    log, track = sys.argv[1], sys.argv[2]
    marks = [l.split("\t") for l in open(log) if "\tTYPE_WAYPOINT\t" in l]
    tracks = {}
    for r in csv.DictReader(open(track)):
        h = float(r["heading_deg"]) if r["heading_deg"] else math.nan
        tracks.setdefault(r["solution"], []).append(
            (float(r["t_s"]), float(r["x_m"]), float(r["y_m"]), h)
        )
    first = tracks["mm_ins"][0][0]
    t0 = int(marks[0][0]) / 1000 - first
    for m in marks:
        t, x, y = int(m[0]) / 1000 - t0, float(m[2]), float(m[3])
        row = f"t {t:6.1f} s truth ({x:6.1f}, {y:5.1f})"
        for s in ("ins", "mm_ins"):
            p = min(tracks[s], key=lambda q: abs(q[0] - t))
            row += f" | {s} ({p[1]:6.1f}, {p[2]:5.1f}) error {math.hypot(p[1] - x, p[2] - y):5.1f}"
        p = min(tracks["mm_ins"], key=lambda q: abs(q[0] - t))
        row += f" heading {p[3]:5.0f}"
        print(row)


if __name__ == "__main__":
    main()
