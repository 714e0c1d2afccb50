//! The marker recording (docs/conventions.md §6): the input of `reconstruct`.

use std::path::Path;

use fastrod_core::kinematics::marker_poses_into;
use fastrod_core::{Arm, MarkerFrame, MarkerNoise, Pose, Posture, Strain};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::StrainDataset;

use crate::IoError;
use crate::dataset::resolve_arm;
use crate::layout::{
    posture_at, push_directors, push_positions, push_row_form, push_vectors, rotation_at, strain_at,
};
use crate::npz::{NpzIn, NpzOut};
use crate::tolerance::{
    DirectorCondition, InputReport, Precision, check_marker_layout, condition_director,
};

/// The true posture and strains of a simulated frame.
#[derive(Clone, Debug, PartialEq)]
pub struct GroundTruth {
    /// Node positions and element frames.
    pub posture: Posture,
    /// Strains.
    pub strain: Strain,
}

/// Marker poses over time, in the arm's reference frame, with optional ground truth.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerRecording {
    /// The arm the recording was made for, when the file says (`arm`).
    pub arm: Option<Arm>,
    /// Frame times \[s\].
    pub time: Vec<f64>,
    /// Marker arc lengths `s_m` \[m\].
    pub marker_s: Vec<f64>,
    /// One frame of marker poses per time.
    pub frames: Vec<MarkerFrame>,
    /// Ground truth per frame, for recordings made from simulation.
    pub truth: Option<Vec<GroundTruth>>,
    /// What the reader did to make the file usable (precision, projected directors,
    /// NaN taken as occluded); default for recordings made in memory.
    pub input: InputReport,
}

