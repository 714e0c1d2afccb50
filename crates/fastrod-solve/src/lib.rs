//! Reconstruction solvers for soft arms: the one-frame [`Reconstructor`] over the
//! forward–backward baseline of the prior work, Levenberg–Marquardt in a basis and on the
//! full strain field, and a network's answer refined to the optimum, all on the same
//! objective `J = U + η/2·Φ` (docs/conventions.md §4); the loop over a recording and the benchmark
//! that compares the solvers.
//!
//! # Brief overview
//!
//! A [`Reconstructor`] is the per-frame entry point: built once from [`Inputs`] (a network
//! as an [`InitialGuess`], a [`Basis`], or an arm alone) and
//! [`ReconstructorOptions`], it turns each [`MarkerFrame`](fastrod_core::MarkerFrame) into
//! a [`FrameResult`] (posture, strains, coefficients, `J` and its parts, iterations,
//! latency, per-marker status, uncertainty), allocation-free, warm-started from the
//! previous frame, serving occluded markers and flagging frames with nothing to fit.
//! [`reconstruct`] (and [`Reconstructor::reconstruct_recording`]) loops it over a
//! [`MarkerRecording`](fastrod_io::MarkerRecording) into a
//! [`Reconstruction`](fastrod_io::Reconstruction) with a [`Summary`];
//! [`bench_reconstruct`] compares the solvers frame by frame.
//!
//! Underneath, each solver owns its scratch space: a [`Basis`] is a
//! [`LinearStrainMap`](fastrod_core::LinearStrainMap) checked against an
//! [`Arm`](fastrod_core::Arm), with its constant energy Hessian; [`BasisLm`] minimises `J`
//! over its coefficients (Marquardt-scaled Levenberg–Marquardt, Huber marker weights,
//! posterior covariance); [`FullLm`] over every free strain (closed-form serial-chain
//! Jacobian, Woodbury solve); [`ForwardBackward`] is the strain-rate gradient method of
//! Kim et al. (ICRA 2022).
//!
//! # Layers
//! `fastrod-solve` depends on `fastrod-core` (kinematics, objective, the guess trait) and
//! `fastrod-io` (recordings and reconstructions) only. It knows no network: a trained
//! `fastrod_learn::Model` implements `fastrod-core`'s `InitialGuess`, and the `fastrod`
//! facade composes the two (a reconstructor from a model file). A crate that serves a
//! stream (e.g. a live node) needs this crate and a model loaded by the facade, or any
//! other `InitialGuess`.
//!
//! ```
//! use fastrod_core::{Arm, LinearStrainMap, MarkerFrame, StrainComponent};
//! use fastrod_solve::{Basis, Reconstructor, ReconstructorOptions};
//!
//! let arm = Arm::preset("br2")?;
//! // a small smooth basis: 2 profiles per curvature component
//! let n = arm.elements();
//! let columns: Vec<_> = [StrainComponent::Kappa1, StrainComponent::Kappa2, StrainComponent::Kappa3]
//!     .into_iter()
//!     .flat_map(|c| (0..2).map(move |j| (c, (0..n - 1).map(|i| (j as f64 * i as f64 / n as f64).cos()).collect())))
//!     .collect();
//! let map = LinearStrainMap::from_component_profiles(arm.rest_strain().clone(), &columns)?;
//! let basis = Basis::new(&arm, &map)?;
//! // the exact markers of a bent arm, reconstructed by Levenberg–Marquardt in the basis
//! let truth = [3.0, -1.0, 2.0, 0.5, 0.4, 0.0];
//! let frame = MarkerFrame::exact(&arm, &map.apply(&truth));
//! let mut reconstructor = Reconstructor::with_basis(basis, ReconstructorOptions::default())?;
//! let result = reconstructor.reconstruct(&frame)?;
//! assert!(result.converged);
//! assert!(result.normalized_loss() < 1e-3);
//! assert_eq!(result.coefficients.len(), 6);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

mod bench;
mod error;
mod estimation;
mod fb;
mod input;
mod lm;
mod map;
mod pipeline;
mod reconstructor;
mod refine;
mod stats;
pub mod temporal;

pub use bench::{
    BenchOptions, BenchReport, BenchRow, BenchSolver, Paired, Ratio, bench_reconstruct,
};
pub use error::SolveError;
pub use estimation::{
    CoefficientPrior, FilterOptions, MapOptions, MotionModel, PRIOR_TAIL, ProcessNoise, Temporal,
    check_noise, chi_square_quantile,
};
pub use fastrod_core::{GuessSession, InitialGuess};
pub use fb::{FbOptions, FbReport, ForwardBackward};
pub use lm::{Basis, BasisLm, FullLm, LmOptions, LmReport, StopReason};
pub use map::{MapNormalEquations, MapObjective};
pub use pipeline::{
    ReconstructOptions, ReconstructionOutput, RecordingOptions, check_recording, reconstruct,
    reconstruct_with_progress, takes,
};
pub use reconstructor::{
    FrameResult, FrameStatus, Inputs, MarkerStatus, OutlierTest, Reconstructor,
    ReconstructorOptions, SolverKind,
};
pub use stats::{Distribution, Summary, TruthErrors, format_seconds, quantile_sorted};
