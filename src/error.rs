//! Typed errors of the library. Each names the file or element at fault and what would fix it.

use std::path::PathBuf;

/// Everything that can go wrong while reading user input or running a stage.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Reading failed. The OS error is in the message, not also chained as a source, so
    /// `{:#}` printing does not repeat it.
    #[error("{path}: cannot read file: {}", describe_io(.cause))]
    Io { path: PathBuf, cause: std::io::Error },
    /// Writing `what` to `path` failed, for the reason given in words.
    #[error("{path}: cannot write {what}: {}", describe_io(.cause))]
    Write {
        path: PathBuf,
        what: String,
        cause: std::io::Error,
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
    /// A scene export cannot go on: `path` is the dataset file at fault (or lacking).
    #[error("{path}: {message}")]
    Export { path: PathBuf, message: String },
    /// The pair asked for is not in its object's pairs table.
    #[error(
        "{table}: no pair `{pair}` in this dataset (its pairs look like {examples}); \
         take a `pair_id` from the pairs table, e.g. with `bimanus report` or a Parquet reader"
    )]
    PairNotFound {
        table: PathBuf,
        pair: String,
        examples: String,
    },
    /// A bug caught at an object's boundary (a panic), reported as that object's failure.
    #[error("{0}")]
    Internal(String),
}

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, cause: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            cause,
        }
    }

    /// A write error on `path` while writing `what` (e.g. "the pairs table of object `box`").
    pub fn write(path: impl Into<PathBuf>, what: impl Into<String>, cause: std::io::Error) -> Self {
        Error::Write {
            path: path.into(),
            what: what.into(),
            cause,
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

/// An I/O error in words a user can act on; the OS text only where no better one is known.
pub fn describe_io(e: &std::io::Error) -> String {
    use std::io::ErrorKind as K;
    match e.kind() {
        K::NotFound => "no such file or directory (a parent directory is missing?)".into(),
        K::PermissionDenied | K::ReadOnlyFilesystem => {
            "permission denied: the directory is read-only or belongs to another user".into()
        }
        K::StorageFull => "the disk is full (no space left on device); free space and rerun to resume".into(),
        K::QuotaExceeded => "the disk quota is exceeded; free space and rerun to resume".into(),
        K::NotADirectory => "a path component is a file, not a directory".into(),
        K::AlreadyExists => "a file is in the way where a directory belongs".into(),
        K::IsADirectory => "it is a directory, not a file".into(),
        _ => e.to_string(),
    }
}

/// Result with the library's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
