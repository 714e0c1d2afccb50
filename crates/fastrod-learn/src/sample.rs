//! The training set: coefficients drawn from the dataset's own coefficient distribution,
//! integrated to postures, and noisy marker poses read at the arm's marker arc lengths.
//!
//! # The training-set file (`training.npz`)
//! Every array of the basis file (so a training set carries its basis and arm), plus:
//!
//! | array | shape | meaning |
//! |---|---|---|
//! | `format` | () string | `fastrod-training-set 1` |
//! | `coefficients` | (N, P) | the true coefficients `α` of each sample |
//! | `features` | (N, 9·N_m) | network input of the noisy markers (docs/conventions.md §5, marker-major: x−x_base, d1, d3) |
//! | `marker_s` | (N_m) | marker arc lengths \[m\] |
//! | `marker_position` | (N, N_m, 3) | noisy marker positions \[m\] |
//! | `marker_director` | (N, N_m, 3, 3) | noisy marker directors, row form (`[t,m,i,:]` = d_(i+1)) |
//! | `noise` | (2) | `σ_p` (fraction of L per coordinate), `σ_a` (rad per rotation-vector component) |
//! | `seed` | () | the sampler's seed |
//! | `covariance` | () string | `diagonal` or `full` |

use std::path::Path;

use fastrod_core::kinematics::marker_poses_into;
use fastrod_core::{MarkerFrame, MarkerNoise, Mat3, Pose, Posture, Strain, Vec3, integrate_into};
use fastrod_io::npz::{NpzIn, NpzOut};
use nalgebra::{DMatrix, SymmetricEigen};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use crate::LearnError;
use crate::basis::StrainBasis;
use crate::features::{FEATURES_PER_MARKER, frame_features_into};
use crate::progress::{Progress, ProgressEvent, Stage, report};

/// The `format` tag of a training-set file.
pub const TRAINING_SET_FORMAT: &str = "fastrod-training-set 1";

/// Which Gaussian the coefficients are drawn from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Covariance {
    /// Independent per coefficient, `α_j ~ N(μ_j, σ_j²)` (the reference publication).
    Diagonal,
    /// The full covariance of the dataset's coefficients, `α ~ N(μ, Σ)`.
    Full,
}

impl Covariance {
    /// `diagonal` or `full`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Covariance::Diagonal => "diagonal",
            Covariance::Full => "full",
        }
    }
}

/// Options of [`sample`].
#[derive(Clone, Debug, PartialEq)]
pub struct SampleOptions {
    /// Number of samples. (default: `100_000`)
    pub count: usize,
    /// Seed; the set does not depend on the number of threads. (default: `0`)
    pub seed: u64,
    /// Marker noise. (default: [`MarkerNoise::REFERENCE`], 0.02·L and 0.02 rad)
    pub noise: MarkerNoise,
    /// The coefficient distribution. (default: [`Covariance::Diagonal`])
    pub covariance: Covariance,
}

impl Default for SampleOptions {
    fn default() -> Self {
        SampleOptions {
            count: 100_000,
            seed: 0,
            noise: MarkerNoise::REFERENCE,
            covariance: Covariance::Diagonal,
        }
    }
}

/// Samples for training: true coefficients, noisy marker frames and their features.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainingSet {
    /// The basis the coefficients belong to (and its arm).
    pub basis: StrainBasis,
    /// The noise the frames carry.
    pub noise: MarkerNoise,
    /// The sampler's seed.
    pub seed: u64,
    /// The coefficient distribution used.
    pub covariance: Covariance,
    /// True coefficients, `N × P` row-major.
    pub coefficients: Vec<f64>,
    /// Noisy marker frames (all markers valid), one per sample.
    pub frames: Vec<MarkerFrame>,
    /// Features of the noisy frames, `N × 9·N_m` row-major.
    pub features: Vec<f64>,
}

impl TrainingSet {
    /// Number of samples.
    #[must_use]
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether there are no samples.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// The true coefficients of sample `i`.
    #[must_use]
    pub fn coefficients_of(&self, i: usize) -> &[f64] {
        let p = self.basis.parameters();
        &self.coefficients[i * p..(i + 1) * p]
    }

    /// The features of sample `i`.
    #[must_use]
    pub fn features_of(&self, i: usize) -> &[f64] {
        let d = self.feature_count();
        &self.features[i * d..(i + 1) * d]
    }

    /// Features per sample, `9·N_m`.
    #[must_use]
    pub fn feature_count(&self) -> usize {
        FEATURES_PER_MARKER * self.basis.arm().marker_count()
    }

