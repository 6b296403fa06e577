//! Checks of a run's inputs at the edge, before anything is written: object paths the dataset
//! can record, each object file taken once, and an output folder apart from the inputs.

use crate::error::{Error, Result};
use std::collections::BTreeSet;
use std::ffi::OsString;
use std::path::{Path, PathBuf};

/// `path` made absolute with symlinks resolved, also where its tail does not exist yet: the
/// nearest existing ancestor is canonicalised and the rest appended (`..` taken lexically,
/// which is exact there, since a folder that does not exist cannot be a symlink).
pub fn resolve(path: &Path) -> PathBuf {
    let absolute = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir().unwrap_or_default().join(path)
    };
    let mut head = absolute.clone();
    let mut tail: Vec<OsString> = Vec::new();
    loop {
        if let Ok(mut resolved) = head.canonicalize() {
            for part in tail.iter().rev() {
                if part == ".." {
                    resolved.pop();
                } else if part != "." {
                    resolved.push(part);
                }
            }
            return resolved;
        }
        let Some(last) = head.components().next_back().map(|c| c.as_os_str().to_owned()) else {
            return absolute;
        };
        if !head.pop() {
            return absolute;
        }
        tail.push(last);
    }
}

/// Refuses a path that is not valid UTF-8 (`what`: "the object", "the hand profile"): the
/// dataset records input paths as text, so every later reader (report, export, shake) would
/// look for a file that is not there.
pub fn require_utf8_path(path: &Path, what: &str) -> Result<()> {
    if path.to_str().is_some() {
        return Ok(());
    }
    Err(Error::Input {
        path: path.to_path_buf(),
        message: format!(
            "the path of {what} is not valid UTF-8, which the dataset cannot record; rename the file (or its folder) to a UTF-8 name"
        ),
    })
}

/// `objects` with each file kept once, at its first listing (files compared by their resolved
/// paths), and how many later listings were dropped.
pub fn drop_duplicates(objects: Vec<PathBuf>) -> (Vec<PathBuf>, usize) {
    let mut seen = BTreeSet::new();
    let mut kept = Vec::with_capacity(objects.len());
    let mut dropped = 0;
    for path in objects {
        if !seen.insert(resolve(&path)) {
            dropped += 1;
        } else {
            kept.push(path);
        }
    }
    (kept, dropped)
}

/// Refuses an `--out` that would mix the dataset with the inputs or cannot be a dataset: the
/// file-system root, an existing non-directory, a folder that contains or sits inside an
/// input folder (`input_dirs`), or one that contains an input file (`input_files`).
pub fn check_out(out: &Path, input_dirs: &[PathBuf], input_files: &[PathBuf]) -> Result<()> {
    let refuse = |message: String| {
        Err(Error::Output {
            path: out.to_path_buf(),
            message,
        })
    };
    let resolved = resolve(out);
    if resolved.parent().is_none() {
        return refuse("--out is the file-system root; give a folder for the dataset, e.g. --out dataset".into());
    }
    if out.exists() && !out.is_dir() {
        return refuse("--out exists and is not a folder; give a new folder, or a dataset's folder to resume".into());
    }
    let beside = |input: &Path| input.parent().unwrap_or(input).join("dataset").display().to_string();
    for dir in input_dirs {
        let input = resolve(dir);
        if resolved.starts_with(&input) {
            return refuse(format!(
                "--out is inside the input folder {}; give an --out outside it, e.g. --out {}",
                dir.display(),
                beside(&input)
            ));
        }
        if input.starts_with(&resolved) {
            return refuse(format!(
                "--out contains the input folder {}, and the dataset's tables (objects/, grasps/, ...) would be written among the inputs; give an --out beside it, e.g. --out {}",
                dir.display(),
                beside(&input)
            ));
        }
    }
    for file in input_files {
        if resolve(file).starts_with(&resolved) {
            return refuse(format!(
                "--out contains the input file {}, and the dataset's tables would be written among the inputs; give an --out that holds no input",
                file.display()
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolve_appends_a_missing_tail_to_the_canonical_ancestor() {
        let tmp = std::env::temp_dir().canonicalize().unwrap();
        let missing = tmp.join("bimanus-no-such-dir/a/../b");
        assert_eq!(resolve(&missing), tmp.join("bimanus-no-such-dir/b"));
        assert_eq!(resolve(Path::new("/")), PathBuf::from("/"));
    }

    #[test]
    fn duplicates_are_dropped_by_resolved_path() {
        let here = PathBuf::from("assets/objects/box.obj");
        let same = PathBuf::from("assets/./objects/../objects/box.obj");
        let (kept, dropped) = drop_duplicates(vec![here.clone(), same, here.clone()]);
        assert_eq!((kept, dropped), (vec![here], 2));
    }
}
