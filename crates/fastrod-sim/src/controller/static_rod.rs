//! COOMM's static rod (`coomm/_rod_tool.py`, `StaticRod`): a pose made from strains by
//! integrating them from the base, and the geometry the muscles read.

// index loops over several arrays of one length: the form the vectoriser takes
#![allow(clippy::needless_range_loop)]

use fastrod_core::{Mat3, Vec3};

use crate::actuators::MuscleGeometry;
use crate::rod::Rod;
use crate::rotations::{Fidelity, inv_rotate, rotation_matrix};

/// A rod without dynamics: its strains `σ`, `κ` are set, its pose follows by integration
/// from the fixed base (`StaticRod.update_from_strain`), and its geometry (lengths, radius,
/// dilatations) follows from the pose.
#[derive(Clone, Debug)]
pub struct StaticRod {
    /// Rest element lengths `l0_k = |x_{k+1} − x_k|` of the initial pose \[m\].
    pub rest_lengths: Vec<f64>,
    /// Rest Voronoi lengths `D0_i = ½(l0_i + l0_{i+1})` \[m\].
    pub rest_voronoi_lengths: Vec<f64>,
    /// Rest element radius `r0_k` (the dynamic rod's radius at the start) \[m\].
    pub rest_radius: Vec<f64>,
    /// Diagonal shear/stretch stiffness `S_k` \[N\].
    pub shear: Vec<Vec3>,
    /// Diagonal bend/twist stiffness `B_i` [N m²].
    pub bend: Vec<Vec3>,
    /// Node positions `x_j` \[m\].
    pub position: Vec<Vec3>,
    /// Element directors `Q_k` (row form, lab → material).
    pub material_from_lab: Vec<Mat3>,
    /// Element lengths `l_k = |x_{k+1} − x_k|` \[m\].
    pub lengths: Vec<f64>,
    /// Current radius `r_k = r0_k √(l0_k/l_k)` \[m\].
    pub radius: Vec<f64>,
    /// Dilatation `e_k = l_k/l0_k`.
    pub dilatation: Vec<f64>,
    /// Voronoi dilatation `e_v,i = ½(l_i + l_{i+1})/D0_i`.
    pub voronoi_dilatation: Vec<f64>,
    /// Shear/stretch strain `σ_k` (material), as set.
    pub sigma: Vec<Vec3>,
    /// Curvature `κ_i` (material) [1/m], as set.
    pub kappa: Vec<Vec3>,
}

impl StaticRod {
    /// The static copy of a dynamic rod in its current pose (`StaticRod.get_rod`): its
    /// positions, directors, radius and stiffnesses; the strains of that pose.
    #[must_use]
    pub fn of_rod(rod: &Rod) -> StaticRod {
        let n = rod.elements();
        let position = rod.position.clone();
        let rest_lengths: Vec<f64> = position.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
        let rest_voronoi_lengths = rest_lengths
            .windows(2)
            .map(|w| 0.5 * (w[1] + w[0]))
            .collect();
        let mut s = StaticRod {
            rest_lengths,
            rest_voronoi_lengths,
            rest_radius: rod.fields.radius.clone(),
            shear: rod.shear_matrix().to_vec(),
            bend: rod.bend_matrix().to_vec(),
            position,
            material_from_lab: rod.material_from_lab.clone(),
            lengths: vec![0.0; n],
            radius: vec![0.0; n],
            dilatation: vec![1.0; n],
            voronoi_dilatation: vec![1.0; n - 1],
            sigma: vec![Vec3::ZERO; n],
            kappa: vec![Vec3::ZERO; n - 1],
        };
        s.update_geometry();
        // the strains of the initial pose (`_compute_shear_stretch_strains`,
        // `_compute_bending_twist_strains`)
        for k in 0..n {
            let d = s.position[k + 1] - s.position[k];
            let t = d * (1.0 / s.lengths[k]);
            let qt = s.material_from_lab[k] * t;
            s.sigma[k] = Vec3::new(
                s.dilatation[k] * qt[0],
                s.dilatation[k] * qt[1],
                s.dilatation[k] * qt[2] - 1.0,
            );
        }
        for i in 0..n - 1 {
            let r = inv_rotate(
                &s.material_from_lab[i],
                &s.material_from_lab[i + 1],
                Fidelity::Exact,
            );
            s.kappa[i] = r * (1.0 / s.rest_voronoi_lengths[i]);
        }
        s
    }

    /// Number of elements.
    #[must_use]
    pub fn elements(&self) -> usize {
        self.rest_lengths.len()
    }

    /// Lengths, radius and dilatations of the current pose
    /// (`_compute_geometry_from_state`, `_compute_all_dilatations`).
    pub fn update_geometry(&mut self) {
        let n = self.elements();
        for k in 0..n {
            let l = (self.position[k + 1] - self.position[k]).norm();
            self.lengths[k] = l;
            self.radius[k] = self.rest_radius[k] * (self.rest_lengths[k] / l).sqrt();
            self.dilatation[k] = l / self.rest_lengths[k];
        }
        for i in 0..n - 1 {
            self.voronoi_dilatation[i] =
                0.5 * (self.lengths[i] + self.lengths[i + 1]) / self.rest_voronoi_lengths[i];
        }
    }

    /// The pose of the current strains, from the fixed base `x_0`, `Q_0`
    /// (`static_pose_evolution`), then its geometry:
    /// ```text
    /// x_{k+1} = x_k + Q_kᵀ (σ_k + e3) l0_k
    /// Q_{k+1} = exp(−[κ_k l0_k]×) Q_k          (COOMM steps with l0_k, not D0_k)
    /// ```
    pub fn integrate_pose(&mut self, trig: Fidelity) {
        let n = self.elements();
        for k in 0..n {
            let s = self.sigma[k];
            let l0 = self.rest_lengths[k];
            let delta = Vec3::new(s[0] * l0, s[1] * l0, (s[2] + 1.0) * l0);
            self.position[k + 1] =
                self.position[k] + self.material_from_lab[k].transpose_mul_vec(delta);
            if k + 1 < n {
                let r = rotation_matrix(1.0, self.kappa[k] * l0, trig);
                self.material_from_lab[k + 1] = r * self.material_from_lab[k];
            }
        }
        self.update_geometry();
    }

    /// The geometry the muscles read.
    #[must_use]
    pub fn muscle_geometry(&self) -> MuscleGeometry<'_> {
        MuscleGeometry {
            radius: &self.radius,
            dilatation: &self.dilatation,
            voronoi_dilatation: &self.voronoi_dilatation,
            sigma: &self.sigma,
            kappa: &self.kappa,
            rest_voronoi_lengths: &self.rest_voronoi_lengths,
        }
    }
}
