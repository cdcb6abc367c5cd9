# The per-walk fit of results.md ("What the residual is made of"): python3 field_dir_fit.py OUT.csv...
# with the CSVs of `field_dir_diag`.
# per-walk: d (rad) vs walk mean, and vs a + b cos(psi) + c sin(psi) (least squares); stdlib only
import csv, math, collections, sys
def solve3(A, y):
    # normal equations
    M=[[sum(a[i]*a[j] for a in A) for j in range(3)] for i in range(3)]
    v=[sum(a[i]*yy for a,yy in zip(A,y)) for i in range(3)]
    # gaussian elimination
    n=3
    for i in range(n):
        p=max(range(i,n),key=lambda r: abs(M[r][i])); M[i],M[p]=M[p],M[i]; v[i],v[p]=v[p],v[i]
        for r in range(i+1,n):
            f=M[r][i]/M[i][i]
            for c in range(i,n): M[r][c]-=f*M[i][c]
            v[r]-=f*v[i]
    x=[0]*n
    for i in reversed(range(n)):
        x[i]=(v[i]-sum(M[i][c]*x[c] for c in range(i+1,n)))/M[i][i]
    return x
wrap=lambda a:(a+math.pi)%(2*math.pi)-math.pi
def analyse(fn):
    rows=collections.defaultdict(list)
    for r in csv.DictReader(open(fn)):
        if float(r['map_b_ut'])<10: continue
        rows[r['walk']].append((math.radians(float(r['d_deg'])), math.radians(float(r['heading_deg']))))
    tot=[];rc=[];rh=[]
    for w,v in rows.items():
        if len(v)<200: continue
        d=[x[0] for x in v]; h=[x[1] for x in v]
        m=math.atan2(sum(map(math.sin,d)),sum(map(math.cos,d)))
        dc=[wrap(x-m) for x in d]
        A=[(1.0,math.cos(a),math.sin(a)) for a in h]
        c=solve3(A,dc)
        r=[wrap(y-(c[0]+c[1]*a[1]+c[2]*a[2])) for y,a in zip(dc,A)]
        tot+=d; rc+=dc; rh+=r
    rms=lambda x: math.degrees(math.sqrt(sum(t*t for t in x)/len(x)))
    med=lambda x: math.degrees(sorted(abs(t) for t in x)[len(x)//2])
    print('%-10s |d| median %.1f, RMS %.1f | walk mean removed %.1f, %.1f | + heading terms %.1f, %.1f'%(fn,med(tot),rms(tot),med(rc),rms(rc),med(rh),rms(rh)))
for fn in sys.argv[1:]: analyse(fn)
