//! Raw motion-capture poses of a marker map's markers, as imported: the bridge between an
//! export ([`Capture`]) and a marker recording in the arm's frame.
//!
//! [`MocapRecording::from_capture`] picks the map's markers out of a capture: a tracked
//! rigid body by name, or a ring fitted from its labelled points against a template
//! (Horn's closed-form rigid fit, [`crate::rigid::fit_rigid`]), with the root-mean-square
//! fit residual per frame and marker. [`MocapRecording::register`] applies the map's
//! registration and calibration, giving a [`MarkerRecording`]. Both are kept in the file
//! `fastrod import` writes (the raw arrays under `mocap_*`, docs/conventions.md §6), so a
//! recording can be calibrated and registered again without the export.

use std::path::Path;

use fastrod_core::{Arm, MarkerFrame, Mat3, Pose, Vec3};

use crate::import::{Capture, Track};
use crate::layout::{push_row_form, rotation_at};
use crate::npz::{NpzIn, NpzOut};
use crate::rigid::{fit_rigid, spans_a_plane};
use crate::{IoError, MarkerMap, MarkerRecording, Registration};

/// Body poses of a map's markers in the motion-capture world, frame by frame.
#[derive(Clone, Debug, PartialEq)]
pub struct MocapRecording {
    /// Where it came from (file and format).
    pub source: String,
    /// Frame times \[s\].
    pub time: Vec<f64>,
    /// The export's frame numbers.
    pub frame_number: Vec<i64>,
    /// The markers' names (the map's, in its order).
    pub names: Vec<String>,
    /// The markers' arc lengths (the map's) \[m\].
    pub marker_s: Vec<f64>,
    /// Per frame, `world_from_body` of every marker (m; `valid` false where occluded).
    pub frames: Vec<MarkerFrame>,
    /// Per frame, `world_from_body` of the base rigid body, when the map uses one.
    pub base: Option<Vec<Option<Pose>>>,
    /// Per frame and marker, the RMS residual of the ring's fit from its points \[m\]
    /// (NaN for tracked bodies and occluded rings).
    pub fit_residual: Vec<Vec<f64>>,
    /// Per marker, the template its ring was fitted to (empty for tracked bodies).
    pub templates: Vec<Vec<Vec3>>,
}

/// The track called `name`: exactly, or as the part after a `Subject:` prefix.
fn find<'a, T>(tracks: &'a [Track<T>], name: &str) -> Result<Option<&'a Track<T>>, String> {
    if let Some(t) = tracks.iter().find(|t| t.name == name) {
        return Ok(Some(t));
    }
    let suffix: Vec<&Track<T>> = tracks
        .iter()
        .filter(|t| t.name.rsplit(':').next() == Some(name))
        .collect();
    match suffix.len() {
        0 => Ok(None),
        1 => Ok(Some(suffix[0])),
        _ => Err(format!(
            "`{name}` matches {}: name it in full in the map",
            suffix
                .iter()
                .map(|t| format!("`{}`", t.name))
                .collect::<Vec<_>>()
                .join(" and ")
        )),
    }
}

fn occluded_frame(m: usize) -> MarkerFrame {
    MarkerFrame {
        position: vec![Vec3::new(f64::NAN, f64::NAN, f64::NAN); m],
        lab_from_material: vec![Mat3([[f64::NAN; 3]; 3]); m],
        valid: vec![false; m],
    }
}

