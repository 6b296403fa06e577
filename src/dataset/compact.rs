//! Compaction: every table of a dataset rewritten into a few large files, sorted by object
//! (in the order a glob of the per-object folders lists them) with each object's rows in the
//! order it wrote them, and row groups that never split an object, so readers skip objects by
//! the row groups' statistics.
//!
//! The commit, per table: the new files are written whole into `.compact/<table>/` (readers
//! skip names starting with `.`), the index is written with the new generation as `current`
//! and the one in place as `previous`, the staged folder and the table folder are exchanged in
//! one rename (`renameat2(RENAME_EXCHANGE)`; two renames where the file system has no exchange,
//! with the table folder put back by the next writer after a crash between them), the index
//! is written again without `previous`, and the old folder is removed. A glob reader lists
//! either the old folder or the new one, never a mix, so no row is seen twice or missed, and a
//! crash at any point leaves a folder in place that the index (or the markers) verify.
//! Compaction runs alone: it holds the compaction and normalisation leases, refuses while a
//! run holds object leases, and runs wait for it (see [`Dataset::lease_object`]).

use super::compacted::{part_name, with_object_column, CompactedFile, Generation, ObjectRows, TableGenerations};
use super::compacted::{CompactionIndex, Location, COMPACTION_FORMAT};
use super::io::{parquet_err, parquet_from_bytes, writer_properties};
use super::records::FileRecord;
use super::{Dataset, Lease, Marker, Scan, TABLES};
use crate::error::{Error, Result};
use arrow::array::RecordBatch;
use arrow::datatypes::SchemaRef;
use parquet::arrow::ArrowWriter;
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The folder (below the dataset root) new generations are written to before they are moved in.
pub const COMPACT_DIR: &str = ".compact";
/// Test-only: the name of a commit step (`<table>:staged`, `<table>:indexed`,
/// `<table>:half-swapped`, `<table>:swapped`, `<table>:committed`) at which the process kills
/// itself with SIGKILL, to test that a crash there leaves a valid dataset.
pub const CRASH_AT_ENV: &str = "BIMANUS_TEST_CRASH_AT";
/// Test-only: set to commit with two renames, as on file systems without an atomic exchange.
pub const NO_EXCHANGE_ENV: &str = "BIMANUS_TEST_NO_EXCHANGE";

/// How large compacted files and row groups grow.
#[derive(Clone, Copy, Debug)]
pub struct CompactOptions {
    /// A file is closed at the first object boundary past this many bytes.
    pub target_file_bytes: u64,
    /// A row group is closed before the object that would take it past this many rows (an
    /// object with more rows gets a row group of its own).
    pub row_group_rows: usize,
}

impl Default for CompactOptions {
    fn default() -> Self {
        Self {
            target_file_bytes: 256 << 20,
            row_group_rows: 1 << 16,
        }
    }
}

/// One table before and after compaction.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct TableFigures {
    pub files_before: usize,
    pub bytes_before: u64,
    pub files_after: usize,
    pub bytes_after: u64,
    pub rows: u64,
}

/// What a compaction did, per table.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct CompactSummary {
    pub objects: usize,
    pub tables: BTreeMap<String, TableFigures>,
}

/// The leases that keep every other writer out while compacted files are committed.
pub struct Exclusive {
    _compact: Lease,
    _normalise: Option<Lease>,
}

impl Dataset {
    fn compact_lease_file(&self) -> PathBuf {
        self.root.join(super::LEASES).join("compact.lease")
    }

    /// Who holds the compaction lease, when a live process does.
    pub fn compaction_holder(&self) -> Option<super::Held> {
        super::Lease::holder(&self.compact_lease_file(), self.lease_timeout).filter(|h| h.blocks(&self.owner))
    }

