//! What a view shows: layers of arms and markers over one shared timeline, read from
//! fastrod's files (docs/conventions.md §6) and checked against each other.

use std::fs::File;
use std::path::Path;

use fastrod_core::kinematics::marker_poses_into;
use fastrod_core::{Arm, MarkerFrame, Pose, Posture, Strain, Vec3};
use fastrod_io::{MarkerRecording, Reconstruction, StrainDataset};

use crate::ViewError;

/// The three kinds of files a view shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FileKind {
    /// A strain dataset (`simulate`'s output): postures and strains.
    Dataset,
    /// A marker recording (`reconstruct`'s input), with ground truth when simulated.
    Recording,
    /// A reconstruction (`reconstruct`'s output).
    Reconstruction,
}

impl FileKind {
    /// The kind of an archive holding the arrays `names` (without `.npy`): a recording has
    /// `marker_position`, a reconstruction `position` with `coefficients` or `J`, a dataset
    /// `kappa` and `nu`.
    #[must_use]
    pub fn of_arrays<S: AsRef<str>>(names: &[S]) -> Option<FileKind> {
        let has = |n: &str| names.iter().any(|s| s.as_ref() == n);
        if has("marker_position") {
            Some(FileKind::Recording)
        } else if has("position") && (has("coefficients") || has("J")) {
            Some(FileKind::Reconstruction)
        } else if has("kappa") && has("nu") {
            Some(FileKind::Dataset)
        } else {
            None
        }
    }

    /// The kind of the `.npz` file at `path`, from its member names alone (the arrays are
    /// not read).
    ///
    /// # Errors
    /// [`ViewError::NotNpz`], [`ViewError::UnknownKind`], or [`ViewError::Io`] when the file
    /// cannot be opened.
    pub fn of_file(path: &Path) -> Result<FileKind, ViewError> {
        let p = path.display().to_string();
        let file = File::open(path).map_err(|source| fastrod_io::IoError::Io {
            path: p.clone(),
            source,
        })?;
        let zip = zip::ZipArchive::new(file).map_err(|e| ViewError::NotNpz {
            path: p.clone(),
            reason: e.to_string(),
        })?;
        let mut names: Vec<String> = zip
            .file_names()
            .map(|n| n.trim_end_matches(".npy").to_string())
            .collect();
        names.sort_unstable();
        FileKind::of_arrays(&names).ok_or_else(|| ViewError::UnknownKind {
            path: p,
            arrays: if names.is_empty() {
                "no arrays".into()
            } else {
                names
                    .iter()
                    .map(|n| format!("`{n}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            },
        })
    }
}

/// A file read for viewing.
#[derive(Clone, Debug)]
pub enum ViewInput {
    /// A strain dataset.
    Dataset(StrainDataset),
    /// A marker recording.
    Recording(MarkerRecording),
    /// A reconstruction.
    Reconstruction(Reconstruction),
}

impl ViewInput {
    /// Reads the file at `path`, whatever its kind ([`FileKind::of_file`]). `arm` is the arm
    /// of a dataset that stores strains only (checked against an embedded one).
    ///
    /// # Errors
    /// [`ViewError`] naming the file: not a `.npz`, an unknown kind, or a schema violation.
    pub fn read(path: &Path, arm: Option<&Arm>) -> Result<ViewInput, ViewError> {
        Ok(match FileKind::of_file(path)? {
            FileKind::Dataset => ViewInput::Dataset(StrainDataset::read_npz(path, arm)?),
            FileKind::Recording => ViewInput::Recording(MarkerRecording::read_npz(path)?),
            FileKind::Reconstruction => ViewInput::Reconstruction(Reconstruction::read_npz(path)?),
        })
    }

    /// The arm the file embeds, if any.
    #[must_use]
    pub fn arm(&self) -> Option<&Arm> {
        match self {
            ViewInput::Dataset(d) => Some(&d.arm),
            ViewInput::Recording(r) => r.arm.as_ref(),
            ViewInput::Reconstruction(r) => Some(&r.arm),
        }
    }
}

/// What a layer is, which decides how it is drawn and compared.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayerRole {
    /// A reconstructed arm (solid tube in its colour; its strains and errors are plotted).
    Estimate,
    /// The ground truth of a simulated recording (translucent tube; the reference).
    Truth,
    /// The postures of a strain dataset (the reference when estimates are shown with it).
    Simulated,
    /// Measured marker poses.
    Markers,
}

impl LayerRole {
    /// `estimate`, `truth`, `simulated`, `markers` (the page's names).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            LayerRole::Estimate => "estimate",
            LayerRole::Truth => "truth",
            LayerRole::Simulated => "simulated",
            LayerRole::Markers => "markers",
        }
    }
}

