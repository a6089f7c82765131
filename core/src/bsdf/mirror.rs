//! The ideal mirror: reflectance 1, no Fresnel (`docs/scenes.md`). It reflects on whichever side `wo`
//! is (the spheres are closed, and a shading normal that tilts away from `wo` near a silhouette
//! must not turn the mirror black).
//!
//! As a delta BSDF its sample has `pdf = 1` (the discrete probability of the only lobe) and
//! `f = 1/|cos θi|` on every channel, so `f·|cos θi|/pdf = 1`.

use super::{BsdfFlags, BsdfSample, is_finite3};

/// `wo` can be reflected: finite, and `|cos θo|` a normal `f32` (so `1/|cos|` is finite).
#[inline]
pub(super) fn usable(wo: [f32; 3]) -> bool {
    is_finite3(wo) && wo[2].abs() >= f32::MIN_POSITIVE
}

#[inline]
pub(super) fn sample_f(wo: [f32; 3]) -> Option<BsdfSample> {
    if !usable(wo) {
        return None;
    }
    let wi = [-wo[0], -wo[1], wo[2]];
    let w = 1.0 / wi[2].abs();
    Some(BsdfSample {
        wi,
        f: [w; 3],
        pdf: 1.0,
        flags: BsdfFlags::SPECULAR | BsdfFlags::REFLECTION,
    })
}

#[inline]
pub(super) fn albedo(wo: [f32; 3]) -> [f32; 3] {
    if usable(wo) { [1.0; 3] } else { [0.0; 3] }
}

#[cfg(test)]
mod tests {
    use super::super::Bsdf;
    use super::super::test_util::*;

    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn furnace_mirror_both_sides() {
        let b = Bsdf::Mirror;
        let mut rng = SplitMix64(5);
        for k in 0..10_000 {
            let mut wo = random_upper_dir(&mut rng);
            if k % 2 == 1 {
                wo[2] = -wo[2];
            }
            let s = b.sample_f(wo, [rng.f32(), rng.f32()], rng.f32());
            assert!(s.is_some(), "{wo:?}");
            if let Some(s) = s {
                let w = s.weight();
                assert!(w.iter().all(|&x| (x - 1.0).abs() < 1e-6), "{w:?}");
                assert_eq!(s.wi, [-wo[0], -wo[1], wo[2]]);
                assert_eq!(s.pdf, 1.0);
            }
            assert_eq!(b.albedo(wo), [1.0; 3]);
            assert_eq!(b.pdf(wo, [-wo[0], -wo[1], wo[2]]), 0.0);
            assert_eq!(b.f(wo, [-wo[0], -wo[1], wo[2]]), [0.0; 3]);
        }
        assert!(b.sample_f([1.0, 0.0, 0.0], [0.5; 2], 0.5).is_none());
        assert!(b.is_delta());
    }
}
