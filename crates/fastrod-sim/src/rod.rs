//! The rod: PyElastica's staggered-grid state and the constants derived from an [`Arm`].

use fastrod_core::{Arm, Mat3, Posture, Vec3};

use crate::fast::soa::SoaConstants;
use crate::internal_forces::compute_internal_forces_and_torques;
use crate::rotations::Fidelity;

/// A discrete Cosserat rod as PyElastica 1.0 stores it (docs/models.md §3.1, `CosseratRod`):
/// the state on the staggered grid, the per-rod constants, and the fields of the last force
/// evaluation.
///
/// Directors are kept in PyElastica's row form `Q_k = R_kᵀ` (rows `d1, d2, d3`, lab →
/// material), because every kernel of the scheme is written in `Q`; [`Rod::posture`] gives
/// the column form of the rest of fastrod. Material-frame vectors (`ω`, `σ`, `κ`, stresses,
/// torques) are in the `(d1, d2, d3)` basis.
///
/// ```text
/// nodes j = 0..n:        x_j, v_j, m_j
/// elements k = 0..n−1:   Q_k, ω_k, l0_k, V_k, J_k, S_k, σ°_k
/// Voronoi i = 0..n−2:    D0_i, B_i, κ°_i
/// ```
#[derive(Clone, Debug)]
pub struct Rod {
    pub(crate) constants: RodConstants,

    /// Node positions `x_j` (n + 1), lab frame \[m\].
    pub position: Vec<Vec3>,
    /// Node velocities `v_j` (n + 1), lab frame [m/s].
    pub velocity: Vec<Vec3>,
    /// Element directors `Q_k` (n), row form: `Q_k.0[i]` is `d_(i+1)` in lab coordinates.
    pub material_from_lab: Vec<Mat3>,
    /// Element angular velocities `ω_k` (n), material frame [rad/s].
    pub omega: Vec<Vec3>,

    /// Fields of the last force evaluation (PyElastica's rod arrays of the same names).
    pub fields: RodFields,
}

/// The per-rod constants (PyElastica's `param_*` arrays).
#[derive(Clone, Debug)]
pub(crate) struct RodConstants {
    pub(crate) rest_lengths: Vec<f64>,
    pub(crate) rest_voronoi_lengths: Vec<f64>,
    pub(crate) volume: Vec<f64>,
    pub(crate) mass: Vec<f64>,
    pub(crate) mass_second_moment: Vec<Vec3>,
    pub(crate) inv_mass_second_moment: Vec<Vec3>,
    pub(crate) shear_matrix: Vec<Vec3>,
    pub(crate) bend_matrix: Vec<Vec3>,
    pub(crate) rest_sigma: Vec<Vec3>,
    pub(crate) rest_kappa: Vec<Vec3>,
    pub(crate) rest_radius: Vec<f64>,
    pub(crate) inv_rest_lengths: Vec<f64>,
    pub(crate) inv_rest_voronoi_lengths: Vec<f64>,
    pub(crate) inv_mass: Vec<f64>,
    /// The same (and more reciprocals) as padded arrays for the fast kernels.
    pub(crate) soa: SoaConstants,
}

