//! Readers for the mesh formats objects and hand collision meshes come in (OBJ, STL, PLY, glTF,
//! COLLADA; one file per format) and the checks every loaded mesh must pass.

mod collada;
mod gltf;
mod obj;
mod ply;
mod stl;

pub use self::gltf::load_gltf;
pub use collada::load_collada;

use super::mesh::TriMesh;
use crate::error::{Error, Result};
use std::path::Path;

pub(super) fn extension(path: &Path) -> String {
    path.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default()
}

/// Loads a triangle mesh from OBJ, STL, PLY, glTF or COLLADA and checks it is usable:
/// non-empty, finite, every index in range.
pub fn load_mesh(path: &Path) -> Result<TriMesh> {
    let mut mesh = TriMesh::default();
    for part in load_mesh_parts(path)? {
        mesh.append(&part);
    }
    validate_mesh(path, &mesh)?;
    Ok(mesh)
}

/// Loads a mesh file as its parts: an OBJ's objects and groups, a glTF's placed primitives, a
/// COLLADA file's geometries; STL and PLY have one part. Parts with no triangles are dropped.
pub fn load_mesh_parts(path: &Path) -> Result<Vec<TriMesh>> {
    if !path.exists() {
        return Err(Error::mesh(path, "file does not exist"));
    }
    crate::error::require_regular_file(path, "the mesh")?;
    let parts = match extension(path).as_str() {
        "obj" => obj::load_obj(path)?,
        "stl" => vec![stl::load_stl(path)?],
        "ply" => vec![ply::load_ply(path)?],
        "glb" | "gltf" => self::gltf::load_gltf(path)?,
        "dae" => collada::load_collada(path)?,
        other => {
            return Err(Error::mesh(
                path,
                format!("unsupported mesh extension `.{other}`; use .obj, .stl, .ply, .glb, .gltf or .dae"),
            ))
        }
    };
    for part in &parts {
        check_indices(path, part)?;
    }
    Ok(parts.into_iter().filter(|p| !p.triangles.is_empty()).collect())
}

/// Runs a third-party reader that may panic on malformed input (mesh-loader's COLLADA reader
/// indexes its arrays unchecked; gltf's accessor reader asserts on strides) and turns a panic
/// into `Err(message)`. The panic is not printed: the caller reports it as the file's error.
pub(super) fn catch_reader_panic<T>(read: impl FnOnce() -> T) -> std::result::Result<T, String> {
    use std::cell::Cell;
    thread_local! {
        static QUIET: Cell<bool> = const { Cell::new(false) };
    }
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(Cell::get) {
                previous(info);
            }
        }));
    });
    let was = QUIET.with(|q| q.replace(true));
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(read));
    QUIET.with(|q| q.set(was));
    outcome.map_err(|payload| crate::error::panic_message(payload.as_ref()))
}

/// Rejects a triangle that indexes a missing vertex, naming it.
fn check_indices(path: &Path, mesh: &TriMesh) -> Result<()> {
    let n = mesh.vertices.len() as u32;
    if let Some((t, tri)) = mesh
        .triangles
        .iter()
        .enumerate()
        .find(|(_, t)| t.iter().any(|&i| i >= n))
    {
        return Err(Error::mesh(
            path,
            format!("triangle {} indexes a missing vertex ({tri:?}, {n} vertices)", t + 1),
        ));
    }
    Ok(())
}

/// Rejects meshes no stage can use, naming the first bad vertex or triangle.
pub fn validate_mesh(path: &Path, mesh: &TriMesh) -> Result<()> {
    if mesh.triangles.is_empty() {
        return Err(Error::mesh(
            path,
            "mesh has no triangles; export the surface, not only points",
        ));
    }
    if let Some((i, v)) = mesh.vertices.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(Error::mesh(
            path,
            format!("vertex {} is not finite ({v:?}); remove NaN/inf coordinates", i + 1),
        ));
    }
    check_indices(path, mesh)?;
    if mesh.area() <= 0.0 {
        return Err(Error::mesh(path, "mesh has zero surface area"));
    }
    Ok(())
}
