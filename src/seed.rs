//! Seeds derived from (run seed, object id, stage, entity key), so every random draw is the same
//! whatever the thread count, the sharding or the order entities were spawned in.

/// FNV-1a over bytes: stable across platforms and releases, unlike `std`'s hasher.
fn fnv1a(mut h: u64, bytes: &[u8]) -> u64 {
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The splitmix64 finaliser: spreads nearby inputs over the whole range.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The seed of one draw: `stage` names the stage, `key` the entity within it.
pub fn derive_seed(run_seed: u64, object_id: &str, stage: &str, key: u64) -> u64 {
    let mut h = fnv1a(0xcbf2_9ce4_8422_2325, &run_seed.to_le_bytes());
    h = fnv1a(h, object_id.as_bytes());
    h = fnv1a(h, &[0xff]);
    h = fnv1a(h, stage.as_bytes());
    h = fnv1a(h, &key.to_le_bytes());
    mix(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_differ_by_every_input_and_are_stable() {
        let base = derive_seed(7, "box", "sample_points", 3);
        assert_eq!(base, derive_seed(7, "box", "sample_points", 3));
        for other in [
            derive_seed(8, "box", "sample_points", 3),
            derive_seed(7, "bowl", "sample_points", 3),
            derive_seed(7, "box", "pso", 3),
            derive_seed(7, "box", "sample_points", 4),
        ] {
            assert_ne!(base, other);
        }
        // Object "ab" + stage "c" must not collide with object "a" + stage "bc".
        assert_ne!(derive_seed(1, "ab", "c", 0), derive_seed(1, "a", "bc", 0));
    }
}
