#!/bin/bash
# Sensitivity of measured defaults to their own values (session 20, branch sens20).
# usage: sens20.sh configs            write $CFG/sens20_*.json (one key each, merged over the defaults;
#                                       CFG default target/sens20-cfg)
#        sens20.sh cv   T OUT NAME..   $T/xtask cv on the real folds, the defaults + the named configs
#        sens20.sh synth T OUT SEED NAME..  $T/xtask synth (no PF) on field seed SEED (0 = committed layout),
#                                       walks in $PWD/target/synth/x01-x20 (SEED 0) or fSEED-x01-x20 (generated when absent)
#        [ONLY=f,g] sens20.sh faults T OUT NAME..   $T/xtask faults on the 60 walks x01-x20, one run per
#                                       name (`defaults` = no --config), OUT-NAME.md / .json
# T = a folder with release `magloc` and `xtask` (e.g. target/release); run from the workspace
# root (target/synth/x01-x20: `cargo xtask synth` generates it); DATA = the shared real data
# (default ../shared/data).
set -e
CFG=${CFG:-target/sens20-cfg}
DATA=${DATA:-../shared/data}
mkdir -p "$CFG"
# mk NAME a.b.c=VALUE: a one-key config (VALUE as JSON) in $CFG/NAME.json.
mk() {
  python3 - "$CFG" "$@" <<'PY'
import json, sys
cfg_dir, name, kv = sys.argv[1:4]
key, value = kv.split("=", 1)
cfg = d = {}
parts = key.split(".")
for p in parts[:-1]:
    d = d.setdefault(p, {})
d[parts[-1]] = json.loads(value)
json.dump(cfg, open(f"{cfg_dir}/{name}.json", "w"), indent=2)
PY
}
MK=mk
case "$1" in
configs)
  # key (default): the value x0.5 and x2 (integers / bounded ones: a step down and up)
  $MK sens20_ssg_lo  navigator.pdr.step_scale_gain=0.015
  $MK sens20_ssg_hi  navigator.pdr.step_scale_gain=0.06
  $MK sens20_pn_lo   navigator.pdr.pos_noise_m_per_sqrt_m=0.1
  $MK sens20_pn_hi   navigator.pdr.pos_noise_m_per_sqrt_m=0.4
  $MK sens20_rva_lo  navigator.integration.refused_vote_agree_m=0.75
  $MK sens20_rva_hi  navigator.integration.refused_vote_agree_m=3.0
  $MK sens20_rvm_lo  navigator.integration.refused_vote_matches=2
  $MK sens20_rvm_hi  navigator.integration.refused_vote_matches=8
  $MK sens20_cmj_lo  navigator.integration.coverage_max_jump_m=4.0
  $MK sens20_cmj_hi  navigator.integration.coverage_max_jump_m=16.0
  $MK sens20_tz_lo   navigator.pdr.turn_zupt_threshold=2.5
  $MK sens20_tz_hi   navigator.pdr.turn_zupt_threshold=10.0
  $MK sens20_rms_lo  navigator.matcher.max_rms_residual_ut=1.5
  $MK sens20_rms_hi  navigator.matcher.max_rms_residual_ut=6.0
  $MK sens20_mef_lo  navigator.matcher.min_explained_fraction=0.5
  $MK sens20_mef_hi  navigator.matcher.min_explained_fraction=0.85
  $MK sens20_sig_lo  navigator.matcher.max_sigma_residual_ut_m=0.12
  $MK sens20_sig_hi  navigator.matcher.max_sigma_residual_ut_m=0.48
  $MK sens20_wl_lo   navigator.sequence.window_length_m=3.5
  $MK sens20_wl_hi   navigator.sequence.window_length_m=14.0
  $MK sens20_te_lo   navigator.sequence.trigger_every_m=0.5
  $MK sens20_te_hi   navigator.sequence.trigger_every_m=2.0
  $MK sens20_gbrw_lo navigator.pdr.noise.gyro_bias_rw_rad_s_sqrt_s=5e-5
  $MK sens20_gbrw_hi navigator.pdr.noise.gyro_bias_rw_rad_s_sqrt_s=2e-4
  $MK sens20_ssf_lo  navigator.pdr.step_sigmas.forward_m_s=0.075
  $MK sens20_ssf_hi  navigator.pdr.step_sigmas.forward_m_s=0.3
  $MK sens20_ssl_lo  navigator.pdr.step_sigmas.lateral_m_s=0.05
  $MK sens20_ssl_hi  navigator.pdr.step_sigmas.lateral_m_s=0.2
  $MK sens20_clst_lo navigator.integration.closed_loop_stand_turn_sigma_rad=0.0436332313
  $MK sens20_clst_hi navigator.integration.closed_loop_stand_turn_sigma_rad=0.1745329252
  $MK sens20_shr_off grid.track_offsets.shrinkage=false
  $MK sens20_toc_lo  grid.track_offsets.cell_m=0.5
  $MK sens20_toc_hi  grid.track_offsets.cell_m=2.0
  $MK sens20_rgs_lo  navigator.integration.reacquire_gap_sigmas=1.5
  $MK sens20_rgs_hi  navigator.integration.reacquire_gap_sigmas=6.0
  # second round: the steps in between (x0.75 / x1.33-1.5) where a neighbour moved
  $MK sens20_ssf_m1  navigator.pdr.step_sigmas.forward_m_s=0.1125
  $MK sens20_ssf_p1  navigator.pdr.step_sigmas.forward_m_s=0.2
  $MK sens20_ssl_m1  navigator.pdr.step_sigmas.lateral_m_s=0.075
  $MK sens20_ssl_p1  navigator.pdr.step_sigmas.lateral_m_s=0.133
  $MK sens20_te_m1   navigator.sequence.trigger_every_m=0.75
  $MK sens20_te_p1   navigator.sequence.trigger_every_m=1.5
  $MK sens20_rms_m1  navigator.matcher.max_rms_residual_ut=2.25
  $MK sens20_rms_p1  navigator.matcher.max_rms_residual_ut=4.0
  $MK sens20_gbrw_m1 navigator.pdr.noise.gyro_bias_rw_rad_s_sqrt_s=7.5e-5
  $MK sens20_gbrw_p1 navigator.pdr.noise.gyro_bias_rw_rad_s_sqrt_s=1.5e-4
  $MK sens20_toc_p1  grid.track_offsets.cell_m=1.5
  $MK sens20_wl_m1   navigator.sequence.window_length_m=5.25
  $MK sens20_wl_p1   navigator.sequence.window_length_m=10.5
  $MK sens20_sig_m1  navigator.matcher.max_sigma_residual_ut_m=0.18
  $MK sens20_sig_p1  navigator.matcher.max_sigma_residual_ut_m=0.36
  $MK sens20_pn_m1   navigator.pdr.pos_noise_m_per_sqrt_m=0.15
  $MK sens20_pn_p1   navigator.pdr.pos_noise_m_per_sqrt_m=0.3
  $MK sens20_ssg_m1  navigator.pdr.step_scale_gain=0.02
  $MK sens20_ssg_p1  navigator.pdr.step_scale_gain=0.045
  $MK sens20_rvm_m1  navigator.integration.refused_vote_matches=3
  $MK sens20_rvm_p1  navigator.integration.refused_vote_matches=6
  $MK sens20_cmj_p1  navigator.integration.coverage_max_jump_m=12.0
  $MK sens20_cmj_p2  navigator.integration.coverage_max_jump_m=24.0
  $MK sens20_mef_p1  navigator.matcher.min_explained_fraction=0.78
  for f in "$CFG"/sens20_*.json; do "${T:-target/release}/magloc" config --config "$f" >/dev/null || echo "BAD $f"; done
  ;;
