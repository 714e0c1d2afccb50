//! Vicon Nexus CSV export (File → Export → CSV): sections of `Segments` (poses) and
//! `Trajectories` (labelled points), each
//!
//! ```text
//! Segments
//! 100
//! ,,arm:ring1,,,,,,arm:ring2,,,,,
//! Frame,Sub Frame,RX,RY,RZ,TX,TY,TZ,RX,RY,RZ,TX,TY,TZ
//! ,,deg,deg,deg,mm,mm,mm,deg,deg,deg,mm,mm,mm
//! 1,0,0,0,0,1.2,-0.3,-96,0,0,0,0.4,0.1,-192
//!
//! Trajectories
//! 100
//! ,,arm:tip_a,,,arm:tip_b,,
//! Frame,Sub Frame,X,Y,Z,X,Y,Z
//! ,,mm,mm,mm,mm,mm,mm
//! 1,0,15,0,-288,-7.5,13,-288
//! ```
//!
//! a section name, its rate (Hz), the names (`Subject:Name`, one per group of columns),
//! the components and their units (`mm` or `m`, `deg` or `rad`), then one row per frame
//! until a blank line. A segment's `RX RY RZ` are Nexus's helical angles (a rotation
//! vector) by default, or Euler angles `R = Rz·Ry·Rx` with
//! [`ViconAngles::EulerXyz`]. Other sections (`Joints`,
//! `Model Outputs`, `Devices`) are skipped. Frames are matched across sections by frame
//! number; time is `(frame − first frame) / rate`. Blank fields are occluded.

use std::collections::BTreeMap;
use std::path::Path;

use fastrod_core::{Mat3, Pose, Vec3, so3};

use super::{
    Capture, ImportOptions, LengthUnit, Track, ViconAngles, fields, number, resolve_units,
};
use crate::IoError;

struct Section {
    kind: String,
    rate: f64,
    /// (name, first column, component names, units)
    groups: Vec<(String, usize, Vec<String>, Vec<String>)>,
    /// (line, frame, fields)
    rows: Vec<(u64, i64, Vec<String>)>,
}

const SECTIONS: [&str; 5] = [
    "Segments",
    "Trajectories",
    "Joints",
    "Model Outputs",
    "Devices",
];

