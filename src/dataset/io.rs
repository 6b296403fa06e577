//! Table and file I/O of a dataset: Parquet encoded in memory (so its size and SHA-256 are
//! known before it touches the disk) and read back whole, and files written and synced with
//! errors that say what was being written.

use super::records::FileRecord;
use crate::error::{Error, Result};
use arrow::array::{Float64Array, RecordBatch};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use std::io::Write;
use std::path::Path;

pub(super) fn parquet_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// `batch` as the bytes of one Parquet file (see [`writer_properties`]). The parquet crate
/// (60) does not write page checksums, so files are guarded by the SHA-256 in their marker
/// instead.
pub fn encode_parquet(batch: &RecordBatch) -> std::result::Result<Vec<u8>, parquet::errors::ParquetError> {
    let props = writer_properties(&batch.schema())?.build();
    let mut writer = ArrowWriter::try_new(Vec::new(), batch.schema(), Some(props))?;
    writer.write(batch)?;
    writer.into_inner()
}

/// The zstd level of every table file: level 9 writes the tables about a tenth smaller than
/// level 3 and still far faster than the pipeline makes rows.
const ZSTD_LEVEL: i32 = 9;

/// The encoding of every table file of `schema`, per-object and compacted alike: zstd over
/// plain floats (leaf columns of lists included), delta-encoded integers and dictionary-encoded
/// text. Plain beats dictionary and byte-stream-split for the floats under zstd: an enclosed
/// point's coordinates repeat for every grasp that encloses it, and zstd finds those 12-byte
/// runs again, as it finds the zero low halves of float64 values that came from float32
/// (contact positions and normals). Every reader (pyarrow, polars, pandas, DuckDB) reads these
/// encodings, and the values are unchanged.
pub fn writer_properties(
    schema: &arrow::datatypes::Schema,
) -> std::result::Result<parquet::file::properties::WriterPropertiesBuilder, parquet::errors::ParquetError> {
    use parquet::basic::{Encoding, Type, ZstdLevel};
    let mut props = WriterProperties::builder().set_compression(Compression::ZSTD(ZstdLevel::try_new(ZSTD_LEVEL)?));
    let descriptor = parquet::arrow::ArrowSchemaConverter::new().convert(schema)?;
    for column in descriptor.columns() {
        let encoding = match column.physical_type() {
            Type::FLOAT | Type::DOUBLE => Encoding::PLAIN,
            Type::INT32 | Type::INT64 => Encoding::DELTA_BINARY_PACKED,
            _ => continue,
        };
        props = props
            .set_column_dictionary_enabled(column.path().clone(), false)
            .set_column_encoding(column.path().clone(), encoding);
    }
    Ok(props)
}

/// Writes `bytes` to `path` and syncs them; `what` names the content for the error message.
pub fn write_file(path: &Path, bytes: &[u8], what: &str) -> Result<FileRecord> {
    std::fs::File::create(path)
        .and_then(|mut f| {
            f.write_all(bytes)?;
            f.sync_all()
        })
        .map_err(|e| Error::write(path, what, e))?;
    Ok(FileRecord::of(bytes))
}

/// Test-only: set (to anything) to make every hard link fail as on a file system without them.
pub const NO_HARDLINKS_ENV: &str = "BIMANUS_TEST_NO_HARDLINKS";

/// Creates `path` holding `bytes` unless it exists (`Ok(false)`). The bytes go to `scratch`
/// first and are hard-linked to `path`; link(2) fails on an existing target, atomically on
/// local file systems and NFS, and `path` is never seen half written. Where hard links are not
/// supported, `path` is created with `create_new` (as atomic) and written in place; readers
/// tolerate that brief half-written window.
pub fn create_exclusive(path: &Path, scratch: &Path, bytes: &[u8], what: &str) -> Result<bool> {
    write_file(scratch, bytes, what)?;
    let linked = hard_link(scratch, path);
    let _ = std::fs::remove_file(scratch);
    let written = match linked {
        Err(e) if links_unsupported(&e) => write_new(path, bytes),
        other => other.map(|()| true),
    };
    match written {
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => Ok(false),
        other => other.map_err(|e| Error::write(path, what, e)),
    }
}

