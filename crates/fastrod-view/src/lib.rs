//! See the arm in 3-D: a self-contained offline HTML viewer of fastrod's files, and static
//! PNG/SVG snapshots for papers.
//!
//! # Brief overview
//!
//! A [`Scene`] holds layers over one timeline, added from strain datasets, marker
//! recordings (measured markers, and ground truth when simulated) and reconstructions;
//! each addition is checked against the others (frames, times, arms). Then
//!
//! - [`write_html`] writes one HTML file with the data and the script inside (no network,
//!   no server, no script library: WebGL and canvas written by hand in `assets/`): the arm
//!   as a tube of its radius with a stripe along `d1` (so twist shows), director frames,
//!   measured markers with their frames, ground truth, base axes, grid and metric scale;
//!   orbit/pan/zoom, a timeline, the strains along the arm at the current frame and the
//!   errors over time; layers toggled in a legend. Arrays are quantised to 16 bits and
//!   deflated (see `encode.rs`): a 100-element arm over 10 000 frames stays a few MB.
//! - [`write_snapshot`] draws chosen frames as a 3-D projection into PNG or SVG with
//!   `plotters`, without a browser.
//!
//! ```no_run
//! use fastrod_view::{Scene, write_html};
//!
//! let mut scene = Scene::new("held-out trajectory");
//! scene.add_file("recording.npz".as_ref(), None)?;
//! scene.add_file("reconstruction.npz".as_ref(), None)?;
//! let summary = write_html(&scene, "view.html".as_ref())?;
//! println!("{summary}");
//! # Ok::<(), fastrod_view::ViewError>(())
//! ```
#![deny(missing_docs)]

mod encode;
mod error;
mod html;
mod scene;
mod snapshot;
pub mod style;

use std::path::Path;

pub use error::ViewError;
pub use html::{HtmlSummary, PageData, html_page, read_page, write_html};
pub use scene::{
    ArmTrack, CentrelineError, FileKind, Layer, LayerRole, MarkerTrack, Scene, ViewInput,
};
pub use snapshot::{SnapshotFormat, SnapshotOptions, write_snapshot};

use fastrod_io::{MarkerRecording, Reconstruction};

/// The view of a reconstructed recording, as `fastrod demo` writes it: the recording's
/// markers and ground truth with the reconstruction, in one page at `path`.
///
/// # Errors
/// [`ViewError`] when the two do not belong together or the page cannot be written.
pub fn write_reconstruction_view(
    path: &Path,
    title: &str,
    recording: (&str, &MarkerRecording),
    reconstruction: (&str, &Reconstruction),
) -> Result<HtmlSummary, ViewError> {
    let mut scene = Scene::new(title);
    scene.set_default_arm(Some(reconstruction.1.arm.clone()));
    scene.add_recording(recording.0, recording.1.clone())?;
    scene.add_reconstruction(reconstruction.0, reconstruction.1.clone())?;
    write_html(&scene, path)
}

/// Writes `bytes` to `path` atomically (`fastrod_io::atomic`): the file appears whole or not
/// at all.
pub(crate) fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), ViewError> {
    fastrod_io::atomic::write_bytes(path, bytes).map_err(ViewError::from)
}
