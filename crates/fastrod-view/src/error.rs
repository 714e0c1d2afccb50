use thiserror::Error;

/// Why a view could not be made.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ViewError {
    /// A file could not be read (its schema is checked by `fastrod-io`).
    #[error(transparent)]
    Io(#[from] fastrod_io::IoError),
    /// The file is not a `.npz` archive at all.
    #[error(
        "`{path}` is not a .npz archive ({reason}); fastrod view takes strain datasets, marker recordings and reconstructions (.npz)"
    )]
    NotNpz {
        /// The file.
        path: String,
        /// What the archive reader said.
        reason: String,
    },
    /// A `.npz` archive of none of the three kinds the viewer shows.
    #[error(
        "`{path}` is none of the files fastrod view shows (it holds {arrays}): give a strain dataset (`kappa`, `nu`, …), a marker recording (`marker_position`, …) or a reconstruction (`position`, `coefficients`, `J`, …); see docs/conventions.md §6"
    )]
    UnknownKind {
        /// The file.
        path: String,
        /// The arrays it holds, comma-separated.
        arrays: String,
    },
    /// A file without frames.
    #[error("`{path}` has no frames to show")]
    Empty {
        /// The file.
        path: String,
    },
    /// Nothing to show.
    #[error(
        "no file to show: give at least one strain dataset, marker recording or reconstruction"
    )]
    NoLayers,
    /// Two files of one view have different numbers of frames.
    #[error(
        "`{path}` has {frames} frames but `{other}` has {other_frames}: a view shows files of one trajectory (a recording and its reconstructions), frame by frame"
    )]
    FrameCount {
        /// The file added.
        path: String,
        /// Its frames.
        frames: usize,
        /// The file already in the view.
        other: String,
        /// Its frames.
        other_frames: usize,
    },
    /// Two files of one view disagree on the time of a frame.
    #[error(
        "frame {frame} is at t = {time} s in `{path}` but at t = {other_time} s in `{other}`: a view shows files of one trajectory"
    )]
    TimeMismatch {
        /// The file added.
        path: String,
        /// The file already in the view.
        other: String,
        /// The first frame that differs.
        frame: usize,
        /// Its time in `path` \[s\].
        time: f64,
        /// Its time in `other` \[s\].
        other_time: f64,
    },
    /// Two files of one view were made for different arms.
    #[error("`{path}` and `{other}` were made for different arms: {difference}")]
    ArmMismatch {
        /// The file added.
        path: String,
        /// The file already in the view.
        other: String,
        /// The difference.
        difference: String,
    },
    /// Ground truth without an arm description to draw it on.
    #[error(
        "`{path}` carries ground truth but no arm description (`arm`): pass the arm (--arm <preset|file>) or view it with a reconstruction of it"
    )]
    NoArm {
        /// The file.
        path: String,
    },
    /// NaN or infinity in a posture or marker pose to draw.
    #[error("`{path}`: {what} holds NaN or infinity at frame {frame}")]
    NonFinite {
        /// The file.
        path: String,
        /// The quantity.
        what: String,
        /// The first such frame.
        frame: usize,
    },
    /// A frame index outside the trajectory.
    #[error("frame {frame} is out of range: the view has {frames} frames (0 to {last})", last = frames.saturating_sub(1))]
    FrameOutOfRange {
        /// The frame asked for.
        frame: usize,
        /// Frames in the view.
        frames: usize,
    },
    /// Text that is not a page written by `write_html`.
    #[error("not a fastrod view page: {0}")]
    Page(String),
    /// An option is out of range.
    #[error("{0}")]
    Option(String),
    /// A snapshot could not be drawn.
    #[error("cannot draw `{path}`: {message}")]
    Draw {
        /// The file.
        path: String,
        /// What the drawing backend said.
        message: String,
    },
}
