import sys,math
from diag import D, load_track, load_truth, interp, rms, pct
for name in sys.argv[1:]:
    tk=load_track(f'{D}/{name}.csv'); tr=load_truth(f'{D}/{name}.truth'); ts=[x[0] for x in tr]
    rows=[]
    for (t,x,y,h,m) in tk:
        g=interp(tr,ts,t)
        if g is None: continue
        rows.append((t,x,y,g,m))
    # jumps: step length > 3x median step
    steps=[math.hypot(rows[i][1]-rows[i-1][1],rows[i][2]-rows[i-1][2]) for i in range(1,len(rows))]
    J=[]
    for i in range(1,len(rows)):
        # detect jump relative to truth step
        g0,g1=rows[i-1][3],rows[i][3]
        ddx=(rows[i][1]-rows[i-1][1])-(g1[0]-g0[0]); ddy=(rows[i][2]-rows[i-1][2])-(g1[1]-g0[1])
        if math.hypot(ddx,ddy)>0.02: J.append(i)
    print(name,'jumps',len(J))
    def err(i): r=rows[i]; return (r[1]-r[3][0], r[2]-r[3][1], r[3][2])
    growth=[];after=[];before=[];red=[]
    for k in range(len(J)-1):
        i,j=J[k],J[k+1]
        eb=err(i-1); ea=err(i); en=err(j-1)
        before.append(math.hypot(eb[0],eb[1])); after.append(math.hypot(ea[0],ea[1]))
        g=(en[0]-ea[0],en[1]-ea[1]); h=ea[2]
        growth.append((g[0]*math.cos(h)+g[1]*math.sin(h), -g[0]*math.sin(h)+g[1]*math.cos(h), math.hypot(rows[j-1][3][0]-rows[i][3][0],rows[j-1][3][1]-rows[i][3][1])))
    print(' err before jump RMS %.3f, after jump RMS %.3f'%(rms(before),rms(after)))
    print(' drift between fixes: along RMS %.3f mean %+.3f, cross RMS %.3f mean %+.3f, per metre cross RMS %.3f'%(rms([g[0] for g in growth]),sum(g[0] for g in growth)/len(growth),rms([g[1] for g in growth]),sum(g[1] for g in growth)/len(growth), rms([g[1]/max(g[2],0.3) for g in growth])))
    c=[g[1] for g in growth]; a=[g[0] for g in growth]
    def ac(v,l):
        m=sum(v)/len(v); n=sum((v[i]-m)*(v[i+l]-m) for i in range(len(v)-l)); d=sum((x-m)**2 for x in v); return n/d
    print(' cross drift autocorr lag1..4: '+' '.join('%.2f'%ac(c,l) for l in (1,2,3,4))+'  along: '+' '.join('%.2f'%ac(a,l) for l in (1,2,3,4)))
    # smoothed over 10 fixes
    k=10; sm=[sum(c[i:i+k])/k for i in range(0,len(c)-k,k)]
    print(' cross drift mean per 10 fixes RMS %.3f (vs %.3f/sqrt(10)=%.3f if white)'%(rms(sm), rms(c), rms(c)/math.sqrt(10)))
