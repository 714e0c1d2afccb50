//! The marker map (TOML, schema in `docs/markers.md`): how a motion-capture rig's names and
//! frames map onto an arm.
//!
//! A motion-capture system reports, per tracked ring (a Vicon segment, an OptiTrack rigid
//! body, or a ring fitted from labelled points), a *body* pose in its *world* frame. The
//! arm needs, per marker, the pose of its own material frame at the marker's arc length,
//! in its *base* (reference) frame (conventions §5). Two transforms connect them:
//!
//! ```text
//! base_from_material(t) = base_from_world(t) · world_from_body(t) · body_from_material
//! ```
//!
//! - `base_from_world` (the registration) is either given, or read every frame from a
//!   tracked base rigid body (`base_from_world = (world_from_basebody · basebody_from_base)⁻¹`),
//!   or fitted once from a rest recording of the straight arm ([`MarkerMap::calibrate`]);
//! - `body_from_material` (the calibration of each marker) is the fixed pose of the arm's
//!   material frame at `s_m` in the ring's body frame: the ring's rotation offset and the
//!   position of the centreline point in the ring's frame. [`MarkerMap::calibrate`] finds
//!   it from a rest recording, where the arm's pose is known (its rest strain).
//!
//! The same map serves `fastrod import`, `fastrod reconstruct --map` and live streams
//! ([`MarkerMap::register_into`] is allocation-free).

use std::path::Path;

use fastrod_core::{Arm, MarkerFrame, Mat3, Pose, Vec3};
use serde::{Deserialize, Serialize};

use crate::IoError;
use crate::rigid::{mean_rotation, rotation_maximizing, rotation_of_quaternion, spans_a_plane};
use crate::tolerance::Precision;

/// Where the transform from the motion-capture world to the arm's base frame comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum Registration {
    /// Given: `x_base = R·x_world + t` (`[world]` `source = "given"`, `rotation`/`quaternion`,
    /// `translation` in m).
    Given {
        /// `base_from_world`.
        base_from_world: Pose,
    },
    /// Read every frame from a tracked rigid body (`source = "rigid-body"`, `body`):
    /// `base_from_world(t) = (world_from_body(t) · body_from_base)⁻¹`.
    RigidBody {
        /// The body's name in the motion-capture data.
        name: String,
        /// The arm's base frame in the body's frame (`rotation`, `translation`; identity
        /// by default).
        body_from_base: Pose,
    },
    /// To be fitted from a rest recording of the straight arm (`source = "rest"`) by
    /// [`MarkerMap::calibrate`], which turns it into [`Registration::Given`].
    Rest,
}

/// One marker of the map.
#[derive(Clone, Debug, PartialEq)]
pub struct MapMarker {
    /// Its name in the motion-capture data: the Vicon segment or labelled trajectory, the
    /// OptiTrack rigid body, the `marker` column of a plain CSV, or a name of your choice
    /// for a ring fitted from [`points`](Self::points).
    pub name: String,
    /// Arc length `s_m` along the arm \[m\].
    pub arc_length: f64,
    /// The arm's material frame at `s_m` in the ring's body frame (identity until
    /// calibrated).
    pub body_from_material: Pose,
    /// Labelled points whose rigid fit gives the ring's pose (empty for a tracked body).
    pub points: Vec<String>,
    /// The points in the ring's body frame, in the order of [`points`](Self::points)
    /// (empty until taken from a rest frame).
    pub template: Vec<Vec3>,
}

/// Where a calibration came from, and how well it fitted (`[calibration]`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationInfo {
    /// The rest recording it was computed from.
    pub recording: String,
    /// Rest frames used (frames with every marker seen).
    pub frames: usize,
    /// Whether `base_from_world` was fitted too (the map said `source = "rest"`).
    pub fitted_world: bool,
    /// Root-mean-square spread of the per-frame position offsets about their mean \[m\]
    /// (noise and motion during the rest recording), over all markers.
    pub position_rms_m: f64,
    /// Root-mean-square spread of the per-frame rotation offsets \[rad\].
    pub angle_rms_rad: f64,
    /// The largest position offset: the distance from a ring's body origin to the
    /// centreline point it sits on \[m\].
    pub largest_offset_m: f64,
}

