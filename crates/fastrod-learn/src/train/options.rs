//! The trainer's options and their checks.

use crate::LearnError;
use crate::sample::TrainingSet;

/// Options of [`train`](super::train).
#[derive(Clone, Debug, PartialEq)]
pub struct TrainOptions {
    /// Hidden layer widths. (default: the arm's `reconstruction.hidden_layers`)
    pub hidden: Option<Vec<usize>>,
    /// Passes over the training split. (default: `100`)
    pub epochs: usize,
    /// Samples per Adam step. (default: `128`)
    pub batch_size: usize,
    /// Adam learning rate (the peak rate under a decaying schedule). (default: `1e-3`)
    pub learning_rate: f64,
    /// How the learning rate changes over the epochs. (default: constant)
    pub lr_schedule: LrSchedule,
    /// Fraction of the samples held out for validation. (default: `0.2`)
    pub validation_fraction: f64,
    /// `η` of `J = U + η/2·Φ`. (default: the arm's `reconstruction.eta`, `1e4`)
    pub eta: Option<f64>,
    /// Seed of the split and of the first network; network `k` uses `seed + k`.
    /// (default: `0`)
    pub seed: u64,
    /// Networks to train (in parallel); the best by validation loss is kept. (default: `1`)
    pub seeds: usize,
}

impl Default for TrainOptions {
    fn default() -> Self {
        TrainOptions {
            hidden: None,
            epochs: 100,
            batch_size: 128,
            learning_rate: 1e-3,
            lr_schedule: LrSchedule::Constant,
            validation_fraction: 0.2,
            eta: None,
            seed: 0,
            seeds: 1,
        }
    }
}

/// The learning rate over the epochs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LrSchedule {
    /// The same rate for every epoch (the reference publication's protocol).
    #[default]
    Constant,
    /// Cosine annealing (Loshchilov & Hutter, "SGDR", ICLR 2017, without restarts) from the
    /// peak rate to 1 % of it:
    /// `lr_e = lr·(f + (1 − f)·½(1 + cos(π·(e − 1)/E)))`, `f = 0.01`, epoch `e = 1…E`.
    Cosine,
}

impl LrSchedule {
    /// Floor of the cosine schedule, as a fraction of the peak rate.
    const COSINE_FLOOR: f64 = 0.01;

    /// The learning rate of epoch `epoch` (1-based) of `epochs`, for peak rate `lr`.
    #[must_use]
    pub fn rate(self, lr: f64, epoch: usize, epochs: usize) -> f64 {
        match self {
            LrSchedule::Constant => lr,
            LrSchedule::Cosine => {
                let f = Self::COSINE_FLOOR;
                let phase = (epoch.saturating_sub(1)) as f64 / epochs.max(1) as f64;
                lr * (f + (1.0 - f) * 0.5 * (1.0 + (std::f64::consts::PI * phase).cos()))
            }
        }
    }
}

impl std::str::FromStr for LrSchedule {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "constant" => Ok(LrSchedule::Constant),
            "cosine" => Ok(LrSchedule::Cosine),
            other => Err(format!(
                "unknown learning-rate schedule `{other}`; use `constant` or `cosine`"
            )),
        }
    }
}

impl std::fmt::Display for LrSchedule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LrSchedule::Constant => "constant",
            LrSchedule::Cosine => "cosine",
        })
    }
}

pub(super) fn check_options(set: &TrainingSet, opts: &TrainOptions) -> Result<(), LearnError> {
    let opt = |option: &'static str, problem: String| Err(LearnError::Option { option, problem });
    if set.len() < 2 {
        return opt(
            "SampleOptions::count",
            format!(
                "gave {} samples; training needs at least 2 (a training and a validation sample)",
                set.len()
            ),
        );
    }
    if opts.epochs == 0 {
        return opt(
            "TrainOptions::epochs",
            "is 0; train for at least one epoch".into(),
        );
    }
    if opts.batch_size == 0 {
        return opt("TrainOptions::batch_size", "is 0; use e.g. 128".into());
    }
    if opts.seeds == 0 {
        return opt(
            "TrainOptions::seeds",
            "is 0; train at least one network".into(),
        );
    }
    if !(opts.learning_rate.is_finite() && opts.learning_rate > 0.0) {
        return opt(
            "TrainOptions::learning_rate",
            format!(
                "is {}; give a positive learning rate, e.g. 1e-3",
                opts.learning_rate
            ),
        );
    }
    if !(opts.validation_fraction > 0.0 && opts.validation_fraction < 1.0) {
        return opt(
            "TrainOptions::validation_fraction",
            format!(
                "is {}; give a fraction in (0, 1), e.g. 0.2",
                opts.validation_fraction
            ),
        );
    }
    if let Some(eta) = opts.eta
        && !(eta.is_finite() && eta > 0.0)
    {
        return opt(
            "TrainOptions::eta",
            format!("is {eta}; give a positive weight, e.g. 1e4"),
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cosine_schedule_runs_from_the_peak_to_one_percent() {
        let (lr, e) = (3e-3, 100);
        assert_eq!(LrSchedule::Constant.rate(lr, 57, e), lr);
        assert!((LrSchedule::Cosine.rate(lr, 1, e) - lr).abs() < 1e-18);
        let mid = LrSchedule::Cosine.rate(lr, e / 2 + 1, e);
        assert!((mid - lr * 0.505).abs() < 1e-15, "{mid}");
        let last = LrSchedule::Cosine.rate(lr, e, e);
        assert!(last > 0.01 * lr && last < 0.011 * lr, "{last}");
        let mut prev = f64::INFINITY;
        for epoch in 1..=e {
            let r = LrSchedule::Cosine.rate(lr, epoch, e);
            assert!(r < prev);
            prev = r;
        }
        assert_eq!("cosine".parse::<LrSchedule>(), Ok(LrSchedule::Cosine));
        assert!(
            "linear"
                .parse::<LrSchedule>()
                .unwrap_err()
                .contains("constant")
        );
    }
}
