#!/bin/bash
# usage: bgap_run_seeds.sh FIXTURES_DIR TAG: `magloc demo --baselines` on every building of
# FIXTURES_DIR once per PF seed (7, the default, then 1-5), reports into
# $BGAP_RUNS/TAG-seedN/ (default /work/bgap-data/runs) for bgap_table.py.
# Configs /tmp/bgap-seedN.json: `python3 /tmp/mk.py bgap-seedN baselines.pf.seed=N
# baselines.grid.radius_m=0.1 baselines.grid.step_m=0.1 baselines.grid.angle_range_rad=0.0
# baselines.grid.refine_levels=0` (the grid baseline made cheap; the PF and MM/INS are
# the same as with the default grid, checked per walk on the committed B walks).
# MAGLOC: the binary (default ./target/release/magloc).
set -e
MAGLOC=${MAGLOC:-./target/release/magloc}
RUNS=${BGAP_RUNS:-/work/bgap-data/runs}
mkdir -p "$RUNS"
for s in 7 1 2 3 4 5; do
  "$MAGLOC" demo --quiet --baselines --fixtures "$1" --config /tmp/bgap-seed$s.json \
    --out "$RUNS/$2-seed$s" > "$RUNS/$2-seed$s.txt"
done
