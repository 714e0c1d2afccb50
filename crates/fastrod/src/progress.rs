//! Progress of long work: indicatif bars on a terminal; elsewhere (a log file, a pipe, CI)
//! one line per stage, since bars would be hidden or garble the log. The libraries report
//! progress as events to a callback, and these turn the events into bars.

use std::io::IsTerminal;
use std::sync::Mutex;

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

/// A bar for `fastrod-learn`'s stages (sampling, training), driven by its
/// [`ProgressEvent`](fastrod_learn::ProgressEvent)s: pass `Some(&|e| bar.event(e))`. Each
/// stage that starts gets a new bar.
#[derive(Debug, Default)]
pub struct LearnBar {
    bar: Mutex<Option<ProgressBar>>,
    show: bool,
}

impl LearnBar {
    /// A bar on stderr; `show = false` draws nothing.
    #[must_use]
    pub fn new(show: bool) -> LearnBar {
        LearnBar {
            bar: Mutex::new(None),
            show: show && on_terminal(),
        }
    }

    /// Follows one event: a stage starts a bar, steps advance it, an epoch shows its
    /// losses, the end clears it.
    pub fn event(&self, event: fastrod_learn::ProgressEvent) {
        use fastrod_learn::{ProgressEvent, Stage};
        if !self.show {
            return;
        }
        let mut slot = self
            .bar
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        match event {
            ProgressEvent::Start { stage, total } => {
                let what = match stage {
                    Stage::Sampling => "sampling",
                    _ => "training",
                };
                let bar = ProgressBar::new(total);
                bar.set_style(
                    ProgressStyle::with_template(&format!(
                        "{what:>9} [{{bar:30}}] {{pos}}/{{len}} {{elapsed_precise}} ETA {{eta}} {{msg}}"
                    ))
                    .expect("a valid template")
                    .progress_chars("=> "),
                );
                *slot = Some(bar);
            }
            ProgressEvent::Advance(n) => {
                if let Some(bar) = &*slot {
                    bar.inc(n);
                }
            }
            ProgressEvent::Epoch {
                epoch,
                train_loss,
                validation_loss,
                noise_floor,
                ..
            } => {
                if let Some(bar) = &*slot {
                    bar.set_message(format!(
                        "epoch {epoch}: train {train_loss:.3e}  val {validation_loss:.3e}  floor {noise_floor:.3e}"
                    ));
                }
            }
            ProgressEvent::Finish => {
                if let Some(bar) = slot.take() {
                    bar.finish_and_clear();
                }
            }
            _ => {}
        }
    }
}
