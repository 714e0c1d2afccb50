//! Rigid fits in closed form: the rotation that best aligns two sets of vectors (Horn's
//! quaternion method), the pose of a ring from its labelled points against a template
//! (Horn/Kabsch), the nearest rotation to a nearly orthonormal matrix, and the mean of
//! rotations.
//!
//! All of them maximise `tr(Rᵀ·M)` over rotations `R` for some 3×3 matrix `M`:
//!
//! ```text
//! min Σ w_i |R·p_i + t − q_i|²   ⇔  max tr(Rᵀ·M),  M = Σ w_i (q_i − q̄)(p_i − p̄)ᵀ,  t = q̄ − R·p̄
//! min ‖R − A‖²_F                 ⇔  max tr(Rᵀ·A)
//! mean of R_1 … R_k (chordal)    ⇔  max tr(Rᵀ·Σ R_j)
//! ```
//!
//! Writing `R` by a unit quaternion `q`, `tr(Rᵀ·M) = qᵀ·N(M)·q` with a symmetric 4×4
//! `N(M)` (below); the maximiser is the eigenvector of its largest eigenvalue. This is
//! B. K. P. Horn, "Closed-form solution of absolute orientation using unit quaternions",
//! J. Opt. Soc. Am. A 4 (1987) 629–642, §4; it always returns a proper rotation (no
//! reflection case, unlike an SVD without its sign fix) and is exact to round-off.

use fastrod_core::{Mat3, Pose, Vec3};
use nalgebra::{Matrix4, SymmetricEigen};

/// The rotation `R` maximising `tr(Rᵀ·M)` (Horn 1987).
///
/// ```text
///        ⎡ M00+M11+M22   M21−M12       M02−M20       M10−M01     ⎤
/// N(M) = ⎢ M21−M12       M00−M11−M22   M01+M10       M02+M20     ⎥ ,  q = (w, x, y, z)
///        ⎢ M02−M20       M01+M10      −M00+M11−M22   M12+M21     ⎥
///        ⎣ M10−M01       M02+M20       M12+M21      −M00−M11+M22 ⎦
/// ```
///
/// When the largest eigenvalue is not unique (e.g. `M` of collinear points), one of the
/// maximisers is returned.
#[must_use]
pub fn rotation_maximizing(m: &Mat3) -> Mat3 {
    let a = &m.0;
    let n = Matrix4::new(
        a[0][0] + a[1][1] + a[2][2],
        a[2][1] - a[1][2],
        a[0][2] - a[2][0],
        a[1][0] - a[0][1],
        a[2][1] - a[1][2],
        a[0][0] - a[1][1] - a[2][2],
        a[0][1] + a[1][0],
        a[0][2] + a[2][0],
        a[0][2] - a[2][0],
        a[0][1] + a[1][0],
        -a[0][0] + a[1][1] - a[2][2],
        a[1][2] + a[2][1],
        a[1][0] - a[0][1],
        a[0][2] + a[2][0],
        a[1][2] + a[2][1],
        -a[0][0] - a[1][1] + a[2][2],
    );
    let eig = SymmetricEigen::new(n);
    let mut best = 0;
    for i in 1..4 {
        if eig.eigenvalues[i] > eig.eigenvalues[best] {
            best = i;
        }
    }
    let q = eig.eigenvectors.column(best);
    rotation_of_quaternion([q[1], q[2], q[3], q[0]])
}

/// The rotation of a quaternion `[x, y, z, w]` (scalar last; normalised here).
#[must_use]
pub fn rotation_of_quaternion(q: [f64; 4]) -> Mat3 {
    let norm = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let [x, y, z, w] = q.map(|c| c / norm);
    Mat3([
        [
            w * w + x * x - y * y - z * z,
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            w * w - x * x + y * y - z * z,
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            w * w - x * x - y * y + z * z,
        ],
    ])
}

/// The nearest rotation to `m` in the Frobenius norm (the orthogonal polar factor of a
/// matrix with positive determinant).
#[must_use]
pub fn nearest_rotation(m: &Mat3) -> Mat3 {
    rotation_maximizing(m)
}

/// The chordal mean of rotations: the rotation nearest to their arithmetic mean.
///
/// # Panics
/// If `rotations` is empty.
#[must_use]
pub fn mean_rotation(rotations: &[Mat3]) -> Mat3 {
    assert!(!rotations.is_empty(), "the mean of no rotation");
    let mut sum = Mat3::ZERO;
    for r in rotations {
        sum += *r;
    }
    rotation_maximizing(&sum)
}

