use fastrod_core::{ArmError, FrameError};
use thiserror::Error;

/// Why a file could not be read or written.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum IoError {
    /// The file system refused.
    #[error("cannot access `{path}`: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error of the file system.
        source: std::io::Error,
    },
    /// Not a readable `.npz` archive (truncated, corrupt, or another format).
    #[error("`{path}` is not a readable .npz archive ({reason}); was it written completely?")]
    NotNpz {
        /// The file.
        path: String,
        /// What the reader said.
        reason: String,
    },
    /// A required array is absent.
    #[error("`{path}` has no array `{array}`{hint}")]
    MissingArray {
        /// The file.
        path: String,
        /// The array.
        array: String,
        /// How to fix it (may be empty).
        hint: String,
    },
    /// An array has the wrong shape.
    #[error("`{path}`: array `{array}` has shape {got:?}, expected {expected}")]
    Shape {
        /// The file.
        path: String,
        /// The array.
        array: String,
        /// The expected shape, with names (`(T, 3, n+1) = (120, 3, 101)`).
        expected: String,
        /// The shape found.
        got: Vec<usize>,
    },
    /// An array has an element type that cannot be read as the schema needs.
    #[error("`{path}`: array `{array}` cannot be read: {reason}")]
    DType {
        /// The file.
        path: String,
        /// The array.
        array: String,
        /// What is wrong.
        reason: String,
    },
    /// NaN or infinity where the schema needs finite numbers.
    #[error("`{path}`: array `{array}` holds NaN or infinity (first at frame {frame})")]
    NonFinite {
        /// The file.
        path: String,
        /// The array.
        array: String,
        /// First frame with a non-finite value.
        frame: usize,
    },
    /// A marker frame is invalid.
    #[error("`{path}`, frame {frame}: {source}")]
    Frame {
        /// The file.
        path: String,
        /// The frame.
        frame: usize,
        /// What is wrong with it.
        source: FrameError,
    },
    /// The embedded arm description is invalid.
    #[error("`{path}`: the embedded arm description is invalid: {source}")]
    Arm {
        /// The file.
        path: String,
        /// The error.
        source: ArmError,
    },
    /// The file was made for another arm than the one given.
    #[error(
        "`{path}` was made for another arm than `{arm}`: {difference}; use the arm the file was made for"
    )]
    ArmMismatch {
        /// The file.
        path: String,
        /// The arm given.
        arm: String,
        /// The first difference.
        difference: String,
    },
    /// The file is readable but its contents contradict each other or the schema.
    #[error("`{path}`: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// What is wrong and how to fix it.
        message: String,
    },
}

impl IoError {
    /// The underlying file-system error (or this error as one), for callers whose own
    /// message names the file already.
    #[must_use]
    pub fn into_io(self) -> std::io::Error {
        match self {
            IoError::Io { source, .. } => source,
            other => std::io::Error::other(other.to_string()),
        }
    }
}
