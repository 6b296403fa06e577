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
