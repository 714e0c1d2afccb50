//! Motion-capture exports read into one [`Capture`]: named tracks of rigid-body poses and
//! of labelled points, in metres and seconds, with occlusions (blank fields, NaN, or the
//! format's own marks) as missing samples.
//!
//! One module per format:
//!
//! | format | module | what it holds |
//! |---|---|---|
//! | Vicon Nexus CSV | [`vicon`] | `Segments` (poses: `RX RY RZ` helical or Euler angles, `TX TY TZ`) and `Trajectories` (labelled points) |
//! | OptiTrack Motive CSV | [`motive`] | rigid bodies (quaternion `X Y Z W`, position) and markers (points) |
//! | C3D | [`c3d`] | labelled points (through the `c3dio` crate) |
//! | plain CSV | [`plain`] | `frame,time,marker,x,y,z[,qx,qy,qz,qw]`, one row per marker and frame |
//!
//! [`crate::MocapRecording::from_capture`] then turns a capture into the poses of a
//! [`MarkerMap`](crate::MarkerMap)'s markers, fitting rings from their points.

pub mod c3d;
pub mod motive;
pub mod plain;
pub mod vicon;

use std::path::Path;

use fastrod_core::{Pose, Vec3};

use crate::IoError;

/// The export formats `fastrod import` reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Vicon Nexus CSV export (`vicon-csv`).
    ViconCsv,
    /// OptiTrack Motive CSV export (`motive-csv`).
    MotiveCsv,
    /// C3D (`c3d`).
    C3d,
    /// Plain CSV `frame,time,marker,x,y,z,qx,qy,qz,qw` (`csv`).
    Csv,
}

impl Format {
    /// All formats, with their names.
    pub const ALL: [(Format, &'static str); 4] = [
        (Format::ViconCsv, "vicon-csv"),
        (Format::MotiveCsv, "motive-csv"),
        (Format::C3d, "c3d"),
        (Format::Csv, "csv"),
    ];

    /// The command-line name.
    #[must_use]
    pub fn name(self) -> &'static str {
        Format::ALL
            .iter()
            .find(|(f, _)| *f == self)
            .map(|(_, n)| *n)
            .expect("every format is listed")
    }
}

impl std::str::FromStr for Format {
    type Err = String;

    fn from_str(s: &str) -> Result<Format, String> {
        Format::ALL
            .iter()
            .find(|(_, n)| *n == s)
            .map(|(f, _)| *f)
            .ok_or_else(|| format!("unknown format `{s}`: use vicon-csv, motive-csv, c3d or csv"))
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A length unit of an export.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LengthUnit {
    /// Millimetres.
    Millimetre,
    /// Centimetres.
    Centimetre,
    /// Metres.
    Metre,
}

impl LengthUnit {
    /// Metres per unit.
    #[must_use]
    pub fn metres(self) -> f64 {
        match self {
            LengthUnit::Millimetre => 1e-3,
            LengthUnit::Centimetre => 1e-2,
            LengthUnit::Metre => 1.0,
        }
    }

    /// Reads a unit as exports spell it (`mm`, `millimeters`, `m`, `Meters`, …).
    #[must_use]
    pub fn parse(s: &str) -> Option<LengthUnit> {
        match s
            .trim()
            .trim_end_matches('\0')
            .to_ascii_lowercase()
            .as_str()
        {
            "mm" | "millimeter" | "millimeters" | "millimetre" | "millimetres" => {
                Some(LengthUnit::Millimetre)
            }
            "cm" | "centimeter" | "centimeters" | "centimetre" | "centimetres" => {
                Some(LengthUnit::Centimetre)
            }
            "m" | "meter" | "meters" | "metre" | "metres" => Some(LengthUnit::Metre),
            _ => None,
        }
    }
}

impl std::fmt::Display for LengthUnit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LengthUnit::Millimetre => "mm",
            LengthUnit::Centimetre => "cm",
            LengthUnit::Metre => "m",
        })
    }
}

impl std::str::FromStr for LengthUnit {
    type Err = String;

    fn from_str(s: &str) -> Result<LengthUnit, String> {
        LengthUnit::parse(s).ok_or_else(|| format!("unknown length unit `{s}`: use mm, cm or m"))
    }
}

/// The order of a quaternion's four numbers in a file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum QuaternionOrder {
    /// `qx, qy, qz, qw` (scalar last: ROS, Motive, Unity, scipy).
    #[default]
    Xyzw,
    /// `qw, qx, qy, qz` (scalar first: Eigen's constructor, many papers).
    Wxyz,
}

impl QuaternionOrder {
    /// `[x, y, z, w]` from four numbers in this order.
    #[must_use]
    pub fn to_xyzw(self, q: [f64; 4]) -> [f64; 4] {
        match self {
            QuaternionOrder::Xyzw => q,
            QuaternionOrder::Wxyz => [q[1], q[2], q[3], q[0]],
        }
    }
}

impl std::str::FromStr for QuaternionOrder {
    type Err = String;

