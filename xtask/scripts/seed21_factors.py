#!/usr/bin/env python3
"""The survey's step-sigma factors per cv fold (docs/results.md, `### Step sigma from the
survey walks (session 21, branch seed21)`).

seed21_factors.py MAGLOC DATA CONFIG: runs `MAGLOC eval --config CONFIG --json` on every
fold of `xtask cv` (ILC F1/F2: the sorted path files, fold k tests index % 5 == k; IPIN:
leave one repetition out) and prints each fold's `map.step_sigma_by_phone` (forward,
lateral factors per phone model of the survey walks) and the test walks' phone models.
"""
import glob, json, os, subprocess, sys, tempfile

magloc, data, config = sys.argv[1:4]
sets = []
for floor in ["F1", "F2"]:
    files = sorted(glob.glob(os.path.join(data, "ilc-site1", floor, "path_data_files", "*.txt")))
    for k in range(5):
        test = [f for i, f in enumerate(files) if i % 5 == k]
        survey = [f for i, f in enumerate(files) if i % 5 != k]
        sets.append((f"ILC {floor} k={k}", "ilc", survey, test))
files = sorted(glob.glob(os.path.join(data, "ipin2023-floor0", "*.txt")))
for r in range(1, 5):
    test = [f for f in files if f"repetition0{r}" in f]
    survey = [f for f in files if f"repetition0{r}" not in f]
    sets.append((f"IPIN rep {r}", "gsd", survey, test))
with tempfile.TemporaryDirectory() as d:
    out = os.path.join(d, "r.json")
    for name, fmt, survey, test in sets:
        cmd = [magloc, "eval", "--quiet", "--format", fmt, "--survey", *survey, "--test", *test,
               "--config", config, "--json", out]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        r = json.load(open(out))
        f = r["map"].get("step_sigma_by_phone", {})
        print(f"{name:<14} " + "  ".join(f"{p}: {v[0]:.3f} / {v[1]:.3f}" for p, v in sorted(f.items())))
