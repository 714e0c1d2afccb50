//! What a [`Reconstructor`](crate::Reconstructor) made of one frame.

use std::time::Duration;

use fastrod_core::{Arm, MarkerFrame, ObjectiveTerms, Pose, Posture, Strain};

use crate::lm::{copy_posture, copy_strain};

/// Whether a frame was reconstructed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum FrameStatus {
    /// Reconstructed from its valid markers.
    Reconstructed,
    /// Flagged: no marker is valid, so there is nothing to fit (the result holds the rest
    /// posture and NaN for `J`, the coefficients and the uncertainty).
    NoValidMarkers,
    /// Flagged: the network alone (`nn`) needs every marker and one is occluded (the result
    /// is as for [`NoValidMarkers`](Self::NoValidMarkers)); `nn+lm` serves such frames.
    Occluded,
    /// No marker is valid, and the temporal filter served the frame with its prediction
    /// from the frames before (not flagged: the posture is the model's best estimate; `J`
    /// has no marker term).
    Predicted,
}

impl FrameStatus {
    /// Whether the frame was flagged (neither reconstructed nor predicted).
    #[must_use]
    pub fn flagged(self) -> bool {
        matches!(self, FrameStatus::NoValidMarkers | FrameStatus::Occluded)
    }
}

/// What became of one marker of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum MarkerStatus {
    /// Valid: it entered the fit.
    Fitted,
    /// Not seen (its `valid` flag is off): it did not enter the fit.
    Occluded,
    /// Seen, but rejected by the outlier test ([`OutlierTest`](crate::OutlierTest)): its
    /// misfit after the fit lay beyond the threshold, and the frame was solved again
    /// without it.
    Rejected,
}

/// The reconstruction of one frame: the posture, the strains, the coefficients, the parts
/// of `J`, the solver's effort and, when asked for, the posterior uncertainty. Its buffers
/// are allocated once by the reconstructor and overwritten by every frame.
///
/// The struct is `#[non_exhaustive]`: new fields (say, per-marker outlier decisions or a
/// filter's state) can arrive without breaking code that reads the existing ones.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct FrameResult {
    /// The posture: node positions `x_k` (`n + 1`) and element frames `R_k = [d1 d2 d3]`
    /// (`n`, material → lab).
    pub posture: Posture,
    /// The strains `κ` (on the `n − 1` Voronoi points) and `ν` (on the `n` elements).
    pub strain: Strain,
    /// The basis coefficients (`p`; empty for `lm-full` and `fb`, which solve for the
    /// strains directly; NaN when flagged).
    pub coefficients: Vec<f64>,
    /// `J = U + η/2·Φ` and its parts at the answer, over the valid markers (NaN when
    /// flagged).
    pub terms: ObjectiveTerms,
    /// `J` at the network's answer before its refinement (`nn+lm`; for `nn` the same as
    /// `terms.value`; NaN for the other solvers and when flagged).
    pub network_objective: f64,
    /// Iterations of the solver (Levenberg–Marquardt trial steps, FB iterations; 0 for the
    /// network alone and when flagged).
    pub iterations: u32,
    /// Whether a convergence test, not the iteration cap, stopped the solver (`true` for
    /// the network alone; `nn+lm`'s refinement usually stops at its cap of 1–3 steps by
    /// design). `false` when flagged.
    pub converged: bool,
    /// Time the frame took, from the call to the answer.
    pub latency: Duration,
    /// Reconstructed or flagged, and why.
    pub status: FrameStatus,
    /// Per marker, whether it entered the fit.
    pub markers: Vec<MarkerStatus>,
    /// Per marker, its misfit at the answer,
    /// `Φ_m = |x(s_m) − x_m|²/L² + ‖R(s_m) − R_m‖²_F/8` (NaN for occluded markers and
    /// flagged frames).
    pub marker_misfit: Vec<f64>,
    /// `nn+map` without the filter: the squared Mahalanobis distance
    /// `d² = (ĉ − μ)ᵀΣ⁻¹(ĉ − μ)` of its MAP answer from the static prior (NaN otherwise).
    pub prior_distance: f64,
    /// Whether that `d²` lay beyond the prior's threshold (`χ²_p` at
    /// [`PRIOR_TAIL`](crate::PRIOR_TAIL)), so that `nn+lm` served the frame: the posture is
    /// one the prior (the training motions) does not describe
    /// ([`MapOptions::trust_prior`](crate::MapOptions::trust_prior)).
    pub beyond_prior: bool,
    pub(crate) covariance: Optional,
    pub(crate) information: Optional,
    pub(crate) strain_variance: Optional,
}

/// A buffer that a solver fills on some frames only (NaN when it did not).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Optional {
    values: Vec<f64>,
    present: bool,
}

impl Optional {
    fn new(len: usize) -> Optional {
        Optional {
            values: vec![f64::NAN; len],
            present: false,
        }
    }

    fn get(&self) -> Option<&[f64]> {
        self.present.then_some(&self.values[..])
    }

    /// A copy of `src` when the solver has it (the buffer stays NaN otherwise).
    pub(crate) fn set(&mut self, src: Option<&[f64]>) {
        if let Some(src) = src {
            self.values.copy_from_slice(src);
            self.present = true;
        }
    }

    fn clear(&mut self) {
        self.values.fill(f64::NAN);
        self.present = false;
    }
}

