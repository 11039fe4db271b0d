//! A counter-based pseudo-random generator: `hash3(seed, a, b)` is a SplitMix64-style
//! finaliser of the three words, so any entry of a random matrix can be generated
//! independently, in any order, on any thread (no `rand` dependency).

#[inline(always)]
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A well-mixed 64-bit hash of `(seed, a, b)`.
#[inline]
#[must_use]
pub fn hash3(seed: u64, a: u64, b: u64) -> u64 {
    hash_in_row(row_key(seed, a), b)
}

/// The part of [`hash3`] that depends on `(seed, a)` only: `hash3(seed, a, b) ==
/// hash_in_row(row_key(seed, a), b)`, so a whole row `b = 0, 1, ...` costs one mix per entry.
#[inline(always)]
#[must_use]
pub(crate) fn row_key(seed: u64, a: u64) -> u64 {
    let h = mix(seed.wrapping_add(0x9E37_79B9_7F4A_7C15));
    mix(h ^ a.wrapping_mul(0xD6E8_FEB8_6659_FD93))
}

/// [`hash3`] from its [`row_key`].
#[inline(always)]
#[must_use]
pub(crate) fn hash_in_row(key: u64, b: u64) -> u64 {
    mix(key ^ b.wrapping_mul(0xA076_1D64_78BD_642F).wrapping_add(0x2545_F491_4F6C_DD1D))
}

/// A uniform number in `[0, 1)` from `(seed, a, b)` (53 random bits).
#[inline]
#[must_use]
pub fn uniform(seed: u64, a: u64, b: u64) -> f64 {
    (hash3(seed, a, b) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A standard normal number from `(seed, a, b)` (Box–Muller on two hashed uniforms).
#[inline]
#[must_use]
pub fn normal(seed: u64, a: u64, b: u64) -> f64 {
    let u1 = 1.0 - uniform(seed, a, b.wrapping_mul(2)); // (0, 1]
    let u2 = uniform(seed, a, b.wrapping_mul(2).wrapping_add(1));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_and_normal_moments() {
        let n = 100_000u64;
        let m: f64 = (0..n).map(|i| uniform(7, i, 3)).sum::<f64>() / n as f64;
        assert!((m - 0.5).abs() < 0.01, "{m}");
        let z: Vec<f64> = (0..n).map(|i| normal(7, 1, i)).collect();
        let mean = z.iter().sum::<f64>() / n as f64;
        let var = z.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.02 && (var - 1.0).abs() < 0.02, "{mean} {var}");
        assert_ne!(hash3(1, 2, 3), hash3(1, 3, 2));
        // The split form is the same function (the constants spelt out once more).
        let reference = |seed: u64, a: u64, b: u64| {
            let h = mix(seed.wrapping_add(0x9E37_79B9_7F4A_7C15));
            let h = mix(h ^ a.wrapping_mul(0xD6E8_FEB8_6659_FD93));
            mix(h ^ b.wrapping_mul(0xA076_1D64_78BD_642F).wrapping_add(0x2545_F491_4F6C_DD1D))
        };
        for (seed, a, b) in [(0, 0, 0), (1, 2, 3), (u64::MAX, 7, u64::MAX), (5, 90_000, 1999)] {
            assert_eq!(hash3(seed, a, b), reference(seed, a, b));
            assert_eq!(hash_in_row(row_key(seed, a), b), reference(seed, a, b));
        }
    }
}
