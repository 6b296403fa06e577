//! Fixtures shared by the unit tests, the integration tests and the benches, kept out of the
//! documented API: the bundled RH8D hand pair most of them grasp with.

use crate::hand::HandPair;
use std::path::PathBuf;

/// The bundled RH8D pair's directory (`assets/hands/rh8d`: both URDFs and `profile.toml`).
pub fn rh8d_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/hands/rh8d")
}

/// The bundled RH8D pair loaded with its bundled profile, as the tests' default hands.
pub fn rh8d() -> HandPair {
    let dir = rh8d_dir();
    HandPair::load(&dir, &dir.join("profile.toml"), false).expect("the bundled rh8d pair loads")
}

/// One convex part of the YCB skillet lid (`src/object/testdata/skillet_lid_part.txt`), whose
/// nearly coplanar points lead parry to give a face a wrong normal: the object frame's points.
pub fn skillet_lid_part() -> Vec<crate::math::Vec3> {
    include_str!("object/testdata/skillet_lid_part.txt")
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let v: Vec<f32> = l.split_whitespace().map(|x| x.parse().expect("a number")).collect();
            crate::math::Vec3::new(v[0], v[1], v[2])
        })
        .collect()
}
