#!/usr/bin/env python3
"""Paired per-walk MM/INS table of a configuration against the defaults, from `magloc demo`
reports (branch aniso, `### Anisotropic match noise` in docs/results.md).

usage: aniso_table.py DEFAULT_REPORT_DIR CONFIG_REPORT_DIR.. [--pf TAG] [--pf-runs DIR]

Per building: pooled MM/INS RMS (the demo's figure) at the defaults and under the config;
the paired per-walk difference config − defaults (mean ± SE = sd / sqrt(n), walks better);
with --pf TAG (the bgap runs TAG-seedN/report.json of `bgap_run_seeds.sh`, seeds 7,1-5):
the per-walk gap MM/INS − PF (PF = mean over seeds) at the defaults and under the config
(mean ± SE, median), and the share of the defaults' mean gap closed.
"""
import json
import math
import os
import statistics as st
import sys

args = sys.argv[1:]
pf_tag, pf_runs = None, "/work/bgap-data/runs"
if "--pf" in args:
    i = args.index("--pf"); pf_tag = args[i + 1]; del args[i:i + 2]
if "--pf-runs" in args:
    i = args.index("--pf-runs"); pf_runs = args[i + 1]; del args[i:i + 2]
load = lambda d: json.load(open(os.path.join(d, "report.json")))["buildings"]
base = load(args[0])
pf = None
if pf_tag:
    pf = [load(f"{pf_runs}/{pf_tag}-seed{s}") for s in (7, 1, 2, 3, 4, 5)]


def pooled(tests):
    n = sum(t["solutions"]["mm_ins"]["n_points"] for t in tests)
    return math.sqrt(sum(t["solutions"]["mm_ins"]["rms_m"] ** 2 * t["solutions"]["mm_ins"]["n_points"] for t in tests) / n)


def mse(d):
    return f"{st.mean(d):+.3f} ± {st.stdev(d) / math.sqrt(len(d)):.3f}" if len(d) > 1 else f"{d[0]:+.3f}"


hdr = "| config | building | walks | MM/INS pooled RMS m (defaults → config) | Δ per walk mean ± SE m | Δ median m | better / worse walks | false acc. |"
if pf:
    hdr += " gap to PF per walk mean ± SE, defaults → config m | gap closed (mean) | gap median, defaults → config m |"
print(hdr)
print("|" + "---|" * (hdr.count("|") - 1))
for d in args[1:]:
    cfg = load(d)
    for b in sorted(base):
        t0, t1 = base[b]["tests"], cfg[b]["tests"]
        assert [t["log"] for t in t0] == [t["log"] for t in t1]
        r0 = [t["solutions"]["mm_ins"]["rms_m"] for t in t0]
        r1 = [t["solutions"]["mm_ins"]["rms_m"] for t in t1]
        dd = [y - x for x, y in zip(r0, r1)]
        fa = sum(t["solutions"]["mm_ins"].get("false_accepts", 0) or 0 for t in t1)
        row = (f"| {os.path.basename(d.rstrip('/'))} | {b} | {len(t0)} | {pooled(t0):.3f} → {pooled(t1):.3f} | {mse(dd)} | {st.median(dd):+.3f} | "
               f"{sum(x < -1e-9 for x in dd)} / {sum(x > 1e-9 for x in dd)} | {fa} |")
        if pf:
            p = [st.mean(r[b]["tests"][w]["solutions"]["pf"]["rms_m"] for r in pf) for w in range(len(t0))]
            for r in pf:
                assert [t["log"] for t in r[b]["tests"]] == [t["log"] for t in t0]
            g0 = [x - q for x, q in zip(r0, p)]
            g1 = [x - q for x, q in zip(r1, p)]
            row += (f" {mse(g0)} → {mse(g1)} | {(st.mean(g0) - st.mean(g1)) / st.mean(g0) * 100:.0f} % |"
                    f" {st.median(g0):+.3f} → {st.median(g1):+.3f} |")
        print(row)
