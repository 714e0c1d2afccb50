//! Plain CSV: one row per marker and frame, a header naming the columns.
//!
//! ```text
//! frame,time,marker,x,y,z,qx,qy,qz,qw
//! 0,0.00,ring1,0.0012,-0.0003,-0.0960,0,0,0,1
//! 0,0.00,tip_a,0.0150,0.0000,-0.2880,,,,
//! ```
//!
//! Columns are found by name (any order, any case): `frame` (integer), `time` (s; without
//! it, `frame / rate`), `marker`, `x`, `y`, `z`, and optionally a quaternion: `qx qy qz qw`
//! (named, any order) or `q0 q1 q2 q3` / `q1 q2 q3 q4` (positional: their order is
//! [`ImportOptions::quaternion_order`], which must then be given). A marker with a
//! quaternion in any of its rows is a rigid body (its rows without one are occluded
//! frames); a marker without any is a labelled point. Blank or NaN fields, and markers missing from a frame, are occluded.
//! Lengths are in [`ImportOptions::units`] (default m).

use std::collections::BTreeMap;
use std::path::Path;

use fastrod_core::Vec3;

use super::{Capture, ImportOptions, LengthUnit, QuaternionOrder, Track, fields, number};
use crate::IoError;

enum Quaternion {
    None,
    Named([usize; 4]),
    Positional([usize; 4]),
}

