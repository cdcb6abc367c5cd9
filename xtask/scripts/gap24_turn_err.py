#!/usr/bin/env python3
"""gap24_turn_err.py OUT: per IPIN walk, the turn the PDR bridged across the 2 s IMU gap (the
magnetometer estimate, `gap_mag_turn`) against the turn the unperturbed run integrated over the
same interval (gyro), the estimate's sigma (5 deg + 5 deg/m coasted at the INS speed) and z;
OUT from xtask/scripts/gap24_pdr.sh."""
import csv,math,bisect,sys
d=sys.argv[1]
def load(fn):
  return [(float(r['t']),float(r['x']),float(r['y']),float(r['vx']),float(r['vy']),float(r['heading']),int(r['static']),float(r['hsd'])) for r in csv.DictReader(open(fn))]
def wrap(a): return (a+math.pi)%(2*math.pi)-math.pi
def idx(tr,t):
  ts=[x[0] for x in tr]; return min(bisect.bisect_left(ts,t),len(tr)-1)
rows=[]
for r in range(1,5):
  for t in range(1,6):
    g=load(f'{d}/gap_T{t}_r{r}.csv'); n=load(f'{d}/none_T{t}_r{r}.csv')
    k=max(range(1,len(g)),key=lambda i:g[i][0]-g[i-1][0]); t0=g[k-1][0]; t1=g[k][0]
    i0=idx(n,t0); i1=idx(n,t1)
    sp=math.hypot(g[k-1][3],g[k-1][4]); coast=sp*(t1-t0); sig=math.hypot(5,5*coast)
    turn=math.degrees(sum(wrap(n[i+1][5]-n[i][5]) for i in range(i0,i1)))
    bturn=math.degrees(wrap(g[k][5]-g[k-1][5]))
    err=bturn-turn
    st=sum(x[6] for x in n[i0:i1])/max(1,i1-i0)
    # heading diff gap vs none at +1s, +3s
    e1=math.degrees(wrap(g[idx(g,t1+1)][5]-n[idx(n,t1+1)][5])); e3=math.degrees(wrap(g[idx(g,t1+3)][5]-n[idx(n,t1+3)][5]))
    rows.append((t,r,err,sig,turn))
    print(f'T{t} r{r} gap@{t0-n[0][0]:5.1f}s  speed(INS) {sp:4.2f}  static frac(none) {st:4.2f}  true turn {turn:7.1f}  mag turn {bturn:7.1f}  err {err:6.1f}  sigma {sig:5.1f}  z {err/sig:5.2f}   dh+1s {e1:6.1f} +3s {e3:6.1f}  hsd after {math.degrees(g[k][7]):5.1f}')
z=[x[2]/x[3] for x in rows]
print('rms z %.2f  mean|err| %.1f  rms err %.1f  mean sigma %.1f  |z|>2: %d'%(math.sqrt(sum(v*v for v in z)/len(z)), sum(abs(x[2]) for x in rows)/len(rows), math.sqrt(sum(x[2]**2 for x in rows)/len(rows)), sum(x[3] for x in rows)/len(rows), sum(abs(v)>2 for v in z)))
