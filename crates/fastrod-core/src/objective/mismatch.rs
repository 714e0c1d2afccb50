//! The objective `J = U + η/2·Φ`, its workspace, and the forward pass that all
//! evaluations share.

use crate::arm::{Arm, OrientationSource};
use crate::kinematics::Posture;
use crate::linalg::{Mat3, Vec3, fused};
use crate::objective::energy::energy_masked;
use crate::objective::frame::MarkerFrame;
use crate::se3::Pose;
use crate::so3;
use crate::strain::{Strain, StrainMask};

/// The reconstruction objective of docs/conventions.md §4:
/// ```text
/// J = U(ε) + η/2·Φ,   Φ = Σ_m valid_m·( |x(s_m) − x_m|²/L² + ‖R(s_m) − R_m‖²_F/8 )
/// ```
/// In plain weights `J = U + Σ_m (w_x/2·|Δx_m|² + w_R/2·‖ΔR_m‖²_F)` with `w_x = η/L²` and
/// `w_R = η/8` (`reference/adjoint/README.md` §1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Objective {
    eta: f64,
    length: f64,
    mask: StrainMask,
}

/// The parts of one evaluation of `J`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ObjectiveTerms {
    /// Elastic energy `U` \[J\].
    pub energy: f64,
    /// Mismatch `Φ` (dimensionless).
    pub mismatch: f64,
    /// `J = U + η/2·Φ`.
    pub value: f64,
    /// Markers that entered `Φ`.
    pub valid_markers: usize,
    /// `η`.
    pub eta: f64,
}

impl ObjectiveTerms {
    /// The normalised loss `J/(η·N_m)` over the valid markers (NaN if none).
    #[must_use]
    pub fn normalized_loss(&self) -> f64 {
        self.value / (self.eta * self.valid_markers as f64)
    }

    /// The reconstruction error `e = Φ/N_m` over the valid markers (NaN if none).
    #[must_use]
    pub fn error(&self) -> f64 {
        self.mismatch / self.valid_markers as f64
    }
}

/// Scratch space for evaluating the objective on one arm: allocated once, reused for every
/// frame (the per-frame path is allocation-free).
#[derive(Clone, Debug)]
pub struct Workspace {
    /// The posture of the last evaluation.
    pub posture: Posture,
    /// Model marker poses of the last evaluation.
    pub marker_pose: Vec<Pose>,
    /// `E_i = Exp(D0_i κ_i)` (n − 1).
    pub(crate) step: Vec<Mat3>,
    /// `Jr(D0_i κ_i)` (n − 1), filled when a gradient or Jacobian is asked for.
    pub(crate) step_jacobian: Vec<Mat3>,
    /// Per marker, `Exp(h κ_i)` and `Jr(h κ_i)` of its orientation span.
    pub(crate) marker_step: Vec<(Mat3, Mat3)>,
    /// Per marker, `∂J/∂x(s_m)` (lab).
    pub(crate) grad_position: Vec<Vec3>,
    /// Per marker, body-frame `∂J/∂θ` at `R(s_m)`.
    pub(crate) grad_rotation: Vec<Vec3>,
    /// Strain buffer for parametrised evaluations.
    pub strain: Strain,
    /// Gradient buffer for parametrised evaluations.
    pub gradient: Strain,
    /// Forward-mode scratch: `δφ`, `δx` (`3·p` each).
    pub(crate) tangent: Vec<f64>,
}

impl Workspace {
    /// Scratch space for `arm`.
    #[must_use]
    pub fn new(arm: &Arm) -> Workspace {
        let n = arm.elements();
        let m = arm.marker_count();
        Workspace {
            posture: Posture::new(n),
            marker_pose: vec![Pose::IDENTITY; m],
            step: vec![Mat3::IDENTITY; n - 1],
            step_jacobian: vec![Mat3::IDENTITY; n - 1],
            marker_step: vec![(Mat3::IDENTITY, Mat3::IDENTITY); m],
            grad_position: vec![Vec3::ZERO; m],
            grad_rotation: vec![Vec3::ZERO; m],
            strain: Strain::straight(n),
            gradient: Strain::zeros(n),
            tangent: Vec::new(),
        }
    }

