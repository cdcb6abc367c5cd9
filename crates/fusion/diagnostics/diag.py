"""Shared by the diagnostics: the data folder, the readers of `magloc locate
--all-solutions` output and of truth rows, interpolation of the truth, and statistics."""
import os
D = os.environ.get("DIAG_DIR", "/tmp/f7")
import math, bisect
def load_track(p, sol='mm_ins'):
    out=[]
    for l in open(p):
        if l.startswith('t_s'): continue
        a=l.strip().split(',')
        if a[4]!=sol: continue
        out.append((float(a[0]),float(a[1]),float(a[2]),math.radians(float(a[3])),int(a[5])))
    return out
def load_truth(p):
    out=[]
    for l in open(p):
        a=l.strip().split(',')
        out.append((float(a[1]),float(a[2]),float(a[3]),float(a[4]) if len(a)>4 and a[4] else float('nan')))
    return out
def interp(tr, ts, t):
    i=bisect.bisect_left(ts,t)
    if i<=0 or i>=len(tr): return None
    a,b=tr[i-1],tr[i]; f=(t-a[0])/(b[0]-a[0])
    h=a[3]+f*math.atan2(math.sin(b[3]-a[3]),math.cos(b[3]-a[3]))
    return (a[1]+f*(b[1]-a[1]), a[2]+f*(b[2]-a[2]), h)
def rms(v): return math.sqrt(sum(x*x for x in v)/len(v)) if v else float('nan')
def pct(v,q):
    v=sorted(v); return v[int(q*(len(v)-1))] if v else float('nan')
