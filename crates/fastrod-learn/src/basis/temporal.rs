//! How a dataset's coefficients move from frame to frame: the process noise of the
//! temporal filter, estimated once when the basis is fitted.

use fastrod_core::Strain;

use crate::basis::StrainBasis;

/// The second moments of a dataset's coefficient changes between consecutive frames of
/// one run (frames `Δt` apart), as the temporal filter's process noise:
/// ```text
/// Q_rw = 1/(N₁Δt) Σ (α_{k+1} − α_k)(α_{k+1} − α_k)ᵀ                 (random walk, per second)
/// Q_a  = 3/(2N₂Δt³) Σ (α_{k+1} − 2α_k + α_{k−1})(…)ᵀ                (white-noise acceleration)
/// ```
/// (second moments about zero: the models' increments have zero mean). For a white-noise
/// acceleration of density `Q_a` the second difference has covariance `⅔·Q_a·Δt³`
/// (Bar-Shalom, Li & Kirubarajan, *Estimation with Applications to Tracking and
/// Navigation*, §6.2).
#[derive(Clone, Debug, PartialEq)]
pub struct TemporalStatistics {
    /// `Q_rw`, row-major `P × P` [per s].
    pub random_walk: Vec<f64>,
    /// `Q_a`, row-major `P × P` [per s³].
    pub acceleration: Vec<f64>,
    /// `Δt`, the frame interval of the dataset \[s\].
    pub frame_interval: f64,
    /// First differences `N₁` the estimate rests on.
    pub increments: usize,
}

impl TemporalStatistics {
    /// The statistics of the frames `(time, run, strain)` in dataset order, projected on
    /// `basis`; `None` when no run has three frames at one spacing.
    #[must_use]
    pub fn estimate(
        basis: &StrainBasis,
        frames: &[(f64, i64, &Strain)],
    ) -> Option<TemporalStatistics> {
        let p = basis.parameters();
        if p == 0 {
            return None;
        }
        let coefficients: Vec<Vec<f64>> = frames.iter().map(|f| basis.project(f.2)).collect();
        let mut intervals: Vec<f64> = frames
            .windows(2)
            .filter(|w| w[0].1 == w[1].1 && w[1].0 > w[0].0)
            .map(|w| w[1].0 - w[0].0)
            .collect();
        if intervals.is_empty() {
            return None;
        }
        intervals.sort_by(f64::total_cmp);
        let dt = intervals[intervals.len() / 2];
        let regular = |a: f64, b: f64| a > b && ((a - b) / dt - 1.0).abs() < 1e-3;
        let mut q1 = vec![0.0; p * p];
        let mut q2 = vec![0.0; p * p];
        let (mut n1, mut n2) = (0usize, 0usize);
        let mut d = vec![0.0; p];
        for k in 1..frames.len() {
            if frames[k].1 != frames[k - 1].1 || !regular(frames[k].0, frames[k - 1].0) {
                continue;
            }
            for j in 0..p {
                d[j] = coefficients[k][j] - coefficients[k - 1][j];
            }
            accumulate(&mut q1, &d);
            n1 += 1;
            if k >= 2 && frames[k - 2].1 == frames[k].1 && regular(frames[k - 1].0, frames[k - 2].0)
            {
                for j in 0..p {
                    d[j] =
                        coefficients[k][j] - 2.0 * coefficients[k - 1][j] + coefficients[k - 2][j];
                }
                accumulate(&mut q2, &d);
                n2 += 1;
            }
        }
        if n1 == 0 || n2 == 0 {
            return None;
        }
        for v in &mut q1 {
            *v /= n1 as f64 * dt;
        }
        for v in &mut q2 {
            *v *= 3.0 / (2.0 * n2 as f64 * dt * dt * dt);
        }
        Some(TemporalStatistics {
            random_walk: q1,
            acceleration: q2,
            frame_interval: dt,
            increments: n1,
        })
    }
}

/// `q += d·dᵀ`.
fn accumulate(q: &mut [f64], d: &[f64]) {
    let p = d.len();
    for i in 0..p {
        for j in 0..p {
            q[i * p + j] += d[i] * d[j];
        }
    }
}
