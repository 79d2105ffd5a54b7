//! FE-derived parameter sets (`corti fe --export`, `--fe-params`, the cochlea node's
//! `fe_params`): JSON files of [`FeSegments`], read and validated with the file named.

use std::path::{Path, PathBuf};

use corti_model::fe::reduce::{FeSegments, SegmentsError};

/// Why an FE parameter set cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum FeParamsError {
    /// The file cannot be read (missing, not a regular file, too large).
    #[error("reading FE parameter set: {0}")]
    Read(#[from] crate::file::FileError),
    /// The file is not a parameter set.
    #[error("parsing FE parameter set {path}: {why}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// serde_json's words.
        why: serde_json::Error,
    },
    /// The set is out of range.
    #[error("checking FE parameter set {path}: {why}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The field and its bound.
        why: SegmentsError,
    },
}

/// Reads and validates an exported FE segment set, naming the file in every error.
pub fn read_segments(path: &Path) -> Result<FeSegments, FeParamsError> {
    let text = crate::file::read_text(path)?;
    let set: FeSegments =
        serde_json::from_str(&text).map_err(|why| FeParamsError::Parse { path: path.to_path_buf(), why })?;
    set.validate().map_err(|why| FeParamsError::Invalid { path: path.to_path_buf(), why })?;
    Ok(set)
}