/// An arm over time: one posture and its strains per frame.
#[derive(Clone, Debug)]
pub struct ArmTrack {
    /// The arm (grid, radius, marker layout).
    pub arm: Arm,
    /// Postures per frame.
    pub postures: Vec<Posture>,
    /// Strains per frame.
    pub strains: Vec<Strain>,
}

impl ArmTrack {
    /// The model poses of the arm's markers at frame `t`.
    #[must_use]
    pub fn marker_poses(&self, t: usize) -> Vec<Pose> {
        let mut out = vec![Pose::IDENTITY; self.arm.marker_count()];
        marker_poses_into(&self.arm, &self.strains[t], &self.postures[t], &mut out);
        out
    }
}

/// Measured markers over time.
#[derive(Clone, Debug)]
pub struct MarkerTrack {
    /// Marker arc lengths `s_m` \[m\].
    pub marker_s: Vec<f64>,
    /// Marker poses per frame (occluded markers are flagged invalid).
    pub frames: Vec<MarkerFrame>,
}

/// One toggled layer of a view.
#[derive(Clone, Debug)]
pub struct Layer {
    /// Legend entry.
    pub name: String,
    /// The file it came from.
    pub file: String,
    /// What it is.
    pub role: LayerRole,
    /// The arm, for all roles but [`LayerRole::Markers`].
    pub arm: Option<ArmTrack>,
    /// The measured markers, for [`LayerRole::Markers`].
    pub markers: Option<MarkerTrack>,
    /// The marker error `e_t = Φ/N_m` per frame, for estimates.
    pub error: Option<Vec<f64>>,
    /// Frames the solver could not reconstruct as asked (drawn, but left out of errors).
    pub flagged: Vec<bool>,
}

/// Per-frame distance of a centreline to the reference one.
#[derive(Clone, Debug, PartialEq)]
pub struct CentrelineError {
    /// `mean_j |x_j − x̂_j|` per frame \[m\] (NaN on flagged frames).
    pub mean: Vec<f64>,
    /// `|x_n − x̂_n|` per frame \[m\].
    pub tip: Vec<f64>,
}

/// Layers over one timeline: what [`write_html`](crate::write_html) and
/// [`write_snapshot`](crate::write_snapshot) draw.
///
/// Layers are added file by file; each addition is checked against the layers already
/// there (same number of frames, same times, the same arm where they are compared).
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// Title of the page and the figures.
    pub title: String,
    time: Vec<f64>,
    layers: Vec<Layer>,
    default_arm: Option<Arm>,
    up: Option<usize>,
}

/// Two frame times are the same when within this much of each other (relative to 1 s).
const TIME_TOLERANCE: f64 = 1e-9;

fn check_finite(path: &str, what: &str, postures: &[Posture]) -> Result<(), ViewError> {
    let bad = postures.iter().position(|p| {
        !p.position.iter().all(|x| x.is_finite())
            || !p.lab_from_material.iter().all(|r| r.is_finite())
    });
    match bad {
        Some(frame) => Err(ViewError::NonFinite {
            path: path.into(),
            what: what.into(),
            frame,
        }),
        None => Ok(()),
    }
}

impl Scene {
    /// An empty scene titled `title`.
    #[must_use]
    pub fn new(title: impl Into<String>) -> Scene {
        Scene {
            title: title.into(),
            ..Scene::default()
        }
    }

    /// The axis drawn upwards (0, 1, 2 for x, y, z; the floor grid lies across it, below
    /// everything). (default: z)
    ///
    /// # Panics
    /// If `axis > 2`.
    pub fn set_up_axis(&mut self, axis: usize) {
        assert!(axis < 3, "an axis is 0, 1 or 2");
        self.up = Some(axis);
    }

    /// The axis drawn upwards (see [`set_up_axis`](Self::set_up_axis)).
    #[must_use]
    pub fn up_axis(&self) -> usize {
        self.up.unwrap_or(2)
    }

