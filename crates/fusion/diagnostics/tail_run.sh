#!/bin/bash
# Runs the `walk_diag` and `tail_diag` examples of `crates/magloc` on the 4 IPIN cv folds
# (leave one repetition out, as `xtask cv`): writes $DISC_DIR/TAG_wd_ipin{1..4}.* and
# TAG_oracle_ipin{1..4}.csv for tail.py (with disc_run.sh TAG's TAG_ipin{1..4}.csv).
# usage: tail_run.sh TAG [CONFIG]   (DATA defaults to /work/shared/data, DISC_DIR to /tmp/disc,
# the binaries to target/release/examples of $CARGO_TARGET_DIR or ./target)
set -e
tag=$1; cfg=${2:+--config $2}
DATA=${DATA:-/work/shared/data}; OUT=${DISC_DIR:-/tmp/disc}; mkdir -p "$OUT"
B=${CARGO_TARGET_DIR:-target}/release/examples
D=$DATA/ipin2023-floor0
for r in 1 2 3 4; do
  S=$(ls $D/*.txt | grep -v "repetition0$r"); T=$(ls $D/*repetition0$r.txt)
  $B/walk_diag gsd $OUT/${tag}_wd_ipin$r --survey $S --test $T $cfg >/dev/null 2>&1
  $B/tail_diag gsd $OUT/${tag}_oracle_ipin$r --survey $S --test $T $cfg >/dev/null 2>&1
done
