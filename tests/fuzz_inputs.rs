//! Property-based tests of every reader of user input (issue 12, part 4): any byte string,
//! and any mutation of a valid file, gives `Ok` or an error that names the file, within a
//! bounded time, and never panics. proptest draws new cases on every run (no persisted seeds).

use bimanus::config::RunConfig;
use bimanus::hand::model::HandModel;
use bimanus::hand::HandPair;
use bimanus::object::formats::load_mesh;
use bimanus::object::load::load_object;
use proptest::prelude::*;
use proptest::sample::Index;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Longest any one parse may take.
const PER_CASE: Duration = Duration::from_secs(5);

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("bimanus-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Writes `bytes` to a scratch file called `name` and checks `read` on it.
fn check_file<T, E: std::fmt::Display>(
    name: &str,
    bytes: &[u8],
    read: impl FnOnce(&Path) -> Result<T, E>,
) -> Result<(), TestCaseError> {
    check_file_naming(name, &[name], bytes, read)
}

/// As [`check_file`]; an error must name one of `names` (the file or one it references).
fn check_file_naming<T, E: std::fmt::Display>(
    name: &str,
    names: &[&str],
    bytes: &[u8],
    read: impl FnOnce(&Path) -> Result<T, E>,
) -> Result<(), TestCaseError> {
    let path = scratch(name);
    std::fs::write(&path, bytes).unwrap();
    let started = Instant::now();
    let outcome = read(&path);
    let took = started.elapsed();
    prop_assert!(took < PER_CASE, "{name}: took {took:?} on {} bytes", bytes.len());
    if let Err(e) = outcome {
        let message = e.to_string();
        prop_assert!(
            names.iter().any(|n| message.contains(n)),
            "{name}: error names none of {names:?}: {message}"
        );
    }
    Ok(())
}

/// A valid file with up to 16 bytes overwritten and the tail cut at a random point.
fn mutated(seed: &'static [u8]) -> impl Strategy<Value = Vec<u8>> {
    (
        proptest::collection::vec((any::<Index>(), any::<u8>()), 0..16),
        any::<Index>(),
        any::<bool>(),
    )
        .prop_map(move |(edits, cut, truncate)| {
            let mut bytes = seed.to_vec();
            for (at, value) in edits {
                let i = at.index(bytes.len());
                bytes[i] = value;
            }
            if truncate {
                bytes.truncate(cut.index(bytes.len() + 1));
            }
            bytes
        })
}

/// Mostly-printable text, which reaches deeper into text parsers than random bytes do.
fn texty() -> impl Strategy<Value = Vec<u8>> {
    proptest::collection::vec(
        prop_oneof![
            Just(b' '),
            Just(b'\n'),
            Just(b'-'),
            Just(b'.'),
            Just(b'/'),
            b'0'..=b'9',
            b'a'..=b'z',
            any::<u8>()
        ],
        0..600,
    )
}

const OBJ: &[u8] =
    b"o a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nvn 0 0 1\nf 1 3 2\nf 1//1 2//1 4//1\ng b\nf 1 4 3\nf 2 3 4 1\n";
const STL_ASCII: &[u8] = b"solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n";
const PLY: &[u8] = b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n4 0 1 2 3\n";
const URDF_OBJECT: &[u8] = br#"<robot name="o"><link name="world"/><joint name="f" type="fixed"><parent link="world"/><child link="b"/><origin xyz="0 0 0.1" rpy="0 0 0"/></joint><link name="b"><inertial><mass value="0.3"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial><visual><origin xyz="0 0 0"/><geometry><box size="0.1 0.2 0.3"/></geometry></visual><collision><geometry><cylinder radius="0.05" length="0.2"/></geometry></collision><collision><geometry><sphere radius="0.02"/></geometry></collision></link></robot>"#;
const HAND_URDF: &[u8] = br#"<robot name="finger"><link name="base"><collision><geometry><box size="0.02 0.02 0.02"/></geometry></collision></link><link name="l1"><collision><origin xyz="0.05 0 0" rpy="0 1.57 0"/><geometry><cylinder radius="0.01" length="0.1"/></geometry></collision></link><link name="l2"><collision><geometry><sphere radius="0.01"/></geometry></collision></link><joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.1 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/><mimic joint="j1" multiplier="2" offset="0"/></joint><joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0.1 0 0"/><axis xyz="0 0 1"/><limit lower="-1.5" upper="1.5" effort="1" velocity="1"/></joint></robot>"#;
const SCHEDULE: &[u8] = b"[object]\nscale = 1.0\nvoxel_m = 0.005\n[approach]\nstep_m = 0.002\nmax_travel_m = 0.1\n[close_fingers.pso]\nparticles = 12\niterations = 12\n[shake_test.physics]\ntimestep_s = 0.008\nsubsteps = 4\n[[shake_test.physics.phases]]\nname = \"x\"\nmotion = \"translate_x\"\namplitude = 0.02\nfrequency_hz = 2.0\nduration_s = 0.25\n[run]\nmax_cloud_points = 1000\n";

fn binary_stl() -> &'static [u8] {
    static BYTES: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    BYTES.get_or_init(|| {
        let mut b = vec![0u8; 80];
        b.extend(2u32.to_le_bytes());
        for tri in [
            [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        ] {
            b.extend([0u8; 12]);
            for v in tri {
                for c in v {
                    b.extend(c.to_le_bytes());
                }
            }
            b.extend([0u8; 2]);
        }
        b
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn obj_reader_survives_any_bytes(bytes in prop_oneof![mutated(OBJ), texty()]) {
        check_file("fuzz.obj", &bytes, load_mesh)?;
    }

    #[test]
    fn stl_reader_survives_any_bytes(bytes in prop_oneof![mutated(STL_ASCII), mutated(binary_stl()), texty()]) {
        check_file("fuzz.stl", &bytes, load_mesh)?;
    }

    #[test]
    fn ply_reader_survives_any_bytes(bytes in prop_oneof![mutated(PLY), texty()]) {
        check_file("fuzz.ply", &bytes, load_mesh)?;
    }

    #[test]
    fn urdf_object_reader_survives_any_bytes(bytes in prop_oneof![mutated(URDF_OBJECT), texty()]) {
        check_file("fuzz_object.urdf", &bytes, load_object)?;
    }

    #[test]
    fn hand_urdf_reader_survives_any_bytes(bytes in prop_oneof![mutated(HAND_URDF), texty()]) {
        check_file("fuzz_hand.urdf", &bytes, |p| HandModel::from_urdf_file(p, true))?;
    }

    #[test]
    fn schedule_parser_survives_any_bytes(bytes in prop_oneof![mutated(SCHEDULE), texty()]) {
        check_file("fuzz_schedule.toml", &bytes, RunConfig::load)?;
    }
}

fn profile_seed() -> &'static [u8] {
    static BYTES: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    BYTES.get_or_init(|| std::fs::read(root().join("assets/hands/rh8d/profile.toml")).unwrap())
}

proptest! {
    // Each valid profile loads both RH8D hands (about a tenth of a second): fewer cases.
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn profile_parser_survives_any_bytes(bytes in prop_oneof![mutated(profile_seed()), texty()]) {
        let hands = root().join("assets/hands/rh8d");
        check_file_naming("fuzz_profile.toml", &["fuzz_profile.toml", "urdf"], &bytes, |p| HandPair::load(&hands, p, false))?;
    }
}
