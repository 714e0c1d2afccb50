//! Helpers shared by the integration tests and the benchmark: smooth random strains, a
//! PCA-like basis from smooth profiles, noisy recordings, and a linear (ridge-regression)
//! initial guess standing in for a trained network.
#![allow(dead_code)]

use std::sync::Arc;

use fastrod_core::dense as cholesky;
use fastrod_core::kinematics::{marker_features_into, marker_poses_into};
use fastrod_core::{
    Arm, LinearStrainMap, MarkerFrame, MarkerNoise, Pose, Strain, StrainComponent, integrate,
};
use fastrod_io::{MarkerRecording, StrainDataset};
use fastrod_solve::{GuessSession, InitialGuess};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Typical amplitudes: curvature [1/m] and shear/stretch [-].
fn amplitude(arm: &Arm, c: StrainComponent) -> f64 {
    let l = arm.length();
    match c {
        // up to ~1.5 rad of bend, ~0.6 rad of twist over the arm
        StrainComponent::Kappa1 | StrainComponent::Kappa2 => 1.5 / l,
        StrainComponent::Kappa3 => 0.6 / l,
        StrainComponent::Nu1 | StrainComponent::Nu2 => 0.01,
        StrainComponent::Nu3 => 0.04,
    }
}

/// Mode `q` of a component: `cos(π q s/L)` on its grid.
fn mode(arm: &Arm, c: StrainComponent, q: usize) -> Vec<f64> {
    let len = c.grid_len(arm.elements());
    (0..len)
        .map(|i| (std::f64::consts::PI * q as f64 * (i as f64 + 0.5) / len as f64).cos())
        .collect()
}

/// A smooth random strain: six cosine modes per free component with decaying amplitudes
/// (modes beyond a 3- or 4-mode basis included), scaled by `scale`.
pub fn smooth_strain(arm: &Arm, rng: &mut ChaCha8Rng, scale: f64) -> Strain {
    let mut s = arm.rest_strain().clone();
    for c in arm.free_strains().components() {
        let amp = amplitude(arm, c) * scale;
        for q in 0..6 {
            let a = rng.random_range(-1.0..1.0) * amp / (1.0 + q as f64).powf(1.5);
            for (i, v) in mode(arm, c, q).iter().enumerate() {
                *s.get_mut(c, i) += a * v;
            }
        }
    }
    s
}

/// A PCA-like basis: per free component the first `per` cosine modes, scaled to the
/// typical amplitude (so coefficients are of order one), offset at rest.
pub fn cosine_basis(arm: &Arm, per: usize) -> LinearStrainMap {
    let cols: Vec<(StrainComponent, Vec<f64>)> = arm
        .free_strains()
        .components()
        .flat_map(|c| {
            (0..per).map(move |q| {
                let amp = amplitude(arm, c) / (1.0 + q as f64).powf(1.5);
                (c, mode(arm, c, q).into_iter().map(|v| v * amp).collect())
            })
        })
        .collect();
    LinearStrainMap::from_component_profiles(arm.rest_strain().clone(), &cols).unwrap()
}

/// A strain inside the basis: random coefficients of order one.
pub fn basis_coefficients(map: &LinearStrainMap, rng: &mut ChaCha8Rng, scale: f64) -> Vec<f64> {
    (0..map.parameters())
        .map(|_| rng.random_range(-1.0..1.0) * scale)
        .collect()
}

/// A recording of `strains` with ground truth and noise `(σ_p [L], σ_a [rad])`.
pub fn recording(arm: &Arm, strains: &[Strain], noise: (f64, f64), seed: u64) -> MarkerRecording {
    let mut ds = StrainDataset::new(arm.clone());
    for (t, s) in strains.iter().enumerate() {
        ds.push_strain(t as f64 / 100.0, 0, s.clone());
    }
    MarkerRecording::from_dataset(
        &ds,
        &MarkerNoise {
            position: noise.0,
            angle: noise.1,
        },
        seed,
    )
}

/// A slow trajectory: `frames` strains interpolated between random smooth key shapes.
pub fn trajectory(arm: &Arm, frames: usize, seed: u64) -> Vec<Strain> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let keys: Vec<Strain> = (0..4).map(|_| smooth_strain(arm, &mut rng, 1.0)).collect();
    (0..frames)
        .map(|t| {
            let x = 3.0 * t as f64 / (frames.max(2) - 1) as f64;
            let j = (x.floor() as usize).min(2);
            let a = x - j as f64;
            let mut s = keys[j].clone();
            for (v, w) in s.kappa.iter_mut().zip(&keys[j + 1].kappa) {
                *v = *v * (1.0 - a) + *w * a;
            }
            for (v, w) in s.nu.iter_mut().zip(&keys[j + 1].nu) {
                *v = *v * (1.0 - a) + *w * a;
            }
            s
        })
        .collect()
}

