//! Progress bars on stderr for long runs (hidden when stderr is not a terminal or with
//! `--quiet`).

use indicatif::{ProgressBar, ProgressStyle};

/// Makes progress bars, or hidden ones.
#[derive(Debug, Clone)]
pub struct Progress {
    enabled: bool,
    /// Put before every bar's own label (e.g. the building of a demo run).
    label: Option<String>,
}

impl Progress {
    /// Progress shown when `enabled` (and stderr is a terminal).
    pub fn new(enabled: bool) -> Self {
        Self {
            enabled,
            label: None,
        }
    }

    /// The same, with `label` before every bar's own label (`A survey`).
    pub fn labelled(&self, label: &str) -> Self {
        Self {
            enabled: self.enabled,
            label: Some(label.to_string()),
        }
    }

    /// A spinner labelled `prefix`, ticking on its own, for a step of unknown length
    /// (reading a log).
    pub fn spinner(&self, prefix: &str) -> ProgressBar {
        if !self.enabled {
            return ProgressBar::hidden();
        }
        let bar = ProgressBar::new_spinner();
        let style = ProgressStyle::with_template("{prefix:>10} {spinner} {msg} ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_spinner());
        bar.set_style(style);
        bar.set_prefix(self.prefix(prefix));
        bar.enable_steady_tick(std::time::Duration::from_millis(200));
        bar
    }

    /// `prefix` after the label, if any.
    fn prefix(&self, prefix: &str) -> String {
        match &self.label {
            Some(l) => format!("{l} {prefix}"),
            None => prefix.to_string(),
        }
    }

    /// A bar of `len` steps labelled `prefix`.
    pub fn bar(&self, len: u64, prefix: &str) -> ProgressBar {
        if !self.enabled {
            return ProgressBar::hidden();
        }
        let bar = ProgressBar::new(len);
        let style = ProgressStyle::with_template("{prefix:>10} [{bar:30}] {pos}/{len} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
        bar.set_style(style);
        bar.set_prefix(self.prefix(prefix));
        bar
    }
}
