import sys,math
rows=[]
for p in sys.argv[1:]:
    for l in open(p):
        a=l.strip().split(',')
        if a[1]!='MmIns' or a[3]!='1': continue
        me=float(a[9]); 
        if math.isnan(me): continue
        rows.append((float(a[6]),int(a[7]),me,float(a[8])))
rows.sort()
n=len(rows); q=n//4
for i in range(4):
    s=rows[i*q:(i+1)*q]
    print('residual quartile %d: res %.2f-%.2f match err RMS %.3f p50 %.3f  pred RMS %.3f'%(i,s[0][0],s[-1][0],math.sqrt(sum(r[2]**2 for r in s)/len(s)),sorted(r[2] for r in s)[len(s)//2],math.sqrt(sum(r[3]**2 for r in s)/len(s))))
