//! Reconstruction solvers for soft arms: the forward–backward baseline of the prior work,
//! Levenberg–Marquardt in a basis and on the full strain field, a network's answer refined
//! to the optimum, and the benchmark that compares them, all on the same objective
//! `J = U + η/2·Φ` (conventions §4).
//!
//! # Brief overview
//!
//! A [`Basis`] is a [`LinearStrainMap`](fastrod_core::LinearStrainMap) checked against an
//! [`Arm`](fastrod_core::Arm), with its constant energy Hessian. [`BasisLm`] minimises `J`
//! over its coefficients (Marquardt-scaled Levenberg–Marquardt, Huber marker weights,
//! posterior covariance); [`FullLm`] over every free strain (closed-form serial-chain
//! Jacobian, Woodbury solve); [`ForwardBackward`] is the strain-rate gradient method of
//! Kim et al. (ICRA 2022). An [`InitialGuess`] (a trained network) gives a [`Refiner`] its
//! start, which 1–3 LM steps bring to the optimum. [`reconstruct`] runs one of them over a
//! [`MarkerRecording`](fastrod_io::MarkerRecording) into a
//! [`Reconstruction`](fastrod_io::Reconstruction) with a [`Summary`]
//! ([`reconstruct_with_model`] for a trained `fastrod_learn::Model`);
//! [`bench_reconstruct`] compares them frame by frame. Each solver owns its scratch space:
//! one per thread, and the per-frame path does not allocate.
//!
//! ```
//! use fastrod_core::{Arm, LinearStrainMap, MarkerFrame, StrainComponent};
//! use fastrod_solve::{Basis, BasisLm, LmOptions};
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
//! // the exact markers of a bent arm, reconstructed from the straight start
//! let truth = [3.0, -1.0, 2.0, 0.5, 0.4, 0.0];
//! let frame = MarkerFrame::exact(&arm, &map.apply(&truth));
//! let mut lm = BasisLm::new(&basis, LmOptions::default())?;
//! let mut c = vec![0.0; 6];
//! let report = lm.solve(&frame, &mut c)?;
//! assert!(report.stop.converged());
//! assert!(report.terms.normalized_loss() < 1e-3);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

mod bench;
pub mod cholesky;
mod error;
mod fb;
mod input;
mod lm;
mod model;
mod pipeline;
mod refine;
mod stats;

pub use bench::{BenchOptions, BenchReport, BenchRow, BenchSolver, Ratio, bench_reconstruct};
pub use error::SolveError;
pub use fb::{FbOptions, FbReport, ForwardBackward};
pub use lm::{Basis, BasisLm, FullLm, LmOptions, LmReport, StopReason};
pub use model::{reconstruct_with_basis, reconstruct_with_model};
pub use pipeline::{
    Inputs, ReconstructOptions, ReconstructionOutput, SolverKind, check_recording, reconstruct,
    reconstruct_with_progress,
};
pub use refine::{GuessSession, InitialGuess, RefineReport, Refiner};
pub use stats::{Distribution, Summary, TruthErrors, format_seconds, quantile_sorted};