    /// Takes the compaction lease (and the normalisation lease with `normalisation`), then
    /// checks that no run holds an object's lease. Each refusal names the lease, its holder
    /// and what to do.
    pub fn lease_exclusive(&self, normalisation: bool) -> Result<Exclusive> {
        let refuse = |why: String| Error::Output {
            path: self.root.clone(),
            message: why,
        };
        let path = self.compact_lease_file();
        let compact = Lease::try_take(&path, &self.staged_path(&path)?, &self.owner, self.lease_timeout)?
            .map_err(|held| refuse(format!("another compaction is in progress: {held}")))?;
        let normalise = if normalisation {
            let path = self.root.join(super::LEASES).join("normalise.lease");
            Some(
                Lease::try_take(&path, &self.staged_path(&path)?, &self.owner, self.lease_timeout)?.map_err(
                    |held| {
                        refuse(format!(
                            "a run is normalising this dataset: {held}; compact once it has finished"
                        ))
                    },
                )?,
            )
        } else {
            None
        };
        let leases = self.root.join(super::LEASES);
        for entry in std::fs::read_dir(&leases).into_iter().flatten().flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if !name.ends_with(".lease") || name == "compact.lease" || name == "normalise.lease" {
                continue;
            }
            if let Some(held) = Lease::holder(&entry.path(), self.lease_timeout).filter(|h| h.blocks(&self.owner)) {
                return Err(refuse(format!(
                    "a run is writing this dataset (object lease {held}); compact once it has finished"
                )));
            }
        }
        Ok(Exclusive {
            _compact: compact,
            _normalise: normalise,
        })
    }

    /// Puts back a table folder that a crash between the two renames of a commit left in
    /// `.compact/`, and removes what else a dead compaction left there. Nothing is done while
    /// a live process holds the compaction lease.
    pub(super) fn recover_compaction(&self) {
        let dir = self.root.join(COMPACT_DIR);
        if !dir.exists() || self.compaction_holder().is_some() {
            return;
        }
        for table in TABLES {
            let (live, staged) = (self.root.join(table), dir.join(table));
            if !live.exists() && staged.is_dir() {
                let _ = std::fs::rename(&staged, &live);
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

impl super::Held {
    /// True when the holder is live and not known dead to `me`: the lease keeps `me` out.
    pub fn blocks(&self, me: &super::Owner) -> bool {
        self.is_live() && !self.by.as_ref().is_some_and(|o| o.is_dead_seen_by(me))
    }
}

/// Compacts the finished dataset at `root`: refuses a directory that is not a dataset, a
/// dataset with no finished manifest, damaged objects or a normalisation that does not cover
/// its objects, and one that another process is writing.
pub fn compact(root: &Path, opts: &CompactOptions) -> Result<CompactSummary> {
    Dataset::open(root)?;
    let dataset = Dataset::create(root)?;
    let _exclusive = dataset.lease_exclusive(true)?;
    let scan = dataset.scan()?;
    check_finished(&dataset, &scan)?;
    let ids: Vec<String> = scan.complete.keys().cloned().collect();
    compact_objects(&dataset, &ids, opts, &scan.complete)
}

fn check_finished(dataset: &Dataset, scan: &Scan) -> Result<()> {
    let refuse = |why: String| Error::Output {
        path: dataset.root.clone(),
        message: format!("cannot compact: {why}"),
    };
    if !super::read_manifests(&dataset.root)?.iter().any(|(_, m)| m.finished) {
        return Err(refuse(
            "the dataset is not finished (no manifest says `finished: true`); finish it with `bimanus run` on \
             the same --out, or `bimanus merge` for a sharded job"
                .into(),
        ));
    }
    if let Some((id, why)) = scan.damaged.iter().next() {
        return Err(refuse(format!(
            "{} objects are damaged (first: `{id}`: {why}); rerun the job on the same --out to redo them",
            scan.damaged.len()
        )));
    }
    if scan.complete.is_empty() {
        return Err(refuse("no object is complete".into()));
    }
    let normalised = scan
        .normalisation
        .as_ref()
        .is_some_and(|n| super::normalise::covers_in_place(dataset, n, scan.complete.keys()));
    if !normalised {
        return Err(refuse(
            "the metrics are not normalised over the complete objects; run `bimanus merge` on it first".into(),
        ));
    }
    Ok(())
}

/// Object ids in the order a glob of `object=<id>/part-0.parquet` folders lists them.
pub fn glob_order(ids: &[String]) -> Vec<String> {
    let mut out = ids.to_vec();
    out.sort_by_cached_key(|id| format!("{id}/"));
    out
}

/// Rewrites every table with the rows of `ids` (each a complete object of `markers`), in
/// compacted files; the caller holds [`Dataset::lease_exclusive`].
pub(crate) fn compact_objects(
    dataset: &Dataset,
    ids: &[String],
    opts: &CompactOptions,
    markers: &BTreeMap<String, Marker>,
) -> Result<CompactSummary> {
    let ids = glob_order(ids);
    let mut summary = CompactSummary {
        objects: ids.len(),
        ..Default::default()
    };
    for table in TABLES {
        let (files_before, bytes_before) = parquet_files(&dataset.root.join(table));
        let mut writer = GenerationWriter::new(dataset, table, *opts)?;
        for id in &ids {
            if !markers.contains_key(id) {
                continue;
            }
            let (batch, source) = object_rows(dataset, table, id)?;
            writer.push(id, &batch, source)?;
        }
        let generation = writer.finish()?;
        let figures = TableFigures {
            files_before,
            bytes_before,
            files_after: generation.files.len(),
            bytes_after: generation.files.iter().map(|f| f.bytes).sum(),
            rows: generation.files.iter().map(|f| f.rows).sum(),
        };
        commit_generation(dataset, table, generation)?;
        summary.tables.insert(table.to_string(), figures);
    }
    Ok(summary)
}

/// Object `id`'s rows of `table` and the record of the file they came from (its one read
/// gives both).
pub(crate) fn object_rows(dataset: &Dataset, table: &str, id: &str) -> Result<(RecordBatch, FileRecord)> {
    match located(dataset, table, id)? {
        Location::File(path) => {
            let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
            let record = FileRecord::of(&bytes);
            Ok((parquet_from_bytes(bytes, &path)?, record))
        }
        location => {
            let Location::Rows { rows, .. } = &location else {
                unreachable!("a file is matched above")
            };
            let source = rows.source.clone();
            Ok((dataset.read_location(&location)?, source))
        }
    }
}

/// Object `id`'s rows of `table`, for a reader that needs no record of their file (no hash).
pub(crate) fn object_batch(dataset: &Dataset, table: &str, id: &str) -> Result<RecordBatch> {
    dataset.read_location(&located(dataset, table, id)?)
}

/// Where object `id`'s rows of `table` are; an error when it has none.
pub(crate) fn located(dataset: &Dataset, table: &str, id: &str) -> Result<Location> {
    dataset.locate(table, id)?.ok_or_else(|| Error::Output {
        path: dataset.table_file(table, id),
        message: format!("object `{id}` has no rows of the {table} table (no file, no compacted rows)"),
    })
}

/// Parquet files below `dir` and their bytes.
fn parquet_files(dir: &Path) -> (usize, u64) {
    let (mut n, mut bytes) = (0, 0);
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            let (a, b) = parquet_files(&p);
            n += a;
            bytes += b;
        } else if p.extension().is_some_and(|x| x == "parquet") {
            n += 1;
            bytes += e.metadata().map(|m| m.len()).unwrap_or(0);
        }
    }
    (n, bytes)
}

/// Kills the process with SIGKILL when [`CRASH_AT_ENV`] names `point`.
fn crash_point(table: &str, step: &str) {
    if std::env::var(CRASH_AT_ENV).is_ok_and(|v| v == format!("{table}:{step}")) {
        #[cfg(unix)]
        // SAFETY: kill(2) on this process; it does not return.
        unsafe {
            libc::kill(libc::getpid(), libc::SIGKILL);
        }
        std::process::abort();
    }
}

/// Moves `generation`, written in `.compact/<table>/`, into place as `table`'s folder, with
/// the index updated before and after (see the module doc).
pub(crate) fn commit_generation(dataset: &Dataset, table: &str, generation: Generation) -> Result<()> {
    crash_point(table, "staged");
    let mut index = (*dataset.compaction_index()?.unwrap_or_default()).clone();
    index.format = COMPACTION_FORMAT.into();
    index.written_by = Some(dataset.owner.clone());
    let previous = index.tables.remove(table).map(|g| g.current);
    index.tables.insert(
        table.to_string(),
        TableGenerations {
            current: generation,
            previous,
        },
    );
    dataset.write_index(&index)?;
    crash_point(table, "indexed");
    let (live, staged) = (dataset.root.join(table), dataset.root.join(COMPACT_DIR).join(table));
    swap_in(&live, &staged, table)?;
    crash_point(table, "swapped");
    if let Some(g) = index.tables.get_mut(table) {
        g.previous = None;
    }
    dataset.write_index(&index)?;
    crash_point(table, "committed");
    let _ = std::fs::remove_dir_all(&staged);
    let _ = std::fs::remove_dir(dataset.root.join(COMPACT_DIR));
    Ok(())
}

/// Puts the folder `staged` in place at `live`, leaving the old `live` at `staged`.
fn swap_in(live: &Path, staged: &Path, table: &str) -> Result<()> {
    let what = format!("the compacted {table} table");
    if !live.exists() {
        return std::fs::rename(staged, live).map_err(|e| Error::write(live, what, e));
    }
    match exchange(live, staged) {
        Ok(()) => Ok(()),
        Err(e) if exchange_unsupported(&e) => {
            let aside = staged.with_extension("old");
            std::fs::rename(live, &aside).map_err(|e| Error::write(live, &what, e))?;
            crash_point(table, "half-swapped");
            std::fs::rename(staged, live).map_err(|e| Error::write(live, &what, e))?;
            std::fs::rename(&aside, staged).map_err(|e| Error::write(staged, &what, e))
        }
        Err(e) => Err(Error::write(live, what, e)),
    }
}

/// Exchanges two paths atomically (Linux `renameat2(RENAME_EXCHANGE)`).
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    if std::env::var_os(NO_EXCHANGE_ENV).is_some() {
        return Err(std::io::ErrorKind::Unsupported.into());
    }
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::ffi::OsStrExt;
        let c = |p: &Path| std::ffi::CString::new(p.as_os_str().as_bytes()).map_err(std::io::Error::other);
        let (ca, cb) = (c(a)?, c(b)?);
        // SAFETY: two valid NUL-terminated paths; renameat2 reads them and nothing else.
        let rc = unsafe {
            libc::renameat2(
                libc::AT_FDCWD,
                ca.as_ptr(),
                libc::AT_FDCWD,
                cb.as_ptr(),
                libc::RENAME_EXCHANGE,
            )
        };
        if rc == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = (a, b);
        Err(std::io::ErrorKind::Unsupported.into())
    }
}

