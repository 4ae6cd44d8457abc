//! Shared helpers of Skywriter's cross-crate tests.

use msgs::Scenario;

/// A scenario from TOML text plus `--set`-style overrides; panics with the message on
/// error (tests only).
pub fn scenario(text: &str, sets: &[&str]) -> Scenario {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scenario::from_toml_str(text, "test", &sets).unwrap_or_else(|e| panic!("{e}"))
}

/// Path of a fixture in `model/tests/fixtures`.
pub fn fixture_path(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../model/tests/fixtures")
        .join(name)
}