    /// Runs `f` on the strains that `fill` writes into the buffer [`strain`](Self::strain),
    /// lent out while `f` runs (so that `f` can use the rest of the workspace) and put back
    /// after: the evaluation of a parametrised strain, e.g. `ε = ε̄ + A·c`. Allocation-free.
    #[inline]
    pub(crate) fn with_strain<R>(
        &mut self,
        fill: impl FnOnce(&mut Strain),
        f: impl FnOnce(&Strain, &mut Workspace) -> R,
    ) -> R {
        let mut strain = std::mem::take(&mut self.strain);
        fill(&mut strain);
        let out = f(&strain, self);
        self.strain = strain;
        out
    }
}

impl Objective {
    /// The objective of `arm` with its default `η` (docs/conventions.md: `1e4`).
    #[must_use]
    pub fn new(arm: &Arm) -> Objective {
        Objective::with_eta(arm, arm.eta())
    }

    /// The objective with weight `η`.
    ///
    /// # Panics
    /// If `η` is not positive and finite (check user input before).
    #[must_use]
    pub fn with_eta(arm: &Arm, eta: f64) -> Objective {
        assert!(
            eta.is_finite() && eta > 0.0,
            "η must be positive and finite, got {eta}"
        );
        Objective {
            eta,
            length: arm.length(),
            mask: arm.free_strains(),
        }
    }

    /// `η`.
    #[must_use]
    pub fn eta(&self) -> f64 {
        self.eta
    }

    /// `w_x = η/L²`.
    #[must_use]
    pub fn position_weight(&self) -> f64 {
        self.eta / (self.length * self.length)
    }

    /// `w_R = η/8`.
    #[must_use]
    pub fn rotation_weight(&self) -> f64 {
        self.eta / 8.0
    }

    /// The free components (those the gradient is taken for).
    #[must_use]
    pub fn free_strains(&self) -> StrainMask {
        self.mask
    }

    /// `J` at `strain`: integrates into `ws.posture` and reads the marker poses into
    /// `ws.marker_pose`. Allocation-free.
    ///
    /// # Panics
    /// If grids or marker counts differ from the arm (check frames with
    /// [`MarkerFrame::check_for`]).
    pub fn value(
        &self,
        arm: &Arm,
        strain: &Strain,
        frame: &MarkerFrame,
        ws: &mut Workspace,
    ) -> ObjectiveTerms {
        forward(arm, strain, ws, false);
        self.terms(arm, strain, frame, ws, false)
    }

    /// `J` at `strain` whose posture is already known (e.g. integrated by a fused kernel):
    /// reads the marker poses from `posture` into `ws.marker_pose` without integrating
    /// again. `ws.posture` is left as it was. Allocation-free.
    ///
    /// # Panics
    /// If grids or marker counts differ from the arm.
    pub fn value_at_posture(
        &self,
        arm: &Arm,
        strain: &Strain,
        posture: &Posture,
        frame: &MarkerFrame,
        ws: &mut Workspace,
    ) -> ObjectiveTerms {
        crate::kinematics::marker_poses_into(arm, strain, posture, &mut ws.marker_pose);
        self.terms(arm, strain, frame, ws, false)
    }

    /// `J` and the direct marker gradients after [`forward`].
    pub(crate) fn terms(
        &self,
        arm: &Arm,
        strain: &Strain,
        frame: &MarkerFrame,
        ws: &mut Workspace,
        direct_gradients: bool,
    ) -> ObjectiveTerms {
        assert_eq!(
            frame.len(),
            arm.marker_count(),
            "frame and arm have different marker counts"
        );
        let inv_l2 = 1.0 / (self.length * self.length);
        let wx = self.position_weight();
        let wr = self.rotation_weight();
        let mut phi = 0.0;
        let mut valid = 0;
        for m in 0..frame.len() {
            if !frame.valid[m] {
                if direct_gradients {
                    ws.grad_position[m] = Vec3::ZERO;
                    ws.grad_rotation[m] = Vec3::ZERO;
                }
                continue;
            }
            valid += 1;
            let pose = &ws.marker_pose[m];
            let dx = pose.position - frame.position[m];
            let r = &pose.lab_from_material;
            let rm = &frame.lab_from_material[m];
            let dr = *r - *rm;
            phi += dx.norm_squared() * inv_l2 + dr.frobenius_norm_squared() * 0.125;
            if direct_gradients {
                ws.grad_position[m] = dx * wx;
                // body gradient at R: w_R·vee(R̂ᵀR − RᵀR̂)
                let a = rm.transpose_mul(r);
                ws.grad_rotation[m] = so3::vee_antisymmetric(&a) * wr;
            }
        }
        let energy = energy_masked(arm, self.mask, strain);
        ObjectiveTerms {
            energy,
            mismatch: phi,
            value: energy + 0.5 * self.eta * phi,
            valid_markers: valid,
            eta: self.eta,
        }
    }
}