impl RodConstants {
    /// PyElastica's factory function (`elastica/rod/factory_function.py`, `allocate`), in
    /// its order of operations, from the arm's element radii and material and the rest
    /// lengths `l0`:
    /// ```text
    /// A = π r r,  I1 = I2 = A A/(4π),  I3 = 2 I1,  J_k = (I1, I2, I3)·(ρ l0_k)
    /// S_k = (α_c G A, α_c G A, E A),   B̃_k = (E I1, E I2, G I3)
    /// B_i = (B̃_{i+1} l0_{i+1} + B̃_i l0_i)/(l0_{i+1} + l0_i),   D0_i = ½(l0_{i+1} + l0_i)
    /// V_k = π r² l0_k,  m_j = ½ρV_j + ½ρV_{j−1}
    /// ```
    /// (the arm's explicit stiffness, if it gives one, replaces `S` and `B`). `fastrod-core`
    /// derives the same constants from `l0 = L/n`; PyElastica's `l0` come from its linspace
    /// nodes and differ from `L/n` by ~1e-14 relative, which the kernel tests resolve.
    fn allocate(arm: &Arm, l0: Vec<f64>) -> RodConstants {
        let n = l0.len();
        let m = &arm.spec().material;
        let (e, g, rho, alpha_c) = (m.youngs_modulus, m.shear_modulus, m.density, m.shear_factor);
        let r = arm.element_radius();
        let pi = std::f64::consts::PI;
        let area: Vec<f64> = r.iter().map(|r| pi * r * r).collect();
        let i1: Vec<f64> = area.iter().map(|a| a * a / (4.0 * pi)).collect();
        let mass_second_moment: Vec<Vec3> = (0..n)
            .map(|k| {
                let dl = rho * l0[k];
                Vec3::new(i1[k] * dl, i1[k] * dl, 2.0 * i1[k] * dl)
            })
            .collect();
        let inv_mass_second_moment = mass_second_moment
            .iter()
            .map(|j| Vec3::new(1.0 / j[0], 1.0 / j[1], 1.0 / j[2]))
            .collect();
        let (shear_matrix, bend_matrix) = if arm.spec().stiffness.is_some() {
            (
                arm.shear_stiffness().to_vec(),
                arm.bend_stiffness().to_vec(),
            )
        } else {
            let shear = area
                .iter()
                .map(|&a| Vec3::new(alpha_c * g * a, alpha_c * g * a, e * a))
                .collect();
            let bend_elem: Vec<Vec3> = i1
                .iter()
                .map(|&i| Vec3::new(e * i, e * i, g * (2.0 * i)))
                .collect();
            let bend = (0..n - 1)
                .map(|i| {
                    Vec3(core::array::from_fn(|a| {
                        (bend_elem[i + 1][a] * l0[i + 1] + bend_elem[i][a] * l0[i])
                            / (l0[i + 1] + l0[i])
                    }))
                })
                .collect();
            (shear, bend)
        };
        let volume: Vec<f64> = (0..n).map(|k| pi * (r[k] * r[k]) * l0[k]).collect();
        let mut mass = vec![0.0; n + 1];
        for k in 0..n {
            mass[k] += 0.5 * rho * volume[k];
        }
        for k in 0..n {
            mass[k + 1] += 0.5 * rho * volume[k];
        }
        let rest_voronoi_lengths: Vec<f64> = l0.windows(2).map(|w| 0.5 * (w[1] + w[0])).collect();
        let rest = arm.rest_strain();
        let recip = |v: &[f64]| v.iter().map(|x| 1.0 / x).collect::<Vec<f64>>();
        let mut c = RodConstants {
            inv_rest_lengths: recip(&l0),
            inv_rest_voronoi_lengths: recip(&rest_voronoi_lengths),
            inv_mass: recip(&mass),
            rest_lengths: l0,
            rest_voronoi_lengths,
            volume,
            mass,
            mass_second_moment,
            inv_mass_second_moment,
            shear_matrix,
            bend_matrix,
            rest_sigma: rest.nu.iter().map(|v| *v - Vec3::Z).collect(),
            rest_kappa: rest.kappa.clone(),
            rest_radius: r.to_vec(),
            soa: SoaConstants::empty(),
        };
        c.soa = SoaConstants::new(&c);
        c
    }
}