/// True for the errors of a file system or kernel without an atomic exchange.
fn exchange_unsupported(e: &std::io::Error) -> bool {
    #[cfg(target_os = "linux")]
    if let Some(code) = e.raw_os_error() {
        return [libc::EINVAL, libc::ENOSYS, libc::EOPNOTSUPP, libc::ENOTSUP].contains(&code);
    }
    e.kind() == std::io::ErrorKind::Unsupported
}

/// A file being written that counts and hashes its bytes as they go.
struct HashingFile {
    out: std::io::BufWriter<std::fs::File>,
    sha: Sha256,
    bytes: u64,
}

impl Write for HashingFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.out.write(buf)?;
        self.sha.update(&buf[..n]);
        self.bytes += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

struct OpenFile {
    writer: ArrowWriter<HashingFile>,
    path: PathBuf,
    rows: u64,
    groups: usize,
    group_rows: usize,
}

/// Writes one table's new generation into `.compact/<table>/`, object after object.
pub(crate) struct GenerationWriter {
    dir: PathBuf,
    table: String,
    opts: CompactOptions,
    schema: Option<SchemaRef>,
    open: Option<OpenFile>,
    generation: Generation,
}

impl GenerationWriter {
    /// A writer into an emptied `.compact/<table>/` of `dataset`.
    pub(crate) fn new(dataset: &Dataset, table: &str, opts: CompactOptions) -> Result<Self> {
        let dir = dataset.root.join(COMPACT_DIR).join(table);
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).map_err(|e| Error::write(&dir, "the compaction folder", e))?;
        Ok(Self {
            dir,
            table: table.to_string(),
            opts,
            schema: None,
            open: None,
            generation: Generation::default(),
        })
    }

    /// Appends object `id`'s rows (from the file recorded as `source`).
    pub(crate) fn push(&mut self, id: &str, batch: &RecordBatch, source: FileRecord) -> Result<()> {
        let batch = with_object_column(batch, id, &self.dir)?;
        match &self.schema {
            None => self.schema = Some(batch.schema()),
            Some(s) if s.fields() != batch.schema().fields() => {
                return Err(Error::Output {
                    path: self.dir.clone(),
                    message: format!(
                        "object `{id}`'s {} table has other columns than the objects before it, so they cannot \
                         share a file; was it written by another version of bimanus?",
                        self.table
                    ),
                })
            }
            Some(_) => {}
        }
        if self.open.is_none() {
            self.open = Some(self.open_file(&batch.schema())?);
        }
        let f = self.open.as_mut().expect("opened above");
        let n = batch.num_rows();
        if f.group_rows > 0 && f.group_rows + n > self.opts.row_group_rows {
            f.writer.flush().map_err(|e| parquet_err(&f.path, e))?;
            f.groups += 1;
            f.group_rows = 0;
        }
        self.generation.objects.insert(
            id.to_string(),
            ObjectRows {
                file: self.generation.files.len(),
                row_group: f.groups,
                offset: f.group_rows,
                rows: n,
                source,
            },
        );
        f.writer.write(&batch).map_err(|e| parquet_err(&f.path, e))?;
        f.group_rows += n;
        f.rows += n as u64;
        if (f.writer.bytes_written() + f.writer.in_progress_size()) as u64 >= self.opts.target_file_bytes {
            self.close_file()?;
        }
        Ok(())
    }

    fn open_file(&self, schema: &SchemaRef) -> Result<OpenFile> {
        let path = self.dir.join(part_name(self.generation.files.len()));
        let file = std::fs::File::create(&path).map_err(|e| Error::write(&path, "a compacted file", e))?;
        let out = HashingFile {
            out: std::io::BufWriter::with_capacity(1 << 20, file),
            sha: Sha256::new(),
            bytes: 0,
        };
        let props = writer_properties(schema)
            .map_err(|e| parquet_err(&path, e))?
            .set_max_row_group_row_count(None)
            .set_max_row_group_bytes(None)
            .build();
        let writer = ArrowWriter::try_new(out, schema.clone(), Some(props)).map_err(|e| parquet_err(&path, e))?;
        Ok(OpenFile {
            writer,
            path,
            rows: 0,
            groups: 0,
            group_rows: 0,
        })
    }

    fn close_file(&mut self) -> Result<()> {
        let Some(f) = self.open.take() else { return Ok(()) };
        let groups = f.groups + usize::from(f.group_rows > 0);
        let mut out = f.writer.into_inner().map_err(|e| parquet_err(&f.path, e))?;
        out.flush()
            .and_then(|()| out.out.get_ref().sync_all())
            .map_err(|e| Error::write(&f.path, "a compacted file", e))?;
        let sha256 = out.sha.finalize().iter().map(|x| format!("{x:02x}")).collect();
        self.generation.files.push(CompactedFile {
            name: part_name(self.generation.files.len()),
            bytes: out.bytes,
            sha256,
            rows: f.rows,
            row_groups: groups,
        });
        Ok(())
    }

    /// Closes the last file; the generation written.
    pub(crate) fn finish(mut self) -> Result<Generation> {
        self.close_file()?;
        Ok(self.generation)
    }
}

