//! Summary statistics of a reconstruction: time per frame, losses, and the error against
//! ground truth when the recording has it.

use fastrod_core::Arm;
use fastrod_io::{GroundTruth, Reconstruction};

/// Order statistics of a sample (its finite values; NaN fields for an empty sample).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Distribution {
    /// Number of finite values.
    pub count: usize,
    /// Mean.
    pub mean: f64,
    /// Smallest value.
    pub min: f64,
    /// 5th percentile.
    pub p5: f64,
    /// 25th percentile.
    pub p25: f64,
    /// Median.
    pub median: f64,
    /// 75th percentile.
    pub p75: f64,
    /// 95th percentile.
    pub p95: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest value.
    pub max: f64,
}

impl Distribution {
    /// The statistics of the finite values of `values` (linear interpolation between
    /// order statistics, NumPy's default).
    #[must_use]
    pub fn of(values: impl IntoIterator<Item = f64>) -> Distribution {
        let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        let q = |p: f64| quantile_sorted(&v, p);
        Distribution {
            count: v.len(),
            mean: if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            },
            min: v.first().copied().unwrap_or(f64::NAN),
            p5: q(0.05),
            p25: q(0.25),
            median: q(0.5),
            p75: q(0.75),
            p95: q(0.95),
            p99: q(0.99),
            max: v.last().copied().unwrap_or(f64::NAN),
        }
    }
}

/// The `p`-quantile of sorted values (linear interpolation), NaN when empty.
#[must_use]
pub fn quantile_sorted(sorted: &[f64], p: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let x = p.clamp(0.0, 1.0) * (n - 1) as f64;
            let i = x.floor() as usize;
            let f = x - i as f64;
            if i + 1 < n {
                sorted[i] * (1.0 - f) + sorted[i + 1] * f
            } else {
                sorted[n - 1]
            }
        }
    }
}

/// Errors against ground truth over the frames that were reconstructed (not flagged).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruthErrors {
    /// Per frame, the mean distance of the nodes to the true nodes \[m\].
    pub centreline: Distribution,
    /// Per frame, the distance of the tip to the true tip \[m\].
    pub tip: Distribution,
    /// RMS of `κ − κ_true` over the reconstructed curvature components [1/m].
    pub kappa_rms: f64,
    /// RMS of `ν − ν_true` over the reconstructed shear/stretch components (NaN when the
    /// arm holds `ν` fixed).
    pub nu_rms: f64,
    /// The arm's length `L` \[m\], for errors in % of `L`.
    pub length: f64,
}

/// What a reconstruction achieved, frame by frame and overall.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    /// The solver (`nn`, `nn+lm`, …).
    pub solver: String,
    /// Frames in the recording.
    pub frames: usize,
    /// Frames flagged (not reconstructed); every statistic below leaves them out.
    pub flagged: usize,
    /// Reconstructed frames whose solver stopped at its iteration cap before a
    /// convergence test was met.
    pub unconverged: usize,
    /// Markers the outlier test rejected, over all frames.
    pub rejected_markers: usize,
    /// Frames with at least one rejected marker.
    pub frames_with_rejections: usize,
    /// Frames whose `nn+map` answer lay beyond the prior's `χ²` threshold, served by
    /// `nn+lm` or by the smoother over their take (postures outside the training motions).
    pub beyond_prior: usize,
    /// Frames served by the smoother.
    pub smoothed: usize,
    /// Time per frame \[s\].
    pub latency: Distribution,
    /// Normalised loss `J/(η·N_m)` per frame (valid markers).
    pub normalized_loss: Distribution,
    /// `J` per frame.
    pub objective: Distribution,
    /// Error `e = Φ/N_m` per frame.
    pub error: Distribution,
    /// Iterations per frame.
    pub iterations: Distribution,
    /// Total time over total iterations \[s\] (`None` without iterations).
    pub time_per_iteration: Option<f64>,
    /// Against ground truth, when the recording has it.
    pub truth: Option<TruthErrors>,
}

