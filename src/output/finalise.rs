//! Dataset-wide normalisation, once every object is complete: the maxima of the force
//! closure residual and of sigma_min over all pairs, then each object's `pairs` file rewritten
//! (atomically) with the normalised metrics and the combined score.

use super::dataset::{write_parquet, Dataset};
use super::tables::NORMALISED_COLUMNS;
use crate::error::{Error, Result};
use crate::metrics::score::{combined_score, normalised_dexterity, normalised_force_closure};
use crate::metrics::Weights;
use arrow::array::{Array, ArrayRef, Float64Array, RecordBatch};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use std::path::Path;
use std::sync::Arc;

/// Reads a whole Parquet file into one batch.
pub fn read_parquet(path: &Path) -> Result<RecordBatch> {
    let err = |e: &dyn std::fmt::Display| Error::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| err(&e))?;
    let schema = builder.schema().clone();
    let batches = builder
        .build()
        .map_err(|e| err(&e))?
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(|e| err(&e))?;
    arrow::compute::concat_batches(&schema, &batches).map_err(|e| err(&e))
}

/// A float64 column of `batch` by name.
pub fn f64_column<'a>(batch: &'a RecordBatch, name: &str) -> Option<&'a Float64Array> {
    batch.column_by_name(name)?.as_any().downcast_ref::<Float64Array>()
}

/// What finalisation found.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Normalisation {
    pub max_fc_residual: f64,
    pub max_sigma_min: f64,
    pub pairs: usize,
    pub objects: usize,
}

/// Normalises every complete object's pairs against the dataset maxima.
pub fn finalise(dataset: &Dataset, weights: &Weights) -> Result<Normalisation> {
    let objects = dataset.complete_objects();
    let files: Vec<_> = objects
        .iter()
        .map(|id| dataset.table_file("pairs", id))
        .filter(|p| p.exists())
        .collect();
    let (mut max_fc, mut max_sigma, mut pairs) = (0.0f64, 0.0f64, 0usize);
    for f in &files {
        let batch = read_parquet(f)?;
        pairs += batch.num_rows();
        for (col, max) in [("fc_residual", &mut max_fc), ("sigma_min", &mut max_sigma)] {
            if let Some(a) = f64_column(&batch, col) {
                for v in a.values().iter().filter(|v| v.is_finite()) {
                    *max = max.max(*v);
                }
            }
        }
    }
    for f in &files {
        let batch = read_parquet(f)?;
        let (Some(fc), Some(sigma), Some(t)) = (
            f64_column(&batch, "fc_residual"),
            f64_column(&batch, "sigma_min"),
            f64_column(&batch, "torque_t"),
        ) else {
            return Err(Error::Output {
                path: f.clone(),
                message: "pairs file lacks fc_residual, sigma_min or torque_t".into(),
            });
        };
        let q_for: Vec<f64> = fc
            .values()
            .iter()
            .map(|v| normalised_force_closure(*v, max_fc))
            .collect();
        let q_dex: Vec<f64> = sigma
            .values()
            .iter()
            .map(|v| normalised_dexterity(*v, max_sigma))
            .collect();
        let q_tor: Vec<f64> = t.values().to_vec();
        let score: Vec<f64> = (0..q_for.len())
            .map(|i| combined_score(q_for[i], q_dex[i], q_tor[i], weights))
            .collect();
        let replacements: [(&str, Vec<f64>); 4] = [
            (NORMALISED_COLUMNS[0], q_for),
            (NORMALISED_COLUMNS[1], q_dex),
            (NORMALISED_COLUMNS[2], q_tor),
            (NORMALISED_COLUMNS[3], score),
        ];
        let schema = batch.schema();
        let mut columns: Vec<ArrayRef> = batch.columns().to_vec();
        for (name, values) in replacements {
            if let Some((i, _)) = schema.column_with_name(name) {
                columns[i] = Arc::new(Float64Array::from(values));
            }
        }
        let out = RecordBatch::try_new(schema.clone(), columns).map_err(|e| Error::Output {
            path: f.clone(),
            message: e.to_string(),
        })?;
        let tmp = f.with_extension(format!("tmp.{}", std::process::id()));
        write_parquet(&tmp, &out)?;
        std::fs::rename(&tmp, f).map_err(|e| Error::io(f, e))?;
    }
    let summary = Normalisation {
        max_fc_residual: max_fc,
        max_sigma_min: max_sigma,
        pairs,
        objects: objects.len(),
    };
    let text = serde_json::to_vec_pretty(&serde_json::json!({
        "normalisation": summary,
        "weights": {"alpha": weights.alpha, "beta": weights.beta, "gamma": weights.gamma},
    }))
    .expect("json");
    super::dataset::write_atomic(&dataset.root.join("dataset.json"), &text)?;
    Ok(summary)
}
