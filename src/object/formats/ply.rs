//! The PLY reader (through ply-rs-bw), ASCII and binary; polygon faces are fanned into
//! triangles: one part.

use crate::error::{Error, Result};
use crate::math::Vec3;
use crate::object::mesh::TriMesh;
use std::path::Path;

pub(super) fn load_ply(path: &Path) -> Result<TriMesh> {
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
