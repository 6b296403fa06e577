//! `bimanus compact` and `bimanus merge --compact`: the command line around
//! [`crate::dataset::compact`], printing what each table was and became.

use super::{Code, SUCCESS};
use crate::dataset::compact::{CompactOptions, CompactSummary};
use anyhow::Result;
use std::path::Path;

/// The arguments of `bimanus compact` (and the `--compact` options of `merge`).
#[derive(clap::Args, Clone, Debug)]
pub struct CompactArgs {
    /// Close a compacted file at the first object boundary past this many megabytes (10^6 bytes).
    #[arg(long, default_value_t = 256, value_parser = clap::value_parser!(u64).range(1..))]
    pub target_size_mb: u64,
    /// Close a row group before the object that would take it past this many rows (an object
    /// with more rows gets a row group of its own).
    #[arg(long, default_value_t = 1 << 16, value_parser = clap::value_parser!(u64).range(1..))]
    pub row_group_rows: u64,
}

impl CompactArgs {
    fn options(&self) -> CompactOptions {
        CompactOptions {
            target_file_bytes: self.target_size_mb.saturating_mul(1_000_000),
            row_group_rows: usize::try_from(self.row_group_rows).unwrap_or(usize::MAX),
        }
    }
}

/// Compacts the finished dataset at `out` and prints the files and bytes of each table
/// before and after.
pub fn compact(out: &Path, args: &CompactArgs) -> Result<()> {
    let s = crate::dataset::compact::compact(out, &args.options())?;
    print!("{}", format_summary(&s));
    Ok(())
}

/// `merge --compact`: compacts once the merge is done. Where the merge left the dataset
/// unfinished (exit 2), the refusal is printed and the merge's exit code kept.
pub fn after_merge(compact: bool, out: &Path, args: &CompactArgs, code: Code) -> Result<Code> {
    if !compact {
        return Ok(code);
    }
    match self::compact(out, args) {
        Ok(()) => Ok(code),
        Err(e) if code != SUCCESS => {
            eprintln!("not compacted: {e:#}");
            Ok(code)
        }
        Err(e) => Err(e),
    }
}

fn format_summary(s: &CompactSummary) -> String {
    let mut text = format!(
        "compacted {} objects\n{:<16}{:>14}{:>14}{:>10}\n",
        s.objects, "table", "files before", "files after", "rows"
    );
    for (table, f) in &s.tables {
        text += &format!(
            "{table:<16}{:>14}{:>14}{:>10}   {:.2} MB -> {:.2} MB\n",
            f.files_before,
            f.files_after,
            f.rows,
            f.bytes_before as f64 / 1e6,
            f.bytes_after as f64 / 1e6
        );
    }
    text
}