    fn from_str(s: &str) -> Result<QuaternionOrder, String> {
        match s {
            "xyzw" => Ok(QuaternionOrder::Xyzw),
            "wxyz" => Ok(QuaternionOrder::Wxyz),
            _ => Err(format!(
                "unknown quaternion order `{s}`: use xyzw (scalar last) or wxyz (scalar first)"
            )),
        }
    }
}

/// How a Vicon export's `RX RY RZ` angles describe a rotation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ViconAngles {
    /// A rotation vector (axis × angle, Nexus's "helical" global angles).
    #[default]
    Helical,
    /// Euler angles about the fixed x, then y, then z axes: `R = Rz·Ry·Rx`.
    EulerXyz,
}

impl std::str::FromStr for ViconAngles {
    type Err = String;

    fn from_str(s: &str) -> Result<ViconAngles, String> {
        match s {
            "helical" => Ok(ViconAngles::Helical),
            "euler-xyz" => Ok(ViconAngles::EulerXyz),
            _ => Err(format!(
                "unknown rotation form `{s}`: use helical or euler-xyz"
            )),
        }
    }
}

/// Settings of the readers; the file's own statement wins where it makes one, except
/// where said.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ImportOptions {
    /// Length unit of positions when the file does not say (Motive and Vicon exports and
    /// C3D files do; plain CSV does not, default m). Given while the file says another
    /// unit, it is refused.
    pub units: Option<LengthUnit>,
    /// Order of the plain CSV's quaternion columns when they are named `q0..q3` or
    /// `q1..q4`; columns named `qx, qy, qz, qw` say it themselves.
    pub quaternion_order: Option<QuaternionOrder>,
    /// Frame rate \[Hz\] when the file does not give times (Vicon and C3D give a rate,
    /// Motive and plain CSV times).
    pub rate: Option<f64>,
    /// Vicon `RX RY RZ`: helical (default) or Euler XYZ.
    pub vicon_angles: ViconAngles,
}

/// A named track of samples, `None` where occluded.
#[derive(Clone, Debug, PartialEq)]
pub struct Track<T> {
    /// Its name in the file (`Subject:Segment` for Vicon).
    pub name: String,
    /// One sample per frame.
    pub samples: Vec<Option<T>>,
}

/// What an export holds, in metres and seconds.
#[derive(Clone, Debug, PartialEq)]
pub struct Capture {
    /// The file and its format, for messages.
    pub source: String,
    /// Frame times \[s\].
    pub time: Vec<f64>,
    /// The file's frame numbers.
    pub frame_number: Vec<i64>,
    /// Rigid-body (segment) poses, `world_from_body`.
    pub bodies: Vec<Track<Pose>>,
    /// Labelled points.
    pub points: Vec<Track<Vec3>>,
}

impl Capture {
    /// Number of frames.
    #[must_use]
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Whether it has no frames.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// The names of its bodies and points, for messages.
    #[must_use]
    pub fn names(&self) -> String {
        let b: Vec<&str> = self.bodies.iter().map(|t| t.name.as_str()).collect();
        let p: Vec<&str> = self.points.iter().map(|t| t.name.as_str()).collect();
        format!(
            "rigid bodies [{}], labelled points [{}]",
            b.join(", "),
            p.join(", ")
        )
    }
}

/// Reads an export.
///
/// # Errors
/// [`IoError`] naming the file, the line or field, and the fix.
pub fn read(path: &Path, format: Format, options: &ImportOptions) -> Result<Capture, IoError> {
    let capture = match format {
        Format::ViconCsv => vicon::read(path, options),
        Format::MotiveCsv => motive::read(path, options),
        Format::C3d => c3d::read(path, options),
        Format::Csv => plain::read(path, options),
    }?;
    if capture.is_empty() {
        return Err(IoError::Invalid {
            path: path.display().to_string(),
            message: format!("the {format} export holds no frames"),
        });
    }
    if let Some(i) = (1..capture.len()).find(|&i| capture.time[i] <= capture.time[i - 1]) {
        return Err(IoError::Invalid {
            path: path.display().to_string(),
            message: format!(
                "frame {} (time {} s) does not come after the frame before it ({} s): frames must be in order of time",
                capture.frame_number[i],
                capture.time[i],
                capture.time[i - 1]
            ),
        });
    }
    Ok(capture)
}

/// The unit in force: the file's, or the option's when the file says none.
pub(crate) fn resolve_units(
    path: &Path,
    file: Option<LengthUnit>,
    option: Option<LengthUnit>,
    default: Option<LengthUnit>,
) -> Result<LengthUnit, IoError> {
    match (file, option) {
        (Some(f), Some(o)) if f != o => Err(IoError::Invalid {
            path: path.display().to_string(),
            message: format!(
                "the file says its lengths are in {f} but --units says {o}; drop --units (the file's unit is used)"
            ),
        }),
        (Some(f), _) => Ok(f),
        (None, Some(o)) => Ok(o),
        (None, None) => default.ok_or_else(|| IoError::Invalid {
            path: path.display().to_string(),
            message: "the file does not say its length unit: pass --units mm or --units m".into(),
        }),
    }
}

