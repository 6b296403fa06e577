//! Dataset-wide normalisation over the complete objects (a failed object is final, not
//! pending): the maxima of the force closure residual and of sigma_min over their pairs, then
//! each object's `pairs` file rewritten with the normalised metrics and the combined score.
//!
//! The record `dataset.json` lists the objects it covered with the hash of each normalised
//! file. It is written (unfinished) before the first file is moved into place and again
//! (finished) after the last, so a kill at any point leaves every pairs file matching its
//! marker, this record or the one it supersedes, and the next run simply normalises again.

use super::io::{encode_parquet, f64_column, read_parquet, write_file};
use super::records::{FileRecord, Normalisation, NORMALISATION_FORMAT};
use super::Dataset;
use crate::error::{Error, Result};
use crate::metrics::{DatasetNormaliser, Weights};
use crate::output::tables::NORMALISED_COLUMNS;
use arrow::array::{ArrayRef, Float64Array, RecordBatch};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

const RECORD_FILE: &str = "dataset.json";
/// How long a run waits for another process's normalisation of the same dataset.
const LEASE_PATIENCE: Duration = Duration::from_secs(600);

/// The record in `dataset.json`, `None` when absent or not valid.
pub fn read_record(dataset: &Dataset) -> Option<Normalisation> {
    let text = std::fs::read(dataset.root.join(RECORD_FILE)).ok()?;
    serde_json::from_slice::<Normalisation>(&text)
        .ok()
        .filter(|n| n.format == NORMALISATION_FORMAT)
}

pub(super) fn write_record(dataset: &Dataset, record: &Normalisation) -> Result<()> {
    let text = serde_json::to_vec_pretty(record).expect("records serialise");
    dataset
        .write_atomic(&dataset.root.join(RECORD_FILE), &text, "the normalisation record")
        .map(drop)
}

/// Normalises every complete object's pairs against the maxima over them, unless the
/// finished record already covers exactly these objects with these weights.
pub fn normalise(dataset: &Dataset, weights: &Weights) -> Result<Normalisation> {
    let _lease = dataset
        .lease_normalisation(LEASE_PATIENCE)?
        .map_err(|held| Error::Output {
            path: dataset.root.clone(),
            message: format!("cannot normalise: the normalisation lease is {held}"),
        })?;
    let scan = dataset.scan()?;
    let previous = scan.normalisation;
    let ids: Vec<&String> = scan.complete.keys().collect();
    if let Some(p) = &previous {
        let in_place = p
            .objects
            .iter()
            .all(|(id, r)| r.mismatch(&dataset.table_file("pairs", id)).is_none());
        if p.covers(ids.iter().copied()) && p.weights == *weights && in_place {
            return Ok(p.clone());
        }
    }
    let mut normaliser = DatasetNormaliser::default();
    let mut pairs = 0;
    for id in &ids {
        let path = dataset.table_file("pairs", id);
        let batch = read_parquet(&path)?;
        pairs += batch.num_rows();
        let (fc, sigma) = (
            column(&batch, &path, "fc_residual")?,
            column(&batch, &path, "sigma_min")?,
        );
        for (f, s) in fc.values().iter().zip(sigma.values()) {
            normaliser.include(*f, *s);
        }
    }
    let mut objects = BTreeMap::new();
    for id in &ids {
        let target = dataset.table_file("pairs", id);
        let out = normalised_batch(&read_parquet(&target)?, &target, &normaliser, weights)?;
        let bytes = encode_parquet(&out).map_err(|e| Error::Output {
            path: target.clone(),
            message: e.to_string(),
        })?;
        let what = format!("the normalised pairs table of object `{id}`");
        objects.insert(
            id.to_string(),
            write_file(&dataset.staged_path(&target)?, &bytes, &what)?,
        );
    }
    let mut record = Normalisation {
        format: NORMALISATION_FORMAT.into(),
        finished: false,
        weights: *weights,
        max_fc_residual: normaliser.max_fc,
        max_sigma_min: normaliser.max_sigma,
        pairs,
        objects,
        superseded: previous.map(superseded_by).unwrap_or_default(),
    };
    write_record(dataset, &record)?;
    for id in record.objects.keys() {
        let what = format!("the normalised pairs table of object `{id}`");
        dataset.commit_staged(&dataset.table_file("pairs", id), &what)?;
    }
    record.finished = true;
    record.superseded.clear();
    write_record(dataset, &record)?;
    Ok(record)
}

/// Every file `previous` accepts, to be accepted while its successor is moved into place.
fn superseded_by(previous: Normalisation) -> BTreeMap<String, Vec<FileRecord>> {
    let mut all = previous.superseded;
    for (id, r) in previous.objects {
        all.entry(id).or_default().push(r);
    }
    all
}

fn column<'a>(batch: &'a RecordBatch, path: &Path, name: &str) -> Result<&'a Float64Array> {
    f64_column(batch, name).ok_or_else(|| Error::Output {
        path: path.to_path_buf(),
        message: format!("pairs file lacks the float64 column `{name}`"),
    })
}

/// `batch` with the normalised metric columns and the score filled in.
fn normalised_batch(
    batch: &RecordBatch,
    path: &Path,
    normaliser: &DatasetNormaliser,
    weights: &Weights,
) -> Result<RecordBatch> {
    let (fc, sigma, t) = (
        column(batch, path, "fc_residual")?,
        column(batch, path, "sigma_min")?,
        column(batch, path, "torque_t")?,
    );
    let rows: Vec<_> = (0..batch.num_rows())
        .map(|i| normaliser.normalise_values(fc.value(i), sigma.value(i), t.value(i), weights))
        .collect();
    let values: [Vec<f64>; 4] = [
        rows.iter().map(|n| n.q_force_closure).collect(),
        rows.iter().map(|n| n.q_dexterity).collect(),
        rows.iter().map(|n| n.q_torque).collect(),
        rows.iter().map(|n| n.score).collect(),
    ];
    let schema = batch.schema();
    let mut columns: Vec<ArrayRef> = batch.columns().to_vec();
    for (name, v) in NORMALISED_COLUMNS.iter().zip(values) {
        if let Some((i, _)) = schema.column_with_name(name) {
            columns[i] = Arc::new(Float64Array::from(v));
        }
    }
    RecordBatch::try_new(schema.clone(), columns).map_err(|e| Error::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}
