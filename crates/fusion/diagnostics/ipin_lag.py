"""The IPIN folds' landmark errors with the closed loop's output taken tau seconds later
(does the output lag the landmarks' clicks?): python3 ipin_lag.py TAG, reading
$DISC_DIR/TAG_wd_ipin{1..4}.track.csv (`walk_diag`); logs in $IPIN_DIR (docs/results.md,
`### An error budget of the IPIN folds (session 18, branch ipin18)`)."""
import os
D = os.environ.get("DISC_DIR", "/tmp/disc")
TAG = __import__("sys").argv[1]
import csv, math, sys, bisect
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from ipin_common import landmarks, Track
def p75(xs):
    s=sorted(xs); r=0.75*(len(s)-1); lo=int(r); hi=min(lo+1,len(s)-1); return s[lo]*(1-(r-lo))+s[hi]*(r-lo)
data=[]
for r in (1,2,3,4):
    byl={}
    for e in csv.DictReader(open(f'{D}/{TAG}_wd_ipin{r}.track.csv')): byl.setdefault(e['log'],[]).append(e)
    for log,rows in byl.items():
        posi=landmarks(log); T=Track(rows,posi)
        data.append((r,log,rows,T,[app+T.offset_s for app,_ in posi]))
for tau in (-0.4,-0.2,0,0.2,0.3,0.4,0.5,0.6,0.8,1.0):
    fp=[];allv=[];insv=[]
    for r in (1,2,3,4):
        v=[]
        for (rr,log,rows,T,lm) in data:
            if rr!=r: continue
            for tt in lm[1:]:
                i=min(bisect.bisect_left(T.t,tt),len(rows)-1); j=min(bisect.bisect_left(T.t,tt+tau),len(rows)-1)
                q=(float(rows[i]['tx']),float(rows[i]['ty'])); p=(float(rows[j]['x']),float(rows[j]['y'])); pi=(float(rows[j]['ix']),float(rows[j]['iy']))
                v.append(math.hypot(p[0]-q[0],p[1]-q[1])); insv.append(math.hypot(pi[0]-q[0],pi[1]-q[1]))
        fp.append(p75(v)); allv+=v
    print('tau %+.1f s: mean %.3f, cv p75 %.3f, INS mean %.3f'%(tau,sum(allv)/len(allv),sum(fp)/4,sum(insv)/len(insv)))
