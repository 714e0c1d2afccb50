//! Why a reduction, sampling, training run or model file failed.

use fastrod_core::{ArmError, FrameError, StrainComponent};
use fastrod_io::IoError;
use thiserror::Error;

/// Every failure of `fastrod-learn` that user input can cause.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum LearnError {
    /// The dataset has too few frames for the requested number of basis functions.
    #[error(
        "component {component}: the dataset has {frames} frames, which determine at most {available} basis functions, but {requested} were requested; simulate more frames or ask for fewer components"
    )]
    TooFewFrames {
        /// The strain component.
        component: StrainComponent,
        /// Frames in the dataset.
        frames: usize,
        /// Basis functions the frames can determine (`frames − 1`, or fewer when the
        /// profiles are linearly dependent).
        available: usize,
        /// Basis functions asked for.
        requested: usize,
    },
    /// A per-component count list does not match the arm's free components.
    #[error(
        "{got} component counts given but the arm `{arm}` has {expected} free strain components ({names}); give one count, or one per free component"
    )]
    ComponentCounts {
        /// The arm.
        arm: String,
        /// Free components of the arm.
        expected: usize,
        /// Counts given.
        got: usize,
        /// Their names.
        names: String,
    },
    /// An option is out of its range.
    #[error("option `{option}` {problem}")]
    Option {
        /// The setting, in library terms (`TrainOptions::epochs`; a command line maps it
        /// to its flag).
        option: &'static str,
        /// What is wrong and the accepted range.
        problem: String,
    },
    /// A strain frame of the dataset is on another grid or holds NaN.
    #[error("dataset frame {frame}: {problem}")]
    Dataset {
        /// The frame.
        frame: usize,
        /// What is wrong and how to fix it.
        problem: String,
    },
    /// A marker frame is unusable for the network.
    #[error("frame {frame}: {source}")]
    Frame {
        /// The frame.
        frame: usize,
        /// What is wrong.
        source: FrameError,
    },
    /// A recording was made for another arm or marker layout than the model.
    #[error(
        "the model was trained for the arm `{model_arm}` but the recording {difference}; use a model trained for this arm and marker layout"
    )]
    ArmMismatch {
        /// The model's arm.
        model_arm: String,
        /// What differs.
        difference: String,
    },
    /// A file could not be read or written, or breaks its schema.
    #[error(transparent)]
    Io(#[from] IoError),
    /// An arm description embedded in a file is invalid.
    #[error("`{path}`: the embedded arm description is invalid: {source}")]
    Arm {
        /// The file.
        path: String,
        /// The error.
        source: ArmError,
    },
    /// A model file is truncated, corrupted or not a fastrod model.
    #[error("`{path}` is not a usable fastrod model: {problem}")]
    Model {
        /// The file.
        path: String,
        /// What is wrong and how to fix it.
        problem: String,
    },
    /// A basis or training-set file breaks its schema.
    #[error("`{path}`: {problem}")]
    File {
        /// The file.
        path: String,
        /// What is wrong and how to fix it.
        problem: String,
    },
    /// Training produced NaN or infinity.
    #[error(
        "training diverged at epoch {epoch} (loss {loss}); lower the learning rate (`TrainOptions::learning_rate`) or check the training set"
    )]
    Diverged {
        /// The epoch.
        epoch: usize,
        /// The last loss.
        loss: f64,
    },
}
