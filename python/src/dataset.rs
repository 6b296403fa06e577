//! A written dataset from Python: its manifest, its stats, its damaged objects, one pair's
//! scene and its shake test, each through the code the CLI's `stats`, `merge`, `export` and
//! `shake` use.

use pyo3::prelude::*;
use pyo3::types::PyBytes;
use std::path::{Path, PathBuf};

/// `bimanus stats --json`: the dataset's summary as JSON text.
#[pyfunction]
pub fn stats_json(py: Python<'_>, out: PathBuf) -> PyResult<String> {
    let stats = py
        .detach(|| bimanus::stats::dataset_stats(&out))
        .map_err(crate::lib_err)?;
    serde_json::to_string(&stats).map_err(|e| crate::BimanusError::new_err(e.to_string()))
}

/// The dataset's manifest as JSON text: `manifest.json`, else a shard's, read and checked as
/// the CLI's tools read it.
#[pyfunction]
pub fn manifest_json(py: Python<'_>, out: PathBuf) -> PyResult<String> {
    let manifest = py
        .detach(|| bimanus::dataset::read::manifest(&out))
        .map_err(crate::lib_err)?;
    serde_json::to_string(&manifest).map_err(|e| crate::BimanusError::new_err(e.to_string()))
}

/// The objects a resume would redo, with why: a marker that is invalid or whose files do not
/// have the recorded sizes and SHA-256 (checked as a run checks them), or input files changed
/// since the object was done.
#[pyfunction]
pub fn damaged(py: Python<'_>, out: PathBuf) -> PyResult<Vec<(String, String)>> {
    py.detach(|| {
        let dataset = bimanus::dataset::Dataset::open(&out)?;
        let scan = dataset.scan()?;
        let (changed, _) = dataset.changed_inputs(&scan.complete);
        let changed = changed.into_iter().map(|(id, why)| (id, format!("changed: {why}")));
        Ok(scan.damaged.into_iter().chain(changed).collect())
    })
    .map_err(crate::lib_err)
}

/// Pair `pair_id`'s scene as GLB bytes, as `bimanus export` writes it.
#[pyfunction]
pub fn pair_glb(py: Python<'_>, out: PathBuf, pair_id: &str) -> PyResult<Py<PyBytes>> {
    let glb = py
        .detach(|| bimanus::report::gltf::SceneSource::open(&out)?.pair_glb(pair_id))
        .map_err(crate::lib_err)?;
    Ok(crate::bytes(py, &glb))
}

/// `bimanus export`: writes pair `pair_id` as `glb` or `mjcf` to `path`; returns the files
/// written (for mjcf, the scene and its protocol).
#[pyfunction]
#[pyo3(signature = (out, pair_id, path, format, grip=None))]
pub fn export(
    py: Python<'_>,
    out: PathBuf,
    pair_id: &str,
    path: PathBuf,
    format: &str,
    grip: Option<&str>,
) -> PyResult<Vec<PathBuf>> {
    let grip = crate::grip_arg(grip)?.map(bimanus::cli::scene::grip_kind);
    match format {
        "glb" => py
            .detach(|| bimanus::report::export_pair(&out, pair_id, &path))
            .map(|()| vec![path])
            .map_err(crate::lib_err),
        "mjcf" => py
            .detach(|| bimanus::export::export_pair_mjcf(&out, pair_id, &path, grip))
            .map(|s| vec![s.scene, s.protocol])
            .map_err(crate::lib_err),
        other => Err(pyo3::exceptions::PyValueError::new_err(format!(
            "format `{other}`: expected \"glb\" or \"mjcf\""
        ))),
    }
}

/// `bimanus shake`: pair `pair_id`'s shake test run again, as JSON text: the new verdict and
/// phases, the recorded verdict, and the per-step trace as the CSV `--trace` writes.
#[pyfunction]
#[pyo3(signature = (out, pair_id, schedule=None, grip=None))]
pub fn shake_json(
    py: Python<'_>,
    out: PathBuf,
    pair_id: &str,
    schedule: Option<PathBuf>,
    grip: Option<&str>,
) -> PyResult<String> {
    let grip = crate::grip_arg(grip)?;
    let rerun = py
        .detach(|| bimanus::cli::scene::rerun_shake(pair_id, &out, schedule.as_deref().map(Path::new), grip))
        .map_err(crate::py_err)?;
    let r = &rerun.result;
    let recorded = &rerun.inputs.recorded;
    let phases: Vec<_> = r
        .phases
        .iter()
        .map(|p| serde_json::json!({"name": p.name, "max_translation_m": p.max_translation_m, "max_rotation_rad": p.max_rotation_rad}))
        .collect();
    Ok(serde_json::json!({
        "pair_id": pair_id,
        "passed": r.passed,
        "aborted": r.aborted,
        "headroom": r.headroom,
        "max_translation_m": r.max_translation_m,
        "max_rotation_rad": r.max_rotation_rad,
        "phases": phases,
        "recorded": recorded,
        "bodies": rerun.inputs.bodies.len(),
        "seconds": rerun.elapsed.as_secs_f64(),
        "trace_csv": bimanus::cli::scene::trace_csv(&rerun.result, &rerun.steps),
    })
    .to_string())
}
