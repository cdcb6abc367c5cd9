import sys,math
for p in sys.argv[1:]:
    I=[]
    for l in open(p):
        a=l.strip().split(',')
        if a[1]!='MmIns' or a[3]!='1': continue
        I.append((float(a[10]),float(a[11])))
    def ac(l): 
        n=sum(I[i][0]*I[i+l][0]+I[i][1]*I[i+l][1] for i in range(len(I)-l)); d=sum(x*x+y*y for x,y in I); return n/d
    print(p, 'innovation autocorr lag1..4', ' '.join('%.2f'%ac(l) for l in (1,2,3,4)))
