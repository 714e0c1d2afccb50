//! `fastrod view`: files → one self-contained HTML page, or PNG/SVG 3-D snapshots.

use std::path::PathBuf;

use anyhow::{Context, bail};
use fastrod_view::{Scene, SnapshotOptions, ViewInput, write_html, write_snapshot};

/// Show strain datasets, marker recordings and reconstructions in 3-D: one offline HTML
/// page (data and script inside; open it in any browser), or PNG/SVG snapshots of chosen
/// frames. Files of one trajectory are layers of one view.
#[derive(clap::Args)]
pub struct Args {
    /// The files (.npz): strain datasets, marker recordings, reconstructions of one
    /// trajectory (the same frames), e.g. a recording and its reconstructions.
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// The page to write. (default: `view.html`, unless only --png/--svg are asked for)
    #[arg(long)]
    out: Option<PathBuf>,
    /// A preset name or an arm file, for files that do not embed their arm.
    #[arg(long)]
    arm: Option<String>,
    /// Title of the page and the snapshots. (default: the file names)
    #[arg(long)]
    title: Option<String>,
    /// Write a PNG snapshot of --frames (a 3-D projection, without a browser).
    #[arg(long)]
    png: Option<PathBuf>,
    /// Write an SVG snapshot of --frames.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Frames of the snapshots, comma-separated, from 0. (default: first, middle, last)
    #[arg(long, value_delimiter = ',')]
    frames: Option<Vec<usize>>,
    /// Camera of the snapshots: azimuth,elevation in degrees (azimuth about the vertical
    /// axis from the first horizontal one).
    #[arg(long, default_value = "35,20", allow_hyphen_values = true)]
    camera: String,
    /// The axis drawn upwards, in the page (where it can be changed) and the snapshots: the
    /// floor grid lies across it.
    #[arg(long, default_value = "z", value_parser = ["x", "y", "z"])]
    up: String,
    /// Size of the snapshots in pixels, WIDTHxHEIGHT.
    #[arg(long, default_value = "1200x900")]
    size: String,
}

fn parse_size(s: &str) -> anyhow::Result<(u32, u32)> {
    let (w, h) = s
        .split_once(['x', 'X', '×'])
        .with_context(|| format!("--size {s}: give WIDTHxHEIGHT, e.g. 1200x900"))?;
    Ok((
        w.trim()
            .parse()
            .with_context(|| format!("--size {s}: width"))?,
        h.trim()
            .parse()
            .with_context(|| format!("--size {s}: height"))?,
    ))
}

fn parse_camera(s: &str) -> anyhow::Result<(f64, f64)> {
    let bad = || format!("--camera {s}: give AZIMUTH,ELEVATION in degrees, e.g. 35,20");
    let (a, e) = s.split_once(',').with_context(bad)?;
    let (a, e): (f64, f64) = (
        a.trim().parse().with_context(bad)?,
        e.trim().parse().with_context(bad)?,
    );
    anyhow::ensure!(a.is_finite() && (-90.0..=90.0).contains(&e), "{}", bad());
    Ok((a, e))
}

/// Runs `fastrod view`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let snapshots = args.png.is_some() || args.svg.is_some();
    if args.frames.is_some() && !snapshots {
        bail!(
            "--frames picks the frames of --png/--svg snapshots; add --png <file> or --svg <file>"
        );
    }
    // options first: a bad one stops before any work
    let (azimuth, elevation) = parse_camera(&args.camera)?;
    let size = parse_size(&args.size)?;
    // an output must not replace one of the files shown
    let inputs: Vec<&std::path::Path> = args.files.iter().map(PathBuf::as_path).collect();
    for out in args.out.iter().chain(&args.png).chain(&args.svg) {
        fastrod_io::atomic::check_distinct(out, &inputs)?;
    }
    let arm = super::optional_arm(args.arm.as_deref())?;
    let mut inputs = Vec::with_capacity(args.files.len());
    for path in &args.files {
        let input = ViewInput::read(path, arm.as_ref())
            .with_context(|| format!("cannot show `{}`", path.display()))?;
        inputs.push((path.display().to_string(), input));
    }
    let title = args.title.unwrap_or_else(|| {
        args.files
            .iter()
            .map(|p| {
                p.file_name().map_or_else(
                    || p.display().to_string(),
                    |n| n.to_string_lossy().into_owned(),
                )
            })
            .collect::<Vec<_>>()
            .join(" + ")
    });
    let mut scene = Scene::new(title);
    scene.set_up_axis(match args.up.as_str() {
        "x" => 0,
        "y" => 1,
        _ => 2,
    });
    // a recording without its arm is drawn on --arm, else on the first arm of the others
    scene.set_default_arm(arm.or_else(|| inputs.iter().find_map(|(_, i)| i.arm().cloned())));
    for (path, input) in inputs {
        scene
            .add(&path, input)
            .context("these files do not make one view")?;
    }
    if let Some(frames) = &args.frames {
        scene.check_frames(frames).context("--frames")?;
    }
    let out = match (&args.out, snapshots) {
        (Some(o), _) => Some(o.clone()),
        (None, false) => Some(PathBuf::from("view.html")),
        (None, true) => None,
    };
    if let Some(out) = out {
        let summary = write_html(&scene, &out)?;
        eprintln!("wrote {summary}");
    }
    if snapshots {
        let opts = SnapshotOptions {
            frames: args.frames.clone(),
            size,
            azimuth,
            elevation,
            ..SnapshotOptions::default()
        };
        for path in args.png.iter().chain(&args.svg) {
            write_snapshot(&scene, path, &opts)?;
            eprintln!("wrote {}", path.display());
        }
    }
    Ok(())
}