cv)
  T=$2; OUT=$3; shift 3
  args=(); for n in "$@"; do args+=(--config $CFG/sens20_$n.json); done
  "$T/xtask" cv --data "$DATA" --jobs 2 --magloc "$T/magloc" "${args[@]}" --json "$OUT.json" > "$OUT.md"
  ;;
synth)
  T=$2; OUT=$3; SEED=$4; shift 4
  args=(); for n in "$@"; do args+=(--config $CFG/sens20_$n.json); done
  if [ "$SEED" = 0 ]; then DIR=$PWD/target/synth/x01-x20; else DIR=$PWD/target/synth/f$SEED-x01-x20; fi
  "$T/xtask" synth --jobs 2 --magloc "$T/magloc" --pf-seeds none --field-seed "$SEED" --dir "$DIR" "${args[@]}" --json "$OUT.json" > "$OUT.md"
  ;;
faults)
  T=$2; OUT=$3; shift 3
  for n in "$@"; do
    c=(); [ "$n" = defaults ] || c=(--config $CFG/sens20_$n.json)
    o=(); [ -z "$ONLY" ] || o=(--only "$ONLY")
    "$T/xtask" faults --fixtures "$PWD/target/synth/x01-x20" "${o[@]}" "${c[@]}" --json "$OUT-$n.json" > "$OUT-$n.md"
  done
  ;;
esac
