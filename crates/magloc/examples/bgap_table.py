#!/usr/bin/env python3
"""Per-walk MM/INS vs PF table from `magloc demo --baselines` reports, one per PF seed.

usage: bgap_table.py TAG [SEEDS]  (reads $BGAP_RUNS/TAG-seedN/report.json, default
/work/bgap-data/runs, written by bgap_run_seeds.sh; SEEDS default 7,1,2,3,4,5)

Per building: pooled RMS (the demo's figure) of MM/INS and of the PF per seed; per walk
RMS, mean and sd over walks; the paired per-walk difference MM/INS - PF (PF = mean of its
seeds' RMS on that walk), its mean, SE (sd / sqrt(n)) and median; walks where the PF is
better. The PF's seed spread is shown as the per-walk sd over seeds.
"""
import json
import math
import os
import sys
import statistics as st

tag = sys.argv[1]
seeds = [int(s) for s in (sys.argv[2] if len(sys.argv) > 2 else "7,1,2,3,4,5").split(",")]
runs = os.environ.get("BGAP_RUNS", "/work/bgap-data/runs")
reps = {s: json.load(open(f"{runs}/{tag}-seed{s}/report.json"))["buildings"] for s in seeds}


def pooled(tests, key):
    n = sum(t["solutions"][key]["n_points"] for t in tests)
    return math.sqrt(sum(t["solutions"][key]["rms_m"] ** 2 * t["solutions"][key]["n_points"] for t in tests) / n)


print(f"## {tag}: PF seeds {seeds}")
print("| building | walks | MM/INS pooled RMS m | PF pooled RMS m per seed (mean) | MM/INS per-walk RMS mean ± sd | PF per-walk RMS mean ± sd | paired Δ (MM/INS − PF) mean ± SE m | Δ median m | PF better (walks) | PF seed sd per walk m |")
print("|---|---|---|---|---|---|---|---|---|---|")
rows = {}
for b in sorted(reps[seeds[0]]):
    tests0 = reps[seeds[0]][b]["tests"]
    n = len(tests0)
    mi = [t["solutions"]["mm_ins"]["rms_m"] for t in tests0]
    for s in seeds:  # MM/INS is deterministic: the same in every seed's run
        assert [t["solutions"]["mm_ins"]["rms_m"] for t in reps[s][b]["tests"]] == mi
    pf_ws = [[reps[s][b]["tests"][w]["solutions"]["pf"]["rms_m"] for s in seeds] for w in range(n)]
    pf = [st.mean(x) for x in pf_ws]
    d = [a - p for a, p in zip(mi, pf)]
    se = st.stdev(d) / math.sqrt(n) if n > 1 else float("nan")
    sdw = st.mean([st.stdev(x) for x in pf_ws]) if len(seeds) > 1 else float("nan")
    pp = [pooled(reps[s][b]["tests"], "pf") for s in seeds]
    sd = lambda x: st.stdev(x) if len(x) > 1 else float("nan")
    print(f"| {b} | {n} | {pooled(tests0, 'mm_ins'):.3f} | {' / '.join(f'{x:.3f}' for x in pp)} ({st.mean(pp):.3f}) | "
          f"{st.mean(mi):.3f} ± {sd(mi):.3f} | {st.mean(pf):.3f} ± {sd(pf):.3f} | {st.mean(d):+.3f} ± {se:.3f} | "
          f"{st.median(d):+.3f} | {sum(x > 0 for x in d)} of {n} | {sdw:.3f} |")
    rows[b] = (tests0, mi, pf_ws)
print()
print("Walks in consecutive pairs (as the committed fixtures' two walks per building): pooled RMS of the pair, MM/INS - PF (mean over seeds)")
for b, (tests0, mi, pf_ws) in rows.items():
    ds = []
    for w in range(0, len(tests0) - 1, 2):
        pair = [tests0[w], tests0[w + 1]]
        pm = pooled(pair, "mm_ins")
        pp = st.mean(pooled([reps[s][b]["tests"][w], reps[s][b]["tests"][w + 1]], "pf") for s in seeds)
        ds.append(pm - pp)
    if ds:
        print(f"  {b}: {len(ds)} pairs, Δ {min(ds):+.3f} .. {max(ds):+.3f} (mean {st.mean(ds):+.3f}, sd {st.stdev(ds) if len(ds) > 1 else float('nan'):.3f}); PF better in {sum(d > 0 for d in ds)} of {len(ds)}")
print()
for b, (tests0, mi, pf_ws) in rows.items():
    print(f"{b} per walk (log, m, MM/INS RMS, PF RMS mean [min-max over seeds], Δ):")
    for t, a, p in zip(tests0, mi, pf_ws):
        name = t["log"].split("/")[-1]
        print(f"  {name:32s} {t['distance_m']:5.0f} {a:.3f}  {st.mean(p):.3f} [{min(p):.3f}-{max(p):.3f}]  {a - st.mean(p):+.3f}")
