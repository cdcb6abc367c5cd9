#!/bin/bash
# IPIN 2023 floor 0 leave one TRIAL out (a route the survey never walked): for each training trial,
# the map from the other four trials' 16 logs, its 4 repetitions the test walks, through `magloc eval`.
# Prints per trial the INS / MM/INS mean, then the walk means, walks worse than INS by > 10 %,
# accepted / attempted closed-loop matches and false accepts.
# Usage: DATA=../shared/data M=./target/release/magloc bash xtask/scripts/ipin_loto.sh OUTDIR [magloc eval args]
O=$1; shift
D=${DATA:-../shared/data}/ipin2023-floor0; M=${M:-./target/release/magloc}; mkdir -p "$O"
for t in 1 2 3 4 5; do
  mapfile -t S < <(ls "$D"/*.txt | grep -v "Trial0${t}_")
  mapfile -t T < <(ls "$D"/*.txt | grep "Trial0${t}_")
  $M eval --quiet --format gsd --survey "${S[@]}" --test "${T[@]}" --json "$O/t$t.json" "$@" > "$O/t$t.txt" 2>&1 &
  if (( t % 2 == 0 )); then wait; fi
done
wait
python3 - "$O" <<'PY'
import json, sys
o = sys.argv[1]; ins = []; mm = []; fa = acc = att = worse = 0; row = []
for t in range(1, 6):
    r = json.load(open(f"{o}/t{t}.json")); s = r["summary"]
    row.append(f"T{t} {s['ins']['mean_m']:.2f}/{s['mm_ins']['mean_m']:.2f}")
    fa += s["mm_ins"].get("false_accepts", 0); acc += s["mm_ins"].get("matches", 0)
    att += s["mm_ins"].get("attempted", 0)
    for w in r["tests"]:
        i = w["solutions"]["ins"]["mean_m"]; m = w["solutions"]["mm_ins"]["mean_m"]
        ins.append(i); mm.append(m); worse += m > 1.1 * i
mi, mm_ = sum(ins) / len(ins), sum(mm) / len(mm)
print(f"per trial INS/MM-INS mean m: {' '.join(row)}")
print(f"walk mean INS {mi:.2f} MM/INS {mm_:.2f} ({mm_ / mi:.2f} x); walks worse than INS by > 10 %: "
      f"{worse} of {len(ins)}; accepted {acc} of {att}; false accepts {fa}")
PY
