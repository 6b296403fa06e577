//! The dataset directory, one implementation for every reader and writer (run, merge, stats,
//! report, export):
//!
//! ```text
//! <table>/object=<id>/part-0.parquet   one file per table and object (hive partitioning)
//! _complete/<id>.json                  completion marker: provenance, size and SHA-256 per file
//! _settings.json                       the settings every writer must share
//! _leases/                             per-object and normalisation leases (their owner)
//! _plans/<hash>.json                   each run's full object list and shard count
//! .staging/<host>/<pid>.<key>.<token>/ files being written, renamed into place when whole
//! manifest*.json, dataset.json         run manifests, the normalisation record
//! ```
//!
//! Nothing partial is ever inside a table folder: files are staged under `.staging/`, which
//! Parquet readers skip (leading `.`), and renamed into place. An object counts as complete
//! only when its marker parses and every file it records has the recorded size and hash.

pub mod compact;
pub mod compacted;
pub mod io;
pub mod normalise;
pub mod owner;
pub mod plan;
pub mod read;
pub mod recorded;
pub mod records;

pub use io::{create_exclusive, encode_parquet, f64_column, read_parquet, write_file, write_parquet};
pub use normalise::normalise;
pub use owner::{host_name, Held, Lease, Owner, DEFAULT_LEASE_TIMEOUT, HOST_ENV, PID_NAMESPACE_ENV};
pub use plan::{shard_of, DatasetPlan, RunPlan};
pub use records::{
    file_sha256, sha256_hex, Failure, FileRecord, HandRecord, HandsFingerprint, HandsRecord, Manifest, Marker,
    Normalisation, RejectionRow, Settings, Shard, StageRow, MARKER_FORMAT, SETTINGS_FORMAT,
};

use crate::error::{Error, Result};
use arrow::array::RecordBatch;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The tables of every object, in writing order.
pub const TABLES: [&str; 5] = ["objects", "grasps", "contacts", "enclosed_points", "pairs"];

const COMPLETE: &str = "_complete";
const STAGING: &str = ".staging";
const LEASES: &str = "_leases";
const SETTINGS_FILE: &str = "_settings.json";
/// How often a run waiting for another's lease says so.
pub const WAIT_REPORT_EVERY: std::time::Duration = std::time::Duration::from_secs(30);
/// How long a file created in place (without hard links) may take to be whole.
const HALF_WRITTEN_WINDOW: std::time::Duration = std::time::Duration::from_secs(2);

/// A dataset directory, as seen by one writing (or reading) process.
#[derive(Clone, Debug)]
pub struct Dataset {
    pub root: PathBuf,
    owner: Owner,
    lease_timeout: std::time::Duration,
    /// Set for writers: removes the staging folder when the last handle is dropped.
    _staging: Option<Arc<StagingGuard>>,
    /// The compaction index and the compacted files' metadata and last decoded row groups.
    rows_cache: compacted::SharedRowsCache,
}

/// Removes a writer's staging folder, and the parents it leaves empty, when dropped, so a
/// run that stops on any path (refused settings, an error, success) leaves none behind.
#[derive(Debug)]
struct StagingGuard {
    root: PathBuf,
    dir: PathBuf,
}

impl Drop for StagingGuard {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
        if let Some(host) = self.dir.parent() {
            let _ = std::fs::remove_dir(host);
        }
        let _ = std::fs::remove_dir(self.root.join(STAGING));
    }
}

/// What a scan of the markers found.
#[derive(Clone, Debug, Default)]
pub struct Scan {
    /// Objects whose marker and files check out.
    pub complete: BTreeMap<String, Marker>,
    /// Objects with a marker that is invalid, or whose files are missing or altered: what is wrong.
    pub damaged: BTreeMap<String, String>,
    /// The normalisation record (`dataset.json`), when there is a valid one.
    pub normalisation: Option<Normalisation>,
}

impl Dataset {
    /// Opens (creating if needed) the dataset at `root` for writing, as this process.
    pub fn create(root: &Path) -> Result<Self> {
        Self::create_as(root, Owner::current())
    }

