//! Typed errors of the library. Each names the file or element at fault and what would fix it.

use std::path::PathBuf;

/// Everything that can go wrong while reading user input or running a stage.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{path}: cannot read file: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Mesh { path: PathBuf, message: String },
    #[error("{path}: {message}")]
    Urdf { path: PathBuf, message: String },
    #[error(
        "{urdf}: link `{link}` references mesh `{mesh}`, which does not exist (resolved to {resolved}); \
         add the file, or set `hands.allow_missing_meshes = true` in the schedule to go on with the link's primitive collisions alone"
    )]
    MissingMesh {
        urdf: PathBuf,
        link: String,
        mesh: String,
        resolved: PathBuf,
    },
    #[error("{path}: {message}")]
    Profile { path: PathBuf, message: String },
    #[error("{path}: {message}")]
    Schedule { path: PathBuf, message: String },
    #[error("{path}: {message}")]
    Output { path: PathBuf, message: String },
    #[error("object `{object}`: {message}")]
    Object { object: String, message: String },
    /// A bug caught at an object's boundary (a panic), reported as that object's failure.
    #[error("{0}")]
    Internal(String),
}

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// A mesh-format error on `path`.
    pub fn mesh(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Mesh {
            path: path.into(),
            message: message.into(),
        }
    }
}

/// Result with the library's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
