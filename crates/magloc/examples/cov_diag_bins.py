import csv, glob, math, statistics, sys
for c in sys.argv[1:]:
  for s in ['F1','F2','IPIN']:
    bins={}
    for f in glob.glob(f'{c}_{s}*.csv'):
        for r in csv.DictReader(open(f)):
            if r['kind']!='attempt': continue
            a,b,d=float(r['cxx']),float(r['cxy']),float(r['cyy'])
            ex=float(r['x'])-float(r['tx']); ey=float(r['y'])-float(r['ty'])
            det=a*d-b*b
            if det<=0: continue
            n=(d*ex*ex-2*b*ex*ey+a*ey*ey)/det
            sd=math.sqrt(a+d)
            k=0 if sd<0.75 else 1 if sd<1.5 else 2 if sd<2.5 else 3
            bins.setdefault(k,[]).append((n,math.hypot(ex,ey),sd,r['accepted']=='1'))
    print(c,s,'  '.join(f"sd{['<.75','.75-1.5','1.5-2.5','>2.5'][k]}: n {len(v)} NEESmed {statistics.median(x[0] for x in v):5.1f} err {statistics.median(x[1] for x in v):4.1f} acc {sum(x[3] for x in v)}" for k,v in sorted(bins.items())))