impl MocapRecording {
    /// Number of frames.
    #[must_use]
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Whether there are no frames.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// The poses of `map`'s markers in `capture`. A ring with `points` is fitted to the
    /// map's template, or, when the map has none, to one taken from frame
    /// `template_frame` (default: the first frame that sees all its points); fewer than
    /// three of its points seen (or points on a line) occlude it in that frame.
    ///
    /// # Errors
    /// [`IoError::Invalid`] for a name the capture lacks (listing what it has), a ring
    /// whose template frame does not see all its points, or a base body that is missing.
    pub fn from_capture(
        capture: &Capture,
        map: &MarkerMap,
        template_frame: Option<usize>,
    ) -> Result<MocapRecording, IoError> {
        let invalid = |message: String| IoError::Invalid {
            path: capture.source.clone(),
            message,
        };
        let t = capture.len();
        let m = map.len();
        let mut frames: Vec<MarkerFrame> = (0..t).map(|_| occluded_frame(m)).collect();
        let mut fit_residual = vec![vec![f64::NAN; m]; t];
        let mut templates = vec![Vec::new(); m];
        for (i, marker) in map.markers.iter().enumerate() {
            if marker.points.is_empty() {
                let track = find(&capture.bodies, &marker.name).map_err(&invalid)?;
                let Some(track) = track else {
                    let hint = if find(&capture.points, &marker.name).ok().flatten().is_some() {
                        format!(
                            "`{}` is a labelled point, not a pose: fit its ring from its points (`points = [...]` in the map)",
                            marker.name
                        )
                    } else {
                        format!(
                            "it has no rigid body `{}`; it has {}",
                            marker.name,
                            capture.names()
                        )
                    };
                    return Err(invalid(format!("marker {} of the map: {hint}", i + 1)));
                };
                for (f, s) in frames.iter_mut().zip(&track.samples) {
                    if let Some(p) = s {
                        f.position[i] = p.position;
                        f.lab_from_material[i] = p.lab_from_material;
                        f.valid[i] = true;
                    }
                }
                continue;
            }
            // a ring from its labelled points
            let mut tracks = Vec::with_capacity(marker.points.len());
            for label in &marker.points {
                match find(&capture.points, label).map_err(&invalid)? {
                    Some(tr) => tracks.push(tr),
                    None => {
                        return Err(invalid(format!(
                            "point `{label}` of ring `{}` is not in it; it has {}",
                            marker.name,
                            capture.names()
                        )));
                    }
                }
            }
            let template = if marker.template.is_empty() {
                let k = match template_frame {
                    Some(k) => {
                        if k >= t || tracks.iter().any(|tr| tr.samples[k].is_none()) {
                            return Err(invalid(format!(
                                "ring `{}`: the template frame {k} does not see all its points",
                                marker.name
                            )));
                        }
                        k
                    }
                    None => (0..t)
                        .find(|&k| tracks.iter().all(|tr| tr.samples[k].is_some()))
                        .ok_or_else(|| {
                            invalid(format!(
                                "ring `{}`: no frame sees all its points, so there is no template to fit it to",
                                marker.name
                            ))
                        })?,
                };
                let pts: Vec<Vec3> = tracks
                    .iter()
                    .map(|tr| tr.samples[k].expect("seen"))
                    .collect();
                let c = pts
                    .iter()
                    .fold(Vec3::ZERO, |a, p| a + *p * (1.0 / pts.len() as f64));
                let tpl: Vec<Vec3> = pts.iter().map(|p| *p - c).collect();
                if !spans_a_plane(&tpl) {
                    return Err(invalid(format!(
                        "ring `{}`: its points lie on a line, which leaves the rotation about it undetermined",
                        marker.name
                    )));
                }
                tpl
            } else {
                marker.template.clone()
            };
            let mut from = Vec::with_capacity(template.len());
            let mut to = Vec::with_capacity(template.len());
            for (k, f) in frames.iter_mut().enumerate() {
                from.clear();
                to.clear();
                for (tr, p) in tracks.iter().zip(&template) {
                    if let Some(x) = tr.samples[k] {
                        from.push(*p);
                        to.push(x);
                    }
                }
                if let Some((pose, rms)) = fit_rigid(&from, &to) {
                    f.position[i] = pose.position;
                    f.lab_from_material[i] = pose.lab_from_material;
                    f.valid[i] = true;
                    fit_residual[k][i] = rms;
                }
            }
            templates[i] = template;
        }
        let base = match &map.registration {
            Registration::RigidBody { name, .. } => {
                let Some(track) = find(&capture.bodies, name).map_err(&invalid)? else {
                    return Err(invalid(format!(
                        "the map reads the arm's base from rigid body `{name}`, which it lacks; it has {}",
                        capture.names()
                    )));
                };
                Some(track.samples.clone())
            }
            _ => None,
        };
        Ok(MocapRecording {
            source: capture.source.clone(),
            time: capture.time.clone(),
            frame_number: capture.frame_number.clone(),
            names: map.names(),
            marker_s: map.arc_lengths(),
            frames,
            base,
            fit_residual,
            templates,
        })
    }

