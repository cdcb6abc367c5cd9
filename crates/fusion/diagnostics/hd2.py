import sys,math
from diag import D, load_track, load_truth, interp, rms, pct
for name in sys.argv[1:]:
    tk=load_track(f'{D}/{name}.csv'); tr=load_truth(f'{D}/{name}.truth'); ts=[x[0] for x in tr]
    rows=[]
    for (t,x,y,h,m) in tk:
        g=interp(tr,ts,t)
        if g is not None: rows.append((t,x,y,g,h,m))
    # 1 s displacement windows, skip windows containing a jump (track step - truth step > 2cm)
    D=[];i=0
    while i < len(rows)-100:
        j=i+50
        ok=True
        for k in range(max(0,i-15),j+1):
            if rows[k][5]: ok=False;break
        if ok:
            dx,dy=rows[j][1]-rows[i][1],rows[j][2]-rows[i][2]; tx,ty=rows[j][3][0]-rows[i][3][0],rows[j][3][1]-rows[i][3][1]
            if math.hypot(tx,ty)>0.4:
                de=math.degrees(math.atan2(dx*ty-dy*tx, dx*tx+dy*ty))
                sc=math.hypot(dx,dy)/math.hypot(tx,ty)
                # phone yaw minus track direction
                yaw_off=math.degrees(math.atan2(math.sin(rows[i][4]-math.atan2(dy,dx)),math.cos(rows[i][4]-math.atan2(dy,dx))))
                D.append((rows[i][0],-de,sc,yaw_off))
        i=j if ok else i+5
    m=sum(d[1] for d in D)/len(D)
    def ac(l): 
        mm=m; return sum((D[k][1]-mm)*(D[k+l][1]-mm) for k in range(len(D)-l))/sum((d[1]-mm)**2 for d in D)
    print(name,'1s windows',len(D),'walk-direction err (track vs truth) RMS %.2f mean %+.2f deg, autocorr lag1,3,10 %.2f %.2f %.2f | scale mean %.3f RMS-1 %.3f'%(rms([d[1] for d in D]),m,ac(1),ac(3),ac(10),sum(d[2] for d in D)/len(D),rms([d[2]-1 for d in D])))
