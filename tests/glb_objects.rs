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

/// A one-triangle `.glb`: POSITION of component type `position_type` and `count` items, its
/// buffer view with the JSON fields `view`, indices of component type `index_type`.
fn triangle_glb(position_type: u32, count: u32, view: &str, index_type: u32) -> Vec<u8> {
    let mut bin: Vec<u8> = [[0.0f32, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]]
        .iter()
        .flatten()
        .flat_map(|c| c.to_le_bytes())
        .collect();
    bin.extend([0u32, 1, 2].iter().flat_map(|i| i.to_le_bytes()));
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1}}]}}],
        "buffers":[{{"byteLength":48}}],
        "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":36{view}}},{{"buffer":0,"byteOffset":36,"byteLength":12}}],
        "accessors":[{{"bufferView":0,"componentType":{position_type},"count":{count},"type":"VEC3","min":[0,0,0],"max":[0.1,0.1,0]}},
        {{"bufferView":1,"componentType":{index_type},"count":3,"type":"SCALAR"}}]}}"#
    );
    let mut json = json.into_bytes();
    while json.len() % 4 != 0 {
        json.push(b' ');
    }
    let mut glb = Vec::new();
    glb.extend(b"glTF");
    glb.extend(2u32.to_le_bytes());
    glb.extend((12 + 8 + json.len() as u32 + 8 + bin.len() as u32).to_le_bytes());
    glb.extend((json.len() as u32).to_le_bytes());
    glb.extend(b"JSON");
    glb.extend(json);
    glb.extend((bin.len() as u32).to_le_bytes());
    glb.extend(b"BIN\0");
    glb.extend(bin);
    glb
}

/// Float indices hit an `unreachable!()` in gltf's reader, a byteStride shorter than a vertex
/// failed its assertion (both panics; exit 101 for a hand mesh), and byte positions were
/// silently read as floats. Each is now an error naming the accessor or view, and the fix.
#[test]
fn glb_with_bad_accessors_is_refused_by_name() {
    let dir = std::env::temp_dir().join(format!("bimanus-glb-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("tri.glb");
    let (float, uint, byte) = (5126, 5125, 5121);
    std::fs::write(&path, triangle_glb(float, 3, "", uint)).unwrap();
    assert_eq!(load_gltf(&path).unwrap()[0].triangles.len(), 1, "the valid file loads");
    for (case, position_type, count, view, index_type, needles) in [
        (
            "float indices",
            float,
            3,
            "",
            float,
            &["tri.glb", "indices accessor 1", "F32"][..],
        ),
        (
            "stride 4",
            float,
            3,
            r#","byteStride":4"#,
            uint,
            &["tri.glb", "buffer view 0", "byteStride 4"],
        ),
        (
            "byte positions",
            byte,
            3,
            "",
            uint,
            &["tri.glb", "POSITION accessor 0", "U8"],
        ),
        (
            "positions past the buffer",
            float,
            1_000_000,
            "",
            uint,
            &["tri.glb", "runs past the end"],
        ),
    ] {
        std::fs::write(&path, triangle_glb(position_type, count, view, index_type)).unwrap();
        let outcome = std::panic::catch_unwind(|| load_gltf(&path));
        let err = outcome
            .unwrap_or_else(|_| panic!("{case}: the reader panicked"))
            .unwrap_err()
            .to_string();
        for n in needles {
            assert!(err.contains(n), "{case}: `{n}` not in: {err}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
