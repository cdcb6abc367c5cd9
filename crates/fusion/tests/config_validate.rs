//! `IntegrationConfig::validate`: the defaults pass, a negative or NaN setting is refused
//! by name, and a navigator does not start on it; `SurveyConfig::validate` alike.

use fusion::survey::SurveyConfig;
use fusion::{IntegrationConfig, Navigator, NavigatorConfig};
use ins_pdr::PdrInit;
use mag_map::MagMap;

/// A key's text in the error and how to set it out of range.
type Case = (&'static str, fn(&mut IntegrationConfig));

#[test]
fn the_defaults_pass_and_a_setting_out_of_range_is_refused_by_name() {
    IntegrationConfig::default().validate().unwrap();
    let cases: [Case; 4] = [
        ("coverage_sigma = -1", |c| c.coverage_sigma = -1.0),
        ("field_sigma_ut = NaN", |c| c.field_sigma_ut = f64::NAN),
        ("fault_check_max_mse_ut2 = -64", |c| {
            c.fault_check_max_mse_ut2 = Some(-64.0)
        }),
        ("walk_offset_sigma_ut = inf", |c| {
            c.walk_offset_sigma_ut = [1.0, f64::INFINITY]
        }),
    ];
    for (key, set) in cases {
        let mut c = IntegrationConfig::default();
        set(&mut c);
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains(&format!("integration.{key} must be")), "{e}");
    }
    // Signed settings may be negative.
    let c = IntegrationConfig {
        poor_fit_min_explained: -0.5,
        axis_deg: Some(-30.0),
        ..IntegrationConfig::default()
    };
    c.validate().unwrap();
    // A navigator refuses to start on a bad setting.
    let map = MagMap::from_fn(0.0, 0.0, 1.0, 4, 4, |_, _| [20.0, -40.0]).unwrap();
    let mut config = NavigatorConfig::default();
    config.integration.gate_floor_m = -1.0;
    let init = PdrInit {
        pos_n_m: [1.5, 1.5, 0.0],
        heading_rad: 0.0,
        roll_pitch_rad: None,
    };
    assert!(Navigator::new(&map, config, init).is_err());
}

#[test]
fn the_survey_defaults_pass_and_a_setting_out_of_range_is_refused_by_name() {
    SurveyConfig::default().validate().unwrap();
    type SurveyCase = (&'static str, fn(&mut SurveyConfig));
    let cases: [SurveyCase; 6] = [
        ("same_place_m = -1", |c| c.same_place_m = -1.0),
        ("detour_min_m = NaN", |c| c.detour_min_m = f64::NAN),
        ("max_speed_m_s = 0", |c| c.max_speed_m_s = 0.0),
        ("max_distance_ratio = 0.5", |c| c.max_distance_ratio = 0.5),
        ("distance_share = 1.5", |c| c.distance_share = 1.5),
        ("coregistration.prior_sigma_m = 0", |c| {
            c.coregistration.prior_sigma_m = 0.0
        }),
    ];
    for (key, set) in cases {
        let mut c = SurveyConfig::default();
        set(&mut c);
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains(&format!("{key} must be")), "{e}");
    }
    // The ends of the ranges are valid.
    let c = SurveyConfig {
        same_place_m: 0.0,
        distance_share: 0.0,
        track_share: 1.0,
        max_distance_ratio: 1.0,
        ..SurveyConfig::default()
    };
    c.validate().unwrap();
}
