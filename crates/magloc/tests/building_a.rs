//! The closed loop on synthetic building A (steep office-corridor field): MM/INS must
//! beat the INS alone by at least 3× RMS (issue 5), with no false accepts.

use magloc::demo::{calibrations, run_building};
use magloc::pipeline::PipelineConfig;
use magloc::progress::Progress;

#[test]
fn closed_loop_beats_the_ins_by_three_times_on_building_a() {
    let fixtures = magloc::demo::default_fixtures();
    let cal = calibrations(&fixtures).unwrap();
    let run = run_building(
        &fixtures.join("A"),
        &cal,
        &PipelineConfig::default(),
        &Progress::new(false),
    )
    .unwrap();
    let s = &run.report.summary;
    let ins = s["ins"].errors.rms_m;
    let mm_ins = s["mm_ins"].errors.rms_m;
    let m = s["mm_ins"].matching.unwrap();
    assert!(
        mm_ins * 3.0 <= ins,
        "MM/INS RMS {mm_ins:.2} m vs INS {ins:.2} m: ratio {:.2} < 3 ({} of {} matches accepted)",
        ins / mm_ins,
        m.matches,
        m.attempted
    );
    assert_eq!(m.false_accepts, 0, "false accepts on building A");
}
