import sys,math,bisect
from diag import D, load_track, load_truth, interp, rms, pct
for name,ev in zip(sys.argv[1::2],sys.argv[2::2]):
    tk=load_track(f'{D}/{name}.csv'); tt=[r[0] for r in tk]
    tr=load_truth(f'{D}/{name}.truth'); ts=[x[0] for x in tr]
    E=[];P=[]
    for l in open(ev):
        a=l.strip().split(',')
        if a[1]!='MmIns' or a[3]!='1': continue
        t=float(a[2]); i=bisect.bisect_left(tt,t-1e-4)
        if i>=len(tk): continue
        g=interp(tr,ts,t)
        if g is None: continue
        px,py=tk[i][1],tk[i][2]
        mx,my=px+float(a[10]),py+float(a[11])
        E.append((mx-g[0],my-g[1])); P.append((px-g[0],py-g[1]))
    def ac(V,l):
        mx=sum(v[0] for v in V)/len(V); my=sum(v[1] for v in V)/len(V)
        n=sum((V[i][0]-mx)*(V[i+l][0]-mx)+(V[i][1]-my)*(V[i+l][1]-my) for i in range(len(V)-l)); d=sum((x-mx)**2+(y-my)**2 for x,y in V); return n/d
    r=lambda V: math.sqrt(sum(x*x+y*y for x,y in V)/len(V))
    print(name,'n',len(E),'match err RMS %.3f (check), track@match RMS %.3f'%(r(E),r(P)),' match-err autocorr', ' '.join('%.2f'%ac(E,l) for l in (1,2,3,5,8)), '| track-err autocorr',' '.join('%.2f'%ac(P,l) for l in (1,2,3,5,8)))
    # oracle: average of the last k match positions' errors (fixed lag ignored)
    for k in (2,3,5):
        S=[(sum(E[j][0] for j in range(i-k+1,i+1))/k, sum(E[j][1] for j in range(i-k+1,i+1))/k) for i in range(k-1,len(E))]
        print('   mean of last %d match errors RMS %.3f'%(k,r(S)))