    /// Opens the dataset at `root` for writing as `owner`, and removes what dead processes of
    /// the owner's host left in staging. Other hosts' staging is never touched.
    pub fn create_as(root: &Path, owner: Owner) -> Result<Self> {
        for dir in [root.to_path_buf(), root.join(COMPLETE)] {
            std::fs::create_dir_all(&dir).map_err(|e| Error::write(&dir, "the dataset directory", e))?;
        }
        let dir = staging_dir(root, &owner);
        let dataset = Self {
            root: root.to_path_buf(),
            owner,
            lease_timeout: DEFAULT_LEASE_TIMEOUT,
            _staging: Some(Arc::new(StagingGuard {
                root: root.to_path_buf(),
                dir,
            })),
            rows_cache: Default::default(),
        };
        dataset.remove_leftovers();
        dataset.recover_compaction();
        Ok(dataset)
    }

    /// The dataset at `root`, read-only: nothing is created or removed.
    pub fn open(root: &Path) -> Result<Self> {
        let err = |m: &str| Error::Output {
            path: root.to_path_buf(),
            message: m.to_string(),
        };
        if !root.exists() {
            return Err(err("dataset directory does not exist"));
        }
        if !root.is_dir() {
            return Err(err("not a directory; expected a bimanus dataset directory"));
        }
        if !root.join(COMPLETE).is_dir() {
            return Err(err("not a bimanus dataset: no _complete/ directory"));
        }
        Ok(Self {
            root: root.to_path_buf(),
            owner: Owner::current(),
            lease_timeout: DEFAULT_LEASE_TIMEOUT,
            _staging: None,
            rows_cache: Default::default(),
        })
    }

    /// This handle with leases taken over once not refreshed for `timeout`.
    pub fn with_lease_timeout(mut self, timeout: std::time::Duration) -> Self {
        self.lease_timeout = timeout;
        self
    }

    /// The process this dataset handle writes as.
    pub fn owner(&self) -> &Owner {
        &self.owner
    }

    /// The file a table's rows of one object live in.
    pub fn table_file(&self, table: &str, object_id: &str) -> PathBuf {
        self.root
            .join(table)
            .join(format!("object={object_id}"))
            .join("part-0.parquet")
    }

    /// The completion marker of an object.
    pub fn marker_file(&self, object_id: &str) -> PathBuf {
        self.root.join(COMPLETE).join(format!("{object_id}.json"))
    }

    /// This process's staging folder, created when needed.
    fn staging(&self) -> Result<PathBuf> {
        let dir = staging_dir(&self.root, &self.owner);
        std::fs::create_dir_all(&dir).map_err(|e| Error::write(&dir, "the staging folder", e))?;
        Ok(dir)
    }