    /// Writes the training-set file (see the [module documentation](self)).
    ///
    /// # Errors
    /// [`LearnError::Io`].
    pub fn write_npz(&self, path: &Path) -> Result<(), LearnError> {
        let n = self.len();
        let m = self.basis.arm().marker_count();
        let p = self.basis.parameters();
        let mut out = NpzOut::create(path, false)?;
        out.string("format", TRAINING_SET_FORMAT)?;
        self.basis.write_into(&mut out)?;
        out.f64("coefficients", &[n, p], self.coefficients.clone())?;
        out.f64(
            "features",
            &[n, self.feature_count()],
            self.features.clone(),
        )?;
        out.f64(
            "marker_s",
            &[m],
            self.basis.arm().marker_arc_lengths().to_vec(),
        )?;
        let mut x = Vec::with_capacity(n * m * 3);
        let mut d = Vec::with_capacity(n * m * 9);
        for f in &self.frames {
            for (p, r) in f.position.iter().zip(&f.lab_from_material) {
                x.extend_from_slice(&p.0);
                // row form: [i, :] = d_(i+1) = column i of R
                for i in 0..3 {
                    d.extend_from_slice(&r.column(i).0);
                }
            }
        }
        out.f64("marker_position", &[n, m, 3], x)?;
        out.f64("marker_director", &[n, m, 3, 3], d)?;
        out.f64("noise", &[2], vec![self.noise.position, self.noise.angle])?;
        out.f64("seed", &[], vec![self.seed as f64])?;
        out.string("covariance", self.covariance.name())?;
        out.finish()?;
        Ok(())
    }

    /// Reads a training-set file.
    ///
    /// # Errors
    /// [`LearnError::Io`] / [`LearnError::File`] naming the missing or malformed array.
    pub fn read_npz(path: &Path) -> Result<TrainingSet, LearnError> {
        let npz = NpzIn::open(path)?;
        let p_str = npz.path().to_string();
        let bad = |problem: String| LearnError::File {
            path: p_str.clone(),
            problem,
        };
        if npz.has("format") && npz.string("format", "")? != TRAINING_SET_FORMAT {
            return Err(bad(format!(
                "it is not a training set (`format` is not `{TRAINING_SET_FORMAT}`); write one with `fastrod sample`"
            )));
        }
        let basis = StrainBasis::read_from(&npz)?;
        let arm = basis.arm().clone();
        let hint = "; write the training set with `fastrod sample`";
        let coeff = npz.f64("coefficients", hint)?;
        let n = coeff.shape().first().copied().unwrap_or(0);
        let p = basis.parameters();
        let m = arm.marker_count();
        npz.expect_shape("coefficients", &coeff, &[n, p], "(N, P)")?;
        npz.expect_finite("coefficients", &coeff)?;
        let feat = npz.f64("features", hint)?;
        npz.expect_shape("features", &feat, &[n, 9 * m], "(N, 9·N_m)")?;
        npz.expect_finite("features", &feat)?;
        let x = npz.f64("marker_position", hint)?;
        npz.expect_shape("marker_position", &x, &[n, m, 3], "(N, N_m, 3)")?;
        npz.expect_finite("marker_position", &x)?;
        let d = npz.f64("marker_director", hint)?;
        npz.expect_shape("marker_director", &d, &[n, m, 3, 3], "(N, N_m, 3, 3)")?;
        npz.expect_finite("marker_director", &d)?;
        let noise = npz.f64("noise", hint)?;
        npz.expect_shape("noise", &noise, &[2], "(2)")?;
        let seed = npz.scalar("seed", hint)? as u64;
        let covariance = match npz.string("covariance", hint)?.as_str() {
            "full" => Covariance::Full,
            _ => Covariance::Diagonal,
        };
        let xs: Vec<f64> = x.iter().copied().collect();
        let ds: Vec<f64> = d.iter().copied().collect();
        let mut frames = Vec::with_capacity(n);
        for t in 0..n {
            let mut f = MarkerFrame::empty(m);
            for k in 0..m {
                let o = (t * m + k) * 3;
                f.position[k] = Vec3::new(xs[o], xs[o + 1], xs[o + 2]);
                let o = (t * m + k) * 9;
                let row = |i: usize| Vec3::new(ds[o + 3 * i], ds[o + 3 * i + 1], ds[o + 3 * i + 2]);
                f.lab_from_material[k] = Mat3::from_columns(row(0), row(1), row(2));
            }
            f.check_for(&arm)
                .map_err(|source| LearnError::Frame { frame: t, source })?;
            frames.push(f);
        }
        Ok(TrainingSet {
            basis,
            noise: MarkerNoise {
                position: noise[0],
                angle: noise[1],
            },
            seed,
            covariance,
            coefficients: coeff.iter().copied().collect(),
            frames,
            features: feat.iter().copied().collect(),
        })
    }
}

/// Samples drawn per random stream (and per parallel task).
const CHUNK: usize = 512;

