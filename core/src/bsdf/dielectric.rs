//! The smooth dielectric: IOR `ior` inside (below the surface, `z < 0`), exactly 1.0 outside;
//! exact unpolarised Fresnel reflectance `F`, reflection chosen with probability `F`, refraction
//! with `1 − F`; total internal reflection gives `F = 1`. Both branches have throughput
//! `f·|cos θi|/pdf = 1`, so reflection + refraction is lossless from either side.
//!
//! Radiance is **not** scaled by `1/η²` on refraction: camera and light paths use the same
//! throughput (exact for importance/photons; for radiance the `η²` factors cancel on every path
//! that starts and ends outside the glass, which is every path of the canonical scenes).

use super::{BsdfFlags, BsdfSample, is_finite3};
use crate::sampling::max0;

/// Unpolarised Fresnel reflectance of a smooth interface between dielectrics, for light
/// arriving at `cos_theta_i` (measured on the incident side, clamped to `[0, 1]`, NaN → 0) and
/// relative index `eta = η_transmitted/η_incident`:
/// `F = (r_s² + r_p²)/2`, `r_s = (cos i − η cos t)/(cos i + η cos t)`,
/// `r_p = (η cos i − cos t)/(η cos i + cos t)`, `sin t = sin i/η`.
///
/// Total internal reflection (`sin t ≥ 1`) gives 1; an unusable `eta` (NaN, ∞, ≤ 0) also
/// gives 1.
///
/// # Examples
/// ```
/// use bdpm_core::bsdf::fresnel_dielectric;
/// let f0 = fresnel_dielectric(1.0, 1.5);
/// assert!((f0 - 0.04).abs() < 1e-6);
/// assert_eq!(fresnel_dielectric(0.1, 1.0 / 1.5), 1.0); // beyond the critical angle
/// ```
#[inline]
pub fn fresnel_dielectric(cos_theta_i: f32, eta: f32) -> f32 {
    if !(eta.is_finite() && eta > 0.0) {
        return 1.0;
    }
    let ci = if cos_theta_i > 0.0 {
        cos_theta_i.min(1.0)
    } else {
        0.0
    };
    let sin2_t = max0(1.0 - ci * ci) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let ct = crate::simd::sqrt(1.0 - sin2_t);
    let rs = (ci - eta * ct) / (ci + eta * ct);
    let rp = (eta * ci - ct) / (eta * ci + ct);
    let f = 0.5 * (rs * rs + rp * rp);
    if f.is_finite() { f.min(1.0) } else { 1.0 }
}

/// An IOR the dielectric can use: finite and > 0.
#[inline]
pub(super) fn ior_ok(ior: f32) -> bool {
    ior.is_finite() && ior > 0.0
}

/// `wo` is finite and `|cos θo|` a normal `f32`.
#[inline]
pub(super) fn usable(wo: [f32; 3]) -> bool {
    is_finite3(wo) && wo[2].abs() >= f32::MIN_POSITIVE
}

#[inline]
pub(super) fn sample_f(ior: f32, wo: [f32; 3], u_lobe: f32) -> Option<BsdfSample> {
    if !ior_ok(ior) || !usable(wo) {
        return None;
    }
    let entering = wo[2] > 0.0;
    let eta = if entering { ior } else { 1.0 / ior };
    let ci = wo[2].abs().min(1.0);
    let fr = fresnel_dielectric(ci, eta);
    if u_lobe < fr {
        let wi = [-wo[0], -wo[1], wo[2]];
        let w = fr / ci;
        return Some(BsdfSample {
            wi,
            f: [w; 3],
            pdf: fr,
            flags: BsdfFlags::SPECULAR | BsdfFlags::REFLECTION,
        });
    }
    let sin2_t = max0(1.0 - ci * ci) / (eta * eta);
    let ct = crate::simd::sqrt(max0(1.0 - sin2_t));
    if ct < f32::MIN_POSITIVE {
        return None;
    }
    let wi = [-wo[0] / eta, -wo[1] / eta, if entering { -ct } else { ct }];
    let pdf = 1.0 - fr;
    let w = pdf / ct;
    if !(pdf > 0.0 && w.is_finite() && is_finite3(wi)) {
        return None;
    }
    Some(BsdfSample {
        wi,
        f: [w; 3],
        pdf,
        flags: BsdfFlags::SPECULAR | BsdfFlags::TRANSMISSION,
    })
}

#[inline]
pub(super) fn albedo(ior: f32, wo: [f32; 3]) -> [f32; 3] {
    if ior_ok(ior) && usable(wo) {
        [1.0; 3]
    } else {
        [0.0; 3]
    }
}

#[cfg(test)]
mod tests {
    use super::super::Bsdf;
    use super::super::test_util::*;
    use super::*;

