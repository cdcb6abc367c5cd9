#!/usr/bin/env python3
"""Tables of docs/results.md `### Turn ZUPT as a default (session 13)` from the CSV of the
`turn_diag` example: the turn ZUPT's accelerometer statistics (eq. 4's accelerometer term and
the spread about the window mean, σ_f units) by moment (turn on the spot, no step, static,
walking) and phone, and, per threshold, the epochs where the option could fire (no accepted
step for 0.7 s, eq. 4 not static, statistic below the threshold) by the truth segment's speed.
`python3 turn_diag.py OUT.csv LOG...` with the logs in the order given to `turn_diag`
(`ilc-site1` paths are ILC, other paths IPIN GetSensorData logs, whose `% Model` line names the
phone; paths containing `syn_X` are synthetic walks of building X)."""
import collections, csv, math, sys

out_csv, logs = sys.argv[1], sys.argv[2:]
phone = {}
for i, f in enumerate(logs):
    if 'syn_' in f:
        phone[i] = 'synthetic ' + f.split('syn_')[1][0]
    elif 'ilc-site1' in f:
        phone[i] = 'ILC ' + [l for l in open(f, errors='replace') if 'Model:' in l][0].split('Model:')[1].split()[0]
    else:
        phone[i] = 'IPIN ' + [l for l in open(f, errors='replace') if l.startswith('% Model')][0].split()[2]
names = {'turn': 'turn on the spot (no step ≥ 0.7 s, not static, \\|ω_z\\| > 30 °/s)',
         'nostep': 'no step ≥ 0.7 s, not static, \\|ω_z\\| ≤ 30 °/s',
         'static': 'eq. 4 static', 'walking': 'walking (step < 0.7 s ago, truth > 0.5 m/s)'}
stats = collections.defaultdict(lambda: ([], []))
thrs = [5, 10, 15, 20, 30, 50, 100]
fire = collections.defaultdict(collections.Counter)
for r in csv.DictReader(open(out_csv)):
    a = float(r['accel_stat'])
    if not math.isfinite(a):
        continue
    sp, ph = float(r['spread']), phone[int(r['file'])]
    st, ns = r['static'] == '1', float(r['since_step']) >= 0.7
    wz, v = abs(float(r['wz_deg_s'])), float(r['truth_speed'])
    c = ('walking' if not ns and v > 0.5 else 'static' if st else
         'turn' if ns and wz > 30 else 'nostep' if ns else None)
    if c:
        stats[(ph, c)][0].append(a)
        stats[(ph, c)][1].append(sp)
    if ns and not st:
        b = 'still' if v < 0.15 else 'slow' if v <= 0.5 else 'moving'
        for t in thrs:
            for k, x in (('term', a), ('spread', sp)):
                if x < t:
                    fire[(ph, k, t)][b] += 1
order = sorted({k[0] for k in stats}, key=lambda p: (p.startswith('synthetic'), p))
print('| set | moment | epochs | eq. 4 accel term: min / p5 / p50 | spread: min / p5 / p50 | share < 5 (term / spread) |')
print('|---|---|---|---|---|---|')
for ph in order:
    for c in ['turn', 'nostep', 'static', 'walking']:
        a, s = (sorted(x) for x in stats.get((ph, c), ([], [])))
        if not a:
            continue
        n = len(a)
        p = lambda x, q: x[min(n - 1, int(q * n))]
        print('| %s | %s | %d | %.1f / %.1f / %.1f | %.1f / %.1f / %.1f | %.3f / %.3f |' % (
            ph, names[c], n, a[0], p(a, .05), p(a, .5), s[0], p(s, .05), p(s, .5),
            sum(x < 5 for x in a) / n, sum(x < 5 for x in s) / n))
print()
print('| set | statistic | ' + ' | '.join('< %d' % t for t in thrs) + ' |')
print('|---|---|' + '---|' * len(thrs))
for ph in order:
    for k in ('term', 'spread'):
        cells = []
        for t in thrs:
            c = fire[(ph, k, t)]
            cells.append('%d / %d / %d' % (c['still'], c['slow'], c['moving']) if sum(c.values()) else '0')
        print('| %s | %s | %s |' % (ph, k, ' | '.join(cells)))
