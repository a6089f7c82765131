//! The one-sided Lambertian BSDF: `f = kd/π` for `wo.z > 0` and `wi.z > 0`, sampled with a
//! cosine-weighted hemisphere, so `f·cos θi/pdf = kd` exactly.

use core::f32::consts::PI;

use super::{BsdfFlags, BsdfSample, is_finite3};
use crate::sampling::{cosine_hemisphere_pdf, lum, sample_cosine_hemisphere};

/// `kd` is already sanitised (every channel finite and ≥ 0).
#[inline]
fn is_black(kd: [f32; 3]) -> bool {
    kd == [0.0; 3]
}

#[inline]
fn same_side_up(wo: [f32; 3], wi: [f32; 3]) -> bool {
    wo[2] > 0.0 && wi[2] > 0.0 && is_finite3(wo) && is_finite3(wi)
}

#[inline]
pub(super) fn f(kd: [f32; 3], wo: [f32; 3], wi: [f32; 3]) -> [f32; 3] {
    if !same_side_up(wo, wi) {
        return [0.0; 3];
    }
    [kd[0] * (1.0 / PI), kd[1] * (1.0 / PI), kd[2] * (1.0 / PI)]
}

#[inline]
pub(super) fn pdf(kd: [f32; 3], wo: [f32; 3], wi: [f32; 3]) -> f32 {
    if is_black(kd) || !same_side_up(wo, wi) {
        return 0.0;
    }
    cosine_hemisphere_pdf(wi[2])
}

#[inline]
pub(super) fn sample_f(kd: [f32; 3], wo: [f32; 3], u: [f32; 2]) -> Option<BsdfSample> {
    if is_black(kd) || !(wo[2] > 0.0 && is_finite3(wo)) {
        return None;
    }
    let wi = sample_cosine_hemisphere(u);
    if wi[2].is_nan() || wi[2] <= 0.0 {
        return None;
    }
    Some(BsdfSample {
        wi,
        f: f(kd, wo, wi),
        pdf: cosine_hemisphere_pdf(wi[2]),
        flags: BsdfFlags::DIFFUSE | BsdfFlags::REFLECTION,
    })
}

#[inline]
pub(super) fn flags(kd: [f32; 3]) -> BsdfFlags {
    if is_black(kd) {
        BsdfFlags::EMPTY
    } else {
        BsdfFlags::DIFFUSE | BsdfFlags::REFLECTION
    }
}

#[inline]
pub(super) fn albedo(kd: [f32; 3], wo: [f32; 3]) -> [f32; 3] {
    if wo[2] > 0.0 && is_finite3(wo) {
        kd
    } else {
        [0.0; 3]
    }
}

/// `∫ (lum f)² cos / ∫ lum f cos = lum(kd)/π`.
#[inline]
pub(super) fn lambda_prior(kd: [f32; 3], wo: [f32; 3]) -> f32 {
    if wo[2] > 0.0 && is_finite3(wo) {
        lum(kd) * (1.0 / PI)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::super::Bsdf;
    use super::super::test_util::*;

    const KD: [f32; 3] = [0.8, 0.5, 0.2];

    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn chi2_lambert() {
        let b = Bsdf::Lambert { kd: KD };
        for (k, theta) in [0.0f64, 45.0, 89.0].into_iter().enumerate() {
            let wo = dir_from_angles(theta, 0.7);
            chi2_shading_frame(&b, wo, 0x1a3b + k as u64, &format!("lambert θo={theta}"));
        }
    }

    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn furnace_and_reciprocity() {
        let b = Bsdf::Lambert {
            kd: [1.0, 0.5, 0.0],
        };
        for theta in [0.0, 30.0, 60.0, 89.9] {
            let wo = dir_from_angles(theta, 0.3);
            assert_eq!(b.albedo(wo), [1.0, 0.5, 0.0]);
            let est = importance_sampled_albedo(&b, wo, 20_000, 5);
            for c in 0..3 {
                // every sample weighs kd exactly
                assert!((est.mean[c] - [1.0, 0.5, 0.0][c]).abs() < 1e-5, "{est:?}");
            }
            let q = quadrature_albedo(&b, wo);
            assert!(
                (q[0] - 1.0).abs() < 1e-5 && (q[1] - 0.5).abs() < 1e-5,
                "{q:?}"
            );
            assert!((quadrature_f_normalized(&b, wo) - 1.0).abs() < 1e-5);
            assert!((f64::from(b.lambda_prior(wo)) - quadrature_lambda_prior(&b, wo)).abs() < 1e-6);
        }
        check_reciprocity(&b, 11);
        assert_eq!(b.albedo([0.0, 0.0, -1.0]), [0.0; 3]);
    }

    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn pdf_integrates_to_acceptance() {
        let b = Bsdf::Lambert { kd: KD };
        let wo = dir_from_angles(70.0, 1.0);
        let (integral, accepted) = pdf_integral_and_acceptance(&b, wo, 200_000, 9);
        assert!((integral - 1.0).abs() < 1e-4, "{integral}");
        assert!((accepted - 1.0).abs() < 1e-3, "{accepted}");
    }
}