    /// `map` with the templates its rings were fitted to (so that later imports fit
    /// the same body frames).
    #[must_use]
    pub fn with_templates(&self, map: &MarkerMap) -> MarkerMap {
        let mut out = map.clone();
        for (m, t) in out.markers.iter_mut().zip(&self.templates) {
            if !t.is_empty() {
                m.template = t.clone();
            }
        }
        out
    }

    /// The largest and the root-mean-square fit residual of the rings fitted from points
    /// (`None` without such rings).
    #[must_use]
    pub fn fit_summary(&self) -> Option<(f64, f64, usize)> {
        let v: Vec<f64> = self
            .fit_residual
            .iter()
            .flatten()
            .copied()
            .filter(|r| r.is_finite())
            .collect();
        if v.is_empty() {
            return None;
        }
        let max = v.iter().copied().fold(0.0, f64::max);
        let rms = (v.iter().map(|r| r * r).sum::<f64>() / v.len() as f64).sqrt();
        Some((max, rms, v.len()))
    }

    /// Checks that `map` describes these markers (same names, in order).
    ///
    /// # Errors
    /// [`IoError::Invalid`].
    pub fn check_map(&self, map: &MarkerMap, map_path: &str) -> Result<(), IoError> {
        if map.names() != self.names {
            return Err(IoError::Invalid {
                path: map_path.to_string(),
                message: format!(
                    "the map's markers [{}] are not the recording's [{}]",
                    map.names().join(", "),
                    self.names.join(", ")
                ),
            });
        }
        Ok(())
    }

    /// The recording in the arm's frame: every frame registered by `map`
    /// ([`MarkerMap::register_into`]); `arm` is embedded when given.
    ///
    /// # Errors
    /// [`IoError::Invalid`] when the map is not calibrated (`source = "rest"`), names other
    /// markers, or needs a base body the recording lacks.
    pub fn register(
        &self,
        map: &MarkerMap,
        map_path: &str,
        arm: Option<&Arm>,
    ) -> Result<MarkerRecording, IoError> {
        self.check_map(map, map_path)?;
        if !map.is_registered() {
            return Err(IoError::Invalid {
                path: map_path.to_string(),
                message: "the map's [world] is `source = \"rest\"`, not fitted yet: calibrate it on a rest recording first (fastrod calibrate)".into(),
            });
        }
        if matches!(map.registration, Registration::RigidBody { .. }) && self.base.is_none() {
            return Err(IoError::Invalid {
                path: map_path.to_string(),
                message: "the map reads the base from a rigid body, but the recording holds no base body poses: import it again with this map".into(),
            });
        }
        let m = self.names.len();
        let frames = (0..self.len())
            .map(|t| {
                let mut out = MarkerFrame::empty(m);
                let base = self.base.as_ref().and_then(|b| b[t].as_ref());
                map.register_into(&self.frames[t], base, &mut out);
                out
            })
            .collect();
        Ok(MarkerRecording {
            arm: arm.cloned(),
            time: self.time.clone(),
            marker_s: map.arc_lengths(),
            frames,
            truth: None,
            input: crate::tolerance::InputReport::default(),
        })
    }

