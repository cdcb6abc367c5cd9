#!/bin/bash
# usage: real_diag_sweep.sh FMT "LOG..." GATE...
# The INS/PDR alone (crates/ins-pdr/examples/real_diag.rs, release build) over the logs with
# navigator.pdr.zero_rate_gate_mahalanobis2 = GATE (`none` = off): the mean over the logs of
# each log's mean error at its truth points. docs/results.md, session 22.
FMT=$1; FILES=$2; shift 2
BIN=${REAL_DIAG:-target/release/examples/real_diag}
CFG=$(mktemp)
for g in "$@"; do
  if [ "$g" = none ]; then echo '{}' > $CFG; else echo "{\"zero_rate_gate_mahalanobis2\": $g}" > $CFG; fi
  s=$(for f in $FILES; do PDR_CONFIG=$CFG $BIN $FMT $f 2>&1 | grep SUMMARY | awk '{print $5}'; done | awk '{s+=$1; n++} END {printf "%.2f (%d logs)", s/n, n}')
  echo "$FMT gate $g: $s"
done
rm -f $CFG
