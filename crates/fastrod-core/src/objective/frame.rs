//! One frame of marker measurements.

use thiserror::Error;

use crate::arm::Arm;
use crate::kinematics::{integrate, marker_poses_into};
use crate::linalg::{Mat3, Vec3};
use crate::se3::Pose;
use crate::strain::Strain;

/// Tolerance on `max |RᵀR − I|` and `|det R − 1|` for a measured director matrix.
pub const ORTHONORMAL_TOLERANCE: f64 = 1e-6;

/// Why a frame of marker measurements was refused.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum FrameError {
    /// The frame has another number of markers than the arm.
    #[error(
        "the frame has {got} markers but the arm `{arm}` has {expected}; record every marker of the arm (mark missing ones invalid) or use the arm the recording was made for"
    )]
    MarkerCount {
        /// The arm's name.
        arm: String,
        /// Markers of the arm.
        expected: usize,
        /// Markers in the frame.
        got: usize,
    },
    /// The arrays of the frame have different lengths.
    #[error("marker `{field}` has {got} entries but `position` has {expected}")]
    Length {
        /// The field.
        field: &'static str,
        /// Entries in `position`.
        expected: usize,
        /// Entries in the field.
        got: usize,
    },
    /// A valid marker holds NaN or infinity.
    #[error(
        "marker {marker}: `{field}` holds NaN or infinity; mark the marker invalid (occluded) instead"
    )]
    NonFinite {
        /// Marker index.
        marker: usize,
        /// `position` or `director`.
        field: &'static str,
    },
    /// A valid marker's directors are not an orthonormal right-handed frame.
    #[error(
        "marker {marker}: the director matrix is not orthonormal and right-handed (max |RᵀR − I|, |det R − 1| = {error:.2e} > {ORTHONORMAL_TOLERANCE:e}); re-orthonormalise the measured frame (d2 = d3 × d1)"
    )]
    NotOrthonormal {
        /// Marker index.
        marker: usize,
        /// The orthonormality error.
        error: f64,
    },
}

/// Measured marker poses of one frame, in the arm's reference frame.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerFrame {
    /// Measured positions `x_m` \[m\].
    pub position: Vec<Vec3>,
    /// Measured frames `R_m = [d1 d2 d3]` (material → lab).
    pub lab_from_material: Vec<Mat3>,
    /// Whether each marker was seen; an occluded marker drops out of `Φ`.
    pub valid: Vec<bool>,
}

impl MarkerFrame {
    /// A checked frame: equal lengths, finite and orthonormal valid markers.
    ///
    /// # Errors
    /// [`FrameError`] naming the marker and the field.
    pub fn new(
        position: Vec<Vec3>,
        lab_from_material: Vec<Mat3>,
        valid: Vec<bool>,
    ) -> Result<MarkerFrame, FrameError> {
        let f = MarkerFrame {
            position,
            lab_from_material,
            valid,
        };
        f.check()?;
        Ok(f)
    }

    /// A frame with every marker at `Pose::IDENTITY`, all valid: a buffer to fill.
    #[must_use]
    pub fn empty(markers: usize) -> MarkerFrame {
        MarkerFrame {
            position: vec![Vec3::ZERO; markers],
            lab_from_material: vec![Mat3::IDENTITY; markers],
            valid: vec![true; markers],
        }
    }

    /// The exact (noise-free) marker poses of `strain` on `arm`.
    #[must_use]
    pub fn exact(arm: &Arm, strain: &Strain) -> MarkerFrame {
        let posture = integrate(arm, strain);
        let mut poses = vec![Pose::IDENTITY; arm.marker_count()];
        marker_poses_into(arm, strain, &posture, &mut poses);
        MarkerFrame::from_poses(&poses)
    }

    /// A frame from poses, all valid.
    #[must_use]
    pub fn from_poses(poses: &[Pose]) -> MarkerFrame {
        MarkerFrame {
            position: poses.iter().map(|p| p.position).collect(),
            lab_from_material: poses.iter().map(|p| p.lab_from_material).collect(),
            valid: vec![true; poses.len()],
        }
    }

    /// Number of markers (valid or not).
    #[must_use]
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// Whether the frame has no markers.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Number of valid markers.
    #[must_use]
    pub fn valid_count(&self) -> usize {
        self.valid.iter().filter(|v| **v).count()
    }

    /// Checks lengths, finiteness and orthonormality of the valid markers.
    ///
    /// # Errors
    /// [`FrameError`].
    pub fn check(&self) -> Result<(), FrameError> {
        let m = self.position.len();
        if self.lab_from_material.len() != m {
            return Err(FrameError::Length {
                field: "director",
                expected: m,
                got: self.lab_from_material.len(),
            });
        }
        if self.valid.len() != m {
            return Err(FrameError::Length {
                field: "valid",
                expected: m,
                got: self.valid.len(),
            });
        }
        for i in 0..m {
            if !self.valid[i] {
                continue;
            }
            if !self.position[i].is_finite() {
                return Err(FrameError::NonFinite {
                    marker: i,
                    field: "position",
                });
            }
            let r = &self.lab_from_material[i];
            if !r.is_finite() {
                return Err(FrameError::NonFinite {
                    marker: i,
                    field: "director",
                });
            }
            let error = r.orthonormality_error();
            if error > ORTHONORMAL_TOLERANCE {
                return Err(FrameError::NotOrthonormal { marker: i, error });
            }
        }
        Ok(())
    }

    /// [`check`](Self::check) plus the marker count of `arm`.
    ///
    /// # Errors
    /// [`FrameError`].
    pub fn check_for(&self, arm: &Arm) -> Result<(), FrameError> {
        if self.len() != arm.marker_count() {
            return Err(FrameError::MarkerCount {
                arm: arm.name().to_string(),
                expected: arm.marker_count(),
                got: self.len(),
            });
        }
        self.check()
    }
}
