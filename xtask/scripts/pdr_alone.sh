#!/bin/bash
# usage: DATA=../shared/data pdr_alone.sh 'PDR_JSON' ...
# The INS/PDR alone (crates/ins-pdr/examples/real_diag.rs, release build, magnetometer fed) under
# each PdrConfig JSON (merged over PdrConfig's defaults; '{}' = the defaults): the mean error of
# ILC F1's walk 5dd9e7bf and the mean over the 20 IPIN 2023 logs of each log's mean error at its
# truth points. docs/results.md, session 23.
D=${DATA:-../shared/data}
BIN=${REAL_DIAG:-target/release/examples/real_diag}
W=$D/ilc-site1/F1/original/5dd9e7bf9191710006b5705f.txt
CFG=$(mktemp)
for c in "$@"; do
  echo "$c" > "$CFG"
  a=$(FEED_MAG=1 PDR_CONFIG=$CFG $BIN ilc "$W" 2>&1 | grep SUMMARY | awk '{print $5}')
  s=$(for f in "$D"/ipin2023-floor0/*.txt; do FEED_MAG=1 PDR_CONFIG=$CFG $BIN gsd "$f" 2>&1 | grep SUMMARY | awk '{print $5}'; done | awk '{s+=$1; n++} END {printf "%.2f (%d logs)", s/n, n}')
  echo "$c | walk 5dd9e7bf $a | IPIN $s"
done
rm -f "$CFG"
