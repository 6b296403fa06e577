//! Where an object's rows of a table live, once a dataset may be compacted: its own file
//! (`<table>/object=<id>/part-0.parquet` before the table was ever compacted,
//! `<table>/object-<id>.parquet` in a compacted table folder) or a run of rows in one of the
//! table's compacted files (`<table>/part-<k>.parquet`), as the compaction index
//! `_compaction.json` records them.
//!
//! The index records, per table, the generation of compacted files in the table's folder and,
//! while a compaction moves a new generation in, the one before; so whichever folder a crash
//! leaves in place, every object it holds is found and verified. Each object's entry keeps the
//! record (size, SHA-256) of the per-object file its rows came from: its marker's, or for
//! `pairs` the normalisation's, which is how a compacted object is tied to its marker.

use super::io::parquet_err;
use super::owner::Owner;
use super::records::FileRecord;
use super::Dataset;
use crate::error::{Error, Result};
use arrow::array::{ArrayRef, DictionaryArray, RecordBatch, StringArray};
use arrow::datatypes::{DataType, Field, Int32Type, Schema};
use parquet::arrow::arrow_reader::{ArrowReaderMetadata, ArrowReaderOptions, ParquetRecordBatchReaderBuilder};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// Format tag of the compaction index.
pub const COMPACTION_FORMAT: &str = "bimanus-compaction/1";
/// The compaction index, in the dataset's root.
pub const INDEX_FILE: &str = "_compaction.json";
/// The column that names each row's object in compacted table folders: the column that hive
/// partitioning (`object=<id>/`) gives readers of a table never compacted, with the type
/// pyarrow and pandas give it there (dictionary of utf8, int32 keys).
pub const OBJECT_COLUMN: &str = "object";

/// `_compaction.json`: per table, the compacted generation in its folder (and the one before,
/// while a compaction commits).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompactionIndex {
    pub format: String,
    pub written_by: Option<Owner>,
    pub tables: BTreeMap<String, TableGenerations>,
}

/// A table's compacted generations.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableGenerations {
    pub current: Generation,
    /// The generation `current` replaces, kept in the index until the folder holding
    /// `current` is in place.
    #[serde(default)]
    pub previous: Option<Generation>,
}

/// One set of compacted files of a table and the rows each object has in them.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Generation {
    pub files: Vec<CompactedFile>,
    pub objects: BTreeMap<String, ObjectRows>,
}

/// One compacted file: its name in the table folder, size and SHA-256, rows and row groups.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompactedFile {
    pub name: String,
    pub bytes: u64,
    pub sha256: String,
    pub rows: u64,
    pub row_groups: usize,
}

impl CompactedFile {
    fn record(&self) -> FileRecord {
        FileRecord {
            bytes: self.bytes,
            sha256: self.sha256.clone(),
        }
    }
}

/// One object's rows of a table: in row group `row_group` of file `file` (an index into the
/// generation's files), from row `offset` of that group, `rows` rows. Row groups never split an
/// object.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectRows {
    pub file: usize,
    pub row_group: usize,
    pub offset: usize,
    pub rows: usize,
    /// The per-object file these rows were written from.
    pub source: FileRecord,
}

/// Where an object's rows of one table are.
#[derive(Clone, Debug, PartialEq)]
pub enum Location {
    /// The object's own file.
    File(PathBuf),
    /// Rows of a compacted file.
    Rows {
        path: PathBuf,
        file: FileRecord,
        rows: ObjectRows,
    },
}

/// What a reading handle caches of compacted files: the index (reloaded when its file
/// changes), each file's Parquet metadata, and the last row group decoded per file, so that
/// reading objects in order decodes each row group once.
#[derive(Debug, Default)]
pub(super) struct RowsCache {
    index: Option<(Option<std::time::SystemTime>, u64, Option<Arc<CompactionIndex>>)>,
    metadata: HashMap<PathBuf, ArrowReaderMetadata>,
    decoded: HashMap<PathBuf, (usize, RecordBatch)>,
    /// Files hashed, by path, expected SHA-256 and modification time: whether they matched.
    verified: HashMap<(PathBuf, String, Option<std::time::SystemTime>), bool>,
}

/// A shared, lockable [`RowsCache`].
pub(super) type SharedRowsCache = Arc<Mutex<RowsCache>>;

impl Dataset {
    /// The file of object `id`'s `table` in a compacted table folder.
    pub fn flat_table_file(&self, table: &str, object_id: &str) -> PathBuf {
        self.root.join(table).join(format!("object-{object_id}.parquet"))
    }

    /// The first compacted file of `table`: present exactly when the table folder in place is
    /// a compacted one, whose objects are then written flat ([`Dataset::flat_table_file`]).
    pub fn table_is_compacted(&self, table: &str) -> bool {
        self.root.join(table).join(part_name(0)).is_file()
    }

