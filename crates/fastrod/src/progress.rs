//! Progress bars of long work (indicatif), hidden when progress is off.

use indicatif::{ProgressBar, ProgressStyle};

/// A bar counting simulation steps.
#[must_use]
pub fn steps_bar(show: bool, total: u64) -> ProgressBar {
    if !show {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template("simulate   [{bar:40}] {percent}% ({per_sec}, eta {eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar
}
