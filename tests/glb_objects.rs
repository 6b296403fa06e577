//! Objects in glTF binary form: a `.glb` the report's writer makes loads back through the
//! object reader, one part per primitive. An integration test, so the object layer's tests do
//! not import the report layer above it.

use bimanus::math::Vec3;
use bimanus::object::formats::load_gltf;
use bimanus::report::gltf::{cube, scene_glb, Part};

/// Issue 12: `.glb` objects were not accepted; each primitive becomes a part.
#[test]
fn glb_object_loads_one_part_per_primitive() {
    let parts: Vec<Part> = [Vec3::ZERO, Vec3::new(1.0, 0.0, 0.0)]
        .iter()
        .enumerate()
        .map(|(i, c)| Part {
            name: format!("p{i}"),
            colour: [1.0; 4],
            mesh: cube(*c, 0.1),
        })
        .collect();
    let dir = std::env::temp_dir().join(format!("bimanus-glb-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("two.glb");
    std::fs::write(&path, scene_glb(&parts).unwrap()).unwrap();
    let loaded = load_gltf(&path).unwrap();
    assert_eq!(loaded.len(), 2);
    for (got, want) in loaded.iter().zip(&parts) {
        assert_eq!(got.triangles.len(), want.mesh.triangles.len());
        let (lo, hi) = got.bounds().unwrap();
        let (wlo, whi) = want.mesh.bounds().unwrap();
        assert!(
            (lo - wlo).length() < 1e-5 && (hi - whi).length() < 1e-5,
            "{lo:?}-{hi:?}"
        );
    }
    std::fs::write(&path, b"glTF garbage").unwrap();
    assert!(load_gltf(&path).unwrap_err().to_string().contains("not a valid glTF"));
}