fn hard_link(from: &Path, to: &Path) -> std::io::Result<()> {
    if std::env::var_os(NO_HARDLINKS_ENV).is_some() {
        #[cfg(unix)]
        return Err(std::io::Error::from_raw_os_error(libc::EPERM));
        #[cfg(not(unix))]
        return Err(std::io::ErrorKind::Unsupported.into());
    }
    std::fs::hard_link(from, to)
}

/// True for the errors link(2) gives on a file system without hard links (FAT, some FUSE and
/// SMB mounts): EPERM, EOPNOTSUPP/ENOTSUP, ENOSYS.
fn links_unsupported(e: &std::io::Error) -> bool {
    #[cfg(unix)]
    if let Some(code) = e.raw_os_error() {
        return [libc::EPERM, libc::EOPNOTSUPP, libc::ENOTSUP, libc::ENOSYS].contains(&code);
    }
    e.kind() == std::io::ErrorKind::Unsupported
}

/// Creates `path` (failing when it exists), writes `bytes` and syncs them; a failed write
/// (a full disk) removes the file it created, so no half-written lease or settings stays.
fn write_new(path: &Path, bytes: &[u8]) -> std::io::Result<bool> {
    let mut f = std::fs::OpenOptions::new().write(true).create_new(true).open(path)?;
    if let Err(e) = f.write_all(bytes).and_then(|()| f.sync_all()) {
        drop(f);
        let _ = std::fs::remove_file(path);
        return Err(e);
    }
    Ok(true)
}

/// Writes `batch` as one Parquet file at `path` and syncs it.
pub fn write_parquet(path: &Path, batch: &RecordBatch) -> Result<FileRecord> {
    let bytes = encode_parquet(batch).map_err(|e| parquet_err(path, e))?;
    write_file(path, &bytes, "a Parquet table")
}

/// Reads a whole Parquet file into one batch.
pub fn read_parquet(path: &Path) -> Result<RecordBatch> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parquet_from_bytes(bytes, path)
}

/// The rows of a Parquet file already read into memory (`path` names it in errors): a caller
/// that also hashes the file reads it once.
pub fn parquet_from_bytes(bytes: Vec<u8>, path: &Path) -> Result<RecordBatch> {
    let builder =
        ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(bytes)).map_err(|e| parquet_err(path, e))?;
    let schema = builder.schema().clone();
    let batches = builder
        .build()
        .map_err(|e| parquet_err(path, e))?
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(|e| parquet_err(path, e))?;
    arrow::compute::concat_batches(&schema, &batches).map_err(|e| parquet_err(path, e))
}

/// A float64 column of `batch` by name.
pub fn f64_column<'a>(batch: &'a RecordBatch, name: &str) -> Option<&'a Float64Array> {
    batch.column_by_name(name)?.as_any().downcast_ref::<Float64Array>()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bug: without hard links a lease or the settings could not be created; the fallback
    /// (`create_new`) creates the file once and refuses a second writer.
    #[test]
    fn exclusive_creation_without_hard_links_creates_once() {
        let dir = std::env::temp_dir().join(format!("bimanus-io-{}-nolink", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let (path, scratch) = (dir.join("x.lease"), dir.join("scratch"));
        assert!(write_new(&path, b"first").unwrap(), "first creation");
        let second = write_new(&path, b"second").unwrap_err();
        assert_eq!(second.kind(), std::io::ErrorKind::AlreadyExists);
        assert!(
            !create_exclusive(&path, &scratch, b"third", "a lease").unwrap(),
            "linked over"
        );
        assert_eq!(std::fs::read(&path).unwrap(), b"first");
        assert!(!scratch.exists(), "scratch left");
        #[cfg(unix)]
        assert!(links_unsupported(&std::io::Error::from_raw_os_error(libc::EPERM)));
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Bug: a full disk was reported as "cannot read file", with the OS text twice.
    #[test]
    fn a_full_disk_is_reported_as_a_write_error_saying_what_was_written() {
        let full = Path::new("/dev/full");
        if !full.exists() {
            eprintln!("skipped: no /dev/full here");
            return;
        }
        let e = write_file(full, b"x", "the pairs table of object `box`")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("cannot write the pairs table of object `box`") && e.contains("disk is full"),
            "{e}"
        );
        assert_eq!(e.matches("No space left").count(), 0, "OS text repeated: {e}");
    }
}