/// The rate in force: the file's, or the option's when the file gives none.
pub(crate) fn resolve_rate(
    path: &Path,
    file: Option<f64>,
    option: Option<f64>,
) -> Result<f64, IoError> {
    let rate = file.filter(|r| *r > 0.0).or(option);
    match rate {
        Some(r) if r.is_finite() && r > 0.0 => Ok(r),
        Some(r) => Err(IoError::Invalid {
            path: path.display().to_string(),
            message: format!("frame rate {r} Hz: a rate must be positive"),
        }),
        None => Err(IoError::Invalid {
            path: path.display().to_string(),
            message: "the file gives no frame rate: pass --rate <Hz>".into(),
        }),
    }
}

/// A number of a CSV field: `None` for a blank field or NaN (occluded), an error for text.
pub(crate) fn number(
    path: &Path,
    line: u64,
    column: usize,
    field: &str,
) -> Result<Option<f64>, IoError> {
    let f = field.trim();
    if f.is_empty() {
        return Ok(None);
    }
    match f.parse::<f64>() {
        Ok(v) if v.is_nan() => Ok(None),
        Ok(v) if v.is_infinite() => Err(IoError::Invalid {
            path: path.display().to_string(),
            message: format!(
                "line {line}, column {}: `{f}` is not a finite number",
                column + 1
            ),
        }),
        Ok(v) => Ok(Some(v)),
        Err(_) => Err(IoError::Invalid {
            path: path.display().to_string(),
            message: format!("line {line}, column {}: `{f}` is not a number", column + 1),
        }),
    }
}

/// The pose of a unit quaternion `[x, y, z, w]` and a position; `None` when any number is
/// missing; an error for a zero or far-from-unit quaternion.
pub(crate) fn pose_of_quaternion(
    path: &Path,
    line: u64,
    q: [Option<f64>; 4],
    x: [Option<f64>; 3],
) -> Result<Option<Pose>, IoError> {
    let (Some(qx), Some(qy), Some(qz), Some(qw)) = (q[0], q[1], q[2], q[3]) else {
        return Ok(None);
    };
    let (Some(a), Some(b), Some(c)) = (x[0], x[1], x[2]) else {
        return Ok(None);
    };
    let n = (qx * qx + qy * qy + qz * qz + qw * qw).sqrt();
    if !(0.9..=1.1).contains(&n) {
        return Err(IoError::Invalid {
            path: path.display().to_string(),
            message: format!(
                "line {line}: the quaternion [{qx}, {qy}, {qz}, {qw}] has length {n:.4}, not 1: is it a quaternion, in the order the options say?"
            ),
        });
    }
    Ok(Some(Pose {
        lab_from_material: crate::rigid::rotation_of_quaternion([qx, qy, qz, qw]),
        position: Vec3::new(a, b, c),
    }))
}

/// Reads a text file, naming it in the error.
pub(crate) fn read_text(path: &Path) -> Result<String, IoError> {
    let bytes = std::fs::read(path).map_err(|source| IoError::Io {
        path: path.display().to_string(),
        source,
    })?;
    String::from_utf8(bytes).map_err(|_| IoError::Invalid {
        path: path.display().to_string(),
        message:
            "not a text (UTF-8) file: is it a CSV export? (a C3D file is read with --format c3d)"
                .into(),
    })
}

/// Splits one CSV line into fields (exports quote no field that holds a comma; quotes are
/// stripped).
pub(crate) fn fields(line: &str) -> Vec<String> {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(line.as_bytes());
    rdr.records()
        .next()
        .and_then(Result::ok)
        .map(|r| r.iter().map(str::to_string).collect())
        .unwrap_or_default()
}

/// The format of an export, from its extension and first line: `.c3d` (or the C3D key
/// byte), a Motive first line (`Format Version,…`), a Vicon section name, or a header
/// with `frame` and `marker` columns. `None` when it cannot tell.
#[must_use]
pub fn detect(path: &Path) -> Option<Format> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("c3d"))
    {
        return Some(Format::C3d);
    }
    let mut head = vec![0u8; 4096];
    let n = {
        use std::io::Read;
        let mut f = std::fs::File::open(path).ok()?;
        f.read(&mut head).ok()?
    };
    head.truncate(n);
    if head.len() >= 512 && head[1] == 0x50 && head[0] >= 2 && head[0] < 20 {
        return Some(Format::C3d);
    }
    let text = String::from_utf8_lossy(&head);
    let first = text.lines().find(|l| !l.trim().is_empty())?;
    let f = fields(first);
    let cell = f.first().map_or("", |s| s.trim());
    if cell == "Format Version" {
        return Some(Format::MotiveCsv);
    }
    if [
        "Segments",
        "Trajectories",
        "Joints",
        "Model Outputs",
        "Devices",
    ]
    .contains(&cell)
    {
        return Some(Format::ViconCsv);
    }
    let lower: Vec<String> = f.iter().map(|s| s.trim().to_ascii_lowercase()).collect();
    if lower.iter().any(|c| c == "frame") && lower.iter().any(|c| c == "marker") {
        return Some(Format::Csv);
    }
    None
}
