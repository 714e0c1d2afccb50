//! The pose at any arc length, and marker poses (docs/conventions.md §3).

use crate::arm::{Arm, MarkerLocation, OrientationSource};
use crate::kinematics::Posture;
use crate::linalg::Vec3;
use crate::se3::Pose;
use crate::so3;
use crate::strain::Strain;

/// The model pose at a located arc length:
/// ```text
/// x(s) = x_k + (s − s_k)·R_k·ν_k                  (linear on the node polygon, exact)
/// R(s) = R_i · Exp((s − c_i)·κ_i)   for c_i ≤ s ≤ c_{i+1};  R_0 before c_0;  R_{n−1} after c_{n−1}
/// ```
#[must_use]
pub fn pose_at(loc: &MarkerLocation, strain: &Strain, posture: &Posture) -> Pose {
    let k = loc.element;
    let rk = posture.lab_from_material[k];
    let position = posture.position[k] + rk * (strain.nu[k] * loc.offset);
    let lab_from_material = match loc.orientation {
        OrientationSource::Base => posture.lab_from_material[0],
        OrientationSource::Tip => *posture.lab_from_material.last().expect("n ≥ 1"),
        OrientationSource::Between { voronoi, h } => {
            posture.lab_from_material[voronoi] * so3::exp(strain.kappa[voronoi] * h)
        }
    };
    Pose {
        lab_from_material,
        position,
    }
}

/// The pose at arc length `s ∈ [0, L]` (clamped to the rod).
#[must_use]
pub fn pose_at_arc_length(arm: &Arm, strain: &Strain, posture: &Posture, s: f64) -> Pose {
    if s <= 0.0 {
        return Pose {
            lab_from_material: posture.lab_from_material[0],
            position: posture.position[0],
        };
    }
    let loc = MarkerLocation::locate(
        s.min(arm.length()),
        arm.node_arc_lengths(),
        arm.element_centres(),
    );
    pose_at(&loc, strain, posture)
}

/// Writes the model poses of the arm's markers into `out` (one per marker). Allocation-free.
///
/// # Panics
/// If `out` does not have one entry per marker.
pub fn marker_poses_into(arm: &Arm, strain: &Strain, posture: &Posture, out: &mut [Pose]) {
    assert_eq!(out.len(), arm.marker_count(), "one pose per marker");
    for (o, loc) in out.iter_mut().zip(arm.markers()) {
        *o = pose_at(loc, strain, posture);
    }
}

/// Network features of one frame of marker poses (docs/conventions.md §5): per marker, marker-major,
/// the position relative to the base node (3), `d1` (3) and `d3` (3), in the arm's
/// reference frame. Writes `9·N_m` numbers.
///
/// # Panics
/// If `out.len() != 9 * poses.len()`.
pub fn marker_features_into(base_position: Vec3, poses: &[Pose], out: &mut [f64]) {
    assert_eq!(out.len(), 9 * poses.len(), "9 features per marker");
    for (chunk, p) in out.chunks_exact_mut(9).zip(poses) {
        let x = p.position - base_position;
        let d1 = p.lab_from_material.column(0);
        let d3 = p.lab_from_material.column(2);
        chunk[0..3].copy_from_slice(&x.0);
        chunk[3..6].copy_from_slice(&d1.0);
        chunk[6..9].copy_from_slice(&d3.0);
    }
}
