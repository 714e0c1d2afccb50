//! Network input of one marker frame (docs/conventions.md §5).

use fastrod_core::{MarkerFrame, Vec3};

/// Numbers per marker: position relative to the base node (3), `d1` (3), `d3` (3).
pub const FEATURES_PER_MARKER: usize = 9;

/// The feature order, as recorded in every model file.
pub const FEATURE_ORDER: &str = "marker-major: x−x_base, d1, d3";

/// Writes the `9·N_m` features of `frame`, marker-major:
/// ```text
/// f[9m..9m+3] = x_m − x_0,   f[9m+3..9m+6] = d1_m,   f[9m+6..9m+9] = d3_m
/// ```
/// in the arm's reference frame (`x_0` the base node; docs/conventions.md §5). Allocation-free;
/// invalid markers are written as they are (the network needs every marker).
///
/// # Panics
/// If `out.len() != 9 * frame.len()`.
pub fn frame_features_into(base_position: Vec3, frame: &MarkerFrame, out: &mut [f64]) {
    assert_eq!(
        out.len(),
        FEATURES_PER_MARKER * frame.len(),
        "9 features per marker"
    );
    for ((chunk, x), r) in out
        .chunks_exact_mut(FEATURES_PER_MARKER)
        .zip(&frame.position)
        .zip(&frame.lab_from_material)
    {
        let d = *x - base_position;
        chunk[0..3].copy_from_slice(&d.0);
        chunk[3..6].copy_from_slice(&r.column(0).0);
        chunk[6..9].copy_from_slice(&r.column(2).0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fastrod_core::kinematics::marker_features_into;
    use fastrod_core::{Arm, Pose, integrate, kinematics::marker_poses_into};

    #[test]
    fn agrees_with_the_core_features_of_poses() {
        let arm = Arm::preset("octopus").unwrap();
        let mut s = arm.rest_strain().clone();
        for (i, k) in s.kappa.iter_mut().enumerate() {
            *k = Vec3::new(0.1 * i as f64, -3.0, 2.0);
        }
        let posture = integrate(&arm, &s);
        let mut poses = vec![Pose::IDENTITY; arm.marker_count()];
        marker_poses_into(&arm, &s, &posture, &mut poses);
        let frame = MarkerFrame::from_poses(&poses);
        let mut a = vec![0.0; 72];
        let mut b = vec![0.0; 72];
        frame_features_into(arm.base().position, &frame, &mut a);
        marker_features_into(arm.base().position, &poses, &mut b);
        assert_eq!(a, b);
    }
}