/// The index's objects (any table, any generation), for runs that must take them out
/// before redoing them.
pub fn compacted_objects(index: &CompactionIndex) -> std::collections::BTreeSet<String> {
    index
        .tables
        .values()
        .flat_map(|g| std::iter::once(&g.current).chain(g.previous.as_ref()))
        .flat_map(|g| g.objects.keys().cloned())
        .collect()
}

/// Takes objects `ids` (about to be redone) out of the compacted files: their markers are
/// removed, then every table is compacted again over the other complete objects. Refused
/// while another process writes the dataset.
pub fn drop_objects(dataset: &Dataset, ids: &[String]) -> Result<()> {
    let _exclusive = dataset.lease_exclusive(true)?;
    for id in ids {
        dataset.remove_marker(id)?;
    }
    let scan = dataset.scan()?;
    let keep: Vec<String> = scan.complete.keys().cloned().collect();
    compact_objects(dataset, &keep, &CompactOptions::default(), &scan.complete).map(drop)
}

#[cfg(test)]
mod tests {
    use super::*;
    use arrow::array::{ArrayRef, StringArray, UInt32Array};
    use std::sync::Arc;

    fn rows(id: &str, n: u32) -> RecordBatch {
        RecordBatch::try_from_iter([
            (
                "object_id",
                Arc::new(StringArray::from(vec![id; n as usize])) as ArrayRef,
            ),
            ("k", Arc::new(UInt32Array::from((0..n).collect::<Vec<_>>())) as ArrayRef),
        ])
        .unwrap()
    }