/// What one force evaluation computes from the state (docs/models.md §3.2–3.4), kept on the rod
/// as PyElastica keeps it: during a run these are the values of the **mid-step** state of the
/// last step.
#[derive(Clone, Debug)]
pub struct RodFields {
    /// Element lengths `l_k = |x_{k+1} − x_k| + 1e-14` \[m\].
    pub lengths: Vec<f64>,
    /// Unit tangents `t_k = (x_{k+1} − x_k)/l_k`, lab frame.
    pub tangents: Vec<Vec3>,
    /// Volume-conserving radius `r_k = √(V_k/(π l_k))` \[m\].
    pub radius: Vec<f64>,
    /// Dilatation `e_k = l_k/l0_k`.
    pub dilatation: Vec<f64>,
    /// Voronoi dilatation `e_v,i = ½(l_i + l_{i+1})/D0_i`.
    pub voronoi_dilatation: Vec<f64>,
    /// Dilatation rate `ė_k` [1/s].
    pub dilatation_rate: Vec<f64>,
    /// Shear/stretch strain `σ_k = e_k Q_k t_k − e3` (material).
    pub sigma: Vec<Vec3>,
    /// Curvature `κ_i` per rest length (material) [1/m].
    pub kappa: Vec<Vec3>,
    /// `n_L,k = S_k (σ_k − σ°_k)` (material) \[N\].
    pub internal_stress: Vec<Vec3>,
    /// `m_L,i = B_i (κ_i − κ°_i)` (material) [N m].
    pub internal_couple: Vec<Vec3>,
    /// Internal nodal forces (lab) \[N\].
    pub internal_forces: Vec<Vec3>,
    /// Internal element torques (material) [N m].
    pub internal_torques: Vec<Vec3>,
    /// Scratch of the force evaluation: `Q_k t_k` (n).
    pub(crate) q_tangent: Vec<Vec3>,
    /// Scratch: `Q_kᵀ n_L,k / e_k` (n).
    pub(crate) lab_stress: Vec<Vec3>,
    /// Scratch: `m_L,i / e_v,i³` (n − 1).
    pub(crate) scaled_couple: Vec<Vec3>,
    /// Scratch: `(κ_i × m_L,i) D0_i / e_v,i³` (n − 1).
    pub(crate) bend_twist_3d: Vec<Vec3>,
}

impl RodFields {
    fn zeros(n: usize) -> RodFields {
        RodFields {
            lengths: vec![0.0; n],
            tangents: vec![Vec3::ZERO; n],
            radius: vec![0.0; n],
            dilatation: vec![1.0; n],
            voronoi_dilatation: vec![1.0; n - 1],
            dilatation_rate: vec![0.0; n],
            sigma: vec![Vec3::ZERO; n],
            kappa: vec![Vec3::ZERO; n - 1],
            internal_stress: vec![Vec3::ZERO; n],
            internal_couple: vec![Vec3::ZERO; n - 1],
            internal_forces: vec![Vec3::ZERO; n + 1],
            internal_torques: vec![Vec3::ZERO; n],
            q_tangent: vec![Vec3::ZERO; n],
            lab_stress: vec![Vec3::ZERO; n],
            scaled_couple: vec![Vec3::ZERO; n - 1],
            bend_twist_3d: vec![Vec3::ZERO; n - 1],
        }
    }
}

/// `numpy.linspace(start, stop, num)` to the last bit: `start + i·(stop − start)/(num − 1)`,
/// the last point set to `stop`.
fn linspace(start: f64, stop: f64, num: usize) -> Vec<f64> {
    let step = (stop - start) / (num - 1) as f64;
    let mut v: Vec<f64> = (0..num).map(|i| i as f64 * step + start).collect();
    v[num - 1] = stop;
    v
}