    /// The arm of a recording that embeds none (for its ground truth).
    pub fn set_default_arm(&mut self, arm: Option<Arm>) {
        self.default_arm = arm;
    }

    /// Frame times \[s\].
    #[must_use]
    pub fn time(&self) -> &[f64] {
        &self.time
    }

    /// Number of frames.
    #[must_use]
    pub fn frames(&self) -> usize {
        self.time.len()
    }

    /// The layers, in legend order.
    #[must_use]
    pub fn layers(&self) -> &[Layer] {
        &self.layers
    }

    /// The layer estimates are compared with: the first ground truth, else the first
    /// dataset when the scene has estimates.
    #[must_use]
    pub fn reference(&self) -> Option<usize> {
        if let Some(i) = self.layers.iter().position(|l| l.role == LayerRole::Truth) {
            return Some(i);
        }
        if self.layers.iter().any(|l| l.role == LayerRole::Estimate) {
            return self
                .layers
                .iter()
                .position(|l| l.role == LayerRole::Simulated);
        }
        None
    }

    /// A file read by [`ViewInput::read`], under the legend name of its file name.
    ///
    /// # Errors
    /// As [`add_dataset`](Self::add_dataset), [`add_recording`](Self::add_recording),
    /// [`add_reconstruction`](Self::add_reconstruction).
    pub fn add(&mut self, file: &str, input: ViewInput) -> Result<(), ViewError> {
        match input {
            ViewInput::Dataset(d) => self.add_dataset(file, d),
            ViewInput::Recording(r) => self.add_recording(file, r),
            ViewInput::Reconstruction(r) => self.add_reconstruction(file, r),
        }
    }

    /// Reads and adds the file at `path` ([`ViewInput::read`]).
    ///
    /// # Errors
    /// As [`ViewInput::read`] and [`add`](Self::add).
    pub fn add_file(&mut self, path: &Path, arm: Option<&Arm>) -> Result<(), ViewError> {
        let input = ViewInput::read(path, arm)?;
        self.add(&path.display().to_string(), input)
    }

    /// A strain dataset: one layer of its postures.
    ///
    /// # Errors
    /// [`ViewError`] when it has no frames or does not fit the layers already added.
    pub fn add_dataset(&mut self, file: &str, dataset: StrainDataset) -> Result<(), ViewError> {
        let time: Vec<f64> = dataset.frames.iter().map(|f| f.time).collect();
        self.check_time(file, &time)?;
        let (postures, strains) = dataset
            .frames
            .into_iter()
            .map(|f| (f.posture, f.strain))
            .unzip();
        let track = ArmTrack {
            arm: dataset.arm,
            postures,
            strains,
        };
        check_finite(file, "`position`/`director`", &track.postures)?;
        let layer = Layer {
            name: format!("{} (simulated)", file_name(file)),
            file: file.into(),
            role: LayerRole::Simulated,
            flagged: vec![false; time.len()],
            arm: Some(track),
            markers: None,
            error: None,
        };
        self.push(time, vec![layer])
    }

    /// A marker recording: a layer of its markers, and one of its ground truth if it has
    /// one (drawn on its embedded arm, else on the [default arm](Self::set_default_arm)).
    ///
    /// # Errors
    /// [`ViewError`] when it has no frames, has ground truth but no arm, or does not fit
    /// the layers already added (frames, times, marker layout).
    pub fn add_recording(
        &mut self,
        file: &str,
        recording: MarkerRecording,
    ) -> Result<(), ViewError> {
        self.check_time(file, &recording.time)?;
        let time = recording.time;
        let mut layers = vec![Layer {
            name: format!("{} (markers)", file_name(file)),
            file: file.into(),
            role: LayerRole::Markers,
            arm: None,
            markers: Some(MarkerTrack {
                marker_s: recording.marker_s,
                frames: recording.frames,
            }),
            error: None,
            flagged: vec![false; time.len()],
        }];
        if let Some(truth) = recording.truth {
            let arm = recording
                .arm
                .or_else(|| self.default_arm.clone())
                .ok_or_else(|| ViewError::NoArm { path: file.into() })?;
            let (postures, strains): (Vec<Posture>, Vec<Strain>) =
                truth.into_iter().map(|g| (g.posture, g.strain)).unzip();
            if postures[0].elements() != arm.elements() {
                return Err(ViewError::ArmMismatch {
                    path: file.into(),
                    other: format!("the arm `{}`", arm.name()),
                    difference: format!(
                        "the ground truth has {} elements, the arm {}",
                        postures[0].elements(),
                        arm.elements()
                    ),
                });
            }
            check_finite(file, "the ground truth", &postures)?;
            layers.push(Layer {
                name: format!("{} (truth)", file_name(file)),
                file: file.into(),
                role: LayerRole::Truth,
                arm: Some(ArmTrack {
                    arm,
                    postures,
                    strains,
                }),
                markers: None,
                error: None,
                flagged: vec![false; time.len()],
            });
        }
        self.push(time, layers)
    }