impl FrameResult {
    /// Buffers for `arm` with `p` coefficients (and the `p × p` covariance and information
    /// matrices) and `variances` strain variances.
    pub(crate) fn new(arm: &Arm, p: usize, variances: usize) -> FrameResult {
        let n = arm.elements();
        let m = arm.marker_count();
        FrameResult {
            posture: Posture::new(n),
            strain: Strain::straight(n),
            coefficients: vec![f64::NAN; p],
            terms: flagged_terms(arm.eta(), 0),
            network_objective: f64::NAN,
            iterations: 0,
            converged: false,
            latency: Duration::ZERO,
            status: FrameStatus::NoValidMarkers,
            markers: vec![MarkerStatus::Occluded; m],
            marker_misfit: vec![f64::NAN; m],
            prior_distance: f64::NAN,
            beyond_prior: false,
            covariance: Optional::new(p * p),
            information: Optional::new(p * p),
            strain_variance: Optional::new(variances),
        }
    }

    /// `J = U + η/2·Φ` at the answer.
    #[must_use]
    pub fn objective(&self) -> f64 {
        self.terms.value
    }

    /// The elastic energy `U` at the answer \[J\].
    #[must_use]
    pub fn energy(&self) -> f64 {
        self.terms.energy
    }

    /// The marker mismatch `Φ` at the answer (dimensionless).
    #[must_use]
    pub fn mismatch(&self) -> f64 {
        self.terms.mismatch
    }

    /// The reconstruction error `e = Φ/N_m` over the valid markers (the publication's
    /// `e_t`).
    #[must_use]
    pub fn error(&self) -> f64 {
        self.terms.error()
    }

    /// The normalised loss `J/(η·N_m)` over the valid markers.
    #[must_use]
    pub fn normalized_loss(&self) -> f64 {
        self.terms.normalized_loss()
    }

    /// Whether the frame was flagged (not reconstructed; see [`status`](Self::status)).
    #[must_use]
    pub fn flagged(&self) -> bool {
        self.status.flagged()
    }

    /// The posterior covariance of the coefficients, `H⁻¹` (row-major `p × p`), for the
    /// solvers in a basis (`lm`, `nn+lm`) with covariance asked for, when `H` is positive
    /// definite.
    #[must_use]
    pub fn covariance(&self) -> Option<&[f64]> {
        self.covariance.get()
    }

    /// The Gauss–Newton information matrix `H` of `J` at the answer (row-major `p × p`)
    /// of the solvers in a basis with covariance asked for: the inverse of
    /// [`covariance`](Self::covariance), and the measurement information of a filter in
    /// coefficient space.
    #[must_use]
    pub fn information(&self) -> Option<&[f64]> {
        self.information.get()
    }

    /// The posterior variance of each free strain, `diag(H⁻¹)` (`lm-full` with covariance
    /// asked for; in the order of [`FullLm::variable_layout`](crate::FullLm::variable_layout)).
    #[must_use]
    pub fn strain_variance(&self) -> Option<&[f64]> {
        self.strain_variance.get()
    }

    /// The frame flagged: the rest posture and strains, NaN for everything computed.
    pub(crate) fn set_flagged(
        &mut self,
        status: FrameStatus,
        arm: &Arm,
        rest: &Posture,
        frame: &MarkerFrame,
    ) {
        copy_posture(&mut self.posture, rest);
        copy_strain(&mut self.strain, arm.rest_strain());
        self.coefficients.fill(f64::NAN);
        self.terms = flagged_terms(arm.eta(), frame.valid_count());
        self.network_objective = f64::NAN;
        self.iterations = 0;
        self.converged = false;
        self.status = status;
        self.set_markers(frame);
        self.marker_misfit.fill(f64::NAN);
        self.prior_distance = f64::NAN;
        self.beyond_prior = false;
        self.clear_uncertainty();
    }

    /// Markers the outlier test rejected in this frame.
    #[must_use]
    pub fn rejected(&self) -> usize {
        self.markers
            .iter()
            .filter(|s| **s == MarkerStatus::Rejected)
            .count()
    }

    /// Marker statuses from the frame's `valid` flags.
    pub(crate) fn set_markers(&mut self, frame: &MarkerFrame) {
        for (s, v) in self.markers.iter_mut().zip(&frame.valid) {
            *s = if *v {
                MarkerStatus::Fitted
            } else {
                MarkerStatus::Occluded
            };
        }
    }

    /// `Φ_m` of every valid marker from the model marker poses at the answer.
    pub(crate) fn set_misfits(&mut self, arm: &Arm, model: &[Pose], frame: &MarkerFrame) {
        let inv_l2 = 1.0 / (arm.length() * arm.length());
        for (m, phi) in self.marker_misfit.iter_mut().enumerate() {
            *phi = if frame.valid[m] {
                let dx = model[m].position - frame.position[m];
                let dr = model[m].lab_from_material - frame.lab_from_material[m];
                dx.norm_squared() * inv_l2 + dr.frobenius_norm_squared() * 0.125
            } else {
                f64::NAN
            };
        }
    }

    /// No uncertainty (NaN buffers).
    pub(crate) fn clear_uncertainty(&mut self) {
        self.covariance.clear();
        self.information.clear();
        self.strain_variance.clear();
    }
}

/// The terms of a flagged frame: NaN, with the frame's valid marker count.
fn flagged_terms(eta: f64, valid_markers: usize) -> ObjectiveTerms {
    ObjectiveTerms {
        energy: f64::NAN,
        mismatch: f64::NAN,
        value: f64::NAN,
        valid_markers,
        eta,
    }
}