impl Rod {
    /// The rod of an arm in its rest pose, at rest (`v = ω = 0`).
    ///
    /// The constants are derived as PyElastica's factory function does
    /// (PyElastica's `allocate`, see the source). A straight arm (rest strain `κ° = 0`, `ν° = e3`) starts as
    /// `CosseratRod.straight_rod` lays it out: nodes on `numpy.linspace` from the base along
    /// `d3`, every element with the base directors. A pre-curved arm starts from its rest
    /// posture (docs/conventions.md §2). The fields are evaluated once, so that they describe the
    /// initial state.
    #[must_use]
    pub fn new(arm: &Arm) -> Rod {
        let n = arm.elements();
        let rest = arm.rest_strain();
        let straight =
            rest.kappa.iter().all(|k| *k == Vec3::ZERO) && rest.nu.iter().all(|v| *v == Vec3::Z);
        let base = arm.base();
        let q0 = base.lab_from_material.transpose();
        let (position, material_from_lab) = if straight {
            let start = base.position;
            let end = start + base.lab_from_material.column(2) * arm.length();
            let axes: Vec<Vec<f64>> = (0..3).map(|a| linspace(start[a], end[a], n + 1)).collect();
            let x = (0..=n)
                .map(|j| Vec3::new(axes[0][j], axes[1][j], axes[2][j]))
                .collect();
            (x, vec![q0; n])
        } else {
            let p = fastrod_core::integrate(arm, rest);
            let q = p.lab_from_material.iter().map(Mat3::transpose).collect();
            (p.position, q)
        };
        let uniform = arm.spec().rest_lengths.is_none();
        let rest_lengths = if straight && uniform {
            // PyElastica: l0_k = |x_{k+1} − x_k| of the linspace nodes (not exactly L/n)
            position
                .windows(2)
                .map(|w: &[Vec3]| {
                    let d = w[1] - w[0];
                    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
                })
                .collect()
        } else {
            arm.rest_lengths().to_vec()
        };
        let constants = RodConstants::allocate(arm, rest_lengths);
        let mut rod = Rod {
            constants,
            position,
            velocity: vec![Vec3::ZERO; n + 1],
            material_from_lab,
            omega: vec![Vec3::ZERO; n],
            fields: RodFields::zeros(n),
        };
        compute_internal_forces_and_torques(&mut rod, Fidelity::default());
        rod
    }

    /// Number of elements `n`.
    #[must_use]
    pub fn elements(&self) -> usize {
        self.constants.rest_lengths.len()
    }

    /// Rest element lengths `l0_k` \[m\].
    #[must_use]
    pub fn rest_lengths(&self) -> &[f64] {
        &self.constants.rest_lengths
    }

    /// Rest Voronoi lengths `D0_i = ½(l0_i + l0_{i+1})` \[m\].
    #[must_use]
    pub fn rest_voronoi_lengths(&self) -> &[f64] {
        &self.constants.rest_voronoi_lengths
    }

    /// Element volumes `V_k = π r0_k² l0_k` \[m³\].
    #[must_use]
    pub fn volume(&self) -> &[f64] {
        &self.constants.volume
    }

    /// Nodal masses `m_j` \[kg\].
    #[must_use]
    pub fn mass(&self) -> &[f64] {
        &self.constants.mass
    }

    /// Diagonal mass second moments `J_k = ρ l0_k diag(I1, I2, I3)` [kg m²].
    #[must_use]
    pub fn mass_second_moment(&self) -> &[Vec3] {
        &self.constants.mass_second_moment
    }

    /// Diagonal of `J_k⁻¹` [1/(kg m²)].
    #[must_use]
    pub fn inv_mass_second_moment(&self) -> &[Vec3] {
        &self.constants.inv_mass_second_moment
    }

    /// Diagonal shear/stretch stiffness `S_k` \[N\].
    #[must_use]
    pub fn shear_matrix(&self) -> &[Vec3] {
        &self.constants.shear_matrix
    }

    /// Diagonal bend/twist stiffness `B_i` on the Voronoi points [N m²].
    #[must_use]
    pub fn bend_matrix(&self) -> &[Vec3] {
        &self.constants.bend_matrix
    }

    /// Element radii of the rest state `r0_k` \[m\].
    #[must_use]
    pub fn rest_radius(&self) -> &[f64] {
        &self.constants.rest_radius
    }