/// Reads a Vicon Nexus CSV export.
///
/// # Errors
/// [`IoError::Invalid`] naming the section, the column or the line.
pub fn read(path: &Path, options: &ImportOptions) -> Result<Capture, IoError> {
    let text = super::read_text(path)?;
    let p = path.display().to_string();
    let invalid = |message: String| IoError::Invalid {
        path: p.clone(),
        message,
    };
    let lines: Vec<&str> = text.lines().collect();
    let mut sections = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let head = fields(lines[i]);
        let name = head.first().map_or("", |s| s.trim());
        if !SECTIONS.contains(&name) || head.iter().skip(1).any(|f| !f.trim().is_empty()) {
            i += 1;
            continue;
        }
        if i + 4 >= lines.len() {
            return Err(invalid(format!(
                "section `{name}` (line {}) ends before its header rows: is the file truncated?",
                i + 1
            )));
        }
        let rate_field = fields(lines[i + 1]);
        let rate: f64 = rate_field
            .first()
            .and_then(|r| r.trim().parse().ok())
            .ok_or_else(|| {
                invalid(format!(
                    "section `{name}`, line {}: expected its frame rate",
                    i + 2
                ))
            })?;
        let names = fields(lines[i + 2]);
        let comps = fields(lines[i + 3]);
        let units = fields(lines[i + 4]);
        if comps.first().map(|c| c.trim()) != Some("Frame") {
            return Err(invalid(format!(
                "section `{name}`, line {}: expected the components row `Frame,Sub Frame,…`",
                i + 4
            )));
        }
        let mut groups: Vec<(String, usize, Vec<String>, Vec<String>)> = Vec::new();
        for (c, comp) in comps.iter().enumerate().skip(2) {
            let n = names.get(c).map_or("", |s| s.trim());
            let comp = comp.trim().to_string();
            let unit = units.get(c).map_or("", |s| s.trim()).to_string();
            if !n.is_empty() {
                groups.push((n.to_string(), c, vec![comp], vec![unit]));
            } else if let Some(g) = groups.last_mut()
                && !comp.is_empty()
            {
                g.2.push(comp);
                g.3.push(unit);
            }
        }
        let mut rows = Vec::new();
        let mut j = i + 5;
        while j < lines.len() {
            let f = fields(lines[j]);
            if f.iter().all(|v| v.trim().is_empty()) {
                break;
            }
            let n = j as u64 + 1;
            if f.len() < comps.len() {
                return Err(invalid(format!(
                    "section `{name}`, line {n} has {} fields, the header {}: is the file truncated?",
                    f.len(),
                    comps.len()
                )));
            }
            let frame: i64 = f[0].trim().parse().map_err(|_| {
                invalid(format!(
                    "line {n}: frame `{}` is not an integer",
                    f[0].trim()
                ))
            })?;
            rows.push((n, frame, f));
            j += 1;
        }
        sections.push(Section {
            kind: name.to_string(),
            rate,
            groups,
            rows,
        });
        i = j;
    }
    let used: Vec<&Section> = sections
        .iter()
        .filter(|s| s.kind == "Segments" || s.kind == "Trajectories")
        .collect();
    if used.is_empty() {
        return Err(invalid(
            "no `Segments` or `Trajectories` section: is it a Vicon Nexus CSV export? (export the segments' global poses or the labelled trajectories)".into(),
        ));
    }
    let rate = super::resolve_rate(path, Some(used[0].rate), options.rate)?;
    if let Some(s) = used.iter().find(|s| (s.rate - rate).abs() > 1e-9 * rate) {
        return Err(invalid(format!(
            "the sections have different rates ({} and {rate} Hz); export them at one rate",
            s.rate
        )));
    }
    let mut frames: Vec<i64> = used
        .iter()
        .flat_map(|s| s.rows.iter().map(|r| r.1))
        .collect();
    frames.sort_unstable();
    frames.dedup();
    let index: BTreeMap<i64, usize> = frames.iter().enumerate().map(|(i, f)| (*f, i)).collect();
    let mut bodies = Vec::new();
    let mut points = Vec::new();
    for s in used {
        for (name, c0, comps, units) in &s.groups {
            let col = |c: &str| {
                comps
                    .iter()
                    .position(|x| x == c)
                    .map(|k| (c0 + k, units[k].as_str()))
            };
            if s.kind == "Segments" {
                let cols = ["RX", "RY", "RZ", "TX", "TY", "TZ"].map(col);
                let Some(cols) = cols.iter().copied().collect::<Option<Vec<(usize, &str)>>>()
                else {
                    return Err(invalid(format!(
                        "segment `{name}` lacks one of the columns RX RY RZ TX TY TZ (it has {})",
                        comps.join(" ")
                    )));
                };
                let angle = match cols[0].1 {
                    "deg" => std::f64::consts::PI / 180.0,
                    "rad" | "" => 1.0,
                    u => {
                        return Err(invalid(format!(
                            "segment `{name}`: unknown angle unit `{u}` (deg or rad)"
                        )));
                    }
                };
                let file_unit = LengthUnit::parse(cols[3].1);
                let scale = resolve_units(path, file_unit, options.units, None)?.metres();
                let mut samples = vec![None; frames.len()];
                for (n, frame, f) in &s.rows {
                    let v: Vec<Option<f64>> = cols
                        .iter()
                        .map(|(c, _)| number(path, *n, *c, &f[*c]))
                        .collect::<Result<_, _>>()?;
                    if v.iter().any(Option::is_none) {
                        continue;
                    }
                    let v: Vec<f64> = v.into_iter().flatten().collect();
                    let r = rotation(options.vicon_angles, Vec3::new(v[0], v[1], v[2]) * angle);
                    samples[index[frame]] = Some(Pose {
                        lab_from_material: r,
                        position: Vec3::new(v[3], v[4], v[5]) * scale,
                    });
                }
                bodies.push(Track {
                    name: name.clone(),
                    samples,
                });
            } else {
                let cols = ["X", "Y", "Z"].map(col);
                let [Some(a), Some(b), Some(c)] = cols else {
                    return Err(invalid(format!(
                        "trajectory `{name}` lacks one of the columns X Y Z"
                    )));
                };
                let scale =
                    resolve_units(path, LengthUnit::parse(a.1), options.units, None)?.metres();
                let mut samples = vec![None; frames.len()];
                for (n, frame, f) in &s.rows {
                    let x = [
                        number(path, *n, a.0, &f[a.0])?,
                        number(path, *n, b.0, &f[b.0])?,
                        number(path, *n, c.0, &f[c.0])?,
                    ];
                    if let [Some(x), Some(y), Some(z)] = x {
                        samples[index[frame]] = Some(Vec3::new(x, y, z) * scale);
                    }
                }
                points.push(Track {
                    name: name.clone(),
                    samples,
                });
            }
        }
    }
    let first = frames.first().copied().unwrap_or(0);
    Ok(Capture {
        source: format!("{p} (Vicon Nexus CSV)"),
        time: frames.iter().map(|f| (f - first) as f64 / rate).collect(),
        frame_number: frames,
        bodies,
        points,
    })
}

/// The rotation of Vicon angles `a` (radians).
fn rotation(form: ViconAngles, a: Vec3) -> Mat3 {
    match form {
        ViconAngles::Helical => so3::exp(a),
        ViconAngles::EulerXyz => {
            so3::exp(Vec3::Z * a[2]) * so3::exp(Vec3::Y * a[1]) * so3::exp(Vec3::X * a[0])
        }
    }
}
