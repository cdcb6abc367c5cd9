#!/bin/bash
# Runs the `dir_disc` example on the 14 cv folds (IPIN leave one repetition out, ILC F1/F2
# 5 folds by index % 5, as `xtask cv`): writes $DIRDISC_DIR/TAG_ipin{1..4}.csv and
# TAG_ilcF{1,2}_{0..4}.csv for dir_disc.py.
# usage: dir_disc_run.sh TAG CONFIG   (DATA defaults to /work/shared/data, DIRDISC_DIR to /tmp/dirdisc,
# BIN to target/release/examples/dir_disc of $CARGO_TARGET_DIR or ./target)
set -e
tag=$1; cfg="--config ${2:?a config with navigator.integration.field_heading.sigma_deg > 0}"
DATA=${DATA:-/work/shared/data}; OUT=${DIRDISC_DIR:-/tmp/dirdisc}; mkdir -p "$OUT"
B=${BIN:-${CARGO_TARGET_DIR:-target}/release/examples/dir_disc}
D=$DATA/ipin2023-floor0
for r in 1 2 3 4; do
  S=$(ls $D/*.txt | grep -v "repetition0$r"); T=$(ls $D/*repetition0$r.txt)
  $B gsd $OUT/${tag}_ipin$r --survey $S --test $T $cfg >/dev/null 2>&1
done
for fl in F1 F2; do
  files=($(ls $DATA/ilc-site1/$fl/path_data_files/*.txt | sort))
  for j in 0 1 2 3 4; do
    S=(); T=()
    for i in "${!files[@]}"; do
      if [ $((i % 5)) = $j ]; then T+=("${files[$i]}"); else S+=("${files[$i]}"); fi
    done
    $B ilc $OUT/${tag}_ilc${fl}_$j --survey "${S[@]}" --test "${T[@]}" $cfg >/dev/null 2>&1
  done
done
