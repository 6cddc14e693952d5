//! Errors of this crate.

use std::path::PathBuf;

/// What can go wrong when loading the humanoid model.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// MuJoCo could not load the MJCF (from a file, or the embedded model).
    #[error("cannot load the MuJoCo model from {source_name}: {message}")]
    Load {
        /// The file, or "the embedded humanoid3d.xml".
        source_name: String,
        /// MuJoCo's message.
        message: String,
    },
    /// The model file does not exist or cannot be read.
    #[error("cannot read the MuJoCo model file {path}: {source}")]
    Read {
        /// The path given.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The model loaded, but it is not laid out like DeepMimic's humanoid3d (a name is
    /// missing, a joint has the wrong type, an actuator drives something unexpected, ...).
    #[error("the model is not the humanoid3d layout this crate expects: {0}")]
    Layout(String),
}
