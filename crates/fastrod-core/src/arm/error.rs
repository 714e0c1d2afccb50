use thiserror::Error;

/// Why an arm description was refused.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ArmError {
    /// A field holds a value that cannot describe an arm.
    #[error("arm description: `{field}` {problem}")]
    Invalid {
        /// The field, as written in the file (e.g. `markers.arc_lengths[2]`).
        field: String,
        /// What is wrong and how to fix it.
        problem: String,
    },
    /// The text is not valid TOML for an arm description.
    #[error("arm description is not valid TOML: {0}")]
    Toml(String),
    /// The text is not valid JSON for an arm description.
    #[error("arm description is not valid JSON: {0}")]
    Json(String),
    /// The file could not be read or written.
    #[error("cannot access arm file `{path}`: {source}")]
    Io {
        /// The file.
        path: String,
        /// The error of the file system.
        source: std::io::Error,
    },
    /// Neither a preset nor a file of that name.
    #[error(
        "`{0}` is neither a built-in arm ({presets}) nor an arm file (.toml or .json)",
        presets = super::PRESETS.join(", ")
    )]
    Unknown(String),
}

impl ArmError {
    pub(crate) fn invalid(field: impl Into<String>, problem: impl Into<String>) -> ArmError {
        ArmError::Invalid {
            field: field.into(),
            problem: problem.into(),
        }
    }
}
