//! The dataset directory: one Parquet file per table and object under
//! `<table>/object=<id>/part-0.parquet` (hive partitioning), written aside and renamed into
//! place, then a completion marker `_complete/<id>.json`. An object without a marker is
//! incomplete and is redone on resume; readers can rely on marked objects.

use crate::error::{Error, Result};
use arrow::array::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use std::path::{Path, PathBuf};

/// A dataset directory being written.
#[derive(Clone, Debug)]
pub struct Dataset {
    pub root: PathBuf,
}

fn out_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Writes `batch` as one Parquet file (snappy) and syncs it to disk.
pub fn write_parquet(path: &Path, batch: &RecordBatch) -> Result<()> {
    let file = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    let props = WriterProperties::builder().set_compression(Compression::SNAPPY).build();
    let mut writer = ArrowWriter::try_new(file, batch.schema(), Some(props)).map_err(|e| out_err(path, e))?;
    writer.write(batch).map_err(|e| out_err(path, e))?;
    let file = writer.into_inner().map_err(|e| out_err(path, e))?;
    file.sync_all().map_err(|e| Error::io(path, e))
}

/// Writes `bytes` to `path` through a temporary file and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension(format!("tmp.{}", std::process::id()));
    std::fs::write(&tmp, bytes).map_err(|e| Error::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

impl Dataset {
    /// Opens (creating if needed) the dataset at `root`, and removes what a killed run left
    /// aside: staging folders and temporary markers of processes that no longer exist.
    pub fn create(root: &Path) -> Result<Self> {
        for dir in [root.to_path_buf(), root.join("_complete"), root.join(".staging")] {
            std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        }
        let dataset = Self {
            root: root.to_path_buf(),
        };
        dataset.remove_leftovers();
        Ok(dataset)
    }

    fn remove_leftovers(&self) {
        let dead = |name: &str| {
            name.rsplit('.')
                .next()
                .and_then(|pid| pid.parse::<u32>().ok())
                .is_some_and(|pid| pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists())
        };
        for (dir, all_staged) in [(self.root.join(".staging"), true), (self.root.join("_complete"), false)] {
            for entry in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
                let name = entry.file_name().to_string_lossy().into_owned();
                if (all_staged || name.contains(".tmp.")) && dead(&name) {
                    let p = entry.path();
                    let _ = if p.is_dir() {
                        std::fs::remove_dir_all(&p)
                    } else {
                        std::fs::remove_file(&p)
                    };
                }
            }
        }
    }

    fn marker(&self, object_id: &str) -> PathBuf {
        self.root.join("_complete").join(format!("{object_id}.json"))
    }

    /// True when the object's files are all in place.
    pub fn is_complete(&self, object_id: &str) -> bool {
        self.marker(object_id).exists()
    }

    /// Ids of the complete objects, sorted.
    pub fn complete_objects(&self) -> Vec<String> {
        let mut ids: Vec<String> = std::fs::read_dir(self.root.join("_complete"))
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                name.strip_suffix(".json").map(str::to_string)
            })
            .collect();
        ids.sort();
        ids
    }

    /// The file a table's rows of one object live in.
    pub fn table_file(&self, table: &str, object_id: &str) -> PathBuf {
        self.root
            .join(table)
            .join(format!("object={object_id}"))
            .join("part-0.parquet")
    }

    /// Writes every table of one object aside, renames them into place, then the marker.
    pub fn write_object(
        &self,
        object_id: &str,
        tables: &[(&str, RecordBatch)],
        marker: &serde_json::Value,
    ) -> Result<()> {
        let staging = self
            .root
            .join(".staging")
            .join(format!("{object_id}.{}", std::process::id()));
        std::fs::create_dir_all(&staging).map_err(|e| Error::io(&staging, e))?;
        for (name, batch) in tables {
            write_parquet(&staging.join(format!("{name}.parquet")), batch)?;
        }
        for (name, _) in tables {
            let target = self.table_file(name, object_id);
            let dir = target.parent().expect("table files have a parent");
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
            let from = staging.join(format!("{name}.parquet"));
            std::fs::rename(&from, &target).map_err(|e| Error::io(&target, e))?;
        }
        let _ = std::fs::remove_dir(&staging);
        let text = serde_json::to_vec_pretty(marker).map_err(|e| out_err(&self.marker(object_id), e))?;
        write_atomic(&self.marker(object_id), &text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::table::TableBuilder;

    /// Bug: a killed run's temporary marker `_complete/<id>.tmp.<pid>` was listed as an object
    /// `<id>.tmp`, and its staging folder was never removed.
    #[test]
    fn leftovers_of_a_dead_process_are_ignored_and_removed() {
        let root = std::env::temp_dir().join(format!("bimanus-ds-left-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        Dataset::create(&root).unwrap();
        let dead_pid = u32::MAX - 1;
        std::fs::write(root.join("_complete").join(format!("a.tmp.{dead_pid}")), b"{").unwrap();
        std::fs::create_dir_all(root.join(".staging").join(format!("a.{dead_pid}"))).unwrap();
        let ds = Dataset::create(&root).unwrap();
        assert!(ds.complete_objects().is_empty(), "{:?}", ds.complete_objects());
        assert_eq!(std::fs::read_dir(root.join(".staging")).unwrap().count(), 0);
        assert_eq!(std::fs::read_dir(root.join("_complete")).unwrap().count(), 0);
    }

    #[test]
    fn object_files_land_with_a_marker_and_no_staging_left() {
        let root = std::env::temp_dir().join(format!("bimanus-ds-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let ds = Dataset::create(&root).unwrap();
        let batch = TableBuilder::new().u32("x", vec![1, 2, 3]).finish();
        assert!(!ds.is_complete("a"));
        ds.write_object("a", &[("grasps", batch)], &serde_json::json!({"ok": true}))
            .unwrap();
        assert!(ds.is_complete("a"));
        assert!(ds.table_file("grasps", "a").exists());
        assert_eq!(std::fs::read_dir(root.join(".staging")).unwrap().count(), 0);
        assert_eq!(ds.complete_objects(), vec!["a".to_string()]);
    }
}
