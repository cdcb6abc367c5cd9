#!/usr/bin/env python3
"""Per-walk MM/INS RMS of an `xtask synth --json` file against the PF (seed 7) of
/work/ref/synth_final.json (or the file given by SYNTH_PF_REF): mean ± SE of the paired
difference per building and config, and the walks where the PF is better.

python3 synth_vs_pf.py RUN.json [RUN.json ..]  (docs/results.md, session 15)
"""
import os
import json,math,sys
ref = json.load(open(os.environ.get("SYNTH_PF_REF", "/work/ref/synth_final.json")))
pf={b['building']:b['pf'][0][1] for b in ref['buildings']}
for fn in sys.argv[1:]:
    r=json.load(open(fn))
    for b in r['buildings']:
        P=pf[b['building']]; pr=dict(zip(P['walks'],P['rms_m']))
        for name,c in b['configs']:
            d=[x-pr[w] for w,x in zip(c['walks'],c['rms_m'])]
            n=len(d); m=sum(d)/n; sd=math.sqrt(sum((x-m)**2 for x in d)/(n-1))
            print(fn.split('/')[-1], b['building'], name.split('/')[-1], f"vs PF {m:+.3f} ± {sd/math.sqrt(n):.3f}, PF better {sum(1 for x in d if x>0)} of {n}")
