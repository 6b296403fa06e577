//! Reading a finished dataset back for stats, export and reporting: every verified object's
//! table files, typed column access by name, and the run's manifest.

use super::compacted::Location;
use super::{read_parquet, Dataset, Manifest, Scan};
use crate::error::{Error, Result};
use arrow::array::{
    Array, ArrayRef, BooleanArray, FixedSizeListArray, Float64Array, ListArray, RecordBatch, StringArray,
};
use arrow::datatypes::DataType;
use std::path::{Path, PathBuf};

/// An error about the dataset at `path`.
pub fn data_err(path: &Path, message: impl Into<String>) -> Error {
    Error::Output {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// The dataset at `out`, read-only (nothing is created), with its objects verified.
pub fn open(out: &Path) -> Result<(Dataset, Scan)> {
    let dataset = Dataset::open(out)?;
    let scan = dataset.scan()?;
    Ok((dataset, scan))
}

/// The dataset's manifest: `manifest.json` (the shards' are not read then), else a shard's.
pub fn manifest(out: &Path) -> Result<Manifest> {
    let whole = out.join("manifest.json");
    if whole.is_file() {
        return crate::dataset::read_manifest(&whole);
    }
    let mut all = crate::dataset::read_manifests(out)?;
    all.sort_by_key(|(_, m)| m.shard.is_none());
    all.pop()
        .map(|(_, m)| m)
        .ok_or_else(|| data_err(out, "no manifest*.json here: is this a bimanus dataset directory?"))
}

/// One table file read whole, with typed column access that names the file on error.
pub struct Table {
    pub path: PathBuf,
    pub batch: RecordBatch,
}

impl Table {
    /// Reads the whole file.
    pub fn read(path: &Path) -> Result<Self> {
        Ok(Self {
            path: path.to_path_buf(),
            batch: read_parquet(path)?,
        })
    }

    /// Reads object `id`'s rows of `table`, from its own file or the compacted file holding
    /// them; `None` when the object has none.
    pub fn read_object(dataset: &Dataset, table: &str, id: &str) -> Result<Option<Self>> {
        let Some(location) = dataset.locate(table, id)? else {
            return Ok(None);
        };
        let path = match &location {
            Location::File(path) | Location::Rows { path, .. } => path.clone(),
        };
        Ok(Some(Self {
            batch: dataset.read_location(&location)?,
            path,
        }))
    }

    /// [`Table::read_object`] for an object that must have the table: its absence is an error
    /// naming the object and the table.
    pub fn read_required(dataset: &Dataset, table: &str, id: &str) -> Result<Self> {
        Self::read_object(dataset, table, id)?.ok_or_else(|| {
            data_err(
                &dataset.table_file(table, id),
                format!("object `{id}` has no {table} rows (no file, no compacted rows)"),
            )
        })
    }

    /// The number of rows.
    pub fn rows(&self) -> usize {
        self.batch.num_rows()
    }

    fn column(&self, name: &str) -> Result<&ArrayRef> {
        self.batch
            .column_by_name(name)
            .ok_or_else(|| data_err(&self.path, format!("no column `{name}`")))
    }

    fn typed<T: 'static>(&self, name: &str) -> Result<&T> {
        self.column(name)?
            .as_any()
            .downcast_ref::<T>()
            .ok_or_else(|| data_err(&self.path, format!("column `{name}` has an unexpected type")))
    }

    /// A utf8 column.
    pub fn strings(&self, name: &str) -> Result<Vec<String>> {
        let a = self.typed::<StringArray>(name)?;
        Ok((0..a.len()).map(|i| a.value(i).to_string()).collect())
    }

    /// A boolean column.
    pub fn bools(&self, name: &str) -> Result<Vec<bool>> {
        let a = self.typed::<BooleanArray>(name)?;
        Ok((0..a.len()).map(|i| a.value(i)).collect())
    }

    /// A numeric scalar column as f64 (nulls as NaN).
    pub fn floats(&self, name: &str) -> Result<Vec<f64>> {
        let c = self.column(name)?;
        Ok(as_f64(&self.path, name, c)?
            .iter()
            .map(|v| v.unwrap_or(f64::NAN))
            .collect())
    }

    /// Row `row` of a fixed-size or variable list column of numbers, as f64.
    pub fn vector(&self, name: &str, row: usize) -> Result<Vec<f64>> {
        let c = self.column(name)?;
        let values = if let Some(l) = c.as_any().downcast_ref::<FixedSizeListArray>() {
            l.value(row)
        } else if let Some(l) = c.as_any().downcast_ref::<ListArray>() {
            l.value(row)
        } else {
            return Err(data_err(&self.path, format!("column `{name}` is not a list")));
        };
        Ok(as_f64(&self.path, name, &values)?
            .iter()
            .map(|v| v.unwrap_or(f64::NAN))
            .collect())
    }

    /// The index of the row whose utf8 column `name` equals `value`.
    pub fn find(&self, name: &str, value: &str) -> Result<Option<usize>> {
        let a = self.typed::<StringArray>(name)?;
        Ok((0..a.len()).find(|&i| a.value(i) == value))
    }
}

fn as_f64(path: &Path, name: &str, a: &ArrayRef) -> Result<Float64Array> {
    let cast =
        arrow::compute::cast(a, &DataType::Float64).map_err(|e| data_err(path, format!("column `{name}`: {e}")))?;
    Ok(cast
        .as_any()
        .downcast_ref::<Float64Array>()
        .expect("cast to Float64 gives a Float64Array")
        .clone())
}