    /// Rest shear/stretch `σ°_k = ν°_k − e3`.
    #[must_use]
    pub fn rest_sigma(&self) -> &[Vec3] {
        &self.constants.rest_sigma
    }

    /// Rest curvature `κ°_i` [1/m].
    #[must_use]
    pub fn rest_kappa(&self) -> &[Vec3] {
        &self.constants.rest_kappa
    }

    /// Sets the state from a posture (column form `R_k`) with the given velocities, and
    /// re-evaluates the fields (with the default [`Fidelity`]).
    ///
    /// # Panics
    /// If the lengths do not match the rod.
    pub fn set_state(&mut self, posture: &Posture, velocity: &[Vec3], omega: &[Vec3]) {
        let n = self.elements();
        assert_eq!(posture.elements(), n, "posture has the rod's elements");
        assert_eq!(velocity.len(), n + 1, "one velocity per node");
        assert_eq!(omega.len(), n, "one ω per element");
        self.position.copy_from_slice(&posture.position);
        for (q, r) in self
            .material_from_lab
            .iter_mut()
            .zip(&posture.lab_from_material)
        {
            *q = r.transpose();
        }
        self.velocity.copy_from_slice(velocity);
        self.omega.copy_from_slice(omega);
        compute_internal_forces_and_torques(self, Fidelity::default());
    }

    /// The current posture in column form (`R_k = Q_kᵀ`).
    #[must_use]
    pub fn posture(&self) -> Posture {
        let mut p = Posture::new(self.elements());
        self.posture_into(&mut p);
        p
    }

    /// [`Rod::posture`] into an existing buffer.
    ///
    /// # Panics
    /// If the posture does not have the rod's number of elements.
    pub fn posture_into(&self, p: &mut Posture) {
        assert_eq!(
            p.elements(),
            self.elements(),
            "posture has the rod's elements"
        );
        p.position.copy_from_slice(&self.position);
        for (r, q) in p.lab_from_material.iter_mut().zip(&self.material_from_lab) {
            *r = q.transpose();
        }
    }

    /// Largest node speed `max_j |v_j|` [m/s] and largest `max_k |ω_k|` [rad/s]; NaN if any
    /// entry is not finite.
    #[must_use]
    pub fn max_rates(&self) -> (f64, f64) {
        let mut vmax = 0.0_f64;
        for v in &self.velocity {
            let s = v.norm_squared();
            if !s.is_finite() {
                return (f64::NAN, f64::NAN);
            }
            vmax = vmax.max(s);
        }
        let mut wmax = 0.0_f64;
        for w in &self.omega {
            let s = w.norm_squared();
            if !s.is_finite() {
                return (f64::NAN, f64::NAN);
            }
            wmax = wmax.max(s);
        }
        (vmax.sqrt(), wmax.sqrt())
    }

    /// Whether positions and directors are all finite.
    #[must_use]
    pub fn pose_is_finite(&self) -> bool {
        self.position.iter().all(|x| x.is_finite())
            && self.material_from_lab.iter().all(Mat3::is_finite)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linspace_hits_both_ends() {
        let v = linspace(0.0, -0.288, 101);
        assert_eq!(v[0], 0.0);
        assert_eq!(v[100], -0.288);
        assert!((v[50] + 0.144).abs() < 1e-16);
    }

    #[test]
    fn br2_rod_starts_straight_and_unstrained() {
        let arm = Arm::preset("br2").unwrap();
        let rod = Rod::new(&arm);
        assert_eq!(rod.position.len(), 101);
        assert!((rod.position[100][2] + 0.288).abs() < 1e-15);
        assert!(rod.fields.sigma.iter().all(|s| s.max_abs() < 1e-14));
        assert!(rod.fields.kappa.iter().all(|k| k.max_abs() < 1e-9));
        assert!(
            rod.fields
                .internal_forces
                .iter()
                .all(|f| f.max_abs() < 1e-11)
        );
    }
}
