//! `fastrod calibrate`: a rest recording of the straight arm → the marker map's
//! registration (when it is to be fitted) and each marker's calibration.
//!
//! ```text
//! fastrod calibrate <rest.npz | rest export> --arm <preset|file> --map markers.toml
//!                   [--format …] [--out calibrated.toml]
//! ```

use std::path::PathBuf;

use anyhow::{Context, bail};
use fastrod_io::import::{Format, ImportOptions, LengthUnit, QuaternionOrder, ViconAngles};
use fastrod_io::{MarkerMap, MocapRecording, Registration};

/// Calibrate a marker map (docs/markers.md) from a rest recording of the straight arm:
/// fits the mocap world → arm base transform when the map says `source = "rest"`, then
/// each marker's rotation and position offset between its ring's frame and the arm's
/// material frame; writes the map back (or to --out).
#[derive(clap::Args)]
pub struct Args {
    /// The rest recording: a file written by `fastrod import`, or the export itself.
    pub rest: PathBuf,
    /// The arm (a preset or an arm file); default: the arm the map names.
    #[arg(long)]
    pub arm: Option<String>,
    /// The marker map to calibrate.
    #[arg(long)]
    pub map: PathBuf,
    /// Where to write the calibrated map (default: over --map).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The export's format, when the rest recording is an export (default: told from
    /// the file).
    #[arg(long)]
    pub format: Option<Format>,
    /// As for `fastrod import`: length unit when the export does not say.
    #[arg(long)]
    pub units: Option<LengthUnit>,
    /// As for `fastrod import`: order of q0..q3 quaternion columns.
    #[arg(long)]
    pub quaternion_order: Option<QuaternionOrder>,
    /// As for `fastrod import`: frame rate [Hz] when the export gives none.
    #[arg(long, allow_negative_numbers = true)]
    pub rate: Option<f64>,
    /// As for `fastrod import`: Vicon RX RY RZ form.
    #[arg(long, default_value = "helical")]
    pub vicon_angles: ViconAngles,
    /// As for `fastrod import`: template frame of rings fitted from points.
    #[arg(long)]
    pub template_frame: Option<usize>,
}

/// Runs `fastrod calibrate`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let out = args.out.clone().unwrap_or_else(|| args.map.clone());
    fastrod_io::atomic::check_distinct(&out, &[&args.rest])?;
    let map_path = args.map.display().to_string();
    let map = MarkerMap::read(&args.map).context("cannot read the marker map")?;
    let Some(arm) = super::import::arm_of(args.arm.as_deref(), &map, &map_path)? else {
        bail!("the map names no arm: pass --arm <preset|file>");
    };
    let is_npz = args
        .rest
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("npz"));
    let mocap = if is_npz && args.format.is_none() {
        let m = MocapRecording::read_npz(&args.rest).with_context(|| {
            format!(
                "cannot read raw motion-capture poses from `{}` (calibration needs a file written by `fastrod import`, or the export itself with --format)",
                args.rest.display()
            )
        })?;
        m.check_map(&map, &map_path)?;
        m
    } else {
        let options = ImportOptions {
            units: args.units,
            quaternion_order: args.quaternion_order,
            rate: args.rate,
            vicon_angles: args.vicon_angles,
        };
        super::import::read_export(&args.rest, args.format, &map, &options, args.template_frame)?
    };
    let with_templates = mocap.with_templates(&map);
    let source = args.rest.display().to_string();
    let calibrated = with_templates
        .calibrate(&arm, &mocap.frames, mocap.base.as_deref(), &source)
        .with_context(|| format!("cannot calibrate from `{source}`"))?;
    calibrated
        .write(&out)
        .with_context(|| format!("cannot write the map `{}`", out.display()))?;

    let info = calibrated.calibration.as_ref().expect("calibrated");
    eprintln!(
        "calibrated {} markers of `{}` from {} rest frames of `{source}` ({} of {} frames see every marker)",
        calibrated.len(),
        arm.name(),
        info.frames,
        info.frames,
        mocap.len()
    );
    if let (true, Registration::Given { base_from_world }) =
        (info.fitted_world, &calibrated.registration)
    {
        let angle = fastrod_core::so3::log(&base_from_world.lab_from_material).norm();
        eprintln!(
            "  world → base fitted from rest: rotation {:.3}°, translation [{:.2}, {:.2}, {:.2}] mm",
            angle.to_degrees(),
            base_from_world.position[0] * 1e3,
            base_from_world.position[1] * 1e3,
            base_from_world.position[2] * 1e3
        );
    }
    for m in &calibrated.markers {
        let o = &m.body_from_material;
        eprintln!(
            "  {:<12} s = {:.4} m: ring → arm frame rotation {:.3}°, centreline point {:.2} mm from the ring's origin",
            m.name,
            m.arc_length,
            fastrod_core::so3::log(&o.lab_from_material)
                .norm()
                .to_degrees(),
            o.position.norm() * 1e3
        );
    }
    eprintln!(
        "  spread over the rest frames (noise, motion): position RMS {:.3} mm, angle RMS {:.3}°",
        info.position_rms_m * 1e3,
        info.angle_rms_rad.to_degrees()
    );
    eprintln!("wrote the calibrated map to {}", out.display());
    Ok(())
}
