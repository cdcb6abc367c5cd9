#!/bin/bash
# The turn-around figures of docs/results.md `### The heading across the turn-arounds
# (session 17, branch turn17)`: real_diag (FEED_MAG=1) over the 20 IPIN logs with the
# PdrConfig JSON given; prints the JUMP lines' mean / RMS / mean |jump|, the mean per-log
# INS error (SUMMARY) and the INS displacement between the two marks of each stand.
# usage: turn_jumps.sh NAME 'JSON' [REAL_DIAG] (outputs in /tmp/turn_jumps/NAME)
N=$1; J=$2; R=${3:-${CARGO_TARGET_DIR:-target}/release/examples/real_diag}
D=/tmp/turn_jumps/$N; mkdir -p $D; echo "$J" > $D/cfg.json
for F in ${DATA:-/work/shared/data}/ipin2023-floor0/*.txt; do
  b=$(basename $F .txt | sed 's/IPIN2023_T3_Training//')
  PDR_CONFIG=$D/cfg.json FEED_MAG=1 $R gsd $F > $D/$b.out 2>/dev/null &
  while [ $(jobs -r | wc -l) -ge 2 ]; do sleep 0.2; done
done; wait
cat $D/*.out | awk -v n=$N '/^JUMP/{j=$NF; sub("°","",j); s+=j; ss+=j*j; a+=(j<0?-j:j); k++} /^SUMMARY/{m+=$5; l++} END{printf "%-12s jump mean %6.2f rms %6.2f |j| %6.2f (n %d)  INS mean %5.2f", n, s/k, sqrt(ss/k), a/k, k, m/l}'
for f in $D/*.out; do python3 - "$f" <<'PY'
import sys, math
P = []
for l in open(sys.argv[1]):
    if l.startswith('truth '):
        t = float(l.split()[3])
        tr = [float(x) for x in l.split('truth [')[1].split(']')[0].split(',')]
        ins = [float(x) for x in l.split('ins [')[1].split(']')[0].split(',')]
        P.append((t, tr, ins))
for a, b in zip(P, P[1:]):
    if math.dist(a[1], b[1]) < 0.5 and b[0] - a[0] > 10:
        print(f"{math.dist(a[2], b[2]):.2f}")
PY
done | awk '{s+=$1; n++} END{printf "  stand displacement mean %.2f m (%d stands)\n", s/n, n}'
