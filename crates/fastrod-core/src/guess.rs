//! A source of starting coefficients: the seam between the learned reconstruction and the
//! solvers.
//!
//! A trained network (`fastrod-learn`'s `Model`) maps marker poses to coefficients `c` of a
//! basis `ε = ε̄ + A·c`; the solvers (`fastrod-solve`) refine such a guess to the optimum of
//! `J`. The trait lives here, below both, so that neither depends on the other: the network
//! implements it, the solvers consume it, and the two are composed only above them (the
//! `fastrod` facade, or any crate that depends on both).

use std::sync::Arc;

use crate::arm::Arm;
use crate::kinematics::{Posture, integrate_into};
use crate::linear_map::LinearStrainMap;
use crate::objective::{MarkerFrame, apply_map_into};
use crate::strain::Strain;

/// A source of starting coefficients in a basis: a trained network, or anything else that
/// maps marker poses to coefficients (a linear regression, a lookup table).
///
/// It is shared between threads (`Send + Sync`, usually behind an [`Arc`]); each thread
/// that uses it opens its own [`GuessSession`] with the per-thread scratch space.
pub trait InitialGuess: Send + Sync + 'static {
    /// The arm it was made for (markers included).
    fn arm(&self) -> &Arm;
    /// Its basis `ε = ε̄ + A·c`.
    fn map(&self) -> &LinearStrainMap;
    /// Per-thread state (e.g. a network's scratch buffers), made once per thread; it keeps
    /// the guess alive through its `Arc`.
    fn session(self: Arc<Self>) -> Box<dyn GuessSession>;
}

/// One thread's use of an [`InitialGuess`].
pub trait GuessSession: Send {
    /// The coefficients for `frame`, whose markers are all valid, into `out`
    /// (`p` values). Allocation-free.
    fn coefficients_into(&mut self, frame: &MarkerFrame, out: &mut [f64]);

    /// The coefficients, their strains `ε̄ + A·c` and the posture for `frame` (all markers
    /// valid). Allocation-free. The default applies `map` and integrates; a network with a
    /// fused kernel overrides it.
    fn reconstruct_into(
        &mut self,
        frame: &MarkerFrame,
        arm: &Arm,
        map: &LinearStrainMap,
        coefficients: &mut [f64],
        strain: &mut Strain,
        posture: &mut Posture,
    ) {
        self.coefficients_into(frame, coefficients);
        apply_map_into(map, coefficients, strain);
        integrate_into(arm, strain, posture);
    }
}