/// The shared forward pass: posture, rotation steps `E_i` (and `Jr_i` when `jacobians`),
/// marker poses and the marker span steps.
pub(crate) fn forward(arm: &Arm, strain: &Strain, ws: &mut Workspace, jacobians: bool) {
    forward_dispatch(arm, strain, ws, jacobians);
}

crate::dispatch_fma!(forward_dispatch, forward_body, (arm: &Arm, strain: &Strain, ws: &mut Workspace, jacobians: bool) -> ());

#[inline(always)]
fn forward_body<const F: bool>(arm: &Arm, strain: &Strain, ws: &mut Workspace, jacobians: bool) {
    let n = arm.elements();
    assert_eq!(
        strain.nu.len(),
        n,
        "strain has {} elements, arm {n}",
        strain.nu.len()
    );
    assert_eq!(
        strain.kappa.len() + 1,
        n,
        "strain kappa has {} points, arm {}",
        strain.kappa.len(),
        n - 1
    );
    assert_eq!(ws.posture.elements(), n, "workspace made for another arm");
    let (l0, d0) = (arm.rest_lengths(), arm.rest_voronoi_lengths());
    let base = arm.base();
    let posture = &mut ws.posture;
    let mut r = base.lab_from_material;
    let mut x = base.position;
    posture.position[0] = x;
    posture.lab_from_material[0] = r;
    let elements = strain
        .nu
        .iter()
        .zip(l0)
        .zip(posture.position[1..].iter_mut());
    let steps = strain
        .kappa
        .iter()
        .zip(d0)
        .zip(posture.lab_from_material[1..].iter_mut());
    let cache = ws.step.iter_mut().zip(ws.step_jacobian.iter_mut());
    for ((((nu, l), x_next), ((kappa, d), r_next)), (e_out, j_out)) in
        elements.zip(steps).zip(cache)
    {
        x += fused::mat_vec::<F>(&r, *nu * *l);
        *x_next = x;
        let phi = *kappa * *d;
        let e = if jacobians {
            let (e, j) = so3::exp_and_right_jacobian_fused::<F>(phi);
            *j_out = j;
            e
        } else {
            so3::exp_fused::<F>(phi)
        };
        *e_out = e;
        r = fused::mat_mul::<F>(&r, &e);
        *r_next = r;
    }
    x += fused::mat_vec::<F>(&r, strain.nu[n - 1] * l0[n - 1]);
    posture.position[n] = x;
    for (m, loc) in arm.markers().iter().enumerate() {
        let k = loc.element;
        let rk = posture.lab_from_material[k];
        let position = posture.position[k] + rk * (strain.nu[k] * loc.offset);
        let lab_from_material = match loc.orientation {
            OrientationSource::Base => posture.lab_from_material[0],
            OrientationSource::Tip => posture.lab_from_material[n - 1],
            OrientationSource::Between { voronoi, h } => {
                let phi = strain.kappa[voronoi] * h;
                let (e, j) = if jacobians {
                    so3::exp_and_right_jacobian(phi)
                } else {
                    (so3::exp(phi), Mat3::IDENTITY)
                };
                ws.marker_step[m] = (e, j);
                posture.lab_from_material[voronoi] * e
            }
        };
        ws.marker_pose[m] = Pose {
            lab_from_material,
            position,
        };
    }
}
