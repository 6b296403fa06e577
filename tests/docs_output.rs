//! docs/output.md against the tables a run writes: for every table, the columns the doc lists
//! (name and type, in order) must be exactly the Parquet schema of a small real run, and the doc
//! must list every table the run writes. A column added, removed, renamed, moved or retyped in
//! the code, without the doc following, fails here.

mod common;

use arrow::datatypes::{DataType, Schema};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The doc's name for an arrow type: `utf8`, `u32`, `f32`, `f64`, `bool`, `f32[3]` for a
/// fixed-size list, `list<f32>` for a variable one. Other types keep arrow's own name, so they
/// never match the doc by accident.
fn type_name(t: &DataType) -> String {
    match t {
        DataType::Utf8 => "utf8".into(),
        DataType::UInt32 => "u32".into(),
        DataType::Float32 => "f32".into(),
        DataType::Float64 => "f64".into(),
        DataType::Boolean => "bool".into(),
        DataType::FixedSizeList(item, n) => format!("{}[{n}]", type_name(item.data_type())),
        DataType::List(item) => format!("list<{}>", type_name(item.data_type())),
        other => format!("{other:?}"),
    }
}

/// (column, type) per table, in the order the doc lists them: each `### <table>` heading under
/// `## Tables`, then its markdown table's first two cells per row (`| column | type | ...`).
fn documented_tables(doc: &str) -> BTreeMap<String, Vec<(String, String)>> {
    let mut tables: BTreeMap<String, Vec<(String, String)>> = BTreeMap::new();
    let mut in_section = false;
    let mut current: Option<String> = None;
    for line in doc.lines() {
        let line = line.trim();
        if let Some(h) = line.strip_prefix("## ") {
            in_section = h.trim() == "Tables";
            current = None;
            continue;
        }
        if !in_section {
            continue;
        }
        if let Some(h) = line.strip_prefix("### ") {
            let name = h.trim().trim_matches('`').to_string();
            assert!(
                !tables.contains_key(&name),
                "docs/output.md: table `{name}` is listed twice"
            );
            tables.insert(name.clone(), Vec::new());
            current = Some(name);
            continue;
        }
        let (Some(table), Some(row)) = (&current, line.strip_prefix('|')) else {
            continue;
        };
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        assert!(
            cells.len() >= 2,
            "docs/output.md, table `{table}`: a row with fewer than two cells: {line}"
        );
        let (column, ty) = (cells[0].trim_matches('`'), cells[1].trim_matches('`'));
        if column == "column" || column.starts_with('-') || column.starts_with(':') {
            continue; // the header row and the separator
        }
        assert!(
            !column.is_empty() && !column.contains([' ', '`', ',']),
            "docs/output.md, table `{table}`: one plain column name per row, got `{}`",
            cells[0]
        );
        tables
            .get_mut(table)
            .unwrap()
            .push((column.to_string(), ty.to_string()));
    }
    tables
}

/// (column, type) of one Parquet file, as the doc names the types.
fn parquet_columns(path: &Path) -> Vec<(String, String)> {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let schema: Schema = ParquetRecordBatchReaderBuilder::try_new(file)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .schema()
        .as_ref()
        .clone();
    schema
        .fields()
        .iter()
        .map(|f| (f.name().clone(), type_name(f.data_type())))
        .collect()
}

/// Every table directory of a dataset (not `_…` or `.…`), with the columns of each of its
/// object files; all files of one table must share them.
fn written_tables(out: &Path) -> BTreeMap<String, Vec<(String, String)>> {
    let mut tables = BTreeMap::new();
    for e in std::fs::read_dir(out).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if !e.path().is_dir() || name.starts_with('_') || name.starts_with('.') {
            continue;
        }
        let mut columns: Option<Vec<(String, String)>> = None;
        for part in std::fs::read_dir(e.path()).unwrap().flatten() {
            let file = part.path().join("part-0.parquet");
            if !file.is_file() {
                continue;
            }
            let these = parquet_columns(&file);
            if let Some(c) = &columns {
                assert_eq!(
                    c,
                    &these,
                    "{}: columns differ from the table's other files",
                    file.display()
                );
            }
            columns = Some(these);
        }
        let columns = columns.unwrap_or_else(|| panic!("{name}: no part-0.parquet under {}", e.path().display()));
        tables.insert(name, columns);
    }
    tables
}

/// One `  column: type` line per column, or a line saying the table is not there.
fn listing(columns: Option<&Vec<(String, String)>>) -> String {
    match columns {
        Some(columns) => columns.iter().map(|(c, t)| format!("  {c}: {t}\n")).collect(),
        None => "  (no such table)\n".into(),
    }
}

#[test]
fn docs_output_lists_exactly_the_columns_each_table_is_written_with() {
    let doc_path = common::root().join("docs/output.md");
    let doc = std::fs::read_to_string(&doc_path).unwrap_or_else(|e| panic!("{}: {e}", doc_path.display()));
    let documented = documented_tables(&doc);
    assert!(
        !documented.is_empty(),
        "docs/output.md: no `### <table>` under `## Tables`"
    );

    let work = common::temp_dir("docs_output", "run");
    let objects = work.join("objects");
    common::copy_bundled_objects(&objects, &["box", "cylinder"]);
    let out = work.join("out");
    let schedule = "[sample_points]\npoints_per_side = 8\n\n[shake_test]\nenabled = false\n";
    common::run_quiet(&objects, schedule, &out, 7);
    let written = written_tables(&out);

    // Every table either side names, compared as a whole so one message lists every mismatch.
    let names: BTreeSet<&String> = documented.keys().chain(written.keys()).collect();
    let mut wrong = String::new();
    for name in names {
        let (doc_columns, run_columns) = (documented.get(name), written.get(name));
        if doc_columns != run_columns {
            wrong += &format!(
                "table `{name}`: the doc lists\n{}but the run writes\n{}",
                listing(doc_columns),
                listing(run_columns)
            );
        }
    }
    assert!(
        wrong.is_empty(),
        "docs/output.md differs from the tables a run writes:\n{wrong}"
    );
    let _ = std::fs::remove_dir_all(&work);
}