/// The rigid motion `T = (R, t)` that maps the points `from` onto `to` best,
/// `min Σ |R·from_i + t − to_i|²`, and the root-mean-square distance left,
/// `√(Σ |R·from_i + t − to_i|² / k)` (Horn 1987).
///
/// Returns `None` for fewer than 3 pairs or points (nearly) on a line, whose rotation about
/// that line is undetermined.
#[must_use]
pub fn fit_rigid(from: &[Vec3], to: &[Vec3]) -> Option<(Pose, f64)> {
    assert_eq!(from.len(), to.len(), "pairs of points");
    let k = from.len();
    if k < 3 || !spans_a_plane(from) {
        return None;
    }
    let inv = 1.0 / k as f64;
    let mut cf = Vec3::ZERO;
    let mut ct = Vec3::ZERO;
    for (p, q) in from.iter().zip(to) {
        cf += *p * inv;
        ct += *q * inv;
    }
    let mut m = Mat3::ZERO;
    for (p, q) in from.iter().zip(to) {
        m += (*q - ct).outer(*p - cf);
    }
    let r = rotation_maximizing(&m);
    let t = ct - r * cf;
    let pose = Pose {
        lab_from_material: r,
        position: t,
    };
    let sum: f64 = from
        .iter()
        .zip(to)
        .map(|(p, q)| (pose.transform_point(*p) - *q).norm_squared())
        .sum();
    Some((pose, (sum * inv).sqrt()))
}

/// Whether the points span a plane: the spread across the best line through them is at
/// least 1e-6 of the spread along it.
#[must_use]
pub fn spans_a_plane(points: &[Vec3]) -> bool {
    if points.len() < 3 {
        return false;
    }
    let inv = 1.0 / points.len() as f64;
    let mut c = Vec3::ZERO;
    for p in points {
        c += *p * inv;
    }
    let mut s = Mat3::ZERO;
    for p in points {
        s += (*p - c).outer(*p - c);
    }
    let eig = nalgebra::SymmetricEigen::new(nalgebra::Matrix3::from_fn(|i, j| s.0[i][j]));
    let mut e: Vec<f64> = eig.eigenvalues.iter().copied().collect();
    e.sort_by(f64::total_cmp);
    e[2] > 0.0 && e[1] > 1e-12 * e[2]
}

#[cfg(test)]
mod tests {
    use super::*;
    use fastrod_core::so3;

    fn close(a: &Mat3, b: &Mat3, tol: f64) -> bool {
        (*a - *b).max_abs() < tol
    }

    #[test]
    fn recovers_rotations_exactly() {
        for phi in so3::examples() {
            let r = so3::exp(phi);
            let got = rotation_maximizing(&r);
            assert!(close(&got, &r, 1e-12), "{phi:?}");
            assert!(got.orthonormality_error() < 1e-14);
        }
    }

    #[test]
    fn quaternions_match_rodrigues() {
        let axis = Vec3::new(0.3, -0.5, 0.8).normalized();
        let angle = 1.1_f64;
        let (s, c) = (angle / 2.0).sin_cos();
        let q = [axis[0] * s, axis[1] * s, axis[2] * s, c];
        assert!(close(
            &rotation_of_quaternion(q),
            &so3::exp(axis * angle),
            1e-15
        ));
    }

    #[test]
    fn nearest_rotation_of_a_perturbed_rotation() {
        let r = so3::exp(Vec3::new(0.4, 1.2, -0.3));
        let mut m = r;
        m.0[0][1] += 3e-6;
        m.0[2][2] -= 2e-6;
        let p = nearest_rotation(&m);
        assert!(p.orthonormality_error() < 1e-14);
        assert!(close(&p, &r, 1e-5));
        // the polar factor is symmetric-free: pᵀm is symmetric
        let s = p.transpose_mul(&m);
        assert!((s - s.transpose()).max_abs() < 1e-13);
    }

    #[test]
    fn rigid_fit_of_a_ring() {
        let template = [
            Vec3::new(0.02, 0.0, 0.0),
            Vec3::new(-0.01, 0.017, 0.0),
            Vec3::new(-0.01, -0.017, 0.003),
            Vec3::new(0.0, 0.0, 0.01),
        ];
        let truth = Pose {
            lab_from_material: so3::exp(Vec3::new(-0.7, 0.2, 2.9)),
            position: Vec3::new(0.1, -0.2, 0.3),
        };
        let seen: Vec<Vec3> = template.iter().map(|p| truth.transform_point(*p)).collect();
        let (pose, rms) = fit_rigid(&template, &seen).unwrap();
        assert!(rms < 1e-15);
        assert!(close(
            &pose.lab_from_material,
            &truth.lab_from_material,
            1e-14
        ));
        assert!((pose.position - truth.position).max_abs() < 1e-15);
        // a point moved by 1 mm: the residual says so
        let mut moved = seen.clone();
        moved[0] += Vec3::new(0.0, 0.0, 1e-3);
        let (_, rms) = fit_rigid(&template, &moved).unwrap();
        assert!(rms > 2e-4 && rms < 1e-3, "{rms}");
        // points on a line give no rotation
        let line = [Vec3::ZERO, Vec3::X, Vec3::X * 2.0];
        assert!(fit_rigid(&line, &line).is_none());
    }

    #[test]
    fn mean_of_rotations() {
        let r = so3::exp(Vec3::new(0.1, 0.2, 0.3));
        let d = Vec3::new(0.0, 0.0, 0.01);
        let rs = [r * so3::exp(d), r * so3::exp(-d)];
        assert!(close(&mean_rotation(&rs), &r, 1e-12));
    }
}
