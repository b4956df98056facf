//! The one RNG type of the suite, and how per-run seeds derive from one base seed.
//!
//! Every random draw in the library takes an explicit `&mut Rng`; nothing uses a
//! thread-local or OS-seeded generator. ChaCha8 gives the same stream on every
//! platform and version of `rand_chacha` 0.9, so a seed names a result.

use rand::SeedableRng;

/// The suite's random number generator.
pub type Rng = rand_chacha::ChaCha8Rng;

/// A generator seeded from a 64-bit seed.
pub fn rng_from_seed(seed: u64) -> Rng {
    Rng::seed_from_u64(seed)
}

/// SplitMix64's finalizer: a bijective, well-mixing map of 64-bit words.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A seed derived from a base seed and a path of labels (experiment, unit, seed
/// index, purpose...). Different paths give unrelated seeds; the same path always
/// gives the same seed.
pub fn derive_seed(base: u64, labels: &[&str]) -> u64 {
    let mut h = mix(base);
    for label in labels {
        for b in label.bytes() {
            h = mix(h ^ u64::from(b));
        }
        h = mix(h ^ 0xFF); // separator, so ["ab","c"] != ["a","bc"]
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng as _;

    #[test]
    fn derived_seeds_differ_by_path_and_repeat() {
        let a = derive_seed(1, &["fig7", "ste", "0"]);
        let b = derive_seed(1, &["fig7", "ste", "1"]);
        let c = derive_seed(2, &["fig7", "ste", "0"]);
        let d = derive_seed(1, &["fig7s", "te", "0"]);
        assert_ne!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
        assert_eq!(a, derive_seed(1, &["fig7", "ste", "0"]));
    }

    #[test]
    fn same_seed_same_stream() {
        let mut r1 = rng_from_seed(42);
        let mut r2 = rng_from_seed(42);
        let v1: Vec<u32> = (0..8).map(|_| r1.random()).collect();
        let v2: Vec<u32> = (0..8).map(|_| r2.random()).collect();
        assert_eq!(v1, v2);
    }
}
