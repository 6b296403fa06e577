//! Typed errors of the library. Each names the file or element at fault and what would fix it.

use std::io::Read;
use std::path::{Path, PathBuf};

/// The most bytes a text input (schedule, list file, profile, URDF, manifest) may hold: far
/// above any real one, and a bound on what `/dev/zero` or a runaway file can make us read.
pub const MAX_TEXT_BYTES: u64 = 64 << 20;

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
    /// An input path that cannot be read as given (not a regular file, too large, not UTF-8).
    #[error("{path}: {message}")]
    Input { path: PathBuf, message: String },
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

/// The text of a caught panic's payload (a `&str` or `String` message), or "unknown panic".
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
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

    /// True for a write that failed because the disk (or the user's quota) is full: the
    /// work is not bad input, and what was written before it stays valid.
    pub fn is_storage_full(&self) -> bool {
        let cause = match self {
            Error::Write { cause, .. } | Error::Io { cause, .. } => cause,
            _ => return false,
        };
        // ENOSPC 28 and EDQUOT 122 on Linux.
        cause.kind() == std::io::ErrorKind::StorageFull
            || cause.kind() == std::io::ErrorKind::QuotaExceeded
            || matches!(cause.raw_os_error(), Some(28 | 122))
    }

    /// A mesh-format error on `path`.
    pub fn mesh(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Mesh {
            path: path.into(),
            message: message.into(),
        }
    }
}

/// What kind of file `meta` describes, in words, for refusing anything but a regular file.
fn file_kind(meta: &std::fs::Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        if t.is_fifo() {
            return "a named pipe (FIFO)";
        }
        if t.is_socket() {
            return "a socket";
        }
        if t.is_char_device() || t.is_block_device() {
            return "a device";
        }
    }
    if meta.is_dir() {
        "a directory"
    } else {
        "not a regular file"
    }
}

/// The error for `path`, which is `meta`'s kind of file where `what` must be a regular file.
fn not_regular(path: &Path, what: &str, meta: &std::fs::Metadata) -> Error {
    Error::Input {
        path: path.to_path_buf(),
        message: format!(
            "{what} is {}, not a regular file; give the path of a file",
            file_kind(meta)
        ),
    }
}

/// Refuses `path` unless it is a regular file (symlinks followed): a FIFO blocks its reader
/// and a device such as `/dev/zero` never ends. A missing file is the usual I/O error.
pub fn require_regular_file(path: &Path, what: &str) -> Result<()> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.is_file() {
        Ok(())
    } else {
        Err(not_regular(path, what, &meta))
    }
}

/// Opens `path` for reading without blocking on a FIFO, and refuses it unless it is a regular
/// file; the check is on the opened file, so nothing can swap it in between.
fn open_regular(path: &Path, what: &str) -> Result<std::fs::File> {
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK);
    }
    let file = options.open(path).map_err(|e| Error::io(path, e))?;
    let meta = file.metadata().map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(not_regular(path, what, &meta));
    }
    Ok(file)
}

/// Reads `what` at `path` as UTF-8 text of at most `max_bytes`, refusing a FIFO, a device or
/// a directory before reading, and a larger file with a message naming the limit.
pub fn read_text_bounded(path: &Path, what: &str, max_bytes: u64) -> Result<String> {
    let file = open_regular(path, what)?;
    let mut bytes = Vec::new();
    file.take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > max_bytes {
        return Err(Error::Input {
            path: path.to_path_buf(),
            message: format!(
                "{what} is larger than {} MiB, more than any real one; check the path",
                max_bytes >> 20
            ),
        });
    }
    String::from_utf8(bytes).map_err(|e| Error::Input {
        path: path.to_path_buf(),
        message: format!(
            "{what} is not UTF-8 text (invalid byte at offset {}); save it as UTF-8",
            e.utf8_error().valid_up_to()
        ),
    })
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
