"""Leave-one-landmark-out on the IPIN walks' own runs: every interior landmark predicted
from its two neighbours by time and by the test run's INS walked distance, along-track
error by the turn at the landmark: python3 ipin_gt_interp.py TAG, reading
$DISC_DIR/TAG_wd_ipin{1..4}.track.csv (`walk_diag`); logs in $IPIN_DIR (docs/results.md,
`### An error budget of the IPIN folds (session 18, branch ipin18)`)."""
import os
D = os.environ.get("DISC_DIR", "/tmp/disc")
TAG = __import__("sys").argv[1]
import csv, math, sys, bisect
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from ipin_common import landmarks, Track
def wrap(a): return (a+180)%360-180
res=[]
for r in (1,2,3,4):
    byl={}
    for e in csv.DictReader(open(f'{D}/{TAG}_wd_ipin{r}.track.csv')): byl.setdefault(e['log'],[]).append(e)
    for log,rows in sorted(byl.items()):
        posi=landmarks(log); T=Track(rows,posi)
        # INS walked distance
        cum=[0.0]
        for a,b in zip(rows,rows[1:]): cum.append(cum[-1]+math.hypot(float(b['ix'])-float(a['ix']),float(b['iy'])-float(a['iy'])))
        def idx(tt): return min(bisect.bisect_left(T.t,tt),len(rows)-1)
        L=[]
        for app,_ in posi:
            i=idx(app+T.offset_s); L.append((app, float(rows[i]['tx']), float(rows[i]['ty']), cum[i]))
        for k in range(1,len(L)-1):
            a,b,c=L[k-1],L[k],L[k+1]
            d1=math.hypot(b[1]-a[1],b[2]-a[2]); d2=math.hypot(c[1]-b[1],c[2]-b[2])
            if d1<1 or d2<1: continue
            ang=wrap(math.degrees(math.atan2(c[2]-b[2],c[1]-b[1])-math.atan2(b[2]-a[2],b[1]-a[1])))
            ftrue=d1/(d1+d2); ftime=(b[0]-a[0])/(c[0]-a[0]); fdist=(b[3]-a[3])/(c[3]-a[3])
            res.append((abs(ang), d1+d2, (ftime-ftrue)*(d1+d2), (fdist-ftrue)*(d1+d2), log[20:27]))
for lim in (15,30,180):
    v=[x for x in res if x[0]<lim]
    rt=math.sqrt(sum(x[2]**2 for x in v)/len(v)); rd=math.sqrt(sum(x[3]**2 for x in v)/len(v))
    print(f'turn at the skipped landmark < {lim} deg: n {len(v)}, span mean {sum(x[1] for x in v)/len(v):.1f} m; along error of the skipped landmark RMS time {rt:.2f} m, distance {rd:.2f} m; mean |.| time {sum(abs(x[2]) for x in v)/len(v):.2f} dist {sum(abs(x[3]) for x in v)/len(v):.2f}')