    /// Removes staging folders of dead runs of this host (see [`Owner::staging_is_dead`]), and
    /// temporary files an older version left inside table folders and `_complete/`
    /// (`*.tmp.<pid>` of a dead process).
    fn remove_leftovers(&self) {
        let host = self.root.join(STAGING).join(&self.owner.host);
        for entry in std::fs::read_dir(&host).into_iter().flatten().flatten() {
            if Owner::staging_is_dead(&entry.file_name().to_string_lossy(), &self.owner) {
                let _ = std::fs::remove_dir_all(entry.path());
            }
        }
        let mut dirs = vec![self.root.join(COMPLETE)];
        for t in TABLES {
            dirs.extend(subdirs(&self.root.join(t)));
        }
        for dir in dirs {
            for entry in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
                let name = entry.file_name().to_string_lossy().into_owned();
                if let Some((_, pid)) = name.rsplit_once(".tmp.") {
                    if Owner::staging_is_dead(pid, &self.owner) {
                        let _ = std::fs::remove_file(entry.path());
                    }
                }
            }
        }
    }

    /// Empties this process's staging folder: what a failed write left there (a full disk's
    /// half-written files) is freed before the run's last writes. Only safe between writes.
    pub fn clear_staging(&self) {
        let dir = staging_dir(&self.root, &self.owner);
        for entry in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            let _ = std::fs::remove_file(entry.path());
        }
    }

    /// Writes `bytes` to `target` through this process's staging folder and a rename.
    pub fn write_atomic(&self, target: &Path, bytes: &[u8], what: &str) -> Result<FileRecord> {
        let staged = self.staging()?.join(staged_name(&self.root, target));
        let record = write_file(&staged, bytes, what)?;
        self.move_into_place(&staged, target, what)?;
        Ok(record)
    }

    fn move_into_place(&self, staged: &Path, target: &Path, what: &str) -> Result<()> {
        let dir = target.parent().expect("dataset files have a parent");
        std::fs::create_dir_all(dir).map_err(|e| Error::write(dir, format!("the folder for {what}"), e))?;
        std::fs::rename(staged, target).map_err(|e| Error::write(target, what, e))
    }

    /// A staged path for `target`, for callers that write several files before moving them.
    pub fn staged_path(&self, target: &Path) -> Result<PathBuf> {
        Ok(self.staging()?.join(staged_name(&self.root, target)))
    }

    /// Moves a file written at [`Dataset::staged_path`] into place.
    pub fn commit_staged(&self, target: &Path, what: &str) -> Result<()> {
        self.move_into_place(&self.staged_path(target)?, target, what)
    }

    /// Records `settings` as the dataset's when it has none, else checks they are the same;
    /// a difference is refused with each differing key named.
    pub fn claim_settings(&self, settings: &Settings) -> Result<()> {
        let path = self.root.join(SETTINGS_FILE);
        if !path.exists() {
            let text = serde_json::to_vec_pretty(settings).expect("settings serialise");
            if create_exclusive(&path, &self.staged_path(&path)?, &text, "the dataset settings")? {
                return Ok(());
            }
        }
        let theirs = self.settled_settings()?.expect("the settings file exists");
        let differences = theirs.differences(settings);
        if differences.is_empty() {
            return Ok(());
        }
        Err(Error::Output {
            path: self.root.clone(),
            message: format!(
                "this dataset was written with other settings, and mixing them would corrupt it: {}. \
                 Write to another --out, or rerun with the dataset's settings (see {})",
                differences.join("; "),
                path.display()
            ),
        })
    }

    /// The dataset's settings as [`Dataset::settings`], waiting out the moment in which a file
    /// system without hard links shows a just-created settings file half written.
    fn settled_settings(&self) -> Result<Option<Settings>> {
        let path = self.root.join(SETTINGS_FILE);
        loop {
            match self.settings() {
                Err(_) if owner::age(&path).is_some_and(|a| a < HALF_WRITTEN_WINDOW) => {
                    std::thread::sleep(std::time::Duration::from_millis(50))
                }
                other => return other,
            }
        }
    }

    /// The dataset's settings, `None` when no run has claimed it yet.
    pub fn settings(&self) -> Result<Option<Settings>> {
        let path = self.root.join(SETTINGS_FILE);
        let text = match std::fs::read(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(Error::io(&path, e)),
        };
        let settings: Settings = serde_json::from_slice(&text).map_err(|e| Error::Output {
            path: path.clone(),
            message: format!("not a bimanus settings file ({e}); restore it from a manifest's `settings`"),
        })?;
        Ok(Some(settings))
    }

    /// The lease file of one object.
    pub fn lease_file(&self, object_id: &str) -> PathBuf {
        self.root.join(LEASES).join(format!("{object_id}.lease"))
    }

    /// Takes the lease on one object, or says who holds it.
    /// While a compaction holds its lease, the object's lease is given back and the
    /// compaction's holder returned, so runs wait for the compaction as for another run.
    pub fn lease_object(&self, object_id: &str) -> Result<std::result::Result<Lease, Held>> {
        let path = self.lease_file(object_id);
        let lease = Lease::try_take(&path, &self.staged_path(&path)?, &self.owner, self.lease_timeout)?;
        if lease.is_ok() {
            if let Some(compaction) = self.compaction_holder() {
                return Ok(Err(compaction));
            }
        }
        Ok(lease)
    }

    /// Who holds one object's lease, `None` when nobody does.
    pub fn lease_holder(&self, object_id: &str) -> Option<Held> {
        Lease::holder(&self.lease_file(object_id), self.lease_timeout)
    }

    /// Takes the normalisation lease, waiting while another run holds it (a lease not
    /// refreshed for the lease timeout is taken over). Says at once, and every 30 s, what
    /// it waits for.
    pub fn lease_normalisation(&self) -> Result<Lease> {
        let path = self.root.join(LEASES).join("normalise.lease");
        let mut said = None::<std::time::Instant>;
        loop {
            match Lease::try_take(&path, &self.staged_path(&path)?, &self.owner, self.lease_timeout)? {
                Ok(lease) => return Ok(lease),
                Err(held) => {
                    if said.is_none_or(|t| t.elapsed() >= WAIT_REPORT_EVERY) {
                        eprintln!("waiting for the normalisation lease: {held}");
                        said = Some(std::time::Instant::now());
                    }
                    std::thread::sleep(std::time::Duration::from_millis(200));
                }
            }
        }
    }

    /// Writes every table of one object aside, moves them into place, then writes the marker
    /// (with each file's size and SHA-256). Returns the marker written. In a table folder that
    /// is compacted the file is written flat, with the object column the compacted files carry,
    /// so that glob readers find one layout there.
    pub fn write_object(&self, tables: &[(&str, RecordBatch)], mut marker: Marker) -> Result<Marker> {
        let id = marker.object_id.clone();
        let mut staged = Vec::new();
        for (table, batch) in tables {
            let what = format!("the {table} table of object `{id}`");
            let (target, batch) = if self.table_is_compacted(table) {
                let target = self.flat_table_file(table, &id);
                let flat = compacted::with_object_column(batch, &id, &target)?;
                (target, flat)
            } else {
                (self.table_file(table, &id), batch.clone())
            };
            let bytes = encode_parquet(&batch).map_err(|e| Error::Output {
                path: target.clone(),
                message: format!("cannot encode {what}: {e}"),
            })?;
            let path = self.staged_path(&target)?;
            marker
                .files
                .insert(table.to_string(), write_file(&path, &bytes, &what)?);
            staged.push((target, what));
        }
        for (target, what) in &staged {
            self.commit_staged(target, what)?;
        }
        let text = serde_json::to_vec_pretty(&marker).expect("markers serialise");
        self.write_atomic(
            &self.marker_file(&id),
            &text,
            &format!("the completion marker of `{id}`"),
        )?;
        Ok(marker)
    }

    /// Removes an object's marker, so that it counts as not done.
    pub fn remove_marker(&self, object_id: &str) -> Result<()> {
        let path = self.marker_file(object_id);
        match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                Err(Error::write(&path, "(removing) a damaged completion marker", e))
            }
            _ => Ok(()),
        }
    }

    /// Ids that have a marker file (valid or not), sorted.
    pub fn marker_ids(&self) -> Vec<String> {
        let mut ids: Vec<String> = std::fs::read_dir(self.root.join(COMPLETE))
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| {
                e.file_name()
                    .to_string_lossy()
                    .strip_suffix(".json")
                    .map(str::to_string)
            })
            .collect();
        ids.sort();
        ids
    }

    /// Checks every marker against the schema, the dataset's settings and the files it
    /// records; a `pairs` file may also match the normalisation record.
    pub fn scan(&self) -> Result<Scan> {
        let settings = self.settings()?;
        let normalisation = normalise::read_record(self)?;
        let mut scan = Scan::default();
        for id in self.marker_ids() {
            match self.check_object(&id, settings.as_ref(), normalisation.as_ref()) {
                Ok(marker) => {
                    scan.complete.insert(id, marker);
                }
                Err(why) => {
                    scan.damaged.insert(id, why);
                }
            }
        }
        scan.normalisation = normalisation;
        Ok(scan)
    }

    /// Of the `complete` objects, those whose input files changed since they were done (what
    /// changed, by id), and those whose object file is not found from here, so that their
    /// inputs cannot be checked (the manifest's paths are relative to where the run started).
    pub fn changed_inputs(&self, complete: &BTreeMap<String, Marker>) -> (BTreeMap<String, String>, Vec<String>) {
        let (mut changed, mut unchecked) = (BTreeMap::new(), Vec::new());
        for (id, marker) in complete {
            let source = Path::new(&marker.source);
            if !source.exists() {
                unchecked.push(id.clone());
            } else if let Some(why) = marker.changed_input(source) {
                changed.insert(id.clone(), why);
            }
        }
        (changed, unchecked)
    }

    /// Removes an object's table files (its marker already removed), so that no reader finds
    /// the rows of an object that is being redone or failed on redo.
    pub fn remove_object_tables(&self, object_id: &str) -> Result<()> {
        for table in TABLES {
            for file in [
                self.table_file(table, object_id),
                self.flat_table_file(table, object_id),
            ] {
                match std::fs::remove_file(&file) {
                    Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                        return Err(Error::write(&file, "(removing) an outdated table file", e))
                    }
                    _ => {}
                }
            }
            let _ = std::fs::remove_dir(self.table_file(table, object_id).parent().expect("in a folder"));
        }
        Ok(())
    }

    /// Checks one object as [`Dataset::scan`] does: its marker, or what is wrong.
    pub fn verify(&self, object_id: &str) -> Result<std::result::Result<Marker, String>> {
        let settings = self.settings()?;
        let normalisation = normalise::read_record(self)?;
        Ok(self.check_object(object_id, settings.as_ref(), normalisation.as_ref()))
    }

    fn check_object(
        &self,
        id: &str,
        settings: Option<&Settings>,
        normalisation: Option<&Normalisation>,
    ) -> std::result::Result<Marker, String> {
        let path = self.marker_file(id);
        let text =
            std::fs::read(&path).map_err(|e| format!("{}: {}", path.display(), crate::error::describe_io(&e)))?;
        let marker: Marker =
            serde_json::from_slice(&text).map_err(|e| format!("{}: not a valid marker: {e}", path.display()))?;
        if let Some(p) = marker.problem(id, &TABLES) {
            return Err(format!("{}: not a valid marker: {p}", path.display()));
        }
        match settings {
            None => return Err("the dataset has no _settings.json, so its settings are unknown".into()),
            Some(s) if s.sha256() != marker.settings_sha256 => {
                return Err(format!(
                    "{}: written with other settings than the dataset's",
                    path.display()
                ))
            }
            Some(_) => {}
        }
        for (table, record) in &marker.files {
            let file = match self.locate(table, id).map_err(|e| e.to_string())? {
                Some(compacted::Location::File(file)) => file,
                Some(compacted::Location::Rows { rows, .. }) => {
                    let normalised = normalisation.is_some_and(|n| n.accepts_record(id, &rows.source));
                    if rows.source == *record || (table == "pairs" && normalised) {
                        continue;
                    }
                    return Err(format!(
                        "{}: the compacted {table} rows of `{id}` were written from another version of the \
                         object than its marker records",
                        self.index_file().display()
                    ));
                }
                None => self.table_file(table, id),
            };
            let Some(why) = record.mismatch(&file) else { continue };
            let normalised = normalisation.is_some_and(|n| n.accepts(id, &file));
            if !(table == "pairs" && normalised) {
                return Err(why);
            }
        }
        Ok(marker)
    }
}

