//! The COLLADA reader (`.dae`, through mesh-loader): one part per geometry.

use crate::error::{Error, Result};
use crate::math::Vec3;
use crate::object::mesh::TriMesh;
use std::path::Path;

/// Reads a COLLADA file's geometries, placed by its visual scene and scaled by its `<unit>`:
/// one part per geometry.
pub fn load_collada(path: &Path) -> Result<Vec<TriMesh>> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let convert = "convert it to .obj or .glb (e.g. with Blender or assimp)";
    let scene = super::catch_reader_panic(|| mesh_loader::collada::from_slice(&bytes))
        .map_err(|panic| {
            Error::mesh(
                path,
                format!(
                    "not a COLLADA file bimanus can read: an index or <accessor> points past its data ({panic}); {convert}"
                ),
            )
        })?
        .map_err(|e| Error::mesh(path, format!("not a COLLADA file bimanus can read: {e}; {convert}")))?;
    Ok(scene
        .meshes
        .into_iter()
        .map(|m| TriMesh {
            vertices: m.vertices.into_iter().map(Vec3::from).collect(),
            triangles: m.faces,
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A COLLADA tetrahedron whose `<accessor>` has `count` and `stride` and whose `<p>` holds
    /// `p`.
    fn tetra(count: u32, stride: u32, p: &str) -> String {
        format!(
            r##"<?xml version="1.0"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
<library_geometries><geometry id="g"><mesh>
<source id="p"><float_array id="pa" count="12">0 0 0 0.1 0 0 0 0.1 0 0 0 0.1</float_array>
<technique_common><accessor source="#pa" count="{count}" stride="{stride}"><param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common></source>
<vertices id="v"><input semantic="POSITION" source="#p"/></vertices>
<triangles count="4"><input semantic="VERTEX" source="#v" offset="0"/><p>{p}</p></triangles>
</mesh></geometry></library_geometries>
<library_visual_scenes><visual_scene id="s"><node id="n"><instance_geometry url="#g"/></node></visual_scene></library_visual_scenes>
<scene><instance_visual_scene url="#s"/></scene></COLLADA>"##
        )
    }

    /// mesh-loader panicked on a `<p>` index past the vertices, an `<accessor>` longer than its
    /// array, one of count 0 and one of stride 0 (exit 101 for a hand mesh). Each is now the
    /// file's error.
    #[test]
    fn inconsistent_collada_is_an_error_not_a_panic() {
        let dir = std::env::temp_dir().join(format!("bimanus-collada-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.dae");
        let faces = "0 2 1 0 1 3 0 3 2 1 2 3";
        std::fs::write(&path, tetra(4, 3, faces)).unwrap();
        assert_eq!(
            load_collada(&path).unwrap()[0].triangles.len(),
            4,
            "the valid file loads"
        );
        for (case, count, stride, p) in [
            ("index past the vertices", 4, 3, "0 2 1 0 1 3 0 3 2 1 2 99"),
            ("accessor longer than its array", 100, 3, faces),
            ("accessor of count 0", 0, 3, faces),
            ("accessor of stride 0", 4, 0, faces),
        ] {
            std::fs::write(&path, tetra(count, stride, p)).unwrap();
            let outcome = std::panic::catch_unwind(|| load_collada(&path));
            let err = outcome
                .unwrap_or_else(|_| panic!("{case}: the reader panicked"))
                .unwrap_err()
                .to_string();
            assert!(
                err.contains("bad.dae") && err.contains("points past its data") && err.contains("convert it"),
                "{case}: {err}"
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
