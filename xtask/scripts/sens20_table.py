#!/usr/bin/env python3
"""sens20_table.py CV.json[,CV2.json] [SYN0.json[,..] [SYN3.json[,..]]]: per config the cv paired deltas (Σ, ILC F1, F2,
IPIN mean, IPIN p75 pooled and per-fold paired), false accepts, and the synthetic per-walk
paired MM/INS RMS deltas (A/B/C) against the defaults' row of the same run."""
import json, math, sys

def se(xs):
    n = len(xs)
    if n < 2:
        return 0.0
    m = sum(xs) / n
    return math.sqrt(sum((x - m) ** 2 for x in xs) / (n - 1) / n)

STEP = {'lo': 0, 'm1': 1, 'off': 2, 'p1': 3, 'p2': 4, 'hi': 5}

def leaf(k):
    """the one value a config sets (/work/cfg/sens20_K.json), for ordering and the table"""
    try:
        v = json.load(open(f'/work/cfg/sens20_{k}.json'))
    except OSError:
        return None
    while isinstance(v, dict):
        v = next(iter(v.values()))
    return v

def order(k):
    key, _, step = k.rpartition('_')
    v = leaf(k)
    return (key, float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else STEP.get(step, 9))

def name(c):
    return c.rsplit('/', 1)[-1].replace('sens20_', '').replace('.json', '')

def cv_rows(paths):
    out = {}
    for path in paths.split(','):
        out.update(cv_one(path))
    return out

def cv_one(path):
    d = json.load(open(path))
    out = {}
    for tot in d['totals']:
        out[name(tot['config'])] = {'sum': tot['sum_mm_ins_mean_m'], 'dsum': tot['delta_sum_to_defaults_m'],
                                    'dsum_se': tot['delta_sum_se_m'], 'd': tot['delta_to_defaults_m'],
                                    'd_se': tot['delta_se_m'], 'bw': list(zip(tot['walks_better_than_defaults'], tot['walks_worse_than_defaults']))}
    for st in d['stats']:
        base = st[0]
        for s in st:
            r = out[name(s['config'])]
            r.setdefault('fa', []).append(s['mm_ins_false_accepts'])
            if s['set'].startswith('IPIN'):
                r['p75'] = s['mm_ins_p75_m']
                r['dp75'] = s['mm_ins_p75_m'] - base['mm_ins_p75_m']
                diffs = [f['mm_ins_p75_m'] - g['mm_ins_p75_m'] for f, g in zip(s['folds'], base['folds'])]
                r['dp75_fold'] = sum(diffs) / len(diffs)
                r['dp75_fold_se'] = se(diffs)
    return out

if __name__ == '__main__':
    cv = cv_rows(sys.argv[1])
    print('| config | Σ | Δ Σ | Δ ILC F1 | Δ ILC F2 | Δ IPIN | IPIN p75 (Δ; per-fold Δ) | false acc. F1/F2/IPIN |')
    print('|---|---|---|---|---|---|---|---|')
    for k, r in cv.items():
        d = ' | '.join(f"{x:+.2f} ± {e:.2f}" for x, e in zip(r['d'], r['d_se']))
        print(f"| {k} | {r['sum']:.2f} | {r['dsum']:+.2f} ± {r['dsum_se']:.2f} | {d} | {r['p75']:.2f} ({r['dp75']:+.2f}; {r['dp75_fold']:+.2f} ± {r['dp75_fold_se']:.2f}) | {'/'.join(map(str, r['fa']))} |")

def syn_rows(paths):
    out = {}
    for path in paths.split(','):
        out.update(syn_one(path))
    return out

def syn_one(path):
    """per config: per building (mean Δ per-walk RMS, SE, false accepts)"""
    d = json.load(open(path))
    out = {}
    for b in d['buildings']:
        base = dict(b['configs'])['defaults']
        for cname, c in b['configs']:
            diffs = [x - y for x, y in zip(c['rms_m'], base['rms_m'])]
            out.setdefault(name(cname), {})[b['building']] = (sum(diffs) / len(diffs), se(diffs), c['false_accepts'], c['pooled_rms_m'])
    return out

def syn_cell(r):
    if r is None:
        return '–'
    return ' / '.join(f"{r[b][0]:+.3f} ± {r[b][1]:.3f}" + (f" ({r[b][2]} FA)" if r[b][2] else '') for b in 'ABC')

def combined(cvp, s0p, s3p):
    cv = cv_rows(cvp)
    s0 = syn_rows(s0p)
    s3 = syn_rows(s3p) if s3p else {}
    print('| config | cv Σ Δ | ILC F1 Δ | ILC F2 Δ | IPIN Δ | IPIN p75 Δ pooled (per-fold paired ± SE) | FA F1/F2/IPIN | synth Δ A / B / C (committed) | synth Δ A / B / C (field seed 3) |')
    print('|---|---|---|---|---|---|---|---|---|')
    for k, r in sorted(cv.items(), key=lambda kv: order(kv[0])):
        if k == 'defaults':
            continue
        d = ' | '.join(f"{x:+.2f} ± {e:.2f}" for x, e in zip(r['d'], r['d_se']))
        print(f"| {k} = {leaf(k)} | {r['dsum']:+.2f} ± {r['dsum_se']:.2f} | {d} | {r['dp75']:+.2f} ({r['dp75_fold']:+.2f} ± {r['dp75_fold_se']:.2f}) | {'/'.join(map(str, r['fa']))} | {syn_cell(s0.get(k))} | {syn_cell(s3.get(k))} |")

if __name__ == '__main__' and len(sys.argv) > 2:
    print()
    combined(sys.argv[1], sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else None)

def flag(d, e, floor):
    """'=' within ~1 SE (or below the floor), '+'/'-' worse/better beyond 1 SE, '++'/'--' beyond 3 SE."""
    if abs(d) < floor or abs(d) <= e:
        return '='
    s = '+' if d > 0 else '-'
    return s * 2 if abs(d) > 3 * e else s

def flags(cvp, s0p, s3p, cvfloor=0.03, synfloor=0.005):
    """per config: the judges' flags F1 F2 IPIN p75 | A B C | A3 B3 C3 and the false accepts."""
    cv = cv_rows(cvp)
    s0 = syn_rows(s0p)
    s3 = syn_rows(s3p) if s3p else {}
    print('| config | F1 F2 IPIN p75 | A B C (committed) | A B C (seed 3) | FA cv | FA synth |')
    print('|---|---|---|---|---|---|')
    for k, r in sorted(cv.items(), key=lambda kv: order(kv[0])):
        if k == 'defaults':
            continue
        c = [flag(x, e, cvfloor) for x, e in zip(r['d'], r['d_se'])] + [flag(r['dp75_fold'], r['dp75_fold_se'], cvfloor)]
        a = [flag(s0[k][b][0], s0[k][b][1], synfloor) for b in 'ABC'] if k in s0 else ['·'] * 3
        b3 = [flag(s3[k][b][0], s3[k][b][1], synfloor) for b in 'ABC'] if k in s3 else ['·'] * 3
        fs = (sum(s0[k][b][2] for b in 'ABC') if k in s0 else 0) + (sum(s3[k][b][2] for b in 'ABC') if k in s3 else 0)
        print(f"| {k} = {leaf(k)} | {' '.join(c)} | {' '.join(a)} | {' '.join(b3)} | {'/'.join(map(str, r['fa']))} | {fs} |")

if __name__ == '__main__' and len(sys.argv) > 2:
    print()
    flags(sys.argv[1], sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else None)
