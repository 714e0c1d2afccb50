//! `fastrod import`: a motion-capture export → a marker recording in the arm's frame.
//!
//! ```text
//! fastrod import <file> [--format vicon-csv|motive-csv|c3d|csv] --map markers.toml
//!                [--arm <preset|file>] [--units mm|cm|m] [--quaternion-order xyzw|wxyz]
//!                [--rate Hz] [--vicon-angles helical|euler-xyz] [--template-frame K]
//!                [--out recording.npz]
//! ```

use std::path::PathBuf;

use anyhow::{Context, bail};
use fastrod_core::Arm;
use fastrod_io::import::{self, Format, ImportOptions, LengthUnit, QuaternionOrder, ViconAngles};
use fastrod_io::{MarkerMap, MocapRecording, write_import};

/// Import a motion-capture export (Vicon Nexus CSV, OptiTrack Motive CSV, C3D, plain CSV)
/// through a marker map (docs/markers.md): the markers' poses registered into the arm's
/// base frame and calibrated, written as a marker recording (docs/conventions.md §6) with
/// the raw poses kept beside it.
#[derive(clap::Args)]
pub struct Args {
    /// The export file.
    pub file: PathBuf,
    /// Its format: vicon-csv, motive-csv, c3d or csv (`frame,time,marker,x,y,z,qx,qy,qz,qw`).
    /// Default: told from the file's extension and first line.
    #[arg(long)]
    pub format: Option<Format>,
    /// The marker map (TOML, docs/markers.md): names, arc lengths, registration and
    /// calibration.
    #[arg(long)]
    pub map: PathBuf,
    /// The arm (a preset or an arm file) to embed and check the map against; default: the
    /// arm the map names.
    #[arg(long)]
    pub arm: Option<String>,
    /// Length unit of positions when the file does not say (plain CSV: default m).
    #[arg(long)]
    pub units: Option<LengthUnit>,
    /// Order of a plain CSV's quaternion columns named q0..q3 or q1..q4: xyzw (scalar
    /// last) or wxyz (scalar first).
    #[arg(long)]
    pub quaternion_order: Option<QuaternionOrder>,
    /// Frame rate [Hz] when the file gives no times or rate.
    #[arg(long, allow_negative_numbers = true)]
    pub rate: Option<f64>,
    /// Vicon segments' RX RY RZ: helical (a rotation vector, Nexus's default) or
    /// euler-xyz.
    #[arg(long, default_value = "helical")]
    pub vicon_angles: ViconAngles,
    /// For rings fitted from labelled points without a template in the map: the frame
    /// whose points are the template (default: the first frame that sees them all).
    #[arg(long)]
    pub template_frame: Option<usize>,
    /// The recording to write (.npz).
    #[arg(long, default_value = "recording.npz")]
    pub out: PathBuf,
}

/// Reads an export through a map into raw poses (shared with `calibrate`).
pub fn read_export(
    file: &std::path::Path,
    format: Option<Format>,
    map: &MarkerMap,
    options: &ImportOptions,
    template_frame: Option<usize>,
) -> anyhow::Result<MocapRecording> {
    let format = match format.or_else(|| import::detect(file)) {
        Some(f) => f,
        None => bail!(
            "cannot tell the format of `{}`: pass --format vicon-csv, motive-csv, c3d or csv",
            file.display()
        ),
    };
    let capture = import::read(file, format, options)
        .with_context(|| format!("cannot read the {format} export `{}`", file.display()))?;
    MocapRecording::from_capture(&capture, map, template_frame)
        .with_context(|| format!("cannot import `{}` with this map", file.display()))
}

/// The arm of `--arm`, else the one the map names (checked against the map).
pub fn arm_of(arm: Option<&str>, map: &MarkerMap, map_path: &str) -> anyhow::Result<Option<Arm>> {
    let name = arm.or(map.arm.as_deref());
    let Some(name) = name else {
        return Ok(None);
    };
    let arm = Arm::resolve(name).with_context(|| format!("cannot load the arm `{name}`"))?;
    map.check_for(&arm, map_path)?;
    Ok(Some(arm))
}

/// Runs `fastrod import`.
pub fn run(args: Args) -> anyhow::Result<()> {
    fastrod_io::atomic::check_distinct(&args.out, &[&args.file, &args.map])?;
    let map_path = args.map.display().to_string();
    let map = MarkerMap::read(&args.map).context("cannot read the marker map")?;
    let arm = arm_of(args.arm.as_deref(), &map, &map_path)?;
    let options = ImportOptions {
        units: args.units,
        quaternion_order: args.quaternion_order,
        rate: args.rate,
        vicon_angles: args.vicon_angles,
    };
    let mocap = read_export(&args.file, args.format, &map, &options, args.template_frame)?;
    let map = mocap.with_templates(&map);
    let registered = if map.is_registered() {
        Some(mocap.register(&map, &map_path, arm.as_ref())?)
    } else {
        None
    };
    write_import(&args.out, &mocap, &map, registered.as_ref())
        .with_context(|| format!("cannot write `{}`", args.out.display()))?;

    let t = mocap.len();
    eprintln!(
        "read {t} frames of {} markers from {} ({:.3} s)",
        mocap.names.len(),
        mocap.source,
        mocap.time.last().copied().unwrap_or(0.0) - mocap.time[0]
    );
    for (i, name) in mocap.names.iter().enumerate() {
        let seen = mocap.frames.iter().filter(|f| f.valid[i]).count();
        let how = if mocap.templates[i].is_empty() {
            "rigid body".to_string()
        } else {
            format!("ring of {} points", mocap.templates[i].len())
        };
        eprintln!(
            "  {name:<12} s = {:.4} m  {how}: seen in {seen} of {t} frames ({} occluded)",
            mocap.marker_s[i],
            t - seen
        );
    }
    if let Some((max, rms, n)) = mocap.fit_summary() {
        eprintln!(
            "  ring fits from points: residual RMS {:.3} mm, largest {:.3} mm over {n} fits (per frame and marker in `fit_residual`)",
            rms * 1e3,
            max * 1e3
        );
    }
    if let Some(base) = &mocap.base {
        let missing = base.iter().filter(|b| b.is_none()).count();
        if missing > 0 {
            eprintln!(
                "  the base body is not seen in {missing} frames: their markers are occluded"
            );
        }
    }
    match &registered {
        Some(r) => eprintln!(
            "wrote {} frames registered into the arm's base frame{} to {}",
            r.len(),
            arm.as_ref()
                .map_or(String::new(), |a| format!(" of `{}`", a.name())),
            args.out.display()
        ),
        None => eprintln!(
            "wrote the raw motion-capture poses to {} (not registered: the map's [world] is to be fitted from rest; run `fastrod calibrate {} --map {}` on this rest recording, or pass --map to `fastrod reconstruct` after calibrating)",
            args.out.display(),
            args.out.display(),
            args.map.display()
        ),
    }
    Ok(())
}
