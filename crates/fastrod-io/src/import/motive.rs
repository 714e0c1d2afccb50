//! OptiTrack Motive CSV export.
//!
//! ```text
//! Format Version,1.23,Take Name,rest,Capture Frame Rate,120.0,Export Frame Rate,120.0,…,Rotation Type,Quaternion,Length Units,Millimeters,Coordinate Space,Global
//!
//! ,,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Marker,Marker,Marker
//! ,,ring1,ring1,ring1,ring1,ring1,ring1,ring1,ring1,tip_a,tip_a,tip_a
//! ,,1,1,1,1,1,1,1,1,2,2,2
//! ,,Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Mean Marker Error,Position,Position,Position
//! Frame,Time (Seconds),X,Y,Z,W,X,Y,Z,,X,Y,Z
//! 0,0.000000,0.0,0.0,0.0,1.0,1.2,-0.3,-96.0,0.0001,15.0,0.0,-288.0
//! ```
//!
//! The first line holds the take's settings as `key,value` pairs: `Rotation Type` must be
//! `Quaternion` (Motive's default; its component row says `X Y Z W`, scalar last), `Length
//! Units` gives the unit. Then the column header rows: type (`Rigid Body`, `Marker`, …),
//! name, ID, quantity (`Rotation`, `Position`, …) and component, the last one starting with
//! `Frame`. Rigid bodies become poses, labelled markers (`Marker`) points; rigid-body
//! markers and skeleton bones are skipped. Blank fields are occluded.

use std::collections::BTreeMap;
use std::path::Path;

use fastrod_core::Vec3;

use super::{Capture, ImportOptions, LengthUnit, Track, fields, number, resolve_units};
use crate::IoError;