    /// Row groups end before the object that would overfill them, files at the first object
    /// past the target size, and the index finds each object's rows whole.
    #[test]
    fn row_groups_and_files_end_between_objects() {
        let root = std::env::temp_dir().join(format!("bimanus-compact-{}-groups", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let ds = Dataset::create(&root).unwrap();
        let opts = CompactOptions {
            target_file_bytes: 1,
            row_group_rows: 5,
        };
        let mut w = GenerationWriter::new(&ds, "pairs", opts).unwrap();
        let record = FileRecord::of(b"x");
        for (id, n) in [("a", 3), ("b", 0), ("c", 4)] {
            w.push(id, &rows(id, n), record.clone()).unwrap();
        }
        let g = w.finish().unwrap();
        // A 1-byte target closes a file after every object: three files, the empty one too.
        assert_eq!(g.files.len(), 3, "{g:?}");
        assert_eq!(
            (g.objects["c"].file, g.objects["c"].row_group, g.objects["c"].offset),
            (2, 0, 0)
        );
        assert_eq!(g.files[1].row_groups, 0, "the empty object made a row group");
        let opts = CompactOptions {
            target_file_bytes: u64::MAX,
            row_group_rows: 5,
        };
        let mut w = GenerationWriter::new(&ds, "pairs", opts).unwrap();
        for (id, n) in [("a", 3), ("b", 2), ("c", 4), ("d", 9)] {
            w.push(id, &rows(id, n), record.clone()).unwrap();
        }
        let g = w.finish().unwrap();
        let at = |id: &str| (g.objects[id].row_group, g.objects[id].offset, g.objects[id].rows);
        assert_eq!(
            [at("a"), at("b"), at("c"), at("d")],
            [(0, 0, 3), (0, 3, 2), (1, 0, 4), (2, 0, 9)]
        );
        assert_eq!((g.files.len(), g.files[0].row_groups, g.files[0].rows), (1, 3, 18));
        let path = root.join(COMPACT_DIR).join("pairs").join(&g.files[0].name);
        for id in ["a", "b", "c", "d"] {
            let location = Location::Rows {
                path: path.clone(),
                file: FileRecord::of(&std::fs::read(&path).unwrap()),
                rows: g.objects[id].clone(),
            };
            let batch = ds.read_location(&location).unwrap();
            let names = batch.column_by_name("object_id").unwrap();
            let names = names.as_any().downcast_ref::<StringArray>().unwrap();
            assert!(names.iter().all(|n| n == Some(id)), "{id}: {names:?}");
            assert_eq!(batch.num_rows(), g.objects[id].rows);
        }
        drop(ds);
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn glob_order_is_the_order_of_the_object_folders() {
        let ids: Vec<String> = ["a", "a.b", "a_b", "B", "a-b"].map(String::from).to_vec();
        let mut paths: Vec<String> = ids.iter().map(|i| format!("object={i}/part-0.parquet")).collect();
        paths.sort();
        let by_glob: Vec<String> = glob_order(&ids)
            .iter()
            .map(|i| format!("object={i}/part-0.parquet"))
            .collect();
        assert_eq!(by_glob, paths);
        assert_ne!(glob_order(&ids), {
            let mut s = ids.clone();
            s.sort();
            s
        });
    }
}