/// The exact marker frame of a strain with noise.
pub fn noisy_frame(arm: &Arm, s: &Strain, noise: (f64, f64), rng: &mut ChaCha8Rng) -> MarkerFrame {
    let mut f = MarkerFrame::exact(arm, s);
    MarkerNoise {
        position: noise.0,
        angle: noise.1,
    }
    .apply(arm.length(), &mut f, rng);
    f
}

/// A small arm for fast tests: `elements` elements of the preset, all markers kept.
pub fn small_arm(preset: &str, elements: usize) -> Arm {
    let mut spec = fastrod_core::arm::presets::spec(preset).unwrap();
    spec.elements = elements;
    if spec.cross_section.node_radius.is_some() {
        spec.cross_section.node_radius = None;
        spec.cross_section.radius = Some(0.008);
    }
    Arm::from_spec(spec).unwrap()
}

/// A linear map from the network features (docs/conventions.md §5) to coefficients, fitted by
/// ridge regression on noisy frames of random in-basis strains: a legitimate, cheap
/// stand-in for a trained network (it sees only the frame).
pub struct LinearGuess {
    arm: Arm,
    map: LinearStrainMap,
    /// `[p][9M + 1]` (the last column is the intercept).
    weights: Vec<f64>,
}

impl LinearGuess {
    /// Fitted on `samples` frames.
    pub fn fit(arm: &Arm, map: &LinearStrainMap, samples: usize, seed: u64) -> LinearGuess {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let m = arm.marker_count();
        let f = 9 * m + 1;
        let p = map.parameters();
        let mut ata = vec![0.0; f * f];
        let mut atb = vec![0.0; f * p];
        let mut x = vec![0.0; f];
        let mut poses = vec![Pose::IDENTITY; m];
        for _ in 0..samples {
            let c = basis_coefficients(map, &mut rng, 1.0);
            let s = map.apply(&c);
            let posture = integrate(arm, &s);
            marker_poses_into(arm, &s, &posture, &mut poses);
            marker_features_into(arm.base().position, &poses, &mut x[..f - 1]);
            x[f - 1] = 1.0;
            for i in 0..f {
                for j in 0..f {
                    ata[i * f + j] += x[i] * x[j];
                }
                for k in 0..p {
                    atb[i * p + k] += x[i] * c[k];
                }
            }
        }
        for i in 0..f {
            ata[i * f + i] += 1e-6 * samples as f64;
        }
        cholesky::factor_in_place(&mut ata, f).unwrap();
        let mut weights = vec![0.0; p * f];
        let mut col = vec![0.0; f];
        for k in 0..p {
            for i in 0..f {
                col[i] = atb[i * p + k];
            }
            cholesky::solve_in_place(&ata, f, &mut col);
            weights[k * f..(k + 1) * f].copy_from_slice(&col);
        }
        LinearGuess {
            arm: arm.clone(),
            map: map.clone(),
            weights,
        }
    }
}

struct LinearSession {
    guess: Arc<LinearGuess>,
    poses: Vec<Pose>,
    features: Vec<f64>,
}

impl InitialGuess for LinearGuess {
    fn arm(&self) -> &Arm {
        &self.arm
    }
    fn map(&self) -> &LinearStrainMap {
        &self.map
    }
    fn session(self: Arc<Self>) -> Box<dyn GuessSession> {
        let m = self.arm.marker_count();
        Box::new(LinearSession {
            guess: self,
            poses: vec![Pose::IDENTITY; m],
            features: vec![0.0; 9 * m + 1],
        })
    }
}

impl GuessSession for LinearSession {
    fn coefficients_into(&mut self, frame: &MarkerFrame, out: &mut [f64]) {
        for (p, (x, r)) in self
            .poses
            .iter_mut()
            .zip(frame.position.iter().zip(&frame.lab_from_material))
        {
            *p = Pose {
                position: *x,
                lab_from_material: *r,
            };
        }
        let f = self.features.len();
        marker_features_into(
            self.guess.arm.base().position,
            &self.poses,
            &mut self.features[..f - 1],
        );
        self.features[f - 1] = 1.0;
        for (k, o) in out.iter_mut().enumerate() {
            let w = &self.guess.weights[k * f..(k + 1) * f];
            *o = w.iter().zip(&self.features).map(|(a, b)| a * b).sum();
        }
    }
}

