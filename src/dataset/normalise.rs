//! Dataset-wide normalisation over the complete objects (a failed object is final, not
//! pending): the maxima of the force closure residual, of sigma_min and of sigma_max over their
//! pairs, then each object's `pairs` file rewritten with the normalised metrics and the combined
//! score. The record names the dexterity normaliser it used, so a merge of shards or a rerun
//! with another one normalises again.
//!
//! The record `dataset.json` lists the objects it covered with the hash of each normalised
//! file. It is written (unfinished) before the first file is moved into place and again
//! (finished) after the last, so a kill at any point leaves every pairs file matching its
//! marker, this record or the one it supersedes, and the next run simply normalises again.

use super::compact::{commit_generation, glob_order, located, object_batch, CompactOptions, GenerationWriter};
use super::compacted::{without_object_column, Location};
use super::io::{encode_parquet, f64_column, parquet_from_bytes, write_file};
use super::records::{FileRecord, Normalisation, NORMALISATION_FORMAT};
use super::Dataset;
use crate::error::{Error, Result};
use crate::metrics::{DatasetNormaliser, DexterityNormaliser, Weights};
use crate::output::tables::NORMALISED_COLUMNS;
use arrow::array::{ArrayRef, Float64Array, RecordBatch};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

const RECORD_FILE: &str = "dataset.json";

/// The record in `dataset.json`, `None` when absent; a record that is there but not valid is
/// an error naming the file, since without it the normalised pairs files cannot be verified.
pub fn read_record(dataset: &Dataset) -> Result<Option<Normalisation>> {
    let path = dataset.root.join(RECORD_FILE);
    let text = match std::fs::read(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(Error::io(&path, e)),
    };
    match serde_json::from_slice::<Normalisation>(&text) {
        Ok(n) if n.format == NORMALISATION_FORMAT => Ok(Some(n)),
        parsed => Err(Error::Output {
            path,
            message: format!(
                "not a valid normalisation record ({}); it vouches for the normalised pairs files, so they \
                 cannot be verified without it. Restore it from a backup, or delete it and rerun the job: the \
                 objects whose pairs were normalised are then redone",
                match parsed {
                    Ok(n) => format!("format `{}`, expected `{NORMALISATION_FORMAT}`", n.format),
                    Err(e) => e.to_string(),
                }
            ),
        }),
    }
}

pub(super) fn write_record(dataset: &Dataset, record: &Normalisation) -> Result<()> {
    let text = serde_json::to_vec_pretty(record).expect("records serialise");
    dataset
        .write_atomic(&dataset.root.join(RECORD_FILE), &text, "the normalisation record")
        .map(drop)
}

/// True when `record` is finished, covers exactly `objects`, and each of their pairs files is
/// the one it normalised (same size and SHA-256): an object redone since then is not covered.
pub fn covers_in_place<'a>(
    dataset: &Dataset,
    record: &Normalisation,
    objects: impl Iterator<Item = &'a String>,
) -> bool {
    record.covers(objects)
        && record.objects.iter().all(|(id, r)| match dataset.locate("pairs", id) {
            Ok(Some(Location::File(file))) => r.mismatch(&file).is_none(),
            Ok(Some(Location::Rows { rows, .. })) => rows.source == *r,
            _ => false,
        })
}