/// Reads a plain CSV export.
///
/// # Errors
/// [`IoError::Invalid`] naming the missing column or the bad line.
pub fn read(path: &Path, options: &ImportOptions) -> Result<Capture, IoError> {
    let text = super::read_text(path)?;
    let p = path.display().to_string();
    let invalid = |message: String| IoError::Invalid {
        path: p.clone(),
        message,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let Some((_, header)) = lines.next() else {
        return Err(invalid("the file is empty".into()));
    };
    let names: Vec<String> = fields(header)
        .iter()
        .map(|h| h.trim().to_ascii_lowercase())
        .collect();
    let col = |n: &str| names.iter().position(|h| h == n);
    let need = |n: &str| {
        col(n).ok_or_else(|| {
            invalid(format!(
                "no `{n}` column in the header `{header}`: a plain CSV has the columns frame,time,marker,x,y,z[,qx,qy,qz,qw]"
            ))
        })
    };
    let (frame_c, marker_c) = (need("frame")?, need("marker")?);
    let (x_c, y_c, z_c) = (need("x")?, need("y")?, need("z")?);
    let time_c = col("time");
    let quaternion = if let (Some(a), Some(b), Some(c), Some(d)) =
        (col("qx"), col("qy"), col("qz"), col("qw"))
    {
        Quaternion::Named([a, b, c, d])
    } else if let Some(first) = ["q0", "q1"].iter().find_map(|n| col(n)) {
        let start: usize = if names[first] == "q0" { 0 } else { 1 };
        let cols: Option<Vec<usize>> = (start..start + 4).map(|i| col(&format!("q{i}"))).collect();
        match cols {
            Some(c) => Quaternion::Positional([c[0], c[1], c[2], c[3]]),
            None => {
                return Err(invalid(format!(
                    "the quaternion columns q{start}… are incomplete: give all four"
                )));
            }
        }
    } else if ["qx", "qy", "qz", "qw"].iter().any(|n| col(n).is_some()) {
        return Err(invalid(
            "the quaternion needs all four columns qx, qy, qz, qw".into(),
        ));
    } else {
        Quaternion::None
    };
    let order = match (&quaternion, options.quaternion_order) {
        (Quaternion::Positional(_), None) => {
            return Err(invalid(
                "the quaternion columns do not say which number is the scalar: pass --quaternion-order xyzw or wxyz".into(),
            ));
        }
        (_, o) => o.unwrap_or(QuaternionOrder::Xyzw),
    };
    let scale = options.units.unwrap_or(LengthUnit::Metre).metres();
    if time_c.is_none() && options.rate.is_none() {
        return Err(invalid(
            "no `time` column: add one, or give the frame rate (--rate <Hz>)".into(),
        ));
    }

    // frame number → (time, marker → (position, quaternion)), in file order of names
    type Sample = ([Option<f64>; 3], Option<[Option<f64>; 4]>, u64);
    #[derive(Default)]
    struct Frame {
        time: Option<f64>,
        samples: BTreeMap<String, Sample>,
    }
    let mut frames: BTreeMap<i64, Frame> = BTreeMap::new();
    let mut names_seen: Vec<String> = Vec::new();
    for (i, line) in lines {
        let n = i as u64 + 1;
        let f = fields(line);
        if f.len() < names.len() {
            return Err(invalid(format!(
                "line {n} has {} fields, the header {}: is the file truncated?",
                f.len(),
                names.len()
            )));
        }
        let frame: i64 = f[frame_c].trim().parse().map_err(|_| {
            invalid(format!(
                "line {n}: frame `{}` is not an integer",
                f[frame_c].trim()
            ))
        })?;
        let name = f[marker_c].trim().to_string();
        if name.is_empty() {
            return Err(invalid(format!("line {n}: the marker name is empty")));
        }
        let entry = frames.entry(frame).or_default();
        if let Some(tc) = time_c {
            let t = number(path, n, tc, &f[tc])?
                .ok_or_else(|| invalid(format!("line {n}: the time is blank")))?;
            match entry.time {
                Some(t0) if t0 != t => {
                    return Err(invalid(format!(
                        "line {n}: frame {frame} has two times, {t0} s and {t} s"
                    )));
                }
                _ => entry.time = Some(t),
            }
        }
        let x = [
            number(path, n, x_c, &f[x_c])?,
            number(path, n, y_c, &f[y_c])?,
            number(path, n, z_c, &f[z_c])?,
        ]
        .map(|v| v.map(|v| v * scale));
        let q = match &quaternion {
            Quaternion::None => None,
            Quaternion::Named(c) | Quaternion::Positional(c) => {
                let v = [
                    number(path, n, c[0], &f[c[0]])?,
                    number(path, n, c[1], &f[c[1]])?,
                    number(path, n, c[2], &f[c[2]])?,
                    number(path, n, c[3], &f[c[3]])?,
                ];
                if v.iter().all(Option::is_none) {
                    None
                } else if let Quaternion::Positional(_) = quaternion {
                    Some(reorder(order, v))
                } else {
                    Some(v)
                }
            }
        };
        if entry.samples.insert(name.clone(), (x, q, n)).is_some() {
            return Err(invalid(format!(
                "line {n}: marker `{name}` appears twice in frame {frame}"
            )));
        }
        if !names_seen.contains(&name) {
            names_seen.push(name);
        }
    }
    let rate = options.rate;
    let mut time = Vec::with_capacity(frames.len());
    let mut frame_number = Vec::with_capacity(frames.len());
    for (k, f) in &frames {
        frame_number.push(*k);
        time.push(match (f.time, rate) {
            (Some(t), _) => t,
            (None, Some(r)) => *k as f64 / r,
            (None, None) => unreachable!("checked above"),
        });
    }
    // a marker with a quaternion in any row is a rigid body; its rows without one (or
    // with blanks) are occluded frames
    let mut bodies = Vec::new();
    let mut points = Vec::new();
    for name in &names_seen {
        let is_body = frames
            .values()
            .any(|f| f.samples.get(name).is_some_and(|s| s.1.is_some()));
        if is_body {
            let mut samples = Vec::with_capacity(frames.len());
            for f in frames.values() {
                samples.push(match f.samples.get(name) {
                    Some((x, Some(q), line)) => super::pose_of_quaternion(path, *line, *q, *x)?,
                    _ => None,
                });
            }
            bodies.push(Track {
                name: name.clone(),
                samples,
            });
        } else {
            let samples = frames
                .values()
                .map(|f| match f.samples.get(name) {
                    Some(([Some(a), Some(b), Some(c)], _, _)) => Some(Vec3::new(*a, *b, *c)),
                    _ => None,
                })
                .collect();
            points.push(Track {
                name: name.clone(),
                samples,
            });
        }
    }
    Ok(Capture {
        source: format!("{p} (plain CSV)"),
        time,
        frame_number,
        bodies,
        points,
    })
}

fn reorder(order: QuaternionOrder, v: [Option<f64>; 4]) -> [Option<f64>; 4] {
    match order {
        QuaternionOrder::Xyzw => v,
        QuaternionOrder::Wxyz => [v[1], v[2], v[3], v[0]],
    }
}
