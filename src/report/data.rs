//! Reading a finished dataset back for export and reporting: every complete object's table
//! files, typed column access by name, and the run's manifest.

use crate::error::{Error, Result};
use crate::output::finalise::read_parquet;
use crate::output::Dataset;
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

/// The dataset at `out`, read-only: no directories are created.
pub fn open(out: &Path) -> Result<Dataset> {
    if !out.join("_complete").is_dir() {
        return Err(data_err(
            out,
            "no _complete/ here: is this a bimanus dataset directory?",
        ));
    }
    Ok(Dataset {
        root: out.to_path_buf(),
    })
}

/// `(object_id, file)` of each complete object's file of `table` that exists.
pub fn table_files(dataset: &Dataset, table: &str) -> Vec<(String, PathBuf)> {
    dataset
        .complete_objects()
        .into_iter()
        .map(|id| {
            let f = dataset.table_file(table, &id);
            (id, f)
        })
        .filter(|(_, f)| f.exists())
        .collect()
}

/// The first manifest of the dataset (`manifest.json`, else a shard's).
pub fn manifest(out: &Path) -> Result<serde_json::Value> {
    let mut all = crate::job::read_manifests(out)?;
    all.sort_by_key(|m| m["shard"].is_null());
    all.pop()
        .ok_or_else(|| data_err(out, "no manifest*.json here: is this a bimanus dataset directory?"))
}

/// One table file read whole, with typed column access that names the file on error.
pub struct Table {
    pub path: PathBuf,
    pub batch: RecordBatch,
}

impl Table {
    pub fn read(path: &Path) -> Result<Self> {
        Ok(Self {
            path: path.to_path_buf(),
            batch: read_parquet(path)?,
        })
    }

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
