#!/bin/bash
# Runs the `dir_disc` example on the 14 cv folds (IPIN leave one repetition out, ILC F1/F2
# 5 folds by index % 5, as `xtask cv`): writes $DIRDISC_DIR/TAG_ipin{1..4}.csv and
# TAG_ilcF{1,2}_{0..4}.csv for dir_disc.py. The fold loop is disc_run.sh's.
# usage: dir_disc_run.sh TAG CONFIG   (DATA defaults to /work/shared/data, DIRDISC_DIR to /tmp/dirdisc,
# BIN to target/release/examples/dir_disc of $CARGO_TARGET_DIR or ./target)
set -e
cfg=${2:?a config with navigator.integration.field_heading.sigma_deg > 0}
BIN=${BIN:-${CARGO_TARGET_DIR:-target}/release/examples/dir_disc} \
DISC_DIR=${DIRDISC_DIR:-/tmp/dirdisc} \
  exec "$(dirname "$0")/disc_run.sh" "$1" "$cfg"
