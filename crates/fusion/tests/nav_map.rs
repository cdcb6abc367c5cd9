//! `fusion::NavMap`: a map prepared once serves many walks exactly as a navigator built
//! on the map itself, and one prepared under other map-shaping settings is rebuilt.

mod common;

use fusion::{IntegrationConfig, NavInput, NavMap, Navigator, NavigatorConfig};
use ins_pdr::PdrInit;

use common::smooth_field as field;

/// Every output of the walk, and the match events, as text (exact equality).
fn trace(mut nav: Navigator, inputs: &[NavInput]) -> (Vec<String>, usize) {
    let out: Vec<String> = inputs
        .iter()
        .filter_map(|i| nav.push(i).unwrap())
        .map(|o| format!("{:?}", o))
        .collect();
    (out, nav.events().len())
}

#[test]
fn a_prepared_map_gives_the_same_walk_and_is_rebuilt_for_other_settings() {
    let map = common::map_30m(field);
    let plan = common::square_loop(1);
    let field_n = |p: [f64; 3]| {
        let m = field(p[0], p[1]);
        [0.0, m[0], m[1]]
    };
    let (_, inputs) = common::simulated_inputs(&plan, &field_n, 11);
    let init: PdrInit = common::square_loop_start(0.0);
    let config: NavigatorConfig = common::with_integration(IntegrationConfig::default());

    let direct = trace(Navigator::new(&map, config.clone(), init).unwrap(), &inputs);
    let nav_map = NavMap::new(&map, &config.integration);
    assert!(nav_map.fits(&config.integration));
    assert_eq!(nav_map.levels().len(), config.integration.pyramid_levels);
    let on = trace(
        Navigator::on(&nav_map, config.clone(), init).unwrap(),
        &inputs,
    );
    assert!(direct.1 > 0, "the walk attempts matches");
    assert_eq!(direct, on);

    // Prepared with one pyramid level, used with the default three: rebuilt, so the
    // walk is the default's again.
    let one_level = IntegrationConfig {
        pyramid_levels: 1,
        ..IntegrationConfig::default()
    };
    let other = NavMap::new(&map, &one_level);
    assert!(!other.fits(&config.integration));
    assert_eq!(other.levels().len(), 1);
    let rebuilt = trace(Navigator::on(&other, config, init).unwrap(), &inputs);
    assert_eq!(direct, rebuilt);
}