    /// The index path.
    pub fn index_file(&self) -> PathBuf {
        self.root.join(INDEX_FILE)
    }

    /// The compaction index, `None` when the dataset was never compacted; an index that is
    /// there but not valid is an error naming it and what would fix it.
    pub fn compaction_index(&self) -> Result<Option<Arc<CompactionIndex>>> {
        let path = self.index_file();
        let meta = match std::fs::metadata(&path) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(Error::io(&path, e)),
        };
        let stamp = (meta.modified().ok(), meta.len());
        let mut cache = self.rows_cache.lock().expect("no panics while holding the cache");
        if let Some((m, l, index)) = &cache.index {
            if (*m, *l) == stamp {
                return Ok(index.clone());
            }
        }
        let text = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
        let index = match serde_json::from_slice::<CompactionIndex>(&text) {
            Ok(i) if i.format == COMPACTION_FORMAT => i,
            parsed => {
                return Err(Error::Output {
                    path,
                    message: format!(
                        "not a valid compaction index ({}); it locates the rows of the compacted tables, which \
                         cannot be read without it. Restore it from a backup, or delete it with the compacted \
                         files (`<table>/part-*.parquet`) and rerun the job to redo those objects",
                        match parsed {
                            Ok(i) => format!("format `{}`, expected `{COMPACTION_FORMAT}`", i.format),
                            Err(e) => e.to_string(),
                        }
                    ),
                })
            }
        };
        let index = Some(Arc::new(index));
        cache.index = Some((stamp.0, stamp.1, index.clone()));
        cache.metadata.clear();
        cache.decoded.clear();
        Ok(index)
    }

    /// Where object `id`'s rows of `table` are: its own file where there is one, else the
    /// first generation of the index whose file holding them is in place. `None` when
    /// neither is found.
    pub fn locate(&self, table: &str, object_id: &str) -> Result<Option<Location>> {
        for file in [
            self.table_file(table, object_id),
            self.flat_table_file(table, object_id),
        ] {
            if file.is_file() {
                return Ok(Some(Location::File(file)));
            }
        }
        let Some(index) = self.compaction_index()? else {
            return Ok(None);
        };
        let Some(gens) = index.tables.get(table) else {
            return Ok(None);
        };
        for generation in std::iter::once(&gens.current).chain(gens.previous.as_ref()) {
            let Some(rows) = generation.objects.get(object_id) else {
                continue;
            };
            let Some(file) = generation.files.get(rows.file) else {
                continue;
            };
            let path = self.root.join(table).join(&file.name);
            if self.file_matches(&path, &file.record()) {
                return Ok(Some(Location::Rows {
                    path,
                    file: file.record(),
                    rows: rows.clone(),
                }));
            }
        }
        Ok(None)
    }

    /// True when the file at `path` has the size and SHA-256 of `record`; each compacted file
    /// is hashed once per handle (and again only when its size or time changes).
    fn file_matches(&self, path: &Path, record: &FileRecord) -> bool {
        let Ok(meta) = std::fs::metadata(path) else {
            return false;
        };
        if meta.len() != record.bytes {
            return false;
        }
        let key = (path.to_path_buf(), record.sha256.clone(), meta.modified().ok());
        let mut cache = self.rows_cache.lock().expect("no panics while holding the cache");
        if let Some(ok) = cache.verified.get(&key) {
            return *ok;
        }
        let ok = record.mismatch(path).is_none();
        cache.verified.insert(key, ok);
        ok
    }

    /// The rows of object `id` at `location`, as a batch.
    pub fn read_location(&self, location: &Location) -> Result<RecordBatch> {
        match location {
            Location::File(path) => super::read_parquet(path),
            Location::Rows { path, rows, .. } if rows.rows == 0 => {
                let schema = self.file_metadata(path)?.schema().clone();
                Ok(RecordBatch::new_empty(schema))
            }
            Location::Rows { path, rows, .. } => {
                let group = self.row_group(path, rows.row_group)?;
                if rows.offset + rows.rows > group.num_rows() {
                    return Err(Error::Output {
                        path: path.clone(),
                        message: format!(
                            "row group {} has {} rows, the compaction index records rows {}..{} in it",
                            rows.row_group,
                            group.num_rows(),
                            rows.offset,
                            rows.offset + rows.rows
                        ),
                    });
                }
                Ok(group.slice(rows.offset, rows.rows))
            }
        }
    }

    /// Row group `group` of the compacted file at `path`, decoded (the last one asked for is
    /// cached).
    fn row_group(&self, path: &Path, group: usize) -> Result<RecordBatch> {
        let cache = self.rows_cache.lock().expect("no panics while holding the cache");
        if let Some((g, batch)) = cache.decoded.get(path) {
            if *g == group {
                return Ok(batch.clone());
            }
        }
        drop(cache);
        let metadata = self.file_metadata(path)?;
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let reader = ParquetRecordBatchReaderBuilder::new_with_metadata(file, metadata.clone())
            .with_row_groups(vec![group])
            .with_batch_size(usize::MAX >> 8)
            .build()
            .map_err(|e| parquet_err(path, e))?;
        let batches = reader
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(|e| parquet_err(path, e))?;
        let batch = arrow::compute::concat_batches(metadata.schema(), &batches).map_err(|e| parquet_err(path, e))?;
        let mut cache = self.rows_cache.lock().expect("no panics while holding the cache");
        cache.decoded.insert(path.to_path_buf(), (group, batch.clone()));
        Ok(batch)
    }

    /// The Parquet metadata of the compacted file at `path` (read once per handle).
    fn file_metadata(&self, path: &Path) -> Result<ArrowReaderMetadata> {
        if let Some(m) = self.rows_cache.lock().expect("no panics").metadata.get(path) {
            return Ok(m.clone());
        }
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let m = ArrowReaderMetadata::load(&file, ArrowReaderOptions::new()).map_err(|e| parquet_err(path, e))?;
        let mut cache = self.rows_cache.lock().expect("no panics while holding the cache");
        cache.metadata.insert(path.to_path_buf(), m.clone());
        Ok(m)
    }

    /// Writes the compaction index (atomically).
    pub(super) fn write_index(&self, index: &CompactionIndex) -> Result<()> {
        let text = serde_json::to_vec(index).expect("indexes serialise");
        self.write_atomic(&self.index_file(), &text, "the compaction index")
            .map(drop)
    }
}

