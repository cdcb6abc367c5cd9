#!/usr/bin/env python3
"""Paired per-walk differences of an `xtask synth --json` file against its `/work/cfg/tz5.json`
row and against the PF (seed 7) of a reference synth JSON (default /work/ref/synth_x1_tz5.json,
or the same file when it ran the PF): `bgap13_table.py RUN.json [PF.json]`. Used in
docs/results.md, `### Building B's gap, session 13`."""
import json, sys, math
ref = json.load(open('/work/ref/synth_x1_tz5.json')) if len(sys.argv) < 3 else json.load(open(sys.argv[2]))
d = json.load(open(sys.argv[1]))
pf = {b['building']: dict(zip(b['pf'][0][1]['walks'], b['pf'][0][1]['rms_m'])) for b in ref['buildings'] if b['pf']}
def ms(x):
    n = len(x); m = sum(x)/n; sd = math.sqrt(sum((v-m)**2 for v in x)/(n-1)); return m, sd/math.sqrt(n)
for b in d['buildings']:
    B = b['building']; cfgs = dict((n, dict(zip(c['walks'], c['rms_m']))) for n, c in b['configs'])
    base = cfgs.get('/work/cfg/tz5.json')
    for n, c in b['configs']:
        r = dict(zip(c['walks'], c['rms_m'])); w = c['walks']
        s = f"{B} {n.split('/')[-1]:28s} pooled {c['pooled_rms_m']:.3f} fa {c['false_accepts']}"
        if base:
            m, se = ms([r[k]-base[k] for k in w]); bw = sum(r[k] < base[k]*0.9 for k in w), sum(r[k] > base[k]*1.1 for k in w)
            s += f" | vs tz5 {m:+.4f} ± {se:.4f} ({bw[0]}/{bw[1]})"
        if B in pf and all(k in pf[B] for k in w):
            m, se = ms([r[k]-pf[B][k] for k in w]); s += f" | vs PF {m:+.4f} ± {se:.4f} PF better {sum(r[k] > pf[B][k] for k in w)}"
        print(s)
