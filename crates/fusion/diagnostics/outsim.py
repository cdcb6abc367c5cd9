import sys,math,bisect
from diag import D, load_track, load_truth, interp, rms, pct
for name,ev in zip(sys.argv[1::2],sys.argv[2::2]):
    tk=load_track(f'{D}/{name}.csv'); tt=[r[0] for r in tk]
    tr=load_truth(f'{D}/{name}.truth'); ts=[x[0] for x in tr]
    fixes=[]
    for l in open(ev):
        a=l.strip().split(',')
        if a[1]!='MmIns' or a[3]!='1': continue
        t=float(a[2]); i=bisect.bisect_left(tt,t-1e-4)
        if i>=len(tk): continue
        mx,my=tk[i][1]+float(a[10]),tk[i][2]+float(a[11])
        # carry the match to the post-jump epoch: find jump within next 15 epochs: use epoch i+12 (after correction), carry by track displacement minus jump
        j=min(i+12,len(tk)-1)
        # residual offset after update: z carried (assume displacement between i and j ~ track disp minus jump)... approximate: residual = z - track(i) - jump; jump = (track(j)-track(i)) - expected disp (use truth disp)
        gi=interp(tr,ts,tk[i][0]); gj=interp(tr,ts,tk[j][0])
        if gi is None or gj is None: continue
        jx=(tk[j][1]-tk[i][1])-(gj[0]-gi[0]); jy=(tk[j][2]-tk[i][2])-(gj[1]-gi[1])
        fixes.append((tk[j][0], mx-tk[i][1]-jx, my-tk[i][2]-jy))
    ft=[f[0] for f in fixes]
    for c in (0,0.3,0.5,0.7,1.0):
        E=[]
        for (t,x,y,h,m) in tk:
            g=interp(tr,ts,t)
            if g is None: continue
            k=bisect.bisect_right(ft,t)-1
            ox=oy=0
            if k>=0 and t-ft[k]<3: ox,oy=c*fixes[k][1],c*fixes[k][2]
            E.append(math.hypot(x+ox-g[0],y+oy-g[1]))
        print(name,'c=%.1f RMS %.3f p50 %.3f'%(c,rms(E),pct(E,.5)))