    /// A reconstruction: one layer of its arm, with its marker error `e_t`.
    ///
    /// # Errors
    /// [`ViewError`] when it has no frames or does not fit the layers already added.
    pub fn add_reconstruction(
        &mut self,
        file: &str,
        reconstruction: Reconstruction,
    ) -> Result<(), ViewError> {
        self.check_time(file, &reconstruction.time)?;
        let solver = if reconstruction.solver.is_empty() {
            String::new()
        } else {
            format!(" ({})", reconstruction.solver)
        };
        let error = reconstruction.frames.iter().map(|f| f.error).collect();
        let flagged = reconstruction.frames.iter().map(|f| f.flagged).collect();
        let (postures, strains) = reconstruction
            .frames
            .into_iter()
            .map(|f| (f.posture, f.strain))
            .unzip();
        let track = ArmTrack {
            arm: reconstruction.arm,
            postures,
            strains,
        };
        check_finite(file, "`position`/`director`", &track.postures)?;
        let layer = Layer {
            name: format!("{}{solver}", file_name(file)),
            file: file.into(),
            role: LayerRole::Estimate,
            arm: Some(track),
            markers: None,
            error: Some(error),
            flagged,
        };
        self.push(reconstruction.time, vec![layer])
    }

    fn check_time(&self, file: &str, time: &[f64]) -> Result<(), ViewError> {
        if time.is_empty() {
            return Err(ViewError::Empty { path: file.into() });
        }
        let Some(first) = self.layers.first() else {
            return Ok(());
        };
        if time.len() != self.time.len() {
            return Err(ViewError::FrameCount {
                path: file.into(),
                frames: time.len(),
                other: first.file.clone(),
                other_frames: self.time.len(),
            });
        }
        if let Some(frame) = (0..time.len()).find(|&i| {
            (time[i] - self.time[i]).abs() > TIME_TOLERANCE * self.time[i].abs().max(1.0)
        }) {
            return Err(ViewError::TimeMismatch {
                path: file.into(),
                other: first.file.clone(),
                frame,
                time: time[frame],
                other_time: self.time[frame],
            });
        }
        Ok(())
    }

    /// Adds checked layers: marker layouts must match the arms of the estimates, and
    /// estimates must have the reference's grid (their centreline errors compare nodes).
    fn push(&mut self, time: Vec<f64>, layers: Vec<Layer>) -> Result<(), ViewError> {
        for new in &layers {
            for old in &self.layers {
                check_pair(new, old)?;
                check_pair(old, new)?;
            }
        }
        if self.layers.is_empty() {
            self.time = time;
        }
        self.layers.extend(layers);
        Ok(())
    }

    /// The centreline error of layer `index` against the [reference](Self::reference),
    /// when the layer is an estimate and the scene has a reference.
    #[must_use]
    pub fn centreline_error(&self, index: usize) -> Option<CentrelineError> {
        let layer = self.layers.get(index)?;
        if layer.role != LayerRole::Estimate {
            return None;
        }
        let est = layer.arm.as_ref()?;
        let reference = self.layers[self.reference()?].arm.as_ref()?;
        let (mut mean, mut tip) = (Vec::new(), Vec::new());
        for (t, (a, b)) in est.postures.iter().zip(&reference.postures).enumerate() {
            if layer.flagged[t] {
                mean.push(f64::NAN);
                tip.push(f64::NAN);
                continue;
            }
            let d: Vec<f64> = a
                .position
                .iter()
                .zip(&b.position)
                .map(|(x, y)| (*x - *y).norm())
                .collect();
            mean.push(d.iter().sum::<f64>() / d.len() as f64);
            tip.push(d.last().copied().unwrap_or(f64::NAN));
        }
        Some(CentrelineError { mean, tip })
    }

