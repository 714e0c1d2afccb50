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

    /// Fills the frame in place from flat arrays in the file layout of a marker recording
    /// (`docs/conventions.md`): `position` holds `x y z` per marker (`3·M` values), `director`
    /// per marker the directors `d1, d2, d3` as rows (`9·M` values, `director[m][i][k]` =
    /// component `k` of `d_(i+1)`, PyElastica's form; in memory `R_m = [d1 d2 d3]`),
    /// `valid` whether each marker was seen. Without `valid`, a marker whose position or
    /// directors hold NaN (the usual mark of an occlusion in motion-capture exports) is
    /// occluded and every other marker valid. The number of markers `M` is kept; the
    /// valid markers are then checked as by [`check`](Self::check). Allocation-free.
    ///
    /// # Errors
    /// [`FrameError::Length`] when an array does not hold `M` markers, and the errors of
    /// [`check`](Self::check).
    pub fn fill_from_arrays(
        &mut self,
        position: &[f64],
        director: &[f64],
        valid: Option<&[bool]>,
    ) -> Result<(), FrameError> {
        let m = self.len();
        let lengths = [
            ("position", position.len(), 3 * m),
            ("director", director.len(), 9 * m),
            ("valid", valid.map_or(m, <[bool]>::len), m),
        ];
        for (field, got, expected) in lengths {
            if got != expected {
                return Err(FrameError::Length {
                    field,
                    expected,
                    got,
                });
            }
        }
        for i in 0..m {
            let x = &position[3 * i..3 * i + 3];
            let d = &director[9 * i..9 * i + 9];
            let row = |r: usize| Vec3::new(d[3 * r], d[3 * r + 1], d[3 * r + 2]);
            self.position[i] = Vec3::new(x[0], x[1], x[2]);
            self.lab_from_material[i] = Mat3::from_columns(row(0), row(1), row(2));
            self.valid[i] = match valid {
                Some(v) => v[i],
                None => x.iter().chain(d).all(|v| !v.is_nan()),
            };
        }
        self.check()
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
