//! The navigator and survey configurations reject keys they do not have (misspelled or
//! in the wrong section) instead of silently running the defaults, at every level of
//! nesting, and still read back what they write.

use fusion::survey::SurveyConfig;
use fusion::NavigatorConfig;

fn error_of<T: serde::de::DeserializeOwned + std::fmt::Debug>(json: &str) -> String {
    serde_json::from_str::<T>(json)
        .expect_err("an unknown key must be an error")
        .to_string()
}

#[test]
fn unknown_keys_are_errors_naming_the_key() {
    // `open_loop` belongs in `integration`, not at the top.
    let e = error_of::<NavigatorConfig>(r#"{"open_loop": false}"#);
    assert!(e.contains("unknown field `open_loop`"), "{e}");
    assert!(
        e.contains("`integration`"),
        "the error lists the known keys: {e}"
    );
    // Misspelled, one level down (integration) and three levels down (pdr.step).
    let e = error_of::<NavigatorConfig>(r#"{"integration": {"open_lop": false}}"#);
    assert!(e.contains("unknown field `open_lop`"), "{e}");
    let e = error_of::<NavigatorConfig>(r#"{"pdr": {"step": {"weinberg": 0.5}}}"#);
    assert!(e.contains("unknown field `weinberg`"), "{e}");
    let e = error_of::<NavigatorConfig>(r#"{"matcher": {"levels": 2}}"#);
    assert!(e.contains("unknown field `levels`"), "{e}");
    let e = error_of::<NavigatorConfig>(r#"{"sequence": {"window_m": 5.0}}"#);
    assert!(e.contains("unknown field `window_m`"), "{e}");
    let e = error_of::<SurveyConfig>(r#"{"interpolate": "time"}"#);
    assert!(e.contains("unknown field `interpolate`"), "{e}");
}

#[test]
fn known_keys_still_parse_and_the_defaults_read_back() {
    let c: NavigatorConfig = serde_json::from_str(r#"{"integration": {"open_loop": false}}"#)
        .expect("a known key parses");
    let mut expected = NavigatorConfig::default();
    expected.integration.open_loop = false;
    assert_eq!(c, expected);
    let json = serde_json::to_string(&NavigatorConfig::default()).unwrap();
    let back: NavigatorConfig = serde_json::from_str(&json).expect("what it writes it reads");
    assert_eq!(back, NavigatorConfig::default());
    let json = serde_json::to_string(&SurveyConfig::default()).unwrap();
    let back: SurveyConfig = serde_json::from_str(&json).expect("what it writes it reads");
    assert_eq!(back, SurveyConfig::default());
}