/// The marker noise of the held-out recordings and of the training samples: 0.5 % of
/// `L` in position, 0.01 rad in angle.
pub const HELD_OUT_NOISE: MarkerNoise = MarkerNoise {
    position: 0.005,
    angle: 0.01,
};

/// The PCA basis of the `br2_like` family (24 runs of 46 frames, every second frame): 3
/// functions per curvature.
pub fn br2_pca_basis(arm: &Arm) -> fastrod_learn::StrainBasis {
    use fastrod_learn::{BasisOptions, StrainBasis};
    StrainBasis::fit_dataset(
        &fastrod_learn::synthetic::br2_like(arm, 24, 46, 1),
        &BasisOptions {
            frame_stride: 2,
            ..BasisOptions::for_arm(arm)
        },
    )
    .unwrap()
}

/// A small model on `basis`: `epochs` epochs on `count` samples with [`HELD_OUT_NOISE`].
pub fn small_model(
    basis: &fastrod_learn::StrainBasis,
    count: usize,
    epochs: usize,
) -> fastrod_learn::Model {
    use fastrod_learn::{SampleOptions, TrainOptions, sample, train};
    let set = sample(
        basis,
        &SampleOptions {
            count,
            seed: 1,
            noise: HELD_OUT_NOISE,
            ..SampleOptions::default()
        },
    )
    .unwrap();
    train(
        &set,
        &TrainOptions {
            epochs,
            learning_rate: 3e-3,
            ..TrainOptions::default()
        },
    )
    .unwrap()
    .model
}

/// A small BR2 model trained in well under a second (4000 samples, 10 epochs) on the
/// `br2_like` family of `fastrod-learn`, with its basis (3 PCA functions per curvature).
pub fn br2_model() -> fastrod_learn::Model {
    let arm = Arm::preset("br2").unwrap();
    small_model(&br2_pca_basis(&arm), 4000, 10)
}

/// Held-out BR2 frames: runs of the `br2_like` family with another seed, noisy markers.
pub fn br2_held_out(runs: usize, frames_per_run: usize, seed: u64) -> MarkerRecording {
    let arm = Arm::preset("br2").unwrap();
    let ds = fastrod_learn::synthetic::br2_like(&arm, runs, frames_per_run, seed);
    MarkerRecording::from_dataset(&ds, &HELD_OUT_NOISE, seed)
}

/// `options` with what the MAP refinement (`nn+map`) needs: the reference marker noise and a
/// unit Gaussian prior on `p` coefficients.
pub fn with_map_prior(
    options: fastrod_solve::ReconstructorOptions,
    p: usize,
) -> fastrod_solve::ReconstructorOptions {
    options
        .with_noise(Some(MarkerNoise::REFERENCE))
        .with_prior(Some(Arc::new(
            fastrod_solve::CoefficientPrior::diagonal(vec![0.0; p], &vec![1.0; p]).unwrap(),
        )))
}

/// `nn+map` with a unit prior on `p` coefficients and the reference noise (see
/// [`with_map_prior`]), tracking with `temporal` (unit process noise at 100 frames/s) or
/// frame by frame (`Temporal::None`).
pub fn map_tracking_options(
    p: usize,
    temporal: fastrod_solve::Temporal,
) -> fastrod_solve::ReconstructOptions {
    let mut options = fastrod_solve::ReconstructOptions::new(fastrod_solve::SolverKind::NnMap);
    options.frame = with_map_prior(options.frame, p);
    if temporal != fastrod_solve::Temporal::None {
        let mut identity = vec![0.0; p * p];
        for j in 0..p {
            identity[j * p + j] = 1.0;
        }
        let process = fastrod_solve::ProcessNoise::new(identity.clone(), identity, 0.01).unwrap();
        options.frame =
            options
                .frame
                .with_temporal(temporal)
                .with_filter(fastrod_solve::FilterOptions {
                    process: Some(Arc::new(process)),
                    ..fastrod_solve::FilterOptions::default()
                });
    }
    options
}

/// The mean of `prior` moved `sigmas` standard deviations along every other coefficient
/// (1, 3, …): a prior the model's own held-out postures lie far outside of.
pub fn moved_prior_mean(prior: &fastrod_learn::ModelPrior, sigmas: f64) -> Vec<f64> {
    let p = prior.mean.len();
    (0..p)
        .map(|j| {
            let shift = if j % 2 == 1 { sigmas } else { 0.0 };
            prior.mean[j] + shift * prior.covariance[j * p + j].sqrt()
        })
        .collect()
}