/// Draws a training set:
/// ```text
/// α ~ N(μ, diag σ²)  (or N(μ, Σ)),   ε = ε̄ + A·α,   posture = integrate(ε),
/// x_m, R_m = pose(s_m) with noise: x_m + δx, δx ~ N(0, (σ_p L)² I);  R_m·Exp(a), a ~ N(0, σ_a² I)
/// ```
/// (the reference publication's protocol; `μ`, `σ`, `Σ` of the basis dataset's own
/// coefficients). Runs in parallel; chunk `c` of 512 samples draws from ChaCha8 stream `c`
/// of `seed`, so the set is the same on any number of threads.
///
/// # Errors
/// [`LearnError::Option`] for a zero count or invalid noise.
pub fn sample(basis: &StrainBasis, opts: &SampleOptions) -> Result<TrainingSet, LearnError> {
    sample_with_progress(basis, opts, None)
}

/// [`sample`], reporting its progress to `progress` ([`Stage::Sampling`]; one unit per
/// sample).
///
/// # Errors
/// As [`sample`].
pub fn sample_with_progress(
    basis: &StrainBasis,
    opts: &SampleOptions,
    progress: Option<Progress<'_>>,
) -> Result<TrainingSet, LearnError> {
    if opts.count == 0 {
        return Err(LearnError::Option {
            option: "SampleOptions::count",
            problem: "is 0; draw at least one sample".into(),
        });
    }
    if !opts.noise.is_valid() {
        return Err(LearnError::Option {
            option: "SampleOptions::noise",
            problem: format!(
                "has position {} (fraction of L) and angle {} rad; both must be finite and non-negative",
                opts.noise.position, opts.noise.angle
            ),
        });
    }
    let arm = basis.arm();
    let p = basis.parameters();
    let m = arm.marker_count();
    let d = FEATURES_PER_MARKER * m;
    let mean = basis.coefficient_mean().to_vec();
    // α = μ + L z with L Lᵀ = Σ (L = V √Λ, which also takes a singular Σ)
    let factor: Vec<f64> = match opts.covariance {
        Covariance::Diagonal => {
            let s = basis.coefficient_std();
            let mut l = vec![0.0; p * p];
            for j in 0..p {
                l[j * p + j] = s[j];
            }
            l
        }
        Covariance::Full => {
            let eig = SymmetricEigen::new(DMatrix::from_row_slice(
                p,
                p,
                basis.coefficient_covariance(),
            ));
            let mut l = vec![0.0; p * p];
            for i in 0..p {
                for k in 0..p {
                    l[i * p + k] = eig.eigenvectors[(i, k)] * eig.eigenvalues[k].max(0.0).sqrt();
                }
            }
            l
        }
    };
    report(
        progress,
        ProgressEvent::Start {
            stage: Stage::Sampling,
            total: opts.count as u64,
        },
    );
    let chunks: Vec<(Vec<f64>, Vec<MarkerFrame>, Vec<f64>)> = (0..opts.count.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let lo = c * CHUNK;
            let hi = (lo + CHUNK).min(opts.count);
            let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
            rng.set_stream(c as u64);
            let mut strain = Strain::straight(arm.elements());
            let mut posture = Posture::new(arm.elements());
            let mut poses = vec![Pose::IDENTITY; m];
            let mut z = vec![0.0; p];
            let mut alpha = vec![0.0; p];
            let mut coeffs = Vec::with_capacity((hi - lo) * p);
            let mut frames = Vec::with_capacity(hi - lo);
            let mut feats = vec![0.0; (hi - lo) * d];
            for f_out in feats.chunks_exact_mut(d) {
                for v in &mut z {
                    *v = StandardNormal.sample(&mut rng);
                }
                for i in 0..p {
                    alpha[i] = mean[i]
                        + factor[i * p..(i + 1) * p]
                            .iter()
                            .zip(&z)
                            .map(|(a, b)| a * b)
                            .sum::<f64>();
                }
                basis.map().apply_into(&alpha, &mut strain);
                integrate_into(arm, &strain, &mut posture);
                marker_poses_into(arm, &strain, &posture, &mut poses);
                let mut frame = MarkerFrame::from_poses(&poses);
                opts.noise.apply(arm.length(), &mut frame, &mut rng);
                frame_features_into(arm.base().position, &frame, f_out);
                coeffs.extend_from_slice(&alpha);
                frames.push(frame);
            }
            report(progress, ProgressEvent::Advance((hi - lo) as u64));
            (coeffs, frames, feats)
        })
        .collect();
    report(progress, ProgressEvent::Finish);
    let mut set = TrainingSet {
        basis: basis.clone(),
        noise: opts.noise,
        seed: opts.seed,
        covariance: opts.covariance,
        coefficients: Vec::with_capacity(opts.count * p),
        frames: Vec::with_capacity(opts.count),
        features: Vec::with_capacity(opts.count * d),
    };
    for (c, f, x) in chunks {
        set.coefficients.extend(c);
        set.frames.extend(f);
        set.features.extend(x);
    }
    Ok(set)
}