/// Reads every manifest of a dataset (`manifest.json`, `manifest-shard-*.json`), by path.
pub fn read_manifests(root: &Path) -> Result<Vec<(PathBuf, Manifest)>> {
    let entries = std::fs::read_dir(root).map_err(|e| Error::io(root, e))?;
    let mut paths: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.is_file()
                && p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(Manifest::is_file_name)
        })
        .collect();
    paths.sort();
    let mut out = Vec::new();
    for p in paths {
        let manifest = read_manifest(&p)?;
        out.push((p, manifest));
    }
    Ok(out)
}

/// Reads one manifest file; the error names it.
pub fn read_manifest(path: &Path) -> Result<Manifest> {
    let text = crate::error::read_text_bounded(path, "the manifest", crate::error::MAX_TEXT_BYTES)?;
    serde_json::from_str(&text).map_err(|e| Error::Output {
        path: path.to_path_buf(),
        message: format!("not a bimanus manifest (invalid JSON or fields: {e})"),
    })
}

/// The staging folder of `owner` in the dataset at `root`.
fn staging_dir(root: &Path, owner: &Owner) -> PathBuf {
    root.join(STAGING).join(&owner.host).join(owner.staging_name())
}

fn subdirs(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .collect()
}

/// A short, unique staging name for `target` below `root`: a hash of its relative path plus
/// its extension, so staging paths stay shorter than the dataset's own (a long object id or
/// `--out` folder name cannot push them past the file system's name limit).
fn staged_name(root: &Path, target: &Path) -> String {
    let relative = target.strip_prefix(root).unwrap_or(target);
    let hash = sha256_hex(relative.as_os_str().as_encoded_bytes());
    match target.extension() {
        Some(ext) => format!("{}.{}", &hash[..16], ext.to_string_lossy()),
        None => hash[..16].to_string(),
    }
}

#[cfg(test)]
mod tests;
