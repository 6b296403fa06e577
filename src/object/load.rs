//! Readers for object meshes (OBJ, STL, PLY, glTF, COLLADA) and the entry point for objects,
//! URDF objects included.

use super::mesh::TriMesh;
use crate::error::{Error, Result};
use crate::math::{quat_from_rpy, Pose, Vec3};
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

fn extension(path: &Path) -> String {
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
    let parts = match extension(path).as_str() {
        "obj" => load_obj(path)?,
        "stl" => vec![load_stl(path)?],
        "ply" => vec![load_ply(path)?],
        "glb" | "gltf" => super::formats::load_gltf(path)?,
        "dae" => super::formats::load_collada(path)?,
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

fn load_obj(path: &Path) -> Result<Vec<TriMesh>> {
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ..Default::default()
    };
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = std::io::BufReader::new(file);
    // Materials are irrelevant to geometry: a missing .mtl must not fail the load.
    let (models, _) = tobj::load_obj_buf(&mut reader, &options, |_| Err(tobj::LoadError::OpenFileFailed))
        .map_err(|e| Error::mesh(path, format!("not a valid OBJ file: {e}")))?;
    let mut parts = Vec::with_capacity(models.len());
    for model in models {
        let m = &model.mesh;
        if m.indices.len() % 3 != 0 {
            return Err(Error::mesh(
                path,
                format!("object `{}` has a face that is not a triangle", model.name),
            ));
        }
        let part = TriMesh {
            vertices: m
                .positions
                .chunks_exact(3)
                .map(|p| Vec3::new(p[0], p[1], p[2]))
                .collect(),
            triangles: m.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
        };
        parts.push(part);
    }
    Ok(parts)
}

fn load_stl(path: &Path) -> Result<TriMesh> {
    let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let stl = stl_io::read_stl(&mut file).map_err(|e| Error::mesh(path, format!("not a valid STL file: {e}")))?;
    Ok(TriMesh {
        vertices: stl.vertices.iter().map(|v| Vec3::new(v.0[0], v.0[1], v.0[2])).collect(),
        triangles: stl.faces.iter().map(|f| f.vertices.map(|i| i as u32)).collect(),
    })
}

fn load_ply(path: &Path) -> Result<TriMesh> {
    use ply_rs_bw::ply::Property;
    let mut file = std::io::BufReader::new(std::fs::File::open(path).map_err(|e| Error::io(path, e))?);
    let parser = ply_rs_bw::parser::Parser::<ply_rs_bw::ply::DefaultElement>::new();
    let ply = parser
        .read_ply(&mut file)
        .map_err(|e| Error::mesh(path, format!("not a valid PLY file: {e}")))?;
    let scalar = |p: Option<&Property>| -> Option<f32> {
        Some(match p? {
            Property::Float(v) => *v,
            Property::Double(v) => *v as f32,
            Property::Int(v) => *v as f32,
            Property::UInt(v) => *v as f32,
            Property::Short(v) => *v as f32,
            Property::UShort(v) => *v as f32,
            Property::Char(v) => *v as f32,
            Property::UChar(v) => *v as f32,
            _ => return None,
        })
    };
    let mut mesh = TriMesh::default();
    for (i, v) in ply.payload.get("vertex").into_iter().flatten().enumerate() {
        let (Some(x), Some(y), Some(z)) = (scalar(v.get("x")), scalar(v.get("y")), scalar(v.get("z"))) else {
            return Err(Error::mesh(
                path,
                format!("vertex element {} lacks numeric x, y, z", i + 1),
            ));
        };
        mesh.vertices.push(Vec3::new(x, y, z));
    }
    for (i, f) in ply.payload.get("face").into_iter().flatten().enumerate() {
        let list = f.get("vertex_indices").or_else(|| f.get("vertex_index"));
        let indices: Vec<u32> = match list {
            Some(Property::ListInt(l)) => l.iter().map(|&x| x as u32).collect(),
            Some(Property::ListUInt(l)) => l.clone(),
            Some(Property::ListUChar(l)) => l.iter().map(|&x| x as u32).collect(),
            Some(Property::ListChar(l)) => l.iter().map(|&x| x as u32).collect(),
            Some(Property::ListShort(l)) => l.iter().map(|&x| x as u32).collect(),
            Some(Property::ListUShort(l)) => l.iter().map(|&x| x as u32).collect(),
            _ => {
                return Err(Error::mesh(
                    path,
                    format!("face element {} lacks a vertex_indices list", i + 1),
                ))
            }
        };
        if indices.len() < 3 {
            return Err(Error::mesh(
                path,
                format!("face element {} has fewer than 3 vertices", i + 1),
            ));
        }
        for k in 1..indices.len() - 1 {
            mesh.triangles.push([indices[0], indices[k], indices[k + 1]]);
        }
    }
    Ok(mesh)
}

/// Converts an urdf-rs pose to ours.
pub fn pose_from_urdf(p: &urdf_rs::Pose) -> Pose {
    let t = Vec3::new(p.xyz[0] as f32, p.xyz[1] as f32, p.xyz[2] as f32);
    let r = quat_from_rpy(p.rpy[0] as f32, p.rpy[1] as f32, p.rpy[2] as f32);
    Pose::from_parts(t, r)
}

/// Resolves a mesh filename of a URDF: `package://pkg/rest` and `file://` are looked up
/// relative to the URDF's directory (`rest`, then the whole path), other names relative to it.
pub fn resolve_mesh_path(urdf_dir: &Path, filename: &str) -> PathBuf {
    if let Some(rest) = filename.strip_prefix("package://") {
        let without_pkg = rest.split_once('/').map(|(_, r)| r).unwrap_or(rest);
        let candidates = [urdf_dir.join(without_pkg), urdf_dir.join(rest)];
        return candidates
            .iter()
            .find(|c| c.exists())
            .cloned()
            .unwrap_or_else(|| candidates[0].clone());
    }
    let path = Path::new(filename.strip_prefix("file://").unwrap_or(filename));
    if path.is_absolute() {
        path.to_path_buf()
    } else {
        urdf_dir.join(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