impl Summary {
    /// The summary of `reconstruction`; `valid_markers[t]` is the number of valid
    /// markers of frame `t` (for the normalised loss), `truth` the recording's ground
    /// truth.
    #[must_use]
    pub fn of(
        reconstruction: &Reconstruction,
        valid_markers: &[usize],
        truth: Option<&[GroundTruth]>,
    ) -> Summary {
        let arm = &reconstruction.arm;
        let eta = arm.eta();
        let frames = &reconstruction.frames;
        let done = || frames.iter().filter(|f| !f.flagged);
        let total_time: f64 = frames.iter().map(|f| f.latency_s).sum();
        let total_iterations: u64 = frames.iter().map(|f| u64::from(f.iterations)).sum();
        Summary {
            solver: reconstruction.solver.clone(),
            frames: frames.len(),
            flagged: frames.iter().filter(|f| f.flagged).count(),
            unconverged: done().filter(|f| !f.converged).count(),
            rejected_markers: frames
                .iter()
                .map(|f| f.rejected.iter().filter(|r| **r).count())
                .sum(),
            frames_with_rejections: frames
                .iter()
                .filter(|f| f.rejected.iter().any(|r| *r))
                .count(),
            beyond_prior: frames.iter().filter(|f| f.beyond_prior).count(),
            smoothed: frames.iter().filter(|f| f.smoothed).count(),
            latency: Distribution::of(frames.iter().map(|f| f.latency_s)),
            normalized_loss: Distribution::of(
                frames
                    .iter()
                    .zip(valid_markers)
                    .filter(|(f, _)| !f.flagged)
                    .map(|(f, m)| f.objective / (eta * *m as f64)),
            ),
            objective: Distribution::of(done().map(|f| f.objective)),
            error: Distribution::of(done().map(|f| f.error)),
            iterations: Distribution::of(done().map(|f| f64::from(f.iterations))),
            time_per_iteration: (total_iterations > 0)
                .then(|| total_time / total_iterations as f64),
            truth: truth.map(|t| truth_errors(arm, reconstruction, t)),
        }
    }

    /// A few human-readable lines (times in µs, errors in mm and % of `L`). Statistics
    /// cover the reconstructed frames only, and say how many were left out.
    #[must_use]
    pub fn report(&self) -> String {
        let done = self.frames - self.flagged;
        if done == 0 {
            return format!(
                "{}: none of the {} frames could be reconstructed (all flagged: no valid marker, or occluded markers for the network alone); nothing to summarise",
                self.solver, self.frames
            );
        }
        let flagged = if self.flagged == 0 {
            String::new()
        } else {
            format!(
                ", {} flagged and left out of these statistics",
                self.flagged
            )
        };
        let mut s = format!(
            "{}: {} frames ({done} reconstructed{flagged}); time per frame median {} (p99 {}); normalised loss J/(η·N_m) median {:.4e} [p5 {:.3e}, p95 {:.3e}]; error Φ/N_m median {:.3e}; iterations median {}",
            self.solver,
            self.frames,
            format_seconds(self.latency.median),
            format_seconds(self.latency.p99),
            self.normalized_loss.median,
            self.normalized_loss.p5,
            self.normalized_loss.p95,
            self.error.median,
            self.iterations.median,
        );
        if let Some(t) = self.time_per_iteration {
            s += &format!(", {} per iteration", format_seconds(t));
        }
        if self.rejected_markers > 0 {
            s += &format!(
                "\noutlier test: {} markers rejected in {} frames (their misfit after the fit lay beyond the threshold; the frames were solved again without them; per frame and marker in `rejected`)",
                self.rejected_markers, self.frames_with_rejections
            );
        }
        if self.beyond_prior > 0 && self.smoothed > 0 {
            s += &format!(
                "\nbeyond the prior: {} of {done} frames had a MAP answer beyond the prior's χ² quantile of tail {:e} (postures outside the training motions); the {} frames of the takes that have them were served by the smoother over each take (per frame in `beyond_prior` and `smoothed`; `--frame-by-frame` solves those frames by nn+lm instead, `--trust-prior` keeps the MAP answer); a dataset that covers these postures would serve them better",
                self.beyond_prior,
                crate::PRIOR_TAIL,
                self.smoothed
            );
        } else if self.beyond_prior > 0 {
            s += &format!(
                "\nbeyond the prior: {} of {done} frames had a MAP answer beyond the prior's χ² quantile of tail {:e} (postures outside the training motions) and were solved by nn+lm (per frame in `beyond_prior`; `--trust-prior` keeps the MAP answer); a dataset that covers these postures would serve them better",
                self.beyond_prior,
                crate::PRIOR_TAIL
            );
        }
        if self.unconverged > 0 {
            s += &format!(
                "\nnot converged: {} of {done} frames stopped at the iteration cap (at most {} iterations) before meeting a convergence test",
                self.unconverged, self.iterations.max
            );
        }
        if let Some(t) = &self.truth {
            let pct = |v: f64| 100.0 * v / t.length;
            s += &format!(
                "\nagainst ground truth: centreline error mean {:.3} mm ({:.3} % of L), tip {:.3} mm ({:.3} % of L); strain RMS error κ {:.4} 1/m",
                t.centreline.mean * 1e3,
                pct(t.centreline.mean),
                t.tip.mean * 1e3,
                pct(t.tip.mean),
                t.kappa_rms
            );
            if t.nu_rms.is_finite() {
                s += &format!(", ν {:.3e}", t.nu_rms);
            }
        }
        s
    }
}

