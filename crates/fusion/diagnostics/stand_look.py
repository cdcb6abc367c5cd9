"""The closed loop's heading around the IPIN turn-around stands (docs/results.md, `### The
heading variance of the turn-around stands (session 15, branch stand15)`).

python3 stand_look.py STANDS.csv A_PREFIX B_PREFIX REP..   STANDS.csv: `stand_turns`'s output on
the IPIN logs; A_PREFIX_REP.csv, B_PREFIX_REP.csv: `drift_diag` on fold REP (two configs). For each
stand of at least 8 s turning at least 120° after the start: per config the heading sigma just
before the step ending it, 1 s and 20 s after (deg), the fixes and axis-hold updates in those
20 s, and the direction error (deg) of the track's 5 s chords starting 0, 5, 10, 15, 20, 30 s
after it (filter minus truth; '-' where the truth moved < 2 m).
"""
import csv, math, sys
stands = {}
for r in csv.DictReader(open(sys.argv[1])):
    if float(r['stand_s']) >= 8 and abs(float(r['turn_deg'])) >= 120 and float(r['from_start_s']) > 5:
        stands.setdefault(r['log'], []).append(float(r['t_s']))
def load(f):
    d = {}
    for r in csv.DictReader(open(f)):
        d.setdefault(r['log'], []).append({k: (float(v) if k != 'log' else v) for k, v in r.items()})
    return d
def wrap(a): return (a + 180) % 360 - 180
def direrr(rows, a, b):
    seg = [r for r in rows if a <= r['t_s'] <= b]
    if len(seg) < 2: return None
    p, q = seg[0], seg[-1]
    if math.hypot(q['tx']-p['tx'], q['ty']-p['ty']) < 2: return None
    e = math.degrees(math.atan2(q['y']-p['y'], q['x']-p['x']) - math.atan2(q['ty']-p['ty'], q['tx']-p['tx']))
    return wrap(e)
def at(rows, t):
    return min(rows, key=lambda r: abs(r['t_s'] - t))
for rep in sys.argv[4:]:
    A = load(f'{sys.argv[2]}_{rep}.csv'); B = load(f'{sys.argv[3]}_{rep}.csv')
    for log in A:
        for tb in stands.get(log, []):
            out = [log.replace('IPIN2023_T3_Training', '')[:20], f'{tb:.0f}']
            for D in (A, B):
                rows = D[log]
                r0, r1, r2 = at(rows, tb - 0.1), at(rows, tb + 1), at(rows, tb + 20)
                errs = [direrr(rows, tb + k, tb + k + 5) for k in (0, 5, 10, 15, 20, 30)]
                out.append('sd %.1f->%.1f->%.1f fx+%d ah+%d err %s' % (r0['hdg_sd_deg'], r1['hdg_sd_deg'], r2['hdg_sd_deg'], r2['fixes'] - r0['fixes'], r2['axis_holds'] - r0['axis_holds'], ' '.join('%4.0f' % e if e is not None else '   -' for e in errs)))
            print(*out, sep=' | ')
