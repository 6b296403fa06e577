//! The entry point for objects: a mesh file (read by [`super::formats`]) or a URDF object (read by
//! [`super::urdf_object`]), chosen by extension.

use super::formats::{extension, load_mesh};
use super::mesh::TriMesh;
use crate::error::Result;
use crate::math::Vec3;
use crate::object::params::SampleGeometry;
use std::path::{Path, PathBuf};

/// What an object file provides: its surface mesh and, from a URDF, hulls and a mass.
#[derive(Clone, Debug)]
pub struct LoadedObject {
    /// Object id: the file stem.
    pub id: String,
    pub path: PathBuf,
    pub mesh: TriMesh,
    /// Convex collision hulls in the same frame as `mesh`, one per collision part (empty when
    /// the file ships none).
    pub hulls: Vec<Vec<Vec3>>,
    pub mass_kg: Option<f32>,
}

/// File extensions `load_object` accepts.
pub const OBJECT_EXTENSIONS: [&str; 7] = ["obj", "stl", "ply", "glb", "gltf", "dae", "urdf"];

/// Loads an object from a mesh or URDF file, chosen by extension; URDFs are sampled on their
/// visual geometry (see [`load_object_with`]).
pub fn load_object(path: &Path) -> Result<LoadedObject> {
    load_object_with(path, SampleGeometry::Visual)
}

/// Loads an object; for a URDF, `geometry` says which of its geometries is the surface.
pub fn load_object_with(path: &Path, geometry: SampleGeometry) -> Result<LoadedObject> {
    let id = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = extension(path);
    let (mesh, hulls, mass_kg) = if ext == "urdf" {
        let o = super::urdf_object::load_urdf_object(path, geometry)?;
        (o.surface, o.hulls, o.mass_kg)
    } else {
        (load_mesh(path)?, Vec::new(), None)
    };
    Ok(LoadedObject {
        id,
        path: path.to_path_buf(),
        mesh,
        hulls,
        mass_kg,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::object::urdf_object::resolve_mesh_path;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    fn temp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("bimanus-load-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    const TETRA_OBJ: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";

    #[test]
    fn obj_tetrahedron_loads_closed_with_positive_volume() {
        let d = temp_dir("obj");
        let m = load_mesh(&write(&d, "t.obj", TETRA_OBJ)).unwrap();
        assert_eq!((m.vertices.len(), m.triangles.len()), (4, 4));
        assert!((m.signed_volume() - 1.0 / 6.0).abs() < 1e-6);
        assert!(m.is_watertight());
    }

    #[test]
    fn ply_ascii_quad_is_triangulated() {
        let d = temp_dir("ply");
        let text = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";
        let m = load_mesh(&write(&d, "q.ply", text)).unwrap();
        assert_eq!(m.triangles.len(), 2);
        assert!((m.area() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn stl_ascii_triangle_loads() {
        let d = temp_dir("stl");
        let text = "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n";
        let m = load_mesh(&write(&d, "t.stl", text)).unwrap();
        assert_eq!(m.triangles.len(), 1);
    }

    #[test]
    fn nan_vertex_is_reported_with_its_index() {
        let d = temp_dir("nan");
        let text = TETRA_OBJ.replace("v 0 0 1", "v 0 nan 1");
        let err = load_mesh(&write(&d, "n.obj", &text)).unwrap_err().to_string();
        assert!(err.contains("vertex 4") && err.contains("n.obj"), "{err}");
    }

    #[test]
    fn empty_mesh_is_an_error() {
        let d = temp_dir("empty");
        let err = load_mesh(&write(&d, "e.obj", "# nothing\n")).unwrap_err().to_string();
        assert!(err.contains("no triangles"), "{err}");
    }

    #[test]
    fn missing_file_is_an_error_naming_it() {
        let err = load_mesh(Path::new("/nonexistent/x.obj")).unwrap_err().to_string();
        assert!(
            err.contains("/nonexistent/x.obj") && err.contains("does not exist"),
            "{err}"
        );
    }

    #[test]
    fn package_uri_resolves_beside_the_urdf() {
        let d = temp_dir("pkg");
        std::fs::create_dir_all(d.join("meshes")).unwrap();
        write(&d.join("meshes"), "a.stl", "");
        assert_eq!(
            resolve_mesh_path(&d, "package://pkg/meshes/a.stl"),
            d.join("meshes/a.stl")
        );
        assert_eq!(resolve_mesh_path(&d, "meshes/a.stl"), d.join("meshes/a.stl"));
    }

    #[test]
    fn urdf_wrapper_applies_origin_and_reads_mass() {
        let d = temp_dir("wrap");
        write(&d, "t.obj", TETRA_OBJ);
        let urdf = r#"<robot name="t"><link name="base_link">
            <visual><origin xyz="1 0 0" rpy="0 0 0"/><geometry><mesh filename="t.obj" scale="2 2 2"/></geometry></visual>
            <collision><origin xyz="1 0 0" rpy="0 0 0"/><geometry><mesh filename="t.obj"/></geometry></collision>
            <inertial><mass value="0.25"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
            </link></robot>"#;
        let o = load_object(&write(&d, "t.urdf", urdf)).unwrap();
        assert_eq!(o.id, "t");
        assert_eq!(o.mass_kg, Some(0.25));
        assert_eq!(o.hulls.len(), 1);
        let (lo, hi) = o.mesh.bounds().unwrap();
        assert!((lo - Vec3::new(1.0, 0.0, 0.0)).length() < 1e-6 && (hi - Vec3::new(3.0, 2.0, 2.0)).length() < 1e-6);
    }
}
