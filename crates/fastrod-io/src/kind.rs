//! What kind of fastrod file a path holds, told from its first bytes and the names of its
//! arrays, so that a command given the wrong file can say which file it got.

use std::io::Read;
use std::path::Path;

/// The files fastrod writes (docs/conventions.md §6).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FileKind {
    /// A strain dataset (`fastrod simulate`).
    StrainDataset,
    /// A marker recording (`fastrod markers`, `fastrod import`).
    MarkerRecording,
    /// Raw motion-capture poses only (`fastrod import` with an uncalibrated map).
    MocapRecording,
    /// A reconstruction (`fastrod reconstruct`).
    Reconstruction,
    /// A PCA strain basis (`fastrod reduce`).
    Basis,
    /// A training set (`fastrod sample`).
    TrainingSet,
    /// A trained model (`fastrod train`).
    Model,
    /// Posterior uncertainties (`fastrod reconstruct --covariance`).
    Uncertainty,
}

impl FileKind {
    /// What it is and which command writes it, for messages.
    #[must_use]
    pub fn describe(self) -> &'static str {
        match self {
            FileKind::StrainDataset => "a strain dataset (written by `fastrod simulate`)",
            FileKind::MarkerRecording => {
                "a marker recording (written by `fastrod markers` or `fastrod import`)"
            }
            FileKind::MocapRecording => {
                "raw motion-capture poses (written by `fastrod import` with an uncalibrated marker map)"
            }
            FileKind::Reconstruction => "a reconstruction (written by `fastrod reconstruct`)",
            FileKind::Basis => "a strain basis (written by `fastrod reduce`)",
            FileKind::TrainingSet => "a training set (written by `fastrod sample`)",
            FileKind::Model => "a model file (written by `fastrod train`)",
            FileKind::Uncertainty => {
                "posterior uncertainties (written by `fastrod reconstruct --covariance`)"
            }
        }
    }
}

/// The kind of file at `path`, or `None` when it is none of fastrod's (or unreadable).
#[must_use]
pub fn detect(path: &Path) -> Option<FileKind> {
    let mut head = [0u8; 4096];
    let n = std::fs::File::open(path).ok()?.read(&mut head).ok()?;
    let head = &head[..n];
    if head.len() > 9 && head[8] == b'{' {
        // safetensors: an 8-byte header length, then the JSON header
        let text = String::from_utf8_lossy(&head[8..]);
        return text.contains("fastrod-model").then_some(FileKind::Model);
    }
    if !head.starts_with(b"PK") {
        return None;
    }
    let file = std::fs::File::open(path).ok()?;
    let mut zip = zip::ZipArchive::new(file).ok()?;
    let names: Vec<String> = zip
        .file_names()
        .map(|n| n.trim_end_matches(".npy").to_string())
        .collect();
    let has = |n: &str| names.iter().any(|m| m == n);
    if has("format") {
        let mut bytes = Vec::new();
        zip.by_name("format.npy")
            .ok()?
            .read_to_end(&mut bytes)
            .ok()?;
        let text = String::from_utf8_lossy(&bytes).replace('\0', "");
        if text.contains("fastrod-training-set") || utf32_contains(&bytes, "fastrod-training-set") {
            return Some(FileKind::TrainingSet);
        }
        if text.contains("fastrod-basis") || utf32_contains(&bytes, "fastrod-basis") {
            return Some(FileKind::Basis);
        }
    }
    if has("marker_position") {
        Some(FileKind::MarkerRecording)
    } else if has("mocap_position") {
        Some(FileKind::MocapRecording)
    } else if has("J") && has("coefficients") && has("position") {
        Some(FileKind::Reconstruction)
    } else if has("kappa") && has("nu") {
        Some(FileKind::StrainDataset)
    } else if has("covariance") || has("strain_variance") {
        Some(FileKind::Uncertainty)
    } else {
        None
    }
}

/// Whether UTF-32LE `bytes` (a NumPy unicode array) hold `needle`.
fn utf32_contains(bytes: &[u8], needle: &str) -> bool {
    let text: String = bytes
        .chunks_exact(4)
        .filter_map(|c| char::from_u32(u32::from_le_bytes([c[0], c[1], c[2], c[3]])))
        .collect();
    text.contains(needle)
}