/// Reads a Motive CSV export.
///
/// # Errors
/// [`IoError::Invalid`] naming the header row, the setting or the line.
pub fn read(path: &Path, options: &ImportOptions) -> Result<Capture, IoError> {
    let text = super::read_text(path)?;
    let p = path.display().to_string();
    let invalid = |message: String| IoError::Invalid {
        path: p.clone(),
        message,
    };
    let lines: Vec<&str> = text.lines().collect();
    let settings = fields(lines.first().copied().unwrap_or(""));
    if settings.first().map(|s| s.trim()) != Some("Format Version") {
        return Err(invalid(
            "not a Motive CSV export: its first line starts with `Format Version` (export from Motive with File → Export Tracking Data → CSV)".into(),
        ));
    }
    let setting = |key: &str| {
        settings
            .iter()
            .position(|s| s.trim() == key)
            .and_then(|i| settings.get(i + 1))
            .map(|v| v.trim().to_string())
    };
    if let Some(r) = setting("Rotation Type")
        && r != "Quaternion"
    {
        return Err(invalid(format!(
            "the rotations are exported as `{r}`: export with Rotation Type = Quaternion"
        )));
    }
    let file_units = match setting("Length Units") {
        Some(u) => Some(LengthUnit::parse(&u).ok_or_else(|| {
            invalid(format!(
                "unknown Length Units `{u}`: expected Millimeters or Meters"
            ))
        })?),
        None => None,
    };
    let scale = resolve_units(path, file_units, options.units, None)?.metres();
    let Some(comp_row) = lines
        .iter()
        .position(|l| fields(l).first().map(|f| f.trim()) == Some("Frame"))
    else {
        return Err(invalid(
            "no column header row starting with `Frame`: is the file complete?".into(),
        ));
    };
    if comp_row < 4 {
        return Err(invalid(
            "the header rows (type, name, ID, quantity, component) are incomplete".into(),
        ));
    }
    let comp = fields(lines[comp_row]);
    let quantity = fields(lines[comp_row - 1]);
    let name = fields(lines[comp_row - 3]);
    let kind = fields(lines[comp_row - 4]);
    let cell = |row: &Vec<String>, c: usize| row.get(c).map_or("", |s| s.trim()).to_string();
    let time_c = comp
        .iter()
        .position(|c| c.trim().starts_with("Time"))
        .ok_or_else(|| invalid("no `Time (Seconds)` column".into()))?;
    // (type, name) → quantity/component → column
    let mut groups: BTreeMap<(String, String), BTreeMap<String, usize>> = BTreeMap::new();
    let mut order: Vec<(String, String)> = Vec::new();
    for c in 2..comp.len() {
        let key = (cell(&kind, c), cell(&name, c));
        if key.1.is_empty() {
            continue;
        }
        let q = format!("{} {}", cell(&quantity, c), cell(&comp, c));
        if !groups.contains_key(&key) {
            order.push(key.clone());
        }
        groups.entry(key).or_default().insert(q, c);
    }
    let mut frame_number = Vec::new();
    let mut time = Vec::new();
    let mut rows = Vec::new();
    for (i, line) in lines.iter().enumerate().skip(comp_row + 1) {
        if line.trim().is_empty() {
            continue;
        }
        let n = i as u64 + 1;
        let f = fields(line);
        if f.len() < comp.len() {
            return Err(invalid(format!(
                "line {n} has {} fields, the header {}: is the file truncated?",
                f.len(),
                comp.len()
            )));
        }
        frame_number.push(f[0].trim().parse::<i64>().map_err(|_| {
            invalid(format!(
                "line {n}: frame `{}` is not an integer",
                f[0].trim()
            ))
        })?);
        time.push(
            number(path, n, time_c, &f[time_c])?
                .ok_or_else(|| invalid(format!("line {n}: the time is blank")))?,
        );
        rows.push((n, f));
    }
    let mut bodies = Vec::new();
    let mut points = Vec::new();
    for key in &order {
        let g = &groups[key];
        let get = |q: &str| g.get(q).copied();
        match key.0.as_str() {
            "Rigid Body" => {
                let cols = [
                    "Rotation X",
                    "Rotation Y",
                    "Rotation Z",
                    "Rotation W",
                    "Position X",
                    "Position Y",
                    "Position Z",
                ]
                .map(get);
                let Some(cols) = cols.iter().copied().collect::<Option<Vec<usize>>>() else {
                    return Err(invalid(format!(
                        "rigid body `{}` lacks a Rotation X Y Z W or Position X Y Z column",
                        key.1
                    )));
                };
                let mut samples = Vec::with_capacity(rows.len());
                for (n, f) in &rows {
                    let v = |i: usize| number(path, *n, cols[i], &f[cols[i]]);
                    let q = [v(0)?, v(1)?, v(2)?, v(3)?];
                    let x = [v(4)?, v(5)?, v(6)?].map(|a| a.map(|a| a * scale));
                    samples.push(super::pose_of_quaternion(path, *n, q, x)?);
                }
                bodies.push(Track {
                    name: key.1.clone(),
                    samples,
                });
            }
            "Marker" => {
                let cols = ["Position X", "Position Y", "Position Z"].map(get);
                let [Some(a), Some(b), Some(c)] = cols else {
                    continue;
                };
                let mut samples = Vec::with_capacity(rows.len());
                for (n, f) in &rows {
                    let x = [
                        number(path, *n, a, &f[a])?,
                        number(path, *n, b, &f[b])?,
                        number(path, *n, c, &f[c])?,
                    ];
                    samples.push(match x {
                        [Some(x), Some(y), Some(z)] => {
                            Some(Vec3::new(x * scale, y * scale, z * scale))
                        }
                        _ => None,
                    });
                }
                points.push(Track {
                    name: key.1.clone(),
                    samples,
                });
            }
            _ => {} // rigid-body markers, bones: not used
        }
    }
    Ok(Capture {
        source: format!("{p} (Motive CSV)"),
        time,
        frame_number,
        bodies,
        points,
    })
}