/// Normalises every complete object's pairs against the maxima over them, `q_dexterity` by
/// `dexterity`, unless the finished record already covers exactly these objects with these
/// weights and this normaliser.
pub fn normalise(dataset: &Dataset, weights: &Weights, dexterity: DexterityNormaliser) -> Result<Normalisation> {
    let _lease = dataset.lease_normalisation()?;
    let scan = dataset.scan()?;
    let previous = scan.normalisation;
    let ids: Vec<&String> = scan.complete.keys().collect();
    if let Some(p) = &previous {
        if covers_in_place(dataset, p, ids.iter().copied())
            && p.weights == *weights
            && p.dexterity_normaliser == dexterity
        {
            return Ok(p.clone());
        }
    }
    let mut normaliser = DatasetNormaliser::with(dexterity);
    let mut pairs = 0;
    let mut compacted = false;
    for id in &ids {
        let location = located(dataset, "pairs", id)?;
        compacted |= !matches!(location, Location::File(_));
        let batch = dataset.read_location(&location)?;
        let path = dataset.table_file("pairs", id);
        pairs += batch.num_rows();
        let (fc, sigma) = (
            column(&batch, &path, "fc_residual")?,
            column(&batch, &path, "sigma_min")?,
        );
        // sigma_max is read only where it divides: `max_sigma_min` normalises a dataset
        // written before the column existed.
        let inv_max = match dexterity {
            DexterityNormaliser::MaxSigmaMax => Some(column(&batch, &path, "inv_sigma_max")?.values()),
            DexterityNormaliser::MaxSigmaMin => f64_column(&batch, "inv_sigma_max").map(|c| c.values()),
        };
        for (i, (f, s)) in fc.values().iter().zip(sigma.values()).enumerate() {
            normaliser.include(*f, *s, inv_max.map_or(0.0, |v| v[i]));
        }
    }
    let mut record = Normalisation {
        format: NORMALISATION_FORMAT.into(),
        finished: false,
        weights: *weights,
        dexterity_normaliser: dexterity,
        max_fc_residual: normaliser.max_fc,
        max_sigma_min: normaliser.max_sigma_min,
        max_sigma_max: normaliser.max_sigma_max,
        pairs,
        objects: BTreeMap::new(),
        superseded: previous.map(superseded_by).unwrap_or_default(),
    };
    if compacted {
        return normalise_compacted(dataset, &ids, &normaliser, record);
    }
    let (mut sources, mut locations) = (BTreeMap::new(), BTreeMap::new());
    for id in &ids {
        let Some(Location::File(target)) = dataset.locate("pairs", id)? else {
            unreachable!("every pairs table is a file when none is compacted")
        };
        let source = std::fs::read(&target).map_err(|e| Error::io(&target, e))?;
        sources.insert(id.to_string(), FileRecord::of(&source));
        locations.insert(id.to_string(), target.clone());
        let out = normalised_batch(&parquet_from_bytes(source, &target)?, &target, &normaliser, weights)?;
        let bytes = encode_parquet(&out).map_err(|e| Error::Output {
            path: target.clone(),
            message: e.to_string(),
        })?;
        let what = format!("the normalised pairs table of object `{id}`");
        record.objects.insert(
            id.to_string(),
            write_file(&dataset.staged_path(&target)?, &bytes, &what)?,
        );
    }
    write_record(dataset, &record)?;
    for id in record.objects.keys() {
        commit_under_lease(dataset, id, &sources[id], &locations[id])?;
    }
    finish_record(dataset, record)
}

fn finish_record(dataset: &Dataset, mut record: Normalisation) -> Result<Normalisation> {
    record.finished = true;
    record.superseded.clear();
    write_record(dataset, &record)?;
    Ok(record)
}

/// Normalises a dataset some of whose pairs rows are compacted: every object's normalised
/// rows go into a new compacted generation of the pairs table, committed as a compaction is
/// (see [`super::compact`]), between the unfinished and the finished record. Each object's
/// record is that of its normalised rows encoded alone, which the index keeps as their source.
fn normalise_compacted(
    dataset: &Dataset,
    ids: &[&String],
    normaliser: &DatasetNormaliser,
    mut record: Normalisation,
) -> Result<Normalisation> {
    let _exclusive = dataset.lease_exclusive(false)?;
    let mut writer = GenerationWriter::new(dataset, "pairs", CompactOptions::default())?;
    let order: Vec<String> = ids.iter().map(|id| id.to_string()).collect();
    for id in glob_order(&order) {
        let batch = object_batch(dataset, "pairs", &id)?;
        let path = dataset.table_file("pairs", &id);
        let out = normalised_batch(&without_object_column(&batch), &path, normaliser, &record.weights)?;
        let bytes = encode_parquet(&out).map_err(|e| Error::Output {
            path: path.clone(),
            message: e.to_string(),
        })?;
        let source = FileRecord::of(&bytes);
        record.objects.insert(id.clone(), source.clone());
        writer.push(&id, &out, source)?;
    }
    let generation = writer.finish()?;
    write_record(dataset, &record)?;
    commit_generation(dataset, "pairs", generation)?;
    finish_record(dataset, record)
}

/// Moves object `id`'s normalised pairs file into place while holding the object's lease,
/// after checking that its pairs file is still `source`, the one normalised: an object redone
/// by another process meanwhile is never overwritten with its old rows. While another run
/// holds the lease (it marks an object complete just before giving its lease back) this waits,
/// as processing does, and says so at once and every 30 s.
fn commit_under_lease(dataset: &Dataset, id: &str, source: &FileRecord, target: &Path) -> Result<()> {
    let target = target.to_path_buf();
    let refuse = |why: String| Error::Output {
        path: target.clone(),
        message: format!("cannot normalise object `{id}`: {why}; run `bimanus merge` again once it is done"),
    };
    let mut said = None::<std::time::Instant>;
    let _lease = loop {
        match dataset.lease_object(id)? {
            Ok(lease) => break lease,
            Err(held) => {
                if said.is_none_or(|t| t.elapsed() >= super::WAIT_REPORT_EVERY) {
                    eprintln!("normalising object `{id}`: waiting for its lease: {held}");
                    said = Some(std::time::Instant::now());
                }
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
        }
    };
    if let Some(change) = source.mismatch(&target) {
        return Err(refuse(format!("it was rewritten while normalising ({change})")));
    }
    let what = format!("the normalised pairs table of object `{id}`");
    dataset.commit_staged(&target, &what)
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
