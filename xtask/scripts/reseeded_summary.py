#!/usr/bin/env python3
"""Summary of `cargo xtask synth --field-seed N --json FILE` runs (session 19, branch bldg19).

Usage: reseeded_summary.py FILE.json [FILE.json ...]

One row per (building, field seed): pooled INS / MM / MM/INS RMS, MM/INS success and
false accepts, the PF's pooled RMS, MM/INS - PF per walk (mean +- SE, walks where the PF
is better), and the same per phone; then per building the pooled figures over all seeds
(walk-level mean +- SE of MM/INS - PF over every walk of every seed, and the spread of
the per-seed means). A walk where the PF's RMS exceeds 1 m counts as "PF lost"; the
"both tracking" columns leave those walks out.
"""
import json
import math
import sys


def mean_se(xs):
    n = len(xs)
    if n == 0:
        return float("nan"), float("nan")
    m = sum(xs) / n
    if n < 2:
        return m, float("nan")
    v = sum((x - m) ** 2 for x in xs) / (n - 1)
    return m, math.sqrt(v / n)


rows = []
for path in sys.argv[1:]:
    r = json.load(open(path))
    seed = r.get("field_seed", 0)
    for b in r["buildings"]:
        d = b["configs"][0][1]
        pf = b["pf"][0][1] if b["pf"] else None
        rows.append((b["building"], seed, d, pf))

LOST_M = 1.0


def median(xs):
    xs = sorted(xs)
    n = len(xs)
    return float("nan") if n == 0 else (xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2]))


print("| building | field seed | INS RMS m | MM RMS m | MM/INS RMS m | success | false acc. | PF RMS m | MM/INS − PF per walk ± SE | median | PF better | PF lost | both tracking: Δ ± SE | midrange-1 Δ | midrange-2 Δ | worst walk MM/INS / PF m |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
pooled = {}
for name, seed, d, pf in sorted(rows, key=lambda x: (x[0], x[1])):
    succ = 100.0 * d["matches"] / d["attempted"] if d["attempted"] else float("nan")
    if pf:
        diff = [a - p for a, p in zip(d["rms_m"], pf["rms_m"])]
        m, se = mean_se(diff)
        better = sum(1 for x in diff if x > 0)
        per_phone = []
        for ph in ("midrange-1", "midrange-2"):
            dd = [x for x, w in zip(diff, d["walks"]) if ph in w]
            pm, pse = mean_se(dd)
            per_phone.append(f"{pm:+.3f} ± {pse:.3f} ({len(dd)})" if dd else "–")
        lost = sum(1 for p in pf["rms_m"] if p > LOST_M)
        kept = [a - p for a, p in zip(d["rms_m"], pf["rms_m"]) if p <= LOST_M and a <= LOST_M]
        km, kse = mean_se(kept)
        k = max(range(len(d["rms_m"])), key=lambda i: d["rms_m"][i])
        worst = f"{d['rms_m'][k]:.3f} / {pf['rms_m'][k]:.3f} ({d['walks'][k][:8]})"
        pooled.setdefault(name, []).append((seed, diff, d, pf))
        print(f"| {name} | {seed} | {d['ins_rms_m']:.2f} | {d['mm_rms_m']:.3f} | {d['pooled_rms_m']:.3f} | {succ:.1f} % | {d['false_accepts']} | {pf['pooled_rms_m']:.3f} | {m:+.3f} ± {se:.3f} | {median(diff):+.3f} | {better} of {len(diff)} | {lost} | {km:+.3f} ± {kse:.3f} | {per_phone[0]} | {per_phone[1]} | {worst} |")
    else:
        print(f"| {name} | {seed} | {d['ins_rms_m']:.2f} | {d['mm_rms_m']:.3f} | {d['pooled_rms_m']:.3f} | {succ:.1f} % | {d['false_accepts']} | – | – | – | – | – | – | – | – | – |")

print()
print("| building | seeds | walks | MM/INS pooled RMS m: mean (min-max) over seeds | false acc. | MM/INS walks > 1 m | MM/INS − PF per walk ± SE (all walks) | median | PF lost | both tracking: Δ ± SE | per-seed 'both tracking' means: min / max | walks PF better |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|")
for name in sorted(pooled):
    items = [it for it in pooled[name] if it[0] != 0]
    if not items:
        continue
    alld = [x for it in items for x in it[1]]
    m, se = mean_se(alld)
    means = [mean_se(it[1])[0] for it in items]
    sm, sse = mean_se(means)
    sd = sse * math.sqrt(len(means)) if len(means) > 1 else float("nan")
    rms = [it[2]["pooled_rms_m"] for it in items]
    fa = sum(it[2]["false_accepts"] for it in items)
    pfb = sum(1 for x in alld if x > 0)
    lost = sum(1 for it in items for p in it[3]["rms_m"] if p > LOST_M)
    mmbad = sum(1 for it in items for a in it[2]["rms_m"] if a > LOST_M)
    def kept(it):
        return [a - p for a, p in zip(it[2]["rms_m"], it[3]["rms_m"]) if p <= LOST_M and a <= LOST_M]
    allk = [x for it in items for x in kept(it)]
    km, kse = mean_se(allk)
    kmeans = [mean_se(kept(it))[0] for it in items]
    print(f"| {name} | {len(items)} (re-seeded) | {len(alld)} | {sum(rms)/len(rms):.3f} ({min(rms):.3f}-{max(rms):.3f}) | {fa} | {mmbad} | {m:+.3f} ± {se:.3f} | {median(alld):+.3f} | {lost} | {km:+.3f} ± {kse:.3f} | {min(kmeans):+.3f} / {max(kmeans):+.3f} | {pfb} of {len(alld)} |")
