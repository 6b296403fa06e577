//! Checks of a run's inputs at the edge, before anything is written: object paths the dataset
//! can record.

use crate::error::{Error, Result};
use std::path::Path;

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
