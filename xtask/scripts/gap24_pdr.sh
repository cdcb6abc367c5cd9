#!/bin/bash
# gap24_pdr.sh GAPDIR OUT [PDR_CONFIG.json]: the PDR alone (`real_diag`, magnetometer fed in
# time order) on the 20 IPIN logs, unperturbed (OUT/none_T?_r?.csv) and as `xtask real-faults
# --only imu-gap-2s --keep` left them in GAPDIR (target/real-faults/<pid>/imu-gap-2s/IPIN):
# OUT/gap_T?_r?.csv. Then `python3 xtask/scripts/gap24_turn_err.py OUT`.
G=$1; O=$2; D=${DATA:-/work/shared/data}/ipin2023-floor0
B=${T:-target/release}/examples/real_diag
mkdir -p $O; [ -n "$3" ] && export PDR_CONFIG=$3
for r in 1 2 3 4; do for t in 1 2 3 4 5; do f=IPIN2023_T3_TrainingTrial0${t}_repetition0$r.txt
  MAG_FIRST=1 FEED_MAG=1 $B gsd $D/$f $O/none_T${t}_r$r.csv > $O/none_T${t}_r$r.txt 2>&1 &
  MAG_FIRST=1 FEED_MAG=1 $B gsd $G/$f $O/gap_T${t}_r$r.csv > $O/gap_T${t}_r$r.txt 2>&1; wait
done; done
