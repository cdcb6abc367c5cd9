import sys,math
from diag import rms, pct
for p in sys.argv[1:]:
    P=[];M=[];rej=0;D=[]
    for l in open(p):
        a=l.strip().split(',')
        if a[1]!='MmIns': continue
        if a[3]=='1':
            pe,me=float(a[8]),float(a[9])
            if math.isnan(pe): continue
            P.append(pe);M.append(me);D.append(math.hypot(float(a[10]),float(a[11])))
        else: rej+=1
    print(p, 'acc',len(M),'rej',rej,'pred RMS %.3f p50 %.3f | match RMS %.3f p50 %.3f | move p50 %.3f p90 %.3f'%(rms(P),pct(P,.5),rms(M),pct(M,.5),pct(D,.5),pct(D,.9)))
    # fraction of matches better than prediction
    print('   match better than pred: %.0f %%'%(100*sum(1 for a,b in zip(P,M) if b<a)/len(M)))
    # smoothed average of matches (mean of last k matches position errors can't do w/o positions)
