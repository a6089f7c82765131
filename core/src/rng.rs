//! Keyed random streams: every light path, camera sample and pilot photon draws from its own
//! stream, seeded by a hash of `(seed, domain, iteration, index)`.
//!
//! Why keyed and not one sequential generator: a path's random numbers must not depend on
//! which thread traced it, on how the work was split into chunks, or on whether a chunk was
//! retraced after a capacity error. With a stream per key, the same seed gives the same
//! image bits for any thread count, and a chunk can be replayed exactly.
//!
//! The generator is `rand_xoshiro`'s `Xoshiro128PlusPlus` (128-bit state, fast, passes
//! BigCrush), seeded from a 64-bit SplitMix64 mix of the key (Steele, Lea, Flood 2014), the
//! seeding `rand_xoshiro` itself recommends. Domains keep unrelated uses apart
//! (`docs/method.md` rule 15: the pilot pass has its own key domain, not "iteration 0").

use rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro128PlusPlus;

/// What a stream is used for (part of its key).
///
/// # Examples
/// The same seed, iteration and index in two domains give unrelated streams:
/// ```
/// use bdpm_core::rng::{Domain, KeyedRng};
/// let mut render = KeyedRng::new(7, Domain::LightPath, 0, 42);
/// let mut pilot = KeyedRng::new(7, Domain::Pilot, 0, 42);
/// assert_ne!(render.next_f32(), pilot.next_f32());
/// // …and one key always gives the same stream.
/// assert_eq!(KeyedRng::new(7, Domain::Pilot, 0, 42).next_f32(), KeyedRng::new(7, Domain::Pilot, 0, 42).next_f32());
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Domain {
    /// Light paths of the render (current photon maps).
    LightPath = 1,
    /// Camera samples of the render.
    CameraPath = 2,
    /// The pilot light pass that builds the frozen map (never added to the image).
    Pilot = 3,
    /// The reference path tracer.
    Reference = 4,
    /// The dark-lobe directions of frozen photons (`transport::mixed::dark_lobe_count`).
    FrozenLobe = 5,
}

/// SplitMix64's finaliser.
#[inline]
fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A random stream for one key.
///
/// # Examples
/// ```
/// use bdpm_core::rng::{Domain, KeyedRng};
/// let mut a = KeyedRng::new(7, Domain::LightPath, 3, 12345);
/// let mut b = KeyedRng::new(7, Domain::LightPath, 3, 12345);
/// let mut c = KeyedRng::new(7, Domain::CameraPath, 3, 12345);
/// let x = a.next_f32();
/// assert!((0.0..1.0).contains(&x));
/// assert_eq!(x, b.next_f32()); // same key, same numbers
/// assert_ne!(x, c.next_f32()); // another domain, another stream
/// ```
#[derive(Clone, Debug)]
pub struct KeyedRng {
    inner: Xoshiro128PlusPlus,
}

impl KeyedRng {
    /// The stream of `(seed, domain, iteration, index)`.
    #[inline]
    pub fn new(seed: u64, domain: Domain, iteration: u32, index: u64) -> Self {
        let k = mix64(seed ^ mix64((domain as u64) << 32 | u64::from(iteration)));
        let k = mix64(k ^ mix64(index.wrapping_add(0x6A09_E667_F3BC_C909)));
        Self {
            inner: Xoshiro128PlusPlus::seed_from_u64(k),
        }
    }

    /// A uniform number in `[0, 1)` with 24 random bits.
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        (self.inner.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }

    /// Two uniform numbers in `[0, 1)`.
    #[inline]
    pub fn next_2d(&mut self) -> [f32; 2] {
        let a = self.next_f32();
        [a, self.next_f32()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn streams_are_uniform_and_distinct() {
        let mut sum = 0.0f64;
        let n = 100_000;
        let mut r = KeyedRng::new(1, Domain::LightPath, 0, 0);
        for _ in 0..n {
            let x = r.next_f32();
            assert!((0.0..1.0).contains(&x));
            sum += f64::from(x);
        }
        // mean of U(0,1): 0.5 ± 1/sqrt(12 n) ≈ 0.0009; 5σ.
        assert!((sum / n as f64 - 0.5).abs() < 0.0046);
        let a = KeyedRng::new(1, Domain::LightPath, 0, 1).next_f32();
        let b = KeyedRng::new(1, Domain::LightPath, 1, 0).next_f32();
        assert_ne!(a, b);
    }
}