    /// Checks that `frames` are frame indices of this scene.
    ///
    /// # Errors
    /// [`ViewError::FrameOutOfRange`] for the first one that is not,
    /// [`ViewError::NoLayers`] for an empty scene.
    pub fn check_frames(&self, frames: &[usize]) -> Result<(), ViewError> {
        if self.layers.is_empty() {
            return Err(ViewError::NoLayers);
        }
        match frames.iter().find(|&&f| f >= self.frames()) {
            Some(&frame) => Err(ViewError::FrameOutOfRange {
                frame,
                frames: self.frames(),
            }),
            None => Ok(()),
        }
    }

    /// Lower and upper corners of everything drawn over all frames \[m\]: node positions
    /// and valid marker positions.
    #[must_use]
    pub fn bounding_box(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut hi = -lo;
        let mut take = |p: Vec3| {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        };
        for l in &self.layers {
            if let Some(a) = &l.arm {
                a.postures
                    .iter()
                    .flat_map(|p| &p.position)
                    .for_each(|p| take(*p));
                take(a.arm.base().position);
            }
            if let Some(m) = &l.markers {
                for f in &m.frames {
                    for (p, v) in f.position.iter().zip(&f.valid) {
                        if *v && p.is_finite() {
                            take(*p);
                        }
                    }
                }
            }
        }
        if !lo[0].is_finite() {
            return (Vec3::ZERO, Vec3::ZERO);
        }
        (lo, hi)
    }

    /// A length scale of the scene \[m\]: the longest arm, else the bounding box diagonal.
    #[must_use]
    pub fn length_scale(&self) -> f64 {
        let arm = self
            .layers
            .iter()
            .filter_map(|l| l.arm.as_ref().map(|a| a.arm.length()))
            .fold(0.0, f64::max);
        if arm > 0.0 {
            return arm;
        }
        let (lo, hi) = self.bounding_box();
        (hi - lo).norm().max(1e-3)
    }

    /// The first arm of the scene, if any.
    #[must_use]
    pub fn first_arm(&self) -> Option<&Arm> {
        self.layers
            .iter()
            .find_map(|l| l.arm.as_ref().map(|a| &a.arm))
    }
}

/// `new` against `old`: a recording's markers must sit where an estimate's arm puts them;
/// an estimate must have the grid of the reference it is compared with.
fn check_pair(new: &Layer, old: &Layer) -> Result<(), ViewError> {
    let mismatch = |difference: String| ViewError::ArmMismatch {
        path: new.file.clone(),
        other: old.file.clone(),
        difference,
    };
    if let (Some(m), Some(a)) = (&new.markers, &old.arm)
        && old.role == LayerRole::Estimate
    {
        let ours = a.arm.marker_arc_lengths();
        if m.marker_s.len() != ours.len() {
            return Err(mismatch(format!(
                "{} markers in the recording, {} on the arm of the reconstruction",
                m.marker_s.len(),
                ours.len()
            )));
        }
        if let Some(i) = (0..ours.len()).find(|&i| (m.marker_s[i] - ours[i]).abs() > 1e-9) {
            return Err(mismatch(format!(
                "marker {i} sits at s = {} m in the recording but at s = {} m on the arm of the reconstruction",
                round6(m.marker_s[i]),
                round6(ours[i])
            )));
        }
    }
    if let (Some(a), Some(b)) = (&new.arm, &old.arm)
        && new.role == LayerRole::Estimate
        && old.role != LayerRole::Estimate
        && a.arm.elements() != b.arm.elements()
    {
        return Err(mismatch(format!(
            "the reconstruction has {} elements, the {} it is compared with {}",
            a.arm.elements(),
            old.role.name(),
            b.arm.elements()
        )));
    }
    Ok(())
}

/// The last component of a path, for legends.
fn file_name(file: &str) -> String {
    Path::new(file)
        .file_name()
        .map_or_else(|| file.to_string(), |n| n.to_string_lossy().into_owned())
}

/// `x` to 6 decimals, for messages (`0.096`, not `0.09599999999999999`).
fn round6(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}
