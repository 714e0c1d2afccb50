//! Reconstructing a recording with a trained model (network only, until the solver crate
//! provides the refinement).

use std::time::Instant;

use fastrod_core::{Objective, Workspace};
use fastrod_io::{MarkerRecording, ReconstructedFrame, Reconstruction};
use fastrod_learn::Model;
use thiserror::Error;

/// Why a recording could not be reconstructed.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ReconstructError {
    /// The recording was made for another arm or marker layout.
    #[error(transparent)]
    Model(#[from] fastrod_learn::LearnError),
}

/// The solvers of the demo.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Solver {
    /// The network alone.
    Network,
}

impl Solver {
    /// The solvers the demo compares.
    pub const DEMO: &'static [Solver] = &[Solver::Network];

    /// Short name.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Solver::Network => "nn",
        }
    }
}

/// Reconstructs every frame of `recording` with `model` (in order, one thread, so the
/// latencies are those of a live loop). Frames with an occluded marker are flagged.
///
/// # Errors
/// [`ReconstructError`] when the recording does not fit the model.
pub fn reconstruct_recording(
    model: &Model,
    recording: &MarkerRecording,
    solver: Solver,
) -> Result<Reconstruction, ReconstructError> {
    model.check_recording(&recording.marker_s, recording.arm.as_ref())?;
    let arm = model.arm();
    let objective = Objective::new(arm);
    let mut ws = Workspace::new(arm);
    let mut scratch = model.scratch();
    let mut frames = Vec::with_capacity(recording.len());
    for frame in &recording.frames {
        let match_solver = solver;
        let Solver::Network = match_solver;
        if frame.valid.iter().any(|v| !*v) {
            frames.push(ReconstructedFrame {
                posture: fastrod_core::integrate(arm, arm.rest_strain()),
                strain: arm.rest_strain().clone(),
                coefficients: vec![f64::NAN; model.parameters()],
                objective: f64::NAN,
                error: f64::NAN,
                latency_s: 0.0,
                iterations: 0,
                flagged: true,
            });
            continue;
        }
        let t = Instant::now();
        model.reconstruct_into(frame, &mut scratch);
        let latency_s = t.elapsed().as_secs_f64();
        let strain = scratch.strain.clone();
        let terms = objective.value(arm, &strain, frame, &mut ws);
        frames.push(ReconstructedFrame {
            posture: scratch.posture.clone(),
            strain,
            coefficients: scratch.coefficients.clone(),
            objective: terms.value,
            error: terms.error(),
            latency_s,
            iterations: 0,
            flagged: false,
        });
    }
    Ok(Reconstruction {
        arm: arm.clone(),
        time: recording.time.clone(),
        frames,
        solver: solver.name().into(),
    })
}
