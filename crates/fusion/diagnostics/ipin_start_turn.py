"""Offline: every IPIN walk's track before its first fix turned about the start by the
INS heading's mean change over [A, B] s after the start (the phone's yaw at the start
click taken as the walking direction instead): python3 ipin_start_turn.py TAG A B, reading
$DISC_DIR/TAG_wd_ipin{1..4}.track.csv and TAG_ipin{1..4}.csv (`walk_diag`, `disc_diag`);
logs in $IPIN_DIR (docs/results.md, `### An error budget of the IPIN folds (session 18,
branch ipin18)`)."""
import os
D = os.environ.get("DISC_DIR", "/tmp/disc")
TAG = __import__("sys").argv[1]
import csv, math, sys, bisect
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from ipin_common import landmarks, Track
A,B=float(sys.argv[2]),float(sys.argv[3])
def wrap(a): return (a+180)%360-180
def p75(xs):
    s=sorted(xs); r=0.75*(len(s)-1); lo=int(r); hi=min(lo+1,len(s)-1); return s[lo]*(1-(r-lo))+s[hi]*(r-lo)
fold=[]
for r in (1,2,3,4):
    fx={}
    for e in csv.DictReader(open(f'{D}/{TAG}_ipin{r}.csv')):
        if e['accepted']=='1' or e['voted']=='1': fx.setdefault(e['log'],[]).append(float(e['t_s']))
    byl={}
    for e in csv.DictReader(open(f'{D}/{TAG}_wd_ipin{r}.track.csv')): byl.setdefault(e['log'],[]).append(e)
    E0=[];E1=[]
    for log,rows in sorted(byl.items()):
        posi=landmarks(log); T=Track(rows,posi); t0=T.t[0]
        def at(tt): return rows[min(bisect.bisect_left(T.t,tt),len(rows)-1)]
        h0=float(rows[0]['hdg_deg'])
        hs=[wrap(float(at(t0+s)['hdg_deg'])-h0) for s in [A+0.05*i for i in range(int((B-A)/0.05))]]
        d=sum(hs)/len(hs)
        f1=min(fx.get(log,[1e18]))
        for app,_ in posi[1:]:
            tt=app+T.offset_s; e=at(tt); p=(float(e['x']),float(e['y'])); q=(float(e['tx']),float(e['ty']))
            e0=math.hypot(p[0]-q[0],p[1]-q[1]); E0.append(e0)
            if tt<f1:
                c,s=math.cos(math.radians(-d)),math.sin(math.radians(-d)); x0,y0=float(rows[0]['x']),float(rows[0]['y'])
                v=(p[0]-x0,p[1]-y0); p2=(x0+c*v[0]-s*v[1], y0+s*v[0]+c*v[1]); E1.append(math.hypot(p2[0]-q[0],p2[1]-q[1]))
            else: E1.append(e0)
        print(r, log[20:27], 'delta %+.1f'%d, end='; ')
    print()
    fold.append((sum(E0)/len(E0),p75(E0),sum(E1)/len(E1),p75(E1)))
for f in fold: print('mean %.2f p75 %.2f -> mean %.2f p75 %.2f'%f)
print('cv p75 %.2f -> %.2f, mean %.2f -> %.2f'%(sum(f[1] for f in fold)/4,sum(f[3] for f in fold)/4,sum(f[0] for f in fold)/4,sum(f[2] for f in fold)/4))
