//! C3D files (labelled points), read by the `c3dio` crate.
//!
//! Points are named by `POINT:LABELS`, their unit is `POINT:UNITS` (`mm` or `m`), the
//! rate the header's. A point whose residual is negative (the C3D mark of an invalid
//! sample) or which holds NaN is occluded. Time is `frame index / rate`, frame numbers
//! start at the header's first frame. A file with fewer frames than its header announces
//! is refused as truncated (`c3dio` itself would read the frames that are there).

use std::path::Path;

use fastrod_core::Vec3;

use super::{Capture, ImportOptions, Track, resolve_units};
use crate::IoError;

/// Reads a C3D file.
///
/// # Errors
/// [`IoError::Invalid`] when it is not a readable C3D file, is truncated, or names no
/// unit.
pub fn read(path: &Path, options: &ImportOptions) -> Result<Capture, IoError> {
    let p = path.display().to_string();
    let invalid = |message: String| IoError::Invalid {
        path: p.clone(),
        message,
    };
    let bytes = std::fs::read(path).map_err(|source| IoError::Io {
        path: p.clone(),
        source,
    })?;
    if bytes.len() >= 2 && bytes[1] != 0x50 {
        return Err(invalid(
            "not a C3D file (its second byte is not the C3D key 0x50): is it a CSV export? (--format vicon-csv, motive-csv or csv)".into(),
        ));
    }
    // c3dio indexes its input without checking every length: a damaged file must be an
    // error here, never a panic, so the parse runs behind catch_unwind
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {})); // no panic text for a damaged file
    let parsed = std::panic::catch_unwind(|| c3dio::C3d::from_bytes(&bytes).map_err(Box::new));
    std::panic::set_hook(hook);
    let c3d = match parsed {
        Ok(Ok(c)) => c,
        Ok(Err(e)) => {
            return Err(invalid(format!(
                "not a readable C3D file ({}); is it complete?",
                describe(e.as_ref())
            )));
        }
        Err(_) => {
            return Err(invalid(
                "not a readable C3D file (its blocks are inconsistent); is it complete?".into(),
            ));
        }
    };
    let pts = &c3d.points;
    let announced = usize::from(pts.last_frame.saturating_sub(pts.first_frame)) + 1;
    let frames = pts.rows();
    // the 16-bit header counts wrap for long recordings: check only where they can speak
    if announced < usize::from(u16::MAX) && frames < announced {
        return Err(invalid(format!(
            "truncated: its header announces {announced} frames but it holds {frames}"
        )));
    }
    let unit: String = pts.units.iter().collect();
    let file_unit = super::LengthUnit::parse(&unit);
    if file_unit.is_none() && !unit.trim().is_empty() {
        return Err(invalid(format!(
            "unknown POINT:UNITS `{}` (expected mm or m)",
            unit.trim()
        )));
    }
    let scale = resolve_units(path, file_unit, options.units, None)?.metres();
    let rate = super::resolve_rate(path, Some(f64::from(pts.frame_rate)), options.rate)?;
    let labels = &pts.labels;
    let count = pts.cols();
    let mut points = Vec::with_capacity(count);
    for j in 0..count {
        let name = labels
            .get(j)
            .map(|l| l.trim().to_string())
            .filter(|l| !l.is_empty())
            .unwrap_or_else(|| format!("point{}", j + 1));
        let samples = (0..frames)
            .map(|t| {
                let m = &pts[t][j];
                let x = m.point.map(f64::from);
                (m.residual >= 0.0 && x.iter().all(|v| v.is_finite()))
                    .then(|| Vec3::new(x[0], x[1], x[2]) * scale)
            })
            .collect();
        points.push(Track { name, samples });
    }
    let first = i64::from(pts.first_frame);
    Ok(Capture {
        source: format!("{p} (C3D)"),
        time: (0..frames).map(|t| t as f64 / rate).collect(),
        frame_number: (0..frames).map(|t| first + t as i64).collect(),
        bodies: Vec::new(),
        points,
    })
}

/// `c3dio`'s error in words.
fn describe(e: &c3dio::C3dParseError) -> String {
    use c3dio::C3dParseError as E;
    match e {
        E::ReadError(io) => format!("read error: {io}"),
        E::InsufficientBlocks(what) => format!("the {what} section is cut short"),
        E::InvalidHeaderStartBlock | E::InvalidParameterStartBlock => {
            "its header does not point to a parameter section".into()
        }
        E::InvalidDataStartBlock => "its header does not point to a data section".into(),
        E::InvalidProcessorType => "unknown processor type in the parameter section".into(),
        E::MissingGroup(g) => format!("parameter group {g} is missing"),
        E::MissingParameter(p) => format!("parameter {p} is missing"),
        _ => "its parameters are inconsistent".into(),
    }
}
