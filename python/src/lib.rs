//! `bimanus._native`: the Rust library's entry points for the Python package. Each function
//! converts its arguments, calls the library (or the CLI's own functions, so the Python API
//! and `bimanus ...` share one implementation) and converts the result; structured results
//! cross as JSON text, which the Python layer parses.

use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use std::ffi::OsString;
use std::path::PathBuf;

mod dataset;
mod run;

pyo3::create_exception!(
    bimanus,
    BimanusError,
    PyException,
    "An error from bimanus: bad input, a damaged dataset, a failed write; the message names the file and element."
);
pyo3::create_exception!(
    bimanus,
    ScheduleError,
    BimanusError,
    "A schedule that does not parse or has a value out of range; the message names the key."
);

/// The Python exception for a library error: [`ScheduleError`] when a schedule caused it,
/// else [`BimanusError`], with the whole cause chain as the message (as the CLI prints it).
pub(crate) fn py_err(e: anyhow::Error) -> PyErr {
    let schedule = e.chain().any(|c| {
        matches!(
            c.downcast_ref::<bimanus::Error>(),
            Some(bimanus::Error::Schedule { .. })
        )
    });
    let message = format!("{e:#}");
    if schedule {
        ScheduleError::new_err(message)
    } else {
        BimanusError::new_err(message)
    }
}

/// [`py_err`] for the library's own error type.
pub(crate) fn lib_err(e: bimanus::Error) -> PyErr {
    py_err(e.into())
}

/// The `bimanus` command line, as the Rust binary runs it: `argv` with the program name
/// first; returns the exit code. The GIL is released while it runs.
#[pyfunction]
fn cli_main(py: Python<'_>, argv: Vec<OsString>) -> u8 {
    py.detach(|| bimanus::cli::main_with_args(argv))
}

/// A schedule given as JSON text (the Python dict) turned into the TOML text a schedule file
/// would hold, for the run to parse and validate as it does a file.
#[pyfunction]
fn schedule_toml(json: &str) -> PyResult<String> {
    let value: serde_json::Value =
        serde_json::from_str(json).map_err(|e| ScheduleError::new_err(format!("<inline schedule>: {e}")))?;
    let table = toml::Table::try_from(value).map_err(|e| {
        ScheduleError::new_err(format!(
            "<inline schedule>: {e} (a schedule is a dict of sections, each a dict of keys to numbers, booleans, strings or lists; None has no TOML form)"
        ))
    })?;
    toml::to_string(&table).map_err(|e| ScheduleError::new_err(format!("<inline schedule>: {e}")))
}

/// The grip a Python `grip=` string names ("motor" or "kinematic").
pub(crate) fn grip_arg(grip: Option<&str>) -> PyResult<Option<bimanus::cli::scene::GripArg>> {
    use bimanus::cli::scene::GripArg;
    match grip {
        None => Ok(None),
        Some("motor") => Ok(Some(GripArg::Motor)),
        Some("kinematic") => Ok(Some(GripArg::Kinematic)),
        Some(other) => Err(PyValueError::new_err(format!(
            "grip `{other}`: expected \"motor\" or \"kinematic\""
        ))),
    }
}

/// `bimanus hand init`: derives a hand pair's profile from its URDFs and writes it; returns
/// the profile's path.
#[pyfunction]
#[pyo3(signature = (hands, output, right=None, left=None, name=None, force=false, allow_same_urdf=false))]
#[allow(clippy::too_many_arguments)]
fn hand_init(
    py: Python<'_>,
    hands: PathBuf,
    output: PathBuf,
    right: Option<PathBuf>,
    left: Option<PathBuf>,
    name: Option<String>,
    force: bool,
    allow_same_urdf: bool,
) -> PyResult<PathBuf> {
    let args = bimanus::cli::hand::InitArgs {
        hands,
        right,
        left,
        name,
        output,
        force,
        allow_same_urdf,
    };
    py.detach(|| bimanus::cli::hand::init(&args)).map_err(py_err)
}

/// `bimanus hand check`: the findings as `(severity, side or None, message)`.
#[pyfunction]
#[pyo3(signature = (hands, profile=None))]
fn hand_check(
    py: Python<'_>,
    hands: PathBuf,
    profile: Option<PathBuf>,
) -> PyResult<Vec<(String, Option<String>, String)>> {
    use bimanus::hand::check::Severity;
    let args = bimanus::cli::hand::HandArgs { hands, profile };
    let findings = py.detach(|| bimanus::cli::hand::check(&args)).map_err(py_err)?;
    Ok(findings
        .into_iter()
        .map(|f| {
            let severity = match f.severity {
                Severity::Info => "info",
                Severity::Warning => "warning",
                Severity::Error => "error",
            };
            (severity.to_string(), f.side.map(|s| s.as_str().to_string()), f.message)
        })
        .collect())
}

/// `bimanus hand preview`: writes the pair's preview scene (GLB) to `output`.
#[pyfunction]
#[pyo3(signature = (hands, output, profile=None))]
fn hand_preview(py: Python<'_>, hands: PathBuf, output: PathBuf, profile: Option<PathBuf>) -> PyResult<()> {
    let args = bimanus::cli::hand::HandArgs { hands, profile };
    py.detach(|| bimanus::cli::hand::preview(&args, &output))
        .map_err(py_err)
}

/// GLB bytes as a Python `bytes` object.
pub(crate) fn bytes(py: Python<'_>, data: &[u8]) -> Py<PyBytes> {
    PyBytes::new(py, data).unbind()
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("BimanusError", py.get_type::<BimanusError>())?;
    m.add("ScheduleError", py.get_type::<ScheduleError>())?;
    m.add("VERSION", bimanus::cli::VERSION)?;
    m.add_function(wrap_pyfunction!(cli_main, m)?)?;
    m.add_function(wrap_pyfunction!(schedule_toml, m)?)?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::manifest_json, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::stats_json, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::damaged, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::pair_glb, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::export, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::shake_json, m)?)?;
    m.add_function(wrap_pyfunction!(hand_init, m)?)?;
    m.add_function(wrap_pyfunction!(hand_check, m)?)?;
    m.add_function(wrap_pyfunction!(hand_preview, m)?)?;
    Ok(())
}
