//! Tolerant, honest input: the one place that decides how close measured numbers must be
//! to what the arm expects, for the precision they were stored in.
//!
//! - Marker arc lengths are compared with the arm's to [`Precision::arc_length_tolerance`]
//!   (1e-9 m for `f64`; for `f32` files a few units in the last place of `L`, since
//!   `0.192` stored as `f32` reads back as `0.19200000166893005`).
//! - A measured director matrix whose orthonormality error (`max |RᵀR − I|`,
//!   `|det R − 1|`) is at most [`DIRECTOR_PROJECTION_TOLERANCE`] is replaced by the nearest
//!   rotation (rounded exports, `f32` matrices), counted in an [`InputReport`]; beyond it
//!   the marker is refused, naming the frame and the marker.
//! - Without a `valid` array, a marker holding NaN is occluded (the usual convention of
//!   motion-capture exports), counted too.
//!
//! `fastrod-solve`'s recording check calls [`check_marker_layout`], so a file accepted
//! here is accepted there.

use fastrod_core::{Arm, Mat3};

/// The precision the numbers of a file were stored in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Precision {
    /// 64-bit floats.
    #[default]
    F64,
    /// 32-bit floats (widened on reading).
    F32,
}

impl Precision {
    /// The machine epsilon.
    #[must_use]
    pub fn epsilon(self) -> f64 {
        match self {
            Precision::F64 => f64::EPSILON,
            Precision::F32 => f64::from(f32::EPSILON),
        }
    }

    /// How far a marker arc length may lie from the arm's: `max(1e-9 m, 16·ε·L)`.
    #[must_use]
    pub fn arc_length_tolerance(self, length: f64) -> f64 {
        (16.0 * self.epsilon() * length).max(1e-9)
    }

    /// `"float64"` or `"float32"`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Precision::F64 => "float64",
            Precision::F32 => "float32",
        }
    }
}

/// The largest orthonormality error of a measured director matrix that is projected to
/// the nearest rotation instead of refused (a matrix rounded to 3 decimals is within it;
/// a shear or a scale of 0.1 % is not).
pub const DIRECTOR_PROJECTION_TOLERANCE: f64 = 1e-3;

/// Orthonormality errors up to this are round-off of an `f64` rotation: left as they are.
pub const DIRECTOR_EXACT_TOLERANCE: f64 = 1e-12;

/// What becomes of one measured director matrix.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DirectorCondition {
    /// A rotation to round-off: kept.
    Exact,
    /// Within [`DIRECTOR_PROJECTION_TOLERANCE`]: replaced by the nearest rotation; the
    /// orthonormality error it had.
    Projected(f64),
    /// Beyond it: refused; the orthonormality error.
    Refused(f64),
}

/// Checks (and, within tolerance, projects in place) one measured director matrix.
#[must_use]
pub fn condition_director(r: &mut Mat3) -> DirectorCondition {
    if !r.is_finite() {
        return DirectorCondition::Refused(f64::INFINITY);
    }
    let e = r.orthonormality_error();
    if e <= DIRECTOR_EXACT_TOLERANCE {
        DirectorCondition::Exact
    } else if e <= DIRECTOR_PROJECTION_TOLERANCE {
        *r = crate::rigid::nearest_rotation(r);
        DirectorCondition::Projected(e)
    } else {
        DirectorCondition::Refused(e)
    }
}

/// Checks marker arc lengths against `arm`'s: as many, each within
/// [`Precision::arc_length_tolerance`].
///
/// # Errors
/// The difference, in words.
pub fn check_marker_layout(
    arm: &Arm,
    marker_s: &[f64],
    precision: Precision,
) -> Result<(), String> {
    let ours = arm.marker_arc_lengths();
    if marker_s.len() != ours.len() {
        return Err(format!(
            "it has {} markers, the arm {}",
            marker_s.len(),
            ours.len()
        ));
    }
    let tol = precision.arc_length_tolerance(arm.length());
    if let Some(m) = (0..ours.len()).find(|&m| (marker_s[m] - ours[m]).abs() > tol) {
        return Err(format!(
            "marker {m} sits at s = {} m in it but at {} m on the arm (tolerance {tol:.1e} m for {} numbers)",
            marker_s[m],
            ours[m],
            precision.name()
        ));
    }
    Ok(())
}

/// What a reader did to make a file's numbers usable, for the user to see.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct InputReport {
    /// The precision of the marker arrays.
    pub precision: Precision,
    /// Valid markers whose directors were projected to the nearest rotation.
    pub projected_directors: usize,
    /// The largest orthonormality error among them.
    pub largest_projection: f64,
    /// Markers taken as occluded because they held NaN (files without `valid`).
    pub nan_occluded: usize,
}

impl InputReport {
    /// Whether the reader changed nothing.
    #[must_use]
    pub fn is_clean(&self) -> bool {
        self.projected_directors == 0 && self.nan_occluded == 0
    }

    /// One line for the user (empty when there is nothing to say).
    #[must_use]
    pub fn describe(&self) -> String {
        let mut parts = Vec::new();
        if self.precision == Precision::F32 {
            parts.push("float32 marker arrays (widened to float64)".to_string());
        }
        if self.projected_directors > 0 {
            parts.push(format!(
                "{} director matrices projected to the nearest rotation (largest orthonormality error {:.1e} ≤ {DIRECTOR_PROJECTION_TOLERANCE:e})",
                self.projected_directors, self.largest_projection
            ));
        }
        if self.nan_occluded > 0 {
            parts.push(format!(
                "{} markers holding NaN taken as occluded (the file has no `valid` array)",
                self.nan_occluded
            ));
        }
        parts.join("; ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fastrod_core::{Vec3, so3};

    #[test]
    fn rounded_directors_are_projected_and_sheared_ones_refused() {
        let r = so3::exp(Vec3::new(0.3, -1.0, 0.5));
        let mut rounded = Mat3(r.0.map(|row| row.map(|v| (v * 1e5).round() / 1e5)));
        let before = rounded.orthonormality_error();
        assert!(before > 1e-6, "{before}");
        match condition_director(&mut rounded) {
            DirectorCondition::Projected(e) => assert_eq!(e, before),
            other => panic!("{other:?}"),
        }
        assert!(rounded.orthonormality_error() < 1e-14);
        assert!((rounded - r).max_abs() < 1e-5);
        let mut exact = r;
        assert_eq!(condition_director(&mut exact), DirectorCondition::Exact);
        assert_eq!(exact, r);
        let mut sheared = r;
        sheared.0[0][1] += 0.01;
        assert!(matches!(
            condition_director(&mut sheared),
            DirectorCondition::Refused(_)
        ));
    }

    #[test]
    fn float32_arc_lengths_are_accepted_for_float32_files_only() {
        let arm = Arm::preset("br2").unwrap();
        let s32: Vec<f64> = arm
            .marker_arc_lengths()
            .iter()
            .map(|s| f64::from(*s as f32))
            .collect();
        assert!(check_marker_layout(&arm, &s32, Precision::F64).is_err());
        check_marker_layout(&arm, &s32, Precision::F32).unwrap();
        let mut off = s32.clone();
        off[1] += 1e-4;
        let e = check_marker_layout(&arm, &off, Precision::F32).unwrap_err();
        assert!(e.contains("marker 1"), "{e}");
    }
}
