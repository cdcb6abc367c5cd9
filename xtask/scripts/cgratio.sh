#!/bin/bash
# usage: cgratio.sh BIN TAG BUILDING [extra json merged]; instruction-count ratio PF above PDR / MM/INS-only above PDR
# Needs valgrind (callgrind_annotate). BIN = a release `magloc`; TAG names the /tmp outputs; BUILDING = A, B or C.
# `cargo xtask cost --config FILE` is the same measurement as a command (all buildings, a config file); this
# script stays for the figures of docs/results.md that cite it (an extra JSON merged on the defaults, k instr/attempt).
BIN=$1; TAG=$2; B=$3; EXTRA=${4:-'{}'}
python3 - "$EXTRA" > /tmp/cgratio-$TAG-$B.json <<'PY'
import json,sys
c={"navigator":{"integration":{"open_loop":False}},"baselines":{"grid":{"radius_m":0.1,"angle_range_rad":0.001}}}
e=json.loads(sys.argv[1])
def merge(a,b):
    for k,v in b.items():
        if isinstance(v,dict): merge(a.setdefault(k,{}),v)
        else: a[k]=v
merge(c,e); print(json.dumps(c))
PY
valgrind --tool=callgrind --callgrind-out-file=/tmp/cgratio-$TAG-$B.out $BIN demo --quiet --baselines --buildings $B --config /tmp/cgratio-$TAG-$B.json --out /tmp/cgratio-$TAG-$B >/dev/null 2>&1
callgrind_annotate --inclusive=yes /tmp/cgratio-$TAG-$B.out 2>/dev/null > /tmp/cgratio-$TAG-$B.txt
python3 - /tmp/cgratio-$TAG-$B.txt $TAG $B /tmp/cgratio-$TAG-$B/report.json <<'PY'
import sys,re,json
d={}
for l in open(sys.argv[1]):
    m=re.match(r'\s*([\d,]+) \(.*?\)\s+\S*?:(\S+) \[',l)
    if m:
        d.setdefault(m.group(2),int(m.group(1).replace(',','')))
run=d.get('fusion::runner::run_on', d.get('fusion::runner::run_on_observed', 0))/2;  # run_on is inlined under LTO
pf=d['baselines::runner::run_pf']; pdr=d['baselines::runner::run_pdr']
r=json.load(open(sys.argv[4]))['buildings'][sys.argv[3]]
att=r['timing']['mm_ins_only']['updates']
print(f"{sys.argv[2]} {sys.argv[3]}: instr M: pf {pf/1e6:.0f} pdr {pdr/1e6:.0f} mm_ins_only {run/1e6:.0f} | above-INS ratio {(pf-pdr)/(run-pdr):.2f} | MM above INS {(run-pdr)/att/1e3:.0f} k instr/attempt ({att} attempts) | match_closed {d.get('fusion::navigator::Navigator::match_closed',0)/2/att/1e3:.0f} k/attempt | rms mm_ins {r['summary']['mm_ins']['rms_m']:.3f} pf {r['summary']['pf']['rms_m']:.3f}")
PY
