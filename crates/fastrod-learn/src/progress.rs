//! Progress of the long stages (sampling, training) as events to a callback: the library
//! draws nothing; a command line turns the events into a progress bar, a GUI into its own
//! widget, a log into lines.

/// A long stage of `fastrod-learn`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Stage {
    /// Drawing a training set ([`sample_with_progress`](crate::sample_with_progress)).
    Sampling,
    /// Training networks ([`train_with_progress`](crate::train_with_progress)).
    Training,
}

/// What a long stage reports.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum ProgressEvent {
    /// A stage starts with `total` units of work: samples to draw, or Adam steps to take
    /// (of all networks together).
    Start {
        /// The stage.
        stage: Stage,
        /// Units of work in all.
        total: u64,
    },
    /// `n` more units of work are done.
    Advance(u64),
    /// A network finished an epoch.
    Epoch {
        /// The network's seed.
        seed: u64,
        /// The epoch (1-based).
        epoch: usize,
        /// Mean normalised training loss `J/(η·N_m)` of the epoch's steps.
        train_loss: f64,
        /// Normalised validation loss after the epoch.
        validation_loss: f64,
        /// The validation set's loss at the true coefficients.
        noise_floor: f64,
    },
    /// The stage is over.
    Finish,
}

/// A progress callback (called from worker threads).
pub type Progress<'a> = &'a (dyn Fn(ProgressEvent) + Sync);

/// Sends `event` to `progress`, if any.
pub(crate) fn report(progress: Option<Progress<'_>>, event: ProgressEvent) {
    if let Some(p) = progress {
        p(event);
    }
}