    /// F at normal incidence, the Brewster angle (r_p = 0) and symmetry of F across the
    /// interface (F(outside, θi) = F(inside, θt)).
    #[test]
    fn fresnel_values() {
        let eta = 1.6f32;
        let f0 = ((eta - 1.0) / (eta + 1.0)).powi(2);
        assert!((fresnel_dielectric(1.0, eta) - f0).abs() < 1e-7);
        assert!((fresnel_dielectric(1.0, 1.0 / eta) - f0).abs() < 1e-7);
        let tb = libm::atanf(eta);
        let ci = libm::cosf(tb);
        let ct = crate::simd::sqrt(1.0 - (1.0 - ci * ci) / (eta * eta));
        let rs = (ci - eta * ct) / (ci + eta * ct);
        assert!((fresnel_dielectric(ci, eta) - 0.5 * rs * rs).abs() < 1e-6);
        for k in 0..100 {
            let ci = (k as f32 + 0.5) / 100.0;
            let ct = crate::simd::sqrt(1.0 - (1.0 - ci * ci) / (eta * eta));
            let a = fresnel_dielectric(ci, eta);
            let b = fresnel_dielectric(ct, 1.0 / eta);
            assert!((a - b).abs() < 2e-5, "{ci}: {a} vs {b}");
            assert!((0.0..=1.0).contains(&a));
        }
        assert_eq!(fresnel_dielectric(0.0, eta), 1.0);
        assert_eq!(fresnel_dielectric(f32::NAN, eta), 1.0);
        assert_eq!(fresnel_dielectric(0.5, f32::NAN), 1.0);
        assert_eq!(fresnel_dielectric(0.5, 1.0), 0.0);
    }

    /// Reflect + refract from both sides: every sample has throughput 1, the two branch
    /// probabilities add to 1, refraction obeys Snell's law, and beyond the critical angle
    /// everything reflects.
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn furnace_dielectric_both_sides() {
        let mut rng = SplitMix64(17);
        for ior in [1.6f32, 1.33, 1.0, 0.7, 2.4] {
            let b = Bsdf::Dielectric { ior };
            for k in 0..4000 {
                let mut wo = random_upper_dir(&mut rng);
                if k % 2 == 1 {
                    wo[2] = -wo[2];
                }
                assert_eq!(b.albedo(wo), [1.0; 3]);
                let refl = b.sample_f(wo, [0.5; 2], 0.0);
                let refr = b.sample_f(wo, [0.5; 2], 0.999_999_94);
                let mut total = 0.0;
                for s in [refl, refr].into_iter().flatten() {
                    let w = s.weight();
                    assert!(
                        w.iter().all(|&x| (x - 1.0).abs() < 1e-5),
                        "{w:?} {wo:?} {ior}"
                    );
                    if s.flags.contains(BsdfFlags::TRANSMISSION) {
                        assert!(s.wi[2] * wo[2] < 0.0);
                        let eta = if wo[2] > 0.0 { ior } else { 1.0 / ior };
                        let sin_o = crate::simd::sqrt(wo[0] * wo[0] + wo[1] * wo[1]);
                        let sin_i = crate::simd::sqrt(s.wi[0] * s.wi[0] + s.wi[1] * s.wi[1]);
                        assert!((sin_o - eta * sin_i).abs() < 1e-5);
                        let l = s.wi.iter().map(|x| x * x).sum::<f32>();
                        assert!((l - 1.0).abs() < 1e-5);
                        total += s.pdf;
                    } else {
                        assert_eq!(s.wi, [-wo[0], -wo[1], wo[2]]);
                        total += s.pdf;
                    }
                }
                // u_lobe = 0 always reflects unless F = 0; u_lobe → 1 always refracts unless
                // F = 1. So the branch probabilities found add to 1 (or one branch is certain).
                let f = fresnel_dielectric(wo[2].abs(), if wo[2] > 0.0 { ior } else { 1.0 / ior });
                if f > 0.0 && f < 1.0 {
                    assert!((total - 1.0).abs() < 1e-6, "{total}");
                }
            }
            // total internal reflection
            if ior > 1.0 {
                let crit = libm::asinf(1.0 / ior);
                let t = crit + 0.05;
                let wo = [libm::sinf(t), 0.0, -libm::cosf(t)];
                for u in [0.0, 0.5, 0.999_999_94] {
                    let s = b.sample_f(wo, [0.5; 2], u);
                    assert!(
                        matches!(s, Some(s) if s.flags.contains(BsdfFlags::REFLECTION) && s.pdf == 1.0)
                    );
                }
            }
        }
    }

    /// The reflection frequency is F (10⁵ Bernoulli trials per angle, 5σ).
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn reflection_frequency_is_fresnel() {
        let b = Bsdf::Dielectric { ior: 1.6 };
        let mut rng = SplitMix64(23);
        for t in [0.0f32, 30.0, 60.0, 80.0, 89.0] {
            for side in [1.0f32, -1.0] {
                let th = t.to_radians();
                let wo = [libm::sinf(th), 0.0, side * libm::cosf(th)];
                let eta = if side > 0.0 { 1.6 } else { 1.0 / 1.6 };
                let f = f64::from(fresnel_dielectric(libm::cosf(th), eta));
                let m = 100_000;
                let mut refl = 0;
                for _ in 0..m {
                    if let Some(s) = b.sample_f(wo, [0.5; 2], rng.f32())
                        && s.flags.contains(BsdfFlags::REFLECTION)
                    {
                        refl += 1;
                    }
                }
                let p = f64::from(refl) / f64::from(m);
                let sigma = (f * (1.0 - f) / f64::from(m)).sqrt();
                assert!(
                    (p - f).abs() <= 5.0 * sigma + 1e-9,
                    "θ={t} side={side}: {p} vs {f}"
                );
            }
        }
    }
}
