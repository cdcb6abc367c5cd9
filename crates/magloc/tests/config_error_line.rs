//! A bad `--config` file is one `magloc: error:` line (docs/cli.md) naming the file, the
//! place (line, column) and the reason, for TOML as for JSON: not the toml crate's
//! multi-line snippet.

mod common;

use std::path::Path;

/// `magloc config --config FILE`: it must fail with exit 1; its stderr.
fn config_error(file: &Path) -> String {
    let out = common::cli(&["config"]).opt("--config", file).output();
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    stderr
}

/// The one line of `stderr` (which must have exactly one, starting `magloc: error:`).
fn one_error_line(stderr: &str) -> &str {
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "one line expected:\n{stderr}");
    assert!(lines[0].starts_with("magloc: error: "), "{stderr}");
    lines[0]
}

#[test]
fn a_misplaced_toml_key_is_one_line_naming_the_file_the_key_and_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("misplaced.toml");
    // `[integration]` belongs under `[navigator]`; it is on line 3, its name at column 2.
    std::fs::write(
        &file,
        "# open loop off\n\n[integration]\nopen_loop = false\n",
    )
    .unwrap();
    let stderr = config_error(&file);
    let line = one_error_line(&stderr);
    assert!(
        line.starts_with(&format!(
            "magloc: error: {}: bad TOML configuration: line 3, column 2: unknown field `integration`",
            file.display()
        )),
        "{line}"
    );
    assert!(!line.contains('^') && !line.contains(" | "), "{line}");
}

#[test]
fn a_toml_syntax_error_is_one_line_with_its_line_and_column_in_characters() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("syntax.toml");
    // A non-ASCII comment before: columns count characters, lines count from 1.
    std::fs::write(&file, "# über\ninit_baseline_m = oops\n").unwrap();
    let stderr = config_error(&file);
    let line = one_error_line(&stderr);
    assert!(
        line.starts_with(&format!(
            "magloc: error: {}: bad TOML configuration: line 2, column 19: ",
            file.display()
        )),
        "{line}"
    );
}

#[test]
fn a_bad_json_key_stays_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bad.json");
    std::fs::write(&file, "{\n  \"integration\": {}\n}\n").unwrap();
    let stderr = config_error(&file);
    let line = one_error_line(&stderr);
    assert!(line.contains("bad.json: bad JSON configuration"), "{line}");
    assert!(line.contains("unknown field `integration`"), "{line}");
    assert!(line.contains("line 2"), "{line}");
}
