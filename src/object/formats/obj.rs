//! The OBJ reader (through tobj): one part per object or group.

use crate::error::{Error, Result};
use crate::math::Vec3;
use crate::object::mesh::TriMesh;
use std::path::Path;

pub(super) fn load_obj(path: &Path) -> Result<Vec<TriMesh>> {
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