/// The marker map: marker names, arc lengths and calibration, and the registration of the
/// motion-capture world to the arm's base frame.
#[derive(Clone, Debug, PartialEq)]
pub struct MarkerMap {
    /// The arm it is for (a preset name or an arm file), when it says.
    pub arm: Option<String>,
    /// `base_from_world`.
    pub registration: Registration,
    /// The markers, from base to tip (the arm's marker order).
    pub markers: Vec<MapMarker>,
    /// Set by [`calibrate`](Self::calibrate).
    pub calibration: Option<CalibrationInfo>,
}

// ---- the TOML form ----

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MapFile {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    arm: Option<String>,
    world: WorldFile,
    #[serde(rename = "marker", default)]
    markers: Vec<MarkerFile>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    calibration: Option<CalibrationInfo>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct WorldFile {
    source: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    body: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rotation: Option<[[f64; 3]; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    quaternion: Option<[f64; 4]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    translation: Option<[f64; 3]>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MarkerFile {
    name: String,
    s: f64,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    points: Vec<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rotation: Option<[[f64; 3]; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    quaternion: Option<[f64; 4]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    translation: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    template: Vec<[f64; 3]>,
}

/// Orthonormality a rotation written in a map must have (rows of 9+ significant digits).
const MAP_ROTATION_TOLERANCE: f64 = 1e-6;

fn pose_of(
    path: &str,
    what: &str,
    rotation: Option<[[f64; 3]; 3]>,
    quaternion: Option<[f64; 4]>,
    translation: Option<[f64; 3]>,
) -> Result<Pose, IoError> {
    let invalid = |message: String| IoError::Invalid {
        path: path.to_string(),
        message: format!("{what}: {message}"),
    };
    let r = match (rotation, quaternion) {
        (Some(_), Some(_)) => {
            return Err(invalid(
                "give `rotation` or `quaternion`, not both".to_string(),
            ));
        }
        (Some(rows), None) => {
            let r = Mat3(rows);
            if !r.is_finite() {
                return Err(invalid("`rotation` holds NaN or infinity".into()));
            }
            let e = r.orthonormality_error();
            if e > MAP_ROTATION_TOLERANCE {
                return Err(invalid(format!(
                    "`rotation` (rows of R) is not a rotation (max |RᵀR − I|, |det R − 1| = {e:.1e}); write it with 9 or more significant digits, or give `quaternion = [qx, qy, qz, qw]`"
                )));
            }
            if e <= crate::tolerance::DIRECTOR_EXACT_TOLERANCE {
                r // as written (a calibrated map round-trips bit for bit)
            } else {
                crate::rigid::nearest_rotation(&r)
            }
        }
        (None, Some(q)) => {
            let n = q.iter().map(|c| c * c).sum::<f64>().sqrt();
            if !n.is_finite() || (n - 1.0).abs() > 1e-3 {
                return Err(invalid(format!(
                    "`quaternion` [qx, qy, qz, qw] must have unit length (it has {n:.6})"
                )));
            }
            rotation_of_quaternion(q)
        }
        (None, None) => Mat3::IDENTITY,
    };
    let t = translation.unwrap_or([0.0; 3]);
    if t.iter().any(|v| !v.is_finite()) {
        return Err(invalid("`translation` holds NaN or infinity".into()));
    }
    Ok(Pose {
        lab_from_material: r,
        position: Vec3(t),
    })
}

fn rows(p: &Pose) -> Option<[[f64; 3]; 3]> {
    (p.lab_from_material != Mat3::IDENTITY).then_some(p.lab_from_material.0)
}

fn translation(p: &Pose) -> Option<[f64; 3]> {
    (p.position != Vec3::ZERO).then_some(p.position.0)
}

impl MarkerMap {
    /// The map of `arm`'s markers under `names`, registered as given by `base_from_world`,
    /// uncalibrated (every `body_from_material` the identity).
    ///
    /// # Panics
    /// If `names` has not one name per marker of `arm`.
    #[must_use]
    pub fn for_arm(arm: &Arm, names: &[String], base_from_world: Pose) -> MarkerMap {
        assert_eq!(names.len(), arm.marker_count(), "one name per marker");
        MarkerMap {
            arm: Some(arm.name().to_string()),
            registration: Registration::Given { base_from_world },
            markers: arm
                .marker_arc_lengths()
                .iter()
                .zip(names)
                .map(|(s, n)| MapMarker {
                    name: n.clone(),
                    arc_length: *s,
                    body_from_material: Pose::IDENTITY,
                    points: Vec::new(),
                    template: Vec::new(),
                })
                .collect(),
            calibration: None,
        }
    }

    /// Default marker names, `marker1` … `markerM` (base to tip).
    #[must_use]
    pub fn default_names(markers: usize) -> Vec<String> {
        (1..=markers).map(|i| format!("marker{i}")).collect()
    }

    /// Parses a map from TOML; `path` names it in messages.
    ///
    /// # Errors
    /// [`IoError::Invalid`] naming the key and the fix.
    pub fn from_toml_str(text: &str, path: &str) -> Result<MarkerMap, IoError> {
        let invalid = |message: String| IoError::Invalid {
            path: path.to_string(),
            message,
        };
        let file: MapFile = toml::from_str(text).map_err(|e| {
            invalid(format!(
                "not a marker map: {}(the schema is in docs/markers.md)",
                e.message().trim_end().to_string() + " "
            ))
        })?;
        let w = file.world;
        let registration = match w.source.as_str() {
            "given" => {
                if w.body.is_some() {
                    return Err(invalid(
                        "[world]: `body` belongs to source = \"rigid-body\"".into(),
                    ));
                }
                Registration::Given {
                    base_from_world: pose_of(
                        path,
                        "[world]",
                        w.rotation,
                        w.quaternion,
                        w.translation,
                    )?,
                }
            }
            "rigid-body" => {
                let Some(name) = w.body else {
                    return Err(invalid(
                        "[world]: source = \"rigid-body\" needs `body`, the name of the tracked base body".into(),
                    ));
                };
                Registration::RigidBody {
                    name,
                    body_from_base: pose_of(
                        path,
                        "[world]",
                        w.rotation,
                        w.quaternion,
                        w.translation,
                    )?,
                }
            }
            "rest" => {
                if w.body.is_some()
                    || w.rotation.is_some()
                    || w.quaternion.is_some()
                    || w.translation.is_some()
                {
                    return Err(invalid(
                        "[world]: source = \"rest\" takes no transform (`fastrod calibrate` fits it)".into(),
                    ));
                }
                Registration::Rest
            }
            other => {
                return Err(invalid(format!(
                    "[world]: unknown source `{other}`: use \"given\", \"rigid-body\" or \"rest\""
                )));
            }
        };
        if file.markers.is_empty() {
            return Err(invalid(
                "no [[marker]]: list the arm's markers from base to tip (name, s)".into(),
            ));
        }
        let mut markers = Vec::with_capacity(file.markers.len());
        for (i, m) in file.markers.into_iter().enumerate() {
            let what = format!("[[marker]] {} (`{}`)", i + 1, m.name);
            if m.name.trim().is_empty() {
                return Err(invalid(format!("{what}: `name` is empty")));
            }
            if !(m.s.is_finite() && m.s > 0.0) {
                return Err(invalid(format!(
                    "{what}: `s` = {} m: an arc length must be positive",
                    m.s
                )));
            }
            if i > 0 && m.s <= markers.last().map_or(0.0, |p: &MapMarker| p.arc_length) {
                return Err(invalid(format!(
                    "{what}: `s` = {} m: markers go from base to tip with increasing s",
                    m.s
                )));
            }
            if !m.points.is_empty() && m.points.len() < 3 {
                return Err(invalid(format!(
                    "{what}: a ring fitted from labelled points needs 3 or more `points` (it has {})",
                    m.points.len()
                )));
            }
            if !m.template.is_empty() {
                if m.template.len() != m.points.len() {
                    return Err(invalid(format!(
                        "{what}: `template` has {} points but `points` {}",
                        m.template.len(),
                        m.points.len()
                    )));
                }
                let t: Vec<Vec3> = m.template.iter().map(|p| Vec3(*p)).collect();
                if t.iter().any(|p| !p.is_finite()) || !spans_a_plane(&t) {
                    return Err(invalid(format!(
                        "{what}: `template` must be finite points that do not lie on a line"
                    )));
                }
            }
            markers.push(MapMarker {
                body_from_material: pose_of(path, &what, m.rotation, m.quaternion, m.translation)?,
                name: m.name,
                arc_length: m.s,
                points: m.points,
                template: m.template.into_iter().map(Vec3).collect(),
            });
        }
        for (i, m) in markers.iter().enumerate() {
            if let Some(j) = markers[..i].iter().position(|o| o.name == m.name) {
                return Err(invalid(format!(
                    "markers {} and {} are both named `{}`: names must be unique",
                    j + 1,
                    i + 1,
                    m.name
                )));
            }
        }
        Ok(MarkerMap {
            arm: file.arm,
            registration,
            markers,
            calibration: file.calibration,
        })
    }

    /// Reads a map file.
    ///
    /// # Errors
    /// [`IoError::Io`] or, as [`from_toml_str`](Self::from_toml_str), [`IoError::Invalid`].
    pub fn read(path: &Path) -> Result<MarkerMap, IoError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| IoError::Io {
            path: p.clone(),
            source,
        })?;
        MarkerMap::from_toml_str(&text, &p)
    }

    /// The TOML form (rotations as the rows of `R`; round-trips exactly).
    #[must_use]
    pub fn to_toml_string(&self) -> String {
        let world = match &self.registration {
            Registration::Given { base_from_world } => WorldFile {
                source: "given".into(),
                body: None,
                rotation: rows(base_from_world),
                quaternion: None,
                translation: translation(base_from_world),
            },
            Registration::RigidBody {
                name,
                body_from_base,
            } => WorldFile {
                source: "rigid-body".into(),
                body: Some(name.clone()),
                rotation: rows(body_from_base),
                quaternion: None,
                translation: translation(body_from_base),
            },
            Registration::Rest => WorldFile {
                source: "rest".into(),
                body: None,
                rotation: None,
                quaternion: None,
                translation: None,
            },
        };
        let file = MapFile {
            arm: self.arm.clone(),
            world,
            markers: self
                .markers
                .iter()
                .map(|m| MarkerFile {
                    name: m.name.clone(),
                    s: m.arc_length,
                    points: m.points.clone(),
                    rotation: rows(&m.body_from_material),
                    quaternion: None,
                    translation: translation(&m.body_from_material),
                    template: m.template.iter().map(|p| p.0).collect(),
                })
                .collect(),
            calibration: self.calibration.clone(),
        };
        let body = toml::to_string(&file).expect("a marker map serialises");
        format!(
            "# fastrod marker map (schema: docs/markers.md)\n# x_base = base_from_world · world_from_body · body_from_material\n{body}"
        )
    }

    /// Writes the map (atomically).
    ///
    /// # Errors
    /// [`IoError::Io`].
    pub fn write(&self, path: &Path) -> Result<(), IoError> {
        crate::atomic::write_bytes(path, self.to_toml_string().as_bytes())
    }

    /// Number of markers.
    #[must_use]
    pub fn len(&self) -> usize {
        self.markers.len()
    }

    /// Whether the map has no markers.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.markers.is_empty()
    }

    /// The markers' arc lengths.
    #[must_use]
    pub fn arc_lengths(&self) -> Vec<f64> {
        self.markers.iter().map(|m| m.arc_length).collect()
    }

    /// The markers' names.
    #[must_use]
    pub fn names(&self) -> Vec<String> {
        self.markers.iter().map(|m| m.name.clone()).collect()
    }

    /// The index of the marker called `name`.
    #[must_use]
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.markers.iter().position(|m| m.name == name)
    }

    /// Whether the registration is usable as it stands (not `source = "rest"` awaiting
    /// [`calibrate`](Self::calibrate)).
    #[must_use]
    pub fn is_registered(&self) -> bool {
        !matches!(self.registration, Registration::Rest)
    }

    /// Checks the map against `arm`: one map marker per arm marker, at the same arc
    /// lengths (to the tolerance of [`Precision::F64`]).
    ///
    /// # Errors
    /// [`IoError::ArmMismatch`] saying which marker differs.
    pub fn check_for(&self, arm: &Arm, path: &str) -> Result<(), IoError> {
        crate::tolerance::check_marker_layout(arm, &self.arc_lengths(), Precision::F64).map_err(
            |difference| IoError::ArmMismatch {
                path: path.to_string(),
                arm: arm.name().to_string(),
                difference: format!("the map: {difference}"),
            },
        )
    }

    /// `base_from_world` of a frame: the given one, or from the base body's pose
    /// (`None` when the base body is not seen in the frame).
    ///
    /// # Panics
    /// For [`Registration::Rest`] (check [`is_registered`](Self::is_registered) first).
    #[must_use]
    pub fn base_from_world(&self, world_from_base_body: Option<&Pose>) -> Option<Pose> {
        match &self.registration {
            Registration::Given { base_from_world } => Some(*base_from_world),
            Registration::RigidBody { body_from_base, .. } => {
                world_from_base_body.map(|b| b.compose(body_from_base).inverse())
            }
            Registration::Rest => panic!("the map's registration is not calibrated yet"),
        }
    }

    /// Registers one frame of body poses in the motion-capture world (`world`: positions
    /// in m, `lab_from_material` = `world_from_body`, `valid` as seen) into marker poses of
    /// the arm's material frame in its base frame (`out`, of the same length). Without a
    /// base pose where the map needs one, every marker of `out` is invalid.
    /// Does not allocate.
    ///
    /// # Panics
    /// If the frames do not have one entry per map marker, or for
    /// [`Registration::Rest`].
    pub fn register_into(
        &self,
        world: &MarkerFrame,
        world_from_base_body: Option<&Pose>,
        out: &mut MarkerFrame,
    ) {
        let m = self.markers.len();
        assert!(
            world.len() == m && out.len() == m,
            "one pose per map marker"
        );
        let Some(base_from_world) = self.base_from_world(world_from_base_body) else {
            out.valid.iter_mut().for_each(|v| *v = false);
            return;
        };
        for (i, marker) in self.markers.iter().enumerate() {
            let body = Pose {
                lab_from_material: world.lab_from_material[i],
                position: world.position[i],
            };
            let pose = base_from_world
                .compose(&body)
                .compose(&marker.body_from_material);
            out.position[i] = pose.position;
            out.lab_from_material[i] = pose.lab_from_material;
            out.valid[i] = world.valid[i];
        }
    }

    /// Calibrates the map from frames of the arm at rest (straight, at its rest strain):
    /// fits `base_from_world` when the map says `source = "rest"`, then each marker's
    /// `body_from_material` so that the rest frames register onto the rest posture of
    /// `arm`. `world` holds body poses in the motion-capture world (m), `base_bodies` the
    /// base body's pose per frame for `source = "rigid-body"`. Only frames with every
    /// marker (and the base body) seen are used.
    ///
    /// `base_from_world` from rest is the rigid motion that brings the mean registered
    /// marker poses (with the map's current offsets, identity when uncalibrated) onto the
    /// rest poses: positions fix the arm's axis and the base point, the markers' rotations
    /// (weighted 1e-6 below positions) the roll about the axis, which positions of a
    /// straight arm cannot see. Each offset then absorbs what is left of its marker.
    ///
    /// # Errors
    /// [`IoError::Invalid`] when no frame is usable or the map does not fit `arm`.
    pub fn calibrate(
        &self,
        arm: &Arm,
        world: &[MarkerFrame],
        base_bodies: Option<&[Option<Pose>]>,
        source: &str,
    ) -> Result<MarkerMap, IoError> {
        self.check_for(arm, source)?;
        let m = self.markers.len();
        let invalid = |message: String| IoError::Invalid {
            path: source.to_string(),
            message,
        };
        let needs_base = matches!(self.registration, Registration::RigidBody { .. });
        if needs_base && base_bodies.is_none() {
            return Err(invalid(
                "the map reads the base from a rigid body, but the recording has no base body poses".into(),
            ));
        }
        let usable: Vec<usize> = (0..world.len())
            .filter(|&t| {
                world[t].len() == m
                    && world[t].valid.iter().all(|v| *v)
                    && (!needs_base || base_bodies.is_some_and(|b| b[t].is_some()))
            })
            .collect();
        if usable.is_empty() {
            return Err(invalid(format!(
                "none of its {} frames sees every marker{}: calibration needs rest frames with all markers visible",
                world.len(),
                if needs_base { " and the base body" } else { "" }
            )));
        }
        let rest = MarkerFrame::exact(arm, arm.rest_strain());
        let rest_pose = |i: usize| Pose {
            lab_from_material: rest.lab_from_material[i],
            position: rest.position[i],
        };
        let body = |t: usize, i: usize| Pose {
            lab_from_material: world[t].lab_from_material[i],
            position: world[t].position[i],
        };
        let mut out = self.clone();
        let mut fitted_world = false;
        if let Registration::Rest = self.registration {
            // mean material-frame pose of each marker in the world, with current offsets
            let k = usable.len() as f64;
            let mut p = vec![Vec3::ZERO; m];
            let mut a = vec![Mat3::ZERO; m];
            for &t in &usable {
                for i in 0..m {
                    let w = body(t, i).compose(&self.markers[i].body_from_material);
                    p[i] += w.position * (1.0 / k);
                    a[i] += w.lab_from_material;
                }
            }
            let a: Vec<Mat3> = a.iter().map(crate::rigid::nearest_rotation).collect();
            let y: Vec<Vec3> = (0..m).map(|i| rest_pose(i).position).collect();
            let (pc, yc) = (centroid(&p), centroid(&y));
            let l2 = arm.length() * arm.length();
            let mut h = Mat3::ZERO;
            for i in 0..m {
                h += (y[i] - yc).outer(p[i] - pc) * (1.0 / l2);
                h += (rest_pose(i).lab_from_material * a[i].transpose()) * 1e-6;
            }
            let r = rotation_maximizing(&h);
            out.registration = Registration::Given {
                base_from_world: Pose {
                    lab_from_material: r,
                    position: yc - r * pc,
                },
            };
            fitted_world = true;
        }
        let mut spread_p = 0.0;
        let mut spread_a = 0.0;
        let mut largest = 0.0_f64;
        for i in 0..m {
            let target = rest_pose(i);
            let offsets: Vec<Pose> = usable
                .iter()
                .map(|&t| {
                    let bw = out
                        .base_from_world(base_bodies.and_then(|b| b[t].as_ref()))
                        .expect("usable frames see the base body");
                    bw.compose(&body(t, i)).inverse().compose(&target)
                })
                .collect();
            let k = offsets.len() as f64;
            let mean_p = offsets
                .iter()
                .fold(Vec3::ZERO, |acc, o| acc + o.position * (1.0 / k));
            let rotations: Vec<Mat3> = offsets.iter().map(|o| o.lab_from_material).collect();
            let mean_r = mean_rotation(&rotations);
            for o in &offsets {
                spread_p += (o.position - mean_p).norm_squared();
                spread_a += fastrod_core::so3::distance(&o.lab_from_material, &mean_r).powi(2);
            }
            largest = largest.max(mean_p.norm());
            out.markers[i].body_from_material = Pose {
                lab_from_material: mean_r,
                position: mean_p,
            };
        }
        let n = (usable.len() * m) as f64;
        out.calibration = Some(CalibrationInfo {
            recording: source.to_string(),
            frames: usable.len(),
            fitted_world,
            position_rms_m: (spread_p / n).sqrt(),
            angle_rms_rad: (spread_a / n).sqrt(),
            largest_offset_m: largest,
        });
        if out.arm.is_none() {
            out.arm = Some(arm.name().to_string());
        }
        Ok(out)
    }
}

fn centroid(p: &[Vec3]) -> Vec3 {
    let k = p.len() as f64;
    p.iter().fold(Vec3::ZERO, |acc, v| acc + *v * (1.0 / k))
}
