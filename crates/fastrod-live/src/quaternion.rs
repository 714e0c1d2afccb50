//! Unit quaternions `q = (x, y, z, w)` (the order of ROS's `geometry_msgs/Quaternion`, of
//! Vicon's and of the JSON frames) and rotation matrices.

use fastrod_core::{Mat3, Vec3};

/// How far a received quaternion's norm may be from 1 before it is refused: float32
/// senders round to about 1e-7; a larger error is a bug of the sender, not round-off.
pub const UNIT_TOLERANCE: f64 = 1e-3;

/// Why a quaternion was refused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum QuaternionError {
    /// A component is NaN or infinite.
    NonFinite,
    /// The norm is zero (or close to it): no rotation.
    Zero,
    /// The norm is off 1 by more than [`UNIT_TOLERANCE`].
    NotUnit {
        /// The norm received.
        norm: f64,
    },
}

impl std::fmt::Display for QuaternionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            QuaternionError::NonFinite => f.write_str("holds NaN or infinity"),
            QuaternionError::Zero => f.write_str(
                "is zero: it holds no rotation (send an occluded marker as `\"occluded\": true` or leave it out)",
            ),
            QuaternionError::NotUnit { norm } => write!(
                f,
                "has norm {norm} (it must be a unit quaternion, within {UNIT_TOLERANCE:e}); normalise it before sending"
            ),
        }
    }
}

/// The rotation of a unit quaternion `q = (x, y, z, w)`, normalised first:
/// ```text
/// R = [ 1 − 2(y² + z²)   2(xy − zw)       2(xz + yw)     ]
///     [ 2(xy + zw)       1 − 2(x² + z²)   2(yz − xw)     ]
///     [ 2(xz − yw)       2(yz + xw)       1 − 2(x² + y²) ]
/// ```
/// (Solà, "Quaternion kinematics for the error-state Kalman filter", 2017, eq. 115.)
///
/// # Errors
/// [`QuaternionError`] for a non-finite, zero or non-unit quaternion.
pub fn rotation_from_quaternion(q: [f64; 4]) -> Result<Mat3, QuaternionError> {
    if q.iter().any(|c| !c.is_finite()) {
        return Err(QuaternionError::NonFinite);
    }
    let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
    if norm < 1e-6 {
        return Err(QuaternionError::Zero);
    }
    if (norm - 1.0).abs() > UNIT_TOLERANCE {
        return Err(QuaternionError::NotUnit { norm });
    }
    let [x, y, z, w] = q.map(|c| c / norm);
    Ok(Mat3([
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]))
}

/// The unit quaternion `(x, y, z, w)` of a rotation, with `w ≥ 0`, by Shepperd's method
/// (the largest of `w², x², y², z²` is taken from the diagonal, the rest from the
/// off-diagonal sums and differences, so no division by a small number; Shepperd,
/// "Quaternion from rotation matrix", J. Guidance and Control 1(3), 1978).
#[must_use]
pub fn quaternion_from_rotation(r: &Mat3) -> [f64; 4] {
    let m = &r.0;
    let trace = m[0][0] + m[1][1] + m[2][2];
    let q = if trace >= m[0][0].max(m[1][1]).max(m[2][2]) {
        let s = 2.0 * (1.0 + trace).sqrt(); // 4w
        [
            (m[2][1] - m[1][2]) / s,
            (m[0][2] - m[2][0]) / s,
            (m[1][0] - m[0][1]) / s,
            0.25 * s,
        ]
    } else if m[0][0] >= m[1][1] && m[0][0] >= m[2][2] {
        let s = 2.0 * (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt(); // 4x
        [
            0.25 * s,
            (m[0][1] + m[1][0]) / s,
            (m[0][2] + m[2][0]) / s,
            (m[2][1] - m[1][2]) / s,
        ]
    } else if m[1][1] >= m[2][2] {
        let s = 2.0 * (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt(); // 4y
        [
            (m[0][1] + m[1][0]) / s,
            0.25 * s,
            (m[1][2] + m[2][1]) / s,
            (m[0][2] - m[2][0]) / s,
        ]
    } else {
        let s = 2.0 * (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt(); // 4z
        [
            (m[0][2] + m[2][0]) / s,
            (m[1][2] + m[2][1]) / s,
            0.25 * s,
            (m[1][0] - m[0][1]) / s,
        ]
    };
    if q[3] < 0.0 { q.map(|c| -c) } else { q }
}

/// `[x, y, z]` of a vector as an array (for the wire formats).
#[must_use]
pub fn xyz(v: Vec3) -> [f64; 3] {
    v.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use fastrod_core::so3;

    #[test]
    fn round_trip_over_the_so3_examples_and_their_axes() {
        let mut cases = so3::examples();
        // rotations by π about each axis and near it: the branches of Shepperd's method
        for axis in [
            Vec3::X,
            Vec3::Y,
            Vec3::Z,
            Vec3::new(1.0, 1.0, 1.0).normalized(),
        ] {
            for angle in [
                0.0,
                0.3,
                2.0,
                std::f64::consts::PI,
                std::f64::consts::PI - 1e-9,
            ] {
                cases.push(axis * angle);
            }
        }
        assert!(cases.len() > 20);
        for phi in cases {
            let r = so3::exp(phi);
            let q = quaternion_from_rotation(&r);
            let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
            assert!((n - 1.0).abs() < 1e-15, "{phi:?}: |q| = {n}");
            let back = rotation_from_quaternion(q).unwrap();
            assert!(
                (back - r).max_abs() < 1e-15,
                "{phi:?}: {:e}",
                (back - r).max_abs()
            );
            // the quaternion's axis and angle are the rotation vector's
            let half = phi.norm() / 2.0;
            assert!((q[3] - half.cos()).abs() < 1e-12 || phi.norm() > 3.0);
        }
    }

    #[test]
    fn bad_quaternions_are_refused() {
        assert_eq!(
            rotation_from_quaternion([0.0, 0.0, 0.0, 0.0]),
            Err(QuaternionError::Zero)
        );
        assert_eq!(
            rotation_from_quaternion([f64::NAN, 0.0, 0.0, 1.0]),
            Err(QuaternionError::NonFinite)
        );
        assert!(matches!(
            rotation_from_quaternion([0.0, 0.0, 0.0, 2.0]),
            Err(QuaternionError::NotUnit { .. })
        ));
        // float32 round-off is accepted and normalised away
        let r = rotation_from_quaternion([0.0, 0.0, 0.0, 1.0 + 1e-7]).unwrap();
        assert!((r - Mat3::IDENTITY).max_abs() < 1e-15);
        assert!(QuaternionError::Zero.to_string().contains("occluded"));
    }
}
