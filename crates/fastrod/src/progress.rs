//! Progress of long work: indicatif bars on a terminal; elsewhere (a log file, a pipe, CI)
//! one line per stage, since bars would be hidden or garble the log.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressStyle};

/// Whether progress bars can be drawn: standard error is a terminal.
#[must_use]
pub fn on_terminal() -> bool {
    std::io::stderr().is_terminal()
}

/// Announces a long stage with one line on standard error when bars cannot be drawn
/// (and `show`).
pub fn stage(show: bool, line: impl std::fmt::Display) {
    if show && !on_terminal() {
        eprintln!("{line}");
    }
}

/// A bar counting simulation steps.
#[must_use]
pub fn steps_bar(show: bool, total: u64) -> ProgressBar {
    if !show || !on_terminal() {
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

/// A bar counting reconstructed frames, labelled with the solver.
#[must_use]
pub fn frames_bar(show: bool, total: u64, solver: &str) -> ProgressBar {
    if !show || !on_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{solver:<10} [{{bar:40}}] {{pos}}/{{len}} frames ({{per_sec}}, eta {{eta}})"
        ))
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar
}
