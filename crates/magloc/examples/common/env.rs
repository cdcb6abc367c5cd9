//! Shared by the diagnostic examples: their numeric settings from environment variables.

/// The environment variable `key` as a number, or `default` when it is unset or not one.
pub fn env_f64(key: &str, default: f64) -> f64 {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}
