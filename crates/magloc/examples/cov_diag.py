#!/usr/bin/env python3
"""NEES of cov_diag.rs's CSVs (docs/results.md, `### The EKF's covariance with the step
update's transition (session 16, branch cov16)`). usage: cov_diag.py [--synth FIXTURES] CSV..
With --synth each CSV is named ..._B.csv for building B of FIXTURES (e.g. target/synth/x01-x20).
Position NEES e^T P^-1 e (2 dof: mean 2, median 1.39, 5 % above 5.99);
heading (synthetic only, truth phone yaw = walk heading + gait yaw offset + wander):
e^2/var (mean 1, median 0.455, 5 % above 3.84)."""
import csv, gzip, json, math, sys, os, bisect
import statistics
class np:
    @staticmethod
    def mean(a): return sum(a)/len(a)
    @staticmethod
    def median(a): return statistics.median(a)
    @staticmethod
    def interp(t, ts, hs):
        i = bisect.bisect_right(ts, t)
        if i <= 0: return hs[0]
        if i >= len(ts): return hs[-1]
        w = (t - ts[i-1])/(ts[i]-ts[i-1]) if ts[i] > ts[i-1] else 0
        return hs[i-1] + w*(hs[i]-hs[i-1])
    @staticmethod
    def unwrap(h):
        out=[h[0]]
        for x in h[1:]:
            d=(x-out[-1]+math.pi)%(2*math.pi)-math.pi
            out.append(out[-1]+d)
        return out
    @staticmethod
    def array(a): return list(a)

args = sys.argv[1:]
synth = None
if args[0] == '--synth':
    synth = args[1]; args = args[2:]
gaits = {}
truth_h = {}
if synth:
    man = json.load(open(os.path.join(synth, 'extra-manifest.json')))
    for g in man['gaits']:
        gaits[g['file']] = (g['file'], g['gait'])

def heading_truth(log, t):
    if log not in gaits:
        return None
    f, g = gaits[log]
    if log not in truth_h:
        ts, hs = [], []
        with gzip.open(os.path.join(synth, f), 'rt') as fh:
            for line in fh:
                if line.startswith('T,'):
                    p = line.strip().split(',')
                    ts.append(float(p[1])); hs.append(float(p[4]))
        truth_h[log] = (np.array(ts), np.unwrap(np.array(hs)))
    ts, hs = truth_h[log]
    if t < ts[0] or t > ts[-1]:
        return None
    h = np.interp(t, ts, hs)
    w = 0.0
    if g['yaw_offset_period_s'] > 0:
        w = g['yaw_offset_wander_rad'] * math.sin(2 * math.pi * t / g['yaw_offset_period_s'])
    return h + g['yaw_offset_rad'] + w, h

def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi

rows = {}
for path in args:
    bld = os.path.basename(path).rsplit('.', 1)[0].rsplit('_', 1)[-1]
    for r in csv.DictReader(open(path)):
        r['log'] = bld + '/' + r['log']
        rows.setdefault(r['kind'], []).append(r)

def stats(rs, label):
    if not rs: return
    pn, hn, hw, e2, tr, he, hs = [], [], [], [], [], [], []
    for r in rs:
        ex = float(r['x']) - float(r['tx']); ey = float(r['y']) - float(r['ty'])
        a, b, d = float(r['cxx']), float(r['cxy']), float(r['cyy'])
        det = a * d - b * b
        if det <= 0:
            continue
        pn.append((d * ex * ex - 2 * b * ex * ey + a * ey * ey) / det)
        e2.append(ex * ex + ey * ey); tr.append(a + d)
        if synth:
            ht = heading_truth(r['log'], float(r['t_s']))
            if ht is not None:
                e = wrap(float(r['hdg']) - ht[0]); v = float(r['hvar'])
                hn.append(e * e / v); he.append(e); hs.append(v)
                hw.append(wrap(float(r['hdg']) - ht[1]) ** 2 / v)
        out = f"{label:22s} n={len(pn):5d} posNEES mean {np.mean(pn):6.2f} med {np.median(pn):5.2f} >5.99 {100*sum(x>5.99 for x in pn)/len(pn):4.1f}% | rms err {math.sqrt(np.mean(e2)):5.2f} m, rms sigma {math.sqrt(np.mean(tr)):5.2f} m"
    if hn:
                out += f" | hdgNEES mean {np.mean(hn):6.2f} med {np.median(hn):5.2f} >3.84 {100*sum(x>3.84 for x in hn)/len(hn):4.1f}% rms err {math.degrees(math.sqrt(np.mean([x*x for x in he]))):4.2f} deg mean err {math.degrees(np.mean(he)):+5.2f} rms sd {math.degrees(math.sqrt(np.mean(hs))):4.2f} deg (vs walk hdg NEES mean {np.mean(hw):5.2f})"
    print(out)

for kind in ['attempt', 'closed', 'open']:
    rs = rows.get(kind, [])
    if not rs:
        continue
    stats(rs, kind)
    if kind == 'attempt':
        stats([r for r in rs if r['accepted'] == '1'], '  accepted')
        fa = [r for r in rs if r['accepted'] == '1' and math.hypot(float(r['mx'])-float(r['tx']), float(r['my'])-float(r['ty'])) > 3]
        print(f"  false accepts (>3 m): {len(fa)}")
        if fa: stats(fa, '  false accepts')
