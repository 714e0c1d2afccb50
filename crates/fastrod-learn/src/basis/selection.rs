//! How many basis functions each component needs, chosen from the dataset by the posture
//! error they leave on runs held out of the fit.

use fastrod_core::{Posture, Strain, StrainComponent, StrainMask, integrate_into};
use fastrod_io::StrainDataset;
use rayon::prelude::*;

use crate::LearnError;
use crate::basis::ComponentBasis;
use crate::basis::pca::{Keep, fit_component};

/// The held-out posture error of one component's basis, per number of functions.
#[derive(Clone, Debug, PartialEq)]
pub struct CountSelection {
    /// The component.
    pub component: StrainComponent,
    /// Per count `k = 1, 2, …`, the mean centreline error \[m\] of the held-out frames whose
    /// component is projected on its first `k` functions (the others exact).
    pub errors: Vec<f64>,
    /// The count chosen: the smallest whose error is within the tolerance (or the largest
    /// tried).
    pub chosen: usize,
}

/// The per-component counts by cross-validation over runs: the dataset's runs are split
/// into `min(4, runs)` folds; for each fold a component's PCA is fitted on the other folds
/// and the held-out frames are rebuilt with that component projected on its first `k`
/// functions, every other component exact,
/// ```text
/// e_c(k) = mean over held-out frames of  1/(n+1) Σ_j |x_j(ε with ε_c ← P_k ε_c) − x_j(ε)|
/// ```
/// and the count of `c` is the smallest `k ≤ max` with `e_c(k) ≤ tolerance·L` (a posture
/// error is what a basis costs a reconstruction, unlike an explained variance of the
/// standardised profiles). The components are `free_strains` (`None`: the arm's). A
/// dataset of one run is validated on itself.
///
/// # Errors
/// [`LearnError::Option`] for a tolerance that is not positive or no frames;
/// [`LearnError::TooFewFrames`] when a fold is too small.
pub fn select_counts(
    dataset: &StrainDataset,
    free_strains: Option<StrainMask>,
    frame_stride: usize,
    tolerance: f64,
    max: usize,
) -> Result<Vec<CountSelection>, LearnError> {
    if !(tolerance.is_finite() && tolerance > 0.0) {
        return Err(LearnError::Option {
            option: "--posture-tolerance",
            problem: format!("is {tolerance}; give a positive fraction of L, e.g. 0.0002"),
        });
    }
    let arm = &dataset.arm;
    let n = arm.elements();
    let frames: Vec<(i64, &Strain)> = dataset
        .frames
        .iter()
        .step_by(frame_stride.max(1))
        .map(|f| (f.run, &f.strain))
        .collect();
    if frames.len() < 3 {
        return Err(LearnError::Option {
            option: "--posture-tolerance",
            problem: "needs a dataset of at least 3 frames".into(),
        });
    }
    let mut runs: Vec<i64> = frames.iter().map(|f| f.0).collect();
    runs.sort_unstable();
    runs.dedup();
    let folds = runs.len().min(4);
    let fold_of = |run: i64| runs.binary_search(&run).expect("a run of the dataset") % folds;
    // the true postures, once
    let truth: Vec<Posture> = frames
        .par_iter()
        .map(|(_, s)| {
            let mut p = Posture::new(n);
            integrate_into(arm, s, &mut p);
            p
        })
        .collect();
    let length = arm.length();
    let mut out = Vec::new();
    for c in free_strains.unwrap_or(arm.free_strains()).components() {
        let g = c.grid_len(n);
        let mut sums = vec![0.0; max];
        let mut counts = vec![0usize; max];
        for f in 0..folds {
            let (train, test): (Vec<usize>, Vec<usize>) = if folds == 1 {
                ((0..frames.len()).collect(), (0..frames.len()).collect())
            } else {
                (0..frames.len()).partition(|&i| fold_of(frames[i].0) != f)
            };
            let strains: Vec<Strain> = train.iter().map(|&i| frames[i].1.clone()).collect();
            let kmax = max.min(strains.len().saturating_sub(1)).min(g);
            if kmax == 0 {
                continue;
            }
            let (basis, _) = fit_component(c, &strains, n, &Keep::Count(kmax))?;
            let errors: Vec<Vec<f64>> = test
                .par_iter()
                .map(|&i| held_out_errors(arm, &basis, frames[i].1, &truth[i], kmax))
                .collect();
            for e in errors {
                for (k, v) in e.iter().enumerate() {
                    sums[k] += v;
                    counts[k] += 1;
                }
            }
        }
        let errors: Vec<f64> = sums
            .iter()
            .zip(&counts)
            .take_while(|(_, n)| **n > 0)
            .map(|(s, n)| s / *n as f64)
            .collect();
        let chosen = errors
            .iter()
            .position(|e| *e <= tolerance * length)
            .map_or(errors.len(), |k| k + 1)
            .max(1);
        out.push(CountSelection {
            component: c,
            errors,
            chosen,
        });
    }
    Ok(out)
}

/// Per `k = 1..=kmax`, the centreline error of `strain` with `basis`'s component projected
/// on `k` functions.
fn held_out_errors(
    arm: &fastrod_core::Arm,
    basis: &ComponentBasis,
    strain: &Strain,
    truth: &Posture,
    kmax: usize,
) -> Vec<f64> {
    let c = basis.component;
    let g = basis.mean.len();
    let z: Vec<f64> = (0..g)
        .map(|i| {
            if basis.std[i] > 0.0 {
                (strain.get(c, i) - basis.mean[i]) / basis.std[i]
            } else {
                0.0
            }
        })
        .collect();
    let mut rebuilt = basis.mean.clone();
    let mut s = strain.clone();
    let mut posture = Posture::new(arm.elements());
    let mut out = Vec::with_capacity(kmax);
    for phi in basis.functions.iter().take(kmax) {
        let a: f64 = phi.iter().zip(&z).map(|(p, z)| p * z).sum();
        for (i, r) in rebuilt.iter_mut().enumerate() {
            *r += basis.std[i] * a * phi[i];
        }
        for (i, r) in rebuilt.iter().enumerate() {
            *s.get_mut(c, i) = *r;
        }
        integrate_into(arm, &s, &mut posture);
        let d: f64 = posture
            .position
            .iter()
            .zip(&truth.position)
            .map(|(a, b)| (*a - *b).norm())
            .sum();
        out.push(d / posture.position.len() as f64);
    }
    out
}
