//! The STL reader (through stl_io), ASCII and binary: one part.

use crate::error::{Error, Result};
use crate::math::Vec3;
use crate::object::mesh::TriMesh;
use std::path::Path;

pub(super) fn load_stl(path: &Path) -> Result<TriMesh> {
    let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let stl = stl_io::read_stl(&mut file).map_err(|e| Error::mesh(path, format!("not a valid STL file: {e}")))?;
    Ok(TriMesh {
        vertices: stl.vertices.iter().map(|v| Vec3::new(v.0[0], v.0[1], v.0[2])).collect(),
        triangles: stl.faces.iter().map(|f| f.vertices.map(|i| i as u32)).collect(),
    })
}