impl MarkerRecording {
    /// The markers of every frame of a dataset, with ground truth, and `noise` added
    /// (frame `t` draws from its own stream `seed + t`, so the result does not depend on
    /// the number of threads).
    #[must_use]
    pub fn from_dataset(
        dataset: &StrainDataset,
        noise: &MarkerNoise,
        seed: u64,
    ) -> MarkerRecording {
        let arm = &dataset.arm;
        let frames = dataset
            .frames
            .par_iter()
            .enumerate()
            .map(|(t, f)| {
                let mut poses = vec![Pose::IDENTITY; arm.marker_count()];
                marker_poses_into(arm, &f.strain, &f.posture, &mut poses);
                let mut frame = MarkerFrame::from_poses(&poses);
                let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(t as u64));
                noise.apply(arm.length(), &mut frame, &mut rng);
                frame
            })
            .collect();
        MarkerRecording {
            arm: Some(arm.clone()),
            time: dataset.frames.iter().map(|f| f.time).collect(),
            marker_s: arm.marker_arc_lengths().to_vec(),
            frames,
            truth: Some(
                dataset
                    .frames
                    .iter()
                    .map(|f| GroundTruth {
                        posture: f.posture.clone(),
                        strain: f.strain.clone(),
                    })
                    .collect(),
            ),
            input: InputReport::default(),
        }
    }

    /// Frames `range` as a recording of their own (their times, markers and ground truth).
    ///
    /// # Panics
    /// If `range` is not within the recording.
    #[must_use]
    pub fn frames_in(&self, range: std::ops::Range<usize>) -> MarkerRecording {
        MarkerRecording {
            arm: self.arm.clone(),
            time: self.time[range.clone()].to_vec(),
            marker_s: self.marker_s.clone(),
            frames: self.frames[range.clone()].to_vec(),
            truth: self.truth.as_ref().map(|t| t[range].to_vec()),
            input: self.input.clone(),
        }
    }

    /// Number of frames.
    #[must_use]
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether there are no frames.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Checks that the recording's marker layout is `arm`'s: the same number of markers at
    /// the same arc lengths (to the tolerance of the file's precision,
    /// [`check_marker_layout`]), and the same rod when the file names its arm.
    ///
    /// # Errors
    /// [`IoError::ArmMismatch`] saying which.
    pub fn check_for(&self, arm: &Arm, path: &str) -> Result<(), IoError> {
        let mismatch = |difference: String| IoError::ArmMismatch {
            path: path.to_string(),
            arm: arm.name().to_string(),
            difference,
        };
        check_marker_layout(arm, &self.marker_s, self.input.precision)
            .map_err(|d| mismatch(format!("the recording: {d}")))?;
        if let Some(a) = &self.arm
            && let Some(d) = arm.difference(a)
        {
            return Err(mismatch(format!("{d} (recording made for `{}`)", a.name())));
        }
        Ok(())
    }

    /// Writes the recording (uncompressed `.npz`).
    ///
    /// # Errors
    /// [`IoError::Io`].
    pub fn write_npz(&self, path: &Path) -> Result<(), IoError> {
        let mut out = NpzOut::create(path, false)?;
        self.write_members(&mut out)?;
        out.finish()
    }

    /// Adds the recording's arrays to an archive being written.
    ///
    /// # Errors
    /// [`IoError::Io`].
    pub fn write_members(&self, out: &mut NpzOut) -> Result<(), IoError> {
        let t = self.frames.len();
        let m = self.marker_s.len();
        out.f64("time", &[t], self.time.clone())?;
        out.f64("marker_s", &[m], self.marker_s.clone())?;
        let mut pos = Vec::with_capacity(t * m * 3);
        let mut dir = Vec::with_capacity(t * m * 9);
        let mut valid = Vec::with_capacity(t * m);
        for f in &self.frames {
            for i in 0..m {
                pos.extend_from_slice(&f.position[i].0);
                push_row_form(&mut dir, &f.lab_from_material[i]);
                valid.push(f.valid[i]);
            }
        }
        out.f64("marker_position", &[t, m, 3], pos)?;
        out.f64("marker_director", &[t, m, 3, 3], dir)?;
        out.bool("valid", &[t, m], valid)?;
        if let Some(truth) = &self.truth {
            let n = truth.first().map_or(0, |g| g.strain.elements());
            let mut x = Vec::new();
            let mut d = Vec::new();
            let mut k = Vec::new();
            let mut nu = Vec::new();
            for g in truth {
                push_positions(&mut x, &g.posture);
                push_directors(&mut d, &g.posture);
                push_vectors(&mut k, &g.strain.kappa);
                push_vectors(&mut nu, &g.strain.nu);
            }
            out.f64("true_position", &[t, 3, n + 1], x)?;
            out.f64("true_director", &[t, 3, 3, n], d)?;
            out.f64("true_kappa", &[t, 3, n - 1], k)?;
            out.f64("true_nu", &[t, 3, n], nu)?;
        }
        if let Some(arm) = &self.arm {
            out.string("arm", &arm.to_json_string())?;
        }
        Ok(())
    }

    /// Reads and checks a recording: shapes, finite values and orthonormal directors of
    /// every valid marker (an occluded marker may hold anything, NaN included).
    ///
    /// Tolerant where real data needs it ([`crate::tolerance`]): `f32` arrays are widened
    /// and their arc lengths compared to `f32` precision; a valid marker's director matrix
    /// within [`DIRECTOR_PROJECTION_TOLERANCE`](crate::tolerance::DIRECTOR_PROJECTION_TOLERANCE)
    /// of a rotation is replaced by the nearest rotation; without a `valid` array, a marker
    /// holding NaN is occluded. [`MarkerRecording::input`] counts what was done.
    ///
    /// # Errors
    /// [`IoError`] naming the array, the frame and the marker.
    pub fn read_npz(path: &Path) -> Result<MarkerRecording, IoError> {
        let npz = NpzIn::open(path)?;
        let p = npz.path().to_string();
        let time = npz.f64_vector("time", "", "(T)")?;
        let t = time.len();
        let s = npz.f64_vector(
            "marker_s",
            "; record the markers' arc lengths along the arm",
            "(M)",
        )?;
        let m = s.len();
        let marker_s: Vec<f64> = s.iter().copied().collect();
        if let Some(i) =
            (0..m).find(|&i| marker_s[i] <= 0.0 || (i > 0 && marker_s[i] <= marker_s[i - 1]))
        {
            return Err(IoError::Invalid {
                path: p,
                message: format!(
                    "`marker_s[{i}]` = {} m: marker arc lengths must be positive and increasing from base to tip",
                    marker_s[i]
                ),
            });
        }
        let x = npz.f64(
            "marker_position",
            if npz.has("mocap_position") {
                "; it holds raw motion-capture poses only, imported with a marker map that was not calibrated yet: calibrate the map on a rest recording (fastrod calibrate), then register the poses with it (fastrod reconstruct --map)"
            } else {
                ""
            },
        )?;
        npz.expect_shape("marker_position", &x, &[t, m, 3], "(T, M, 3)")?;
        let d = npz.f64("marker_director", "")?;
        npz.expect_shape("marker_director", &d, &[t, m, 3, 3], "(T, M, 3, 3)")?;
        let valid = if npz.has("valid") {
            let v = npz.bool("valid", "")?;
            npz.expect_shape("valid", &v, &[t, m], "(T, M)")?;
            Some(v)
        } else {
            None
        };
        let mut input = InputReport {
            precision: if ["marker_s", "marker_position", "marker_director"]
                .iter()
                .any(|a| npz.is_f32(a))
            {
                Precision::F32
            } else {
                Precision::F64
            },
            ..InputReport::default()
        };
        let mut frames = Vec::with_capacity(t);
        for i in 0..t {
            let mut f = MarkerFrame {
                position: (0..m)
                    .map(|j| fastrod_core::Vec3::new(x[[i, j, 0]], x[[i, j, 1]], x[[i, j, 2]]))
                    .collect(),
                lab_from_material: (0..m).map(|j| rotation_at(&d, i, j)).collect(),
                valid: (0..m)
                    .map(|j| valid.as_ref().is_none_or(|v| v[[i, j]]))
                    .collect(),
            };
            condition_frame(&mut f, valid.is_none(), &mut input).map_err(|(marker, error)| {
                IoError::NotRotation {
                    path: p.clone(),
                    frame: i,
                    marker,
                    error,
                }
            })?;
            f.check().map_err(|source| IoError::Frame {
                path: p.clone(),
                frame: i,
                source,
            })?;
            frames.push(f);
        }
        let truth_names = ["true_position", "true_director", "true_kappa", "true_nu"];
        let present: Vec<bool> = truth_names.iter().map(|n| npz.has(n)).collect();
        let truth = if present.iter().all(|b| *b) {
            let tx = npz.f64("true_position", "")?;
            let n = tx.shape().get(2).map_or(0, |v| v.saturating_sub(1));
            if n < 2 {
                return Err(IoError::Shape {
                    path: p,
                    array: "true_position".into(),
                    expected: "(T, 3, n+1)".into(),
                    got: tx.shape().to_vec(),
                });
            }
            npz.expect_shape("true_position", &tx, &[t, 3, n + 1], "(T, 3, n+1)")?;
            let td = npz.f64("true_director", "")?;
            npz.expect_shape("true_director", &td, &[t, 3, 3, n], "(T, 3, 3, n)")?;
            let tk = npz.f64("true_kappa", "")?;
            npz.expect_shape("true_kappa", &tk, &[t, 3, n - 1], "(T, 3, n−1)")?;
            let tn = npz.f64("true_nu", "")?;
            npz.expect_shape("true_nu", &tn, &[t, 3, n], "(T, 3, n)")?;
            for (name, a) in [
                ("true_position", &tx),
                ("true_director", &td),
                ("true_kappa", &tk),
                ("true_nu", &tn),
            ] {
                npz.expect_finite(name, a)?;
            }
            Some(
                (0..t)
                    .map(|i| GroundTruth {
                        posture: posture_at(&tx, &td, i),
                        strain: strain_at(&tk, &tn, i),
                    })
                    .collect::<Vec<_>>(),
            )
        } else if let Some(j) = present
            .iter()
            .position(|b| !*b)
            .filter(|_| present.iter().any(|b| *b))
        {
            return Err(IoError::MissingArray {
                path: p,
                array: truth_names[j].into(),
                hint:
                    "; ground truth needs all of true_position, true_director, true_kappa, true_nu"
                        .into(),
            });
        } else {
            None
        };
        let arm = if npz.has("arm") {
            Some(resolve_arm(&npz, None)?)
        } else {
            None
        };
        if let (Some(a), Some(tr)) = (&arm, &truth)
            && tr
                .first()
                .is_some_and(|g| g.strain.elements() != a.elements())
        {
            return Err(IoError::Invalid {
                path: npz.path().into(),
                message: format!(
                    "ground truth has {} elements but the embedded arm {}",
                    tr[0].strain.elements(),
                    a.elements()
                ),
            });
        }
        Ok(MarkerRecording {
            arm,
            time: time.iter().copied().collect(),
            marker_s,
            frames,
            truth,
            input,
        })
    }
}