/// `12.3 µs`, `4.56 ms`, `1.23 s`.
#[must_use]
pub fn format_seconds(t: f64) -> String {
    if !t.is_finite() {
        "–".into()
    } else if t < 1e-3 {
        format!("{:.1} µs", t * 1e6)
    } else if t < 1.0 {
        format!("{:.2} ms", t * 1e3)
    } else {
        format!("{t:.2} s")
    }
}

fn truth_errors(arm: &Arm, rec: &Reconstruction, truth: &[GroundTruth]) -> TruthErrors {
    let mut centre = Vec::new();
    let mut tip = Vec::new();
    let free = arm.free_strains();
    let (mut k2, mut kn, mut n2, mut nn) = (0.0, 0usize, 0.0, 0usize);
    for (f, t) in rec.frames.iter().zip(truth) {
        if f.flagged {
            continue;
        }
        let x = &f.posture.position;
        let xt = &t.posture.position;
        let d: f64 = x.iter().zip(xt).map(|(a, b)| (*a - *b).norm()).sum();
        centre.push(d / x.len() as f64);
        tip.push((f.posture.tip() - t.posture.tip()).norm());
        for c in free.components() {
            for i in 0..c.grid_len(arm.elements()) {
                let e = f.strain.get(c, i) - t.strain.get(c, i);
                if c.is_curvature() {
                    k2 += e * e;
                    kn += 1;
                } else {
                    n2 += e * e;
                    nn += 1;
                }
            }
        }
    }
    let rms = |s: f64, n: usize| {
        if n == 0 {
            f64::NAN
        } else {
            (s / n as f64).sqrt()
        }
    };
    TruthErrors {
        centreline: Distribution::of(centre),
        tip: Distribution::of(tip),
        kappa_rms: rms(k2, kn),
        nu_rms: rms(n2, nn),
        length: arm.length(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_follow_numpy() {
        let d = Distribution::of([4.0, 1.0, f64::NAN, 3.0, 2.0, 5.0]);
        assert_eq!(d.count, 5);
        assert_eq!(d.median, 3.0);
        assert_eq!(d.p25, 2.0);
        assert!((d.p99 - 4.96).abs() < 1e-12);
        assert_eq!(d.mean, 3.0);
        let e = Distribution::of([]);
        assert!(e.median.is_nan() && e.count == 0);
    }
}
