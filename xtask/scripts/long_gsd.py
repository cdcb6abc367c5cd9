#!/usr/bin/env python3
"""A long GetSensorData log for memory checks: the ACCE / GYRO / MAGN lines of SRC
repeated N times, each copy shifted in both time stamps by the length of the one
before; the POSI lines of the first copy only (the start). Usage:
long_gsd.py SRC N OUT."""
import sys
src, n, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
head, rows = [], []
for line in open(src, encoding='utf-8', errors='replace'):
    if line.startswith('%') or not line.strip():
        head.append(line); continue
    rows.append(line.rstrip('\n').split(';'))
sens = [r for r in rows if r[0] in ('ACCE','GYRO','MAGN')]
app0, app1 = float(sens[0][1]), float(sens[-1][1])
s0, s1 = float(sens[0][2]), float(sens[-1][2])
dur = max(app1-app0, s1-s0) + 0.02
with open(out, 'w') as f:
    f.writelines(head)
    for k in range(n):
        for r in rows:
            if r[0] not in ('ACCE','GYRO','MAGN','POSI'): continue
            if r[0] == 'POSI':
                if k == 0: f.write(';'.join(r)+'\n')
                continue
            r2 = list(r); r2[1] = '%.3f' % (float(r[1]) + k*dur); r2[2] = '%.3f' % (float(r[2]) + k*dur)
            f.write(';'.join(r2)+'\n')
