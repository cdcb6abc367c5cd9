#!/bin/bash
# usage: bgap_run_seeds.sh FIXTURES_DIR TAG: `magloc demo --baselines` once per PF seed
# (configs /tmp/bgap-seedN.json: `python3 /tmp/mk.py bgap-seedN baselines.pf.seed=N
# baselines.grid.radius_m=0.1 baselines.grid.step_m=0.1 baselines.grid.angle_range_rad=0.0
# baselines.grid.refine_levels=0`, the grid baseline made cheap; PF and MM/INS unchanged)
set -e
for s in 7 1 2 3 4 5; do
  /work/target-bgap/release/magloc demo --quiet --baselines --fixtures $1 --config /tmp/bgap-seed$s.json --out /work/bgap-data/runs/$2-seed$s > /work/bgap-data/runs/$2-seed$s.txt
done
