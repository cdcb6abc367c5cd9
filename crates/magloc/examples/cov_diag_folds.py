#!/usr/bin/env python3
"""Runs the cov_diag example on the real folds of `xtask cv` (ILC F1 / F2 k = 0..4:
test = files with index % 5 == k; IPIN: leave one repetition out).
usage: cov_diag_folds.py DATA OUTDIR NAME [CONFIG] -> OUTDIR/NAME_{F1kK,F2kK,IPINrR}.csv
(binary: $CARGO_TARGET_DIR/release/examples/cov_diag, default target/)."""
import sys, os, glob, subprocess, re
from concurrent.futures import ThreadPoolExecutor
D, outdir, name = sys.argv[1:4]; cfg = sys.argv[4:] and ['--config', sys.argv[4]] or []
exe = os.path.join(os.environ.get('CARGO_TARGET_DIR', 'target'), 'release/examples/cov_diag')
jobs = []
for fl in ['F1', 'F2']:
    files = sorted(glob.glob(f'{D}/ilc-site1/{fl}/path_data_files/*.txt'))
    for k in range(5):
        te = [f for i, f in enumerate(files) if i % 5 == k]; su = [f for i, f in enumerate(files) if i % 5 != k]
        jobs.append((f'{name}_{fl}k{k}', 'ilc', su, te))
files = sorted(glob.glob(f'{D}/ipin2023-floor0/*.txt'))
reps = sorted({int(m.group(1)) for f in files for m in [re.search(r'repetition0(\d)', f)] if m})
for r in reps:
    te = [f for f in files if f'repetition0{r}' in f]; su = [f for f in files if f'repetition0' in f and f not in te]
    jobs.append((f'{name}_IPINr{r}', 'gsd', su, te))
def run(j):
    out, fmt, su, te = j
    subprocess.run([exe, fmt, os.path.join(outdir, out), '--survey', *su, '--test', *te, *cfg], check=True, stderr=subprocess.DEVNULL)
with ThreadPoolExecutor(2) as ex:
    list(ex.map(run, jobs))