    /// Adds the raw arrays to an archive (`marker_names`, `frame_number`,
    /// `mocap_position`, `mocap_director`, `mocap_valid`, `fit_residual`, and, where they
    /// apply, `marker_template`, `base_position`, `base_director`, `base_valid`), and
    /// `time`, `marker_s` when `with_axes` (an archive without a registered recording).
    ///
    /// # Errors
    /// [`IoError::Io`].
    pub fn write_members(&self, out: &mut NpzOut, with_axes: bool) -> Result<(), IoError> {
        let t = self.len();
        let m = self.names.len();
        if with_axes {
            out.f64("time", &[t], self.time.clone())?;
            out.f64("marker_s", &[m], self.marker_s.clone())?;
        }
        out.string(
            "marker_names",
            &serde_json::to_string(&self.names).expect("names serialise"),
        )?;
        out.string("mocap_source", &self.source)?;
        out.i64("frame_number", &[t], self.frame_number.clone())?;
        let mut x = Vec::with_capacity(t * m * 3);
        let mut d = Vec::with_capacity(t * m * 9);
        let mut v = Vec::with_capacity(t * m);
        for f in &self.frames {
            for i in 0..m {
                x.extend_from_slice(&f.position[i].0);
                push_row_form(&mut d, &f.lab_from_material[i]);
                v.push(f.valid[i]);
            }
        }
        out.f64("mocap_position", &[t, m, 3], x)?;
        out.f64("mocap_director", &[t, m, 3, 3], d)?;
        out.bool("mocap_valid", &[t, m], v)?;
        out.f64("fit_residual", &[t, m], self.fit_residual.concat())?;
        let k = self.templates.iter().map(Vec::len).max().unwrap_or(0);
        if k > 0 {
            let mut tpl = vec![f64::NAN; m * k * 3];
            for (i, tp) in self.templates.iter().enumerate() {
                for (j, p) in tp.iter().enumerate() {
                    tpl[(i * k + j) * 3..(i * k + j) * 3 + 3].copy_from_slice(&p.0);
                }
            }
            out.f64("marker_template", &[m, k, 3], tpl)?;
        }
        if let Some(base) = &self.base {
            let mut x = Vec::with_capacity(t * 3);
            let mut d = Vec::with_capacity(t * 9);
            for b in base {
                let p = b.unwrap_or(Pose {
                    lab_from_material: Mat3([[f64::NAN; 3]; 3]),
                    position: Vec3::new(f64::NAN, f64::NAN, f64::NAN),
                });
                x.extend_from_slice(&p.position.0);
                push_row_form(&mut d, &p.lab_from_material);
            }
            out.f64("base_position", &[t, 3], x)?;
            out.f64("base_director", &[t, 3, 3], d)?;
            out.bool(
                "base_valid",
                &[t],
                base.iter().map(Option::is_some).collect(),
            )?;
        }
        Ok(())
    }

    /// Whether the file at `path` holds raw motion-capture poses.
    #[must_use]
    pub fn is_in(npz: &NpzIn) -> bool {
        npz.has("mocap_position")
    }

