import sys, math
from diag import D, load_track, load_truth, interp, rms, pct
for name in sys.argv[1:]:
    tk=load_track(f'{D}/{name}.csv'); tr=load_truth(f'{D}/{name}.truth'); ts=[x[0] for x in tr]
    E=[];first=None;since=[];along=[];cross=[];herr=[];dist=0;last=None
    rec=[]
    lastmatch=None; dist_since=0
    for (t,x,y,h,m) in tk:
        g=interp(tr,ts,t)
        if g is None: continue
        ex,ey=x-g[0],y-g[1]
        if last is not None:
            d=math.hypot(g[0]-last[0],g[1]-last[1]); dist+=d; dist_since+=d
        last=g
        if m: lastmatch=t; dist_since=0
        e=math.hypot(ex,ey)
        c,s=math.cos(g[2]),math.sin(g[2])
        al=ex*c+ey*s; cr=-ex*s+ey*c
        dh=math.degrees(math.atan2(math.sin(h-g[2]),math.cos(h-g[2])))
        rec.append((t,e,al,cr,dh,m,lastmatch,dist_since,dist))
    allE=[r[1] for r in rec]
    pre=[r for r in rec if r[6] is None]
    post=[r for r in rec if r[6] is not None]
    print(f'== {name}: RMS {rms(allE):.3f} p50 {pct(allE,.5):.3f}  n={len(rec)}')
    print(f'  before first match: {len(pre)} epochs, dist {pre[-1][8] if pre else 0:.1f} m, RMS {rms([r[1] for r in pre]):.3f}; after: RMS {rms([r[1] for r in post]):.3f} p50 {pct([r[1] for r in post],.5):.3f}')
    print(f'  along RMS {rms([r[2] for r in post]):.3f} mean {sum(r[2] for r in post)/len(post):+.3f}  cross RMS {rms([r[3] for r in post]):.3f} mean {sum(r[3] for r in post)/len(post):+.3f}  heading err RMS {rms([r[4] for r in post]):.2f} deg mean {sum(r[4] for r in post)/len(post):+.2f}')
    # by distance since match
    bins=[(0,0.25),(0.25,0.5),(0.5,0.75),(0.75,1.0),(1.0,1.5),(1.5,3),(3,100)]
    for a,b in bins:
        v=[r for r in post if a<=r[7]<b]
        if v: print(f'   dist since match {a:4}-{b:<4}: n {len(v):6} RMS {rms([r[1] for r in v]):.3f} along {rms([r[2] for r in v]):.3f} cross {rms([r[3] for r in v]):.3f} hd {rms([r[4] for r in v]):.2f}')
    # jumps at matches: error just before vs just after
    jb=[];ja=[]
    for i in range(1,len(rec)):
        if rec[i][5] and rec[i-1][6] is not None:
            jb.append(rec[i-1][1]); ja.append(rec[i][1])
    print(f'  at match: before RMS {rms(jb):.3f}  after RMS {rms(ja):.3f} (n {len(ja)})')
    # time windows of big error
    big=[r for r in post if r[1]>0.6]
    print(f'  epochs >0.6 m: {len(big)} ({100*len(big)/len(post):.1f} %), contribution to MS {sum(r[1]**2 for r in big)/sum(r[1]**2 for r in post)*100:.0f} %')
    # time segments of 10 s
    segs={}
    for r in post: segs.setdefault(int(r[0]//10),[]).append(r)
    print('  10s segs RMS/along/cross:', ' '.join(f'{k*10}:{rms([r[1] for r in v]):.2f}/{sum(r[2] for r in v)/len(v):+.2f}/{sum(r[3] for r in v)/len(v):+.2f}' for k,v in sorted(segs.items())))
    tot=sum(r[1]**2 for r in rec)
    t1=post[0][0] if post else 0
    cats={'pre-first':[r for r in pre],'first10s':[r for r in post if r[0]<t1+10],'rejstretch':[r for r in post if r[0]>=t1+10 and r[7]>=1.0],'rest':[r for r in post if r[0]>=t1+10 and r[7]<1.0]}
    print('  MS share: '+'  '.join(f'{k} {100*len(v)/len(rec):.0f}% of time, {100*sum(r[1]**2 for r in v)/tot:.0f}% of MS, RMS {rms([r[1] for r in v]):.2f}' for k,v in cats.items()))
    rest=cats['rest']
    print(f'  RMS without pre-first & first10s: {rms([r[1] for r in rec if r in rest or r in cats["rejstretch"]]) if False else rms([r[1] for r in cats["rest"]+cats["rejstretch"]]):.3f}')
