#!/usr/bin/env python3
"""Heading-error models of the ILC cross-validation tracks (issue 6), on the JSON lines of
`cargo run --release -p magloc --example ilc_heading`: per walk and solution, the mean
error after the best (a) constant heading offset, (b) heading drift linear in time from
zero at the start, (c) both, (d) both and a scale, applied to the track's 0.1 s
increments (coordinate descent on the mean error at the truth instants). Also the
direction error of every truth segment of 3 m or more (track displacement between the
segment's two marks against the segment), binned by the distance walked.
Python stdlib only.

usage: crates/magloc/examples/ilc_heading_drift.py TRACKS.jsonl
"""

import bisect
import cmath
import json
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from ilc_heading import pct, pos_at, wrap_deg  # noqa: E402


def fit(w, sol):
    tr=w['truth']; trk=w[sol]
    t0=tr[0][0]
    ts=[p[0] for p in trk]
    z=[complex(p[1],p[2]) for p in trk]
    dz=[z[i+1]-z[i] for i in range(len(z)-1)]
    tm=[0.5*(ts[i]+ts[i+1])-t0 for i in range(len(z)-1)]
    idx=[]; tz=[]
    for t,x,y in tr[1:]:
        i=bisect.bisect_right(ts,t)-1
        if i<0 or i>=len(ts)-1: continue
        idx.append(i); tz.append(complex(x,y))
    if not idx: return None
    z0=complex(tr[0][1],tr[0][2])
    # start of track at t0
    i0=bisect.bisect_right(ts,t0)-1; i0=max(i0,0)
    def err(a,b,s=1.0):
        # corrected track: z0 + sum over k>=i0 of s*e^{i(a+b t)} dz_k
        acc=z0; k=i0; tot=0; j=0
        out=0.0
        for i,zt in zip(idx,tz):
            while k<i:
                acc+= s*cmath.exp(1j*(a+b*tm[k]))*dz[k]; k+=1
            out+=abs(acc-zt)
        return out/len(idx)
    def descend(a,b,s,free):
        e=err(a,b,s); st=[math.radians(2),math.radians(0.05),0.05]
        while max(st[0],st[1]*30,st[2])>1e-4:
            imp=False
            for d in range(3):
                if not free[d]: continue
                for sg in (-1,1):
                    v=[a,b,s]; v[d]+=sg*st[d]
                    ne=err(*v)
                    if ne<e: a,b,s=v; e=ne; imp=True
            if not imp: st=[x/2 for x in st]
        return a,b,s,e
    e0=err(0,0)
    # coarse start for a
    ba=min((err(math.radians(k),0),math.radians(k)) for k in range(-60,61,3))[1]
    A=descend(ba,0,1,(1,0,0))
    bb=min((err(0,math.radians(k*0.05)),math.radians(k*0.05)) for k in range(-40,41))[1]
    B=descend(0,bb,1,(0,1,0))
    C=descend(A[0],B[1],1,(1,1,0))
    C2=descend(A[0],0,1,(1,1,0))
    if C2[3]<C[3]: C=C2
    D=descend(C[0],C[1],1,(1,1,1))
    dur=tr[-1][0]-t0
    return dict(n=len(idx),e0=e0,A=A,B=B,C=C,D=D,dur=dur)
def segments(path):
    bins={}
    for line in open(path):
        w=json.loads(line)
        tr=w['truth']; t0=tr[0][0]
        for sol in ('ins','mm_ins'):
            trk=w[sol]
            acc=0
            for a,b in zip(tr,tr[1:]):
                L=math.hypot(b[1]-a[1],b[2]-a[2])
                mid=acc+L/2; acc+=L
                if L<3: continue
                pa=pos_at(trk,a[0]); pb=pos_at(trk,b[0])
                if pa is None or pb is None: continue
                li=math.hypot(pb[0]-pa[0],pb[1]-pa[1])
                if li<1.5: continue
                d=wrap_deg(math.degrees(math.atan2(pb[1]-pa[1],pb[0]-pa[0])-math.atan2(b[2]-a[2],b[1]-a[1])))
                k=min(int(mid//10),8)
                bins.setdefault((sol,k),[]).append(d)
    for sol in ('ins','mm_ins'):
        print(sol)
        for k in range(9):
            v=bins.get((sol,k),[])
            if not v: continue
            rms=math.sqrt(sum(x*x for x in v)/len(v))
            print(f"  arc {k*10:3d}-{k*10+10 if k<8 else 999:3d} m: n {len(v):4d} mean {sum(v)/len(v):6.1f}  p50|.| {pct([abs(x) for x in v],50):5.1f}  p75|.| {pct([abs(x) for x in v],75):5.1f}  rms {rms:5.1f}")


segments(sys.argv[1])
res={'ins':[],'mm_ins':[]}
for line in open(sys.argv[1]):
    w=json.loads(line)
    for sol in res:
        r=fit(w,sol)
        if r: r['floor']=w['floor']; res[sol].append(r)
for sol,rs in res.items():
  for fl in ('F1','F2',None):
    sel=[r for r in rs if fl is None or r['floor']==fl]
    n=sum(r['n'] for r in sel)
    pw=lambda f: sum(f(r)*r['n'] for r in sel)/n
    print(f"{sol} {fl or 'all'}: walks {len(sel)}  point-weighted mean {pw(lambda r:r['e0']):.2f}; offset only {pw(lambda r:r['A'][3]):.2f}; drift only {pw(lambda r:r['B'][3]):.2f}; offset+drift {pw(lambda r:r['C'][3]):.2f}; +scale {pw(lambda r:r['D'][3]):.2f}")
  print(f"  |offset| (offset+drift fit) deg p25/50/75: {pct([abs(math.degrees(r['C'][0])) for r in rs],25):.1f} {pct([abs(math.degrees(r['C'][0])) for r in rs],50):.1f} {pct([abs(math.degrees(r['C'][0])) for r in rs],75):.1f}")
  print(f"  |drift| deg/s p25/50/75: {pct([abs(math.degrees(r['C'][1])) for r in rs],25):.3f} {pct([abs(math.degrees(r['C'][1])) for r in rs],50):.3f} {pct([abs(math.degrees(r['C'][1])) for r in rs],75):.3f}; mean signed {sum(math.degrees(r['C'][1]) for r in rs)/len(rs):.3f}")
  print(f"  |drift only| deg/s p50/75 {pct([abs(math.degrees(r['B'][1])) for r in rs],50):.3f} {pct([abs(math.degrees(r['B'][1])) for r in rs],75):.3f}; duration p50 {pct([r['dur'] for r in rs],50):.0f} s")