/// The reader's tolerance for one frame ([`crate::tolerance`]): with `nan_is_occluded`
/// (no `valid` array), a marker holding NaN becomes occluded; a valid marker's directors
/// are projected onto the nearest rotation within tolerance. Counts into `report`.
///
/// # Errors
/// `(marker, orthonormality error)` of a director matrix beyond the tolerance.
pub fn condition_frame(
    frame: &mut MarkerFrame,
    nan_is_occluded: bool,
    report: &mut InputReport,
) -> Result<(), (usize, f64)> {
    for j in 0..frame.len() {
        if !frame.valid[j] {
            continue;
        }
        let has_nan = frame.position[j].0.iter().any(|v| v.is_nan())
            || frame.lab_from_material[j]
                .0
                .iter()
                .flatten()
                .any(|v| v.is_nan());
        if has_nan && nan_is_occluded {
            frame.valid[j] = false;
            report.nan_occluded += 1;
            continue;
        }
        if !frame.lab_from_material[j].is_finite() {
            continue; // refused by MarkerFrame::check, naming the field
        }
        match condition_director(&mut frame.lab_from_material[j]) {
            DirectorCondition::Exact => {}
            DirectorCondition::Projected(e) => {
                report.projected_directors += 1;
                report.largest_projection = report.largest_projection.max(e);
            }
            DirectorCondition::Refused(e) => return Err((j, e)),
        }
    }
    Ok(())
}