/// The name of compacted file `k` of a table.
pub fn part_name(k: usize) -> String {
    format!("part-{k:05}.parquet")
}

/// The type of the object column of compacted tables.
pub fn object_column_type() -> DataType {
    DataType::Dictionary(Box::new(DataType::Int32), Box::new(DataType::Utf8))
}

/// `batch` (one object's rows) with the object column appended, as the rows of a compacted
/// table folder carry it; unchanged when it has one.
pub fn with_object_column(batch: &RecordBatch, object_id: &str, path: &Path) -> Result<RecordBatch> {
    if batch.schema().column_with_name(OBJECT_COLUMN).is_some() {
        return Ok(batch.clone());
    }
    let keys = arrow::array::Int32Array::from(vec![0; batch.num_rows()]);
    let values: ArrayRef = Arc::new(StringArray::from(vec![object_id]));
    let column: ArrayRef =
        Arc::new(DictionaryArray::<Int32Type>::try_new(keys, values).map_err(|e| parquet_err(path, e))?);
    let mut fields: Vec<Field> = batch.schema().fields().iter().map(|f| f.as_ref().clone()).collect();
    fields.push(Field::new(OBJECT_COLUMN, object_column_type(), false));
    let mut columns = batch.columns().to_vec();
    columns.push(column);
    RecordBatch::try_new(Arc::new(Schema::new(fields)), columns).map_err(|e| parquet_err(path, e))
}

/// `batch` without the object column (what a per-object file of a table never compacted holds).
pub fn without_object_column(batch: &RecordBatch) -> RecordBatch {
    match batch.schema().index_of(OBJECT_COLUMN) {
        Ok(i) => {
            let mut b = batch.clone();
            b.remove_column(i);
            b
        }
        Err(_) => batch.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_object_column_is_added_once_and_removed() {
        let batch =
            RecordBatch::try_from_iter([("pair_id", Arc::new(StringArray::from(vec!["a/1", "a/2"])) as ArrayRef)])
                .unwrap();
        let with = with_object_column(&batch, "a", Path::new("x")).unwrap();
        assert_eq!(with.num_columns(), 2);
        assert_eq!(with.schema().field(1).data_type(), &object_column_type());
        let again = with_object_column(&with, "a", Path::new("x")).unwrap();
        assert_eq!(again.num_columns(), 2, "added twice");
        let cast = arrow::compute::cast(with.column(1), &DataType::Utf8).unwrap();
        let names = cast.as_any().downcast_ref::<StringArray>().unwrap();
        assert_eq!((names.value(0), names.value(1)), ("a", "a"));
        assert_eq!(without_object_column(&with), batch);
    }

    #[test]
    fn part_names_sort_in_file_order() {
        let names: Vec<String> = [0, 9, 10, 99_999].map(part_name).to_vec();
        let mut sorted = names.clone();
        sorted.sort();
        assert_eq!(names, sorted);
    }
}