    /// Reads the raw arrays of a file written by `fastrod import`.
    ///
    /// # Errors
    /// [`IoError`] naming the array.
    pub fn read_npz(path: &Path) -> Result<MocapRecording, IoError> {
        let npz = NpzIn::open(path)?;
        let p = npz.path().to_string();
        let hint = "; raw motion-capture poses come from `fastrod import`";
        let time = npz.f64_vector("time", "", "(T)")?;
        let t = time.len();
        let s = npz.f64_vector("marker_s", "", "(M)")?;
        let m = s.len();
        let names: Vec<String> =
            serde_json::from_str(&npz.string("marker_names", hint)?).map_err(|e| {
                IoError::DType {
                    path: p.clone(),
                    array: "marker_names".into(),
                    reason: format!("not a JSON list of names: {e}"),
                }
            })?;
        if names.len() != m {
            return Err(IoError::Invalid {
                path: p,
                message: format!("{} marker names for {m} markers", names.len()),
            });
        }
        let x = npz.f64("mocap_position", hint)?;
        npz.expect_shape("mocap_position", &x, &[t, m, 3], "(T, M, 3)")?;
        let d = npz.f64("mocap_director", hint)?;
        npz.expect_shape("mocap_director", &d, &[t, m, 3, 3], "(T, M, 3, 3)")?;
        let v = npz.bool("mocap_valid", hint)?;
        npz.expect_shape("mocap_valid", &v, &[t, m], "(T, M)")?;
        let frame_number = if npz.has("frame_number") {
            npz.i64("frame_number", "")?.iter().copied().collect()
        } else {
            (0..t as i64).collect()
        };
        let frames: Vec<MarkerFrame> = (0..t)
            .map(|i| MarkerFrame {
                position: (0..m)
                    .map(|j| Vec3::new(x[[i, j, 0]], x[[i, j, 1]], x[[i, j, 2]]))
                    .collect(),
                lab_from_material: (0..m).map(|j| rotation_at(&d, i, j)).collect(),
                valid: (0..m).map(|j| v[[i, j]]).collect(),
            })
            .collect();
        let fit_residual = if npz.has("fit_residual") {
            let r = npz.f64("fit_residual", "")?;
            npz.expect_shape("fit_residual", &r, &[t, m], "(T, M)")?;
            (0..t)
                .map(|i| (0..m).map(|j| r[[i, j]]).collect())
                .collect()
        } else {
            vec![vec![f64::NAN; m]; t]
        };
        let mut templates = vec![Vec::new(); m];
        if npz.has("marker_template") {
            let tp = npz.f64("marker_template", "")?;
            let k = tp.shape().get(1).copied().unwrap_or(0);
            npz.expect_shape("marker_template", &tp, &[m, k, 3], "(M, K, 3)")?;
            for (i, out) in templates.iter_mut().enumerate() {
                *out = (0..k)
                    .map(|j| Vec3::new(tp[[i, j, 0]], tp[[i, j, 1]], tp[[i, j, 2]]))
                    .filter(|p| p.is_finite())
                    .collect();
            }
        }
        let base = if npz.has("base_position") {
            let bx = npz.f64("base_position", "")?;
            npz.expect_shape("base_position", &bx, &[t, 3], "(T, 3)")?;
            let bd = npz.f64("base_director", "")?;
            npz.expect_shape("base_director", &bd, &[t, 3, 3], "(T, 3, 3)")?;
            let bv = npz.bool("base_valid", "")?;
            npz.expect_shape("base_valid", &bv, &[t], "(T)")?;
            Some(
                (0..t)
                    .map(|i| {
                        bv[i].then(|| {
                            let mut r = Mat3::ZERO;
                            for a in 0..3 {
                                for b in 0..3 {
                                    r.0[b][a] = bd[[i, a, b]];
                                }
                            }
                            Pose {
                                lab_from_material: r,
                                position: Vec3::new(bx[[i, 0]], bx[[i, 1]], bx[[i, 2]]),
                            }
                        })
                    })
                    .collect(),
            )
        } else {
            None
        };
        let source = if npz.has("mocap_source") {
            npz.string("mocap_source", "")?
        } else {
            p.clone()
        };
        Ok(MocapRecording {
            source,
            time: time.iter().copied().collect(),
            frame_number,
            names,
            marker_s: s.iter().copied().collect(),
            frames,
            base,
            fit_residual,
            templates,
        })
    }
}

/// Writes what `fastrod import` produces: the raw motion-capture arrays, the map used
/// (`marker_map`, its TOML), and, when the map could register them, the marker recording
/// in the arm's frame (docs/conventions.md §6), all in one `.npz`.
///
/// # Errors
/// [`IoError::Io`].
pub fn write_import(
    path: &Path,
    mocap: &MocapRecording,
    map: &MarkerMap,
    registered: Option<&MarkerRecording>,
) -> Result<(), IoError> {
    let mut out = NpzOut::create(path, false)?;
    if let Some(rec) = registered {
        rec.write_members(&mut out)?;
    }
    mocap.write_members(&mut out, registered.is_none())?;
    out.string("marker_map", &map.to_toml_string())?;
    out.finish()
}
