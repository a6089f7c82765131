//! Warping functions, an orthonormal frame and luminance.
//!
//! Every warping function is a pure map from uniform numbers `u ∈ [0,1)²` (passed in as
//! arguments, never drawn inside) to a direction or a point, paired with a function that gives
//! its density (pbrt's naming: `sample_x(u)` and `x_pdf(..)`). The renderer's keyed random
//! streams decide where `u` comes from; this module only shapes it.
//!
//! | sampler | density (solid angle, or area for the disk) |
//! |---|---|
//! | [`sample_uniform_disk_concentric`] | 1/π on the unit disk (Shirley–Chiu concentric map) |
//! | [`sample_cosine_hemisphere`] | [`cosine_hemisphere_pdf`] = cos θ/π (Malley's method on the concentric disk) |
//! | [`sample_uniform_hemisphere`] | [`uniform_hemisphere_pdf`] = 1/(2π) |
//! | [`sample_uniform_sphere`] | [`uniform_sphere_pdf`] = 1/(4π) |
//! | [`sample_phong_lobe`] | [`phong_lobe_pdf`] = (n+1)/(2π)·cosⁿα around +z |
//!
//! Directions are returned in a local frame whose +z is the lobe axis; [`Frame`] takes them to
//! and from the frame of a normal (Duff et al., *Building an Orthonormal Basis, Revisited*,
//! JCGT 2017: branchless, continuous except across `n.z = 0`'s sign change, no normalisation).
//!
//! Rules of this module:
//! * pure functions of their arguments; no `mul_add` (results are the same bits on every
//!   build with the same ISA flags);
//! * inputs outside `[0,1)` never panic; they give some direction (possibly not unit length),
//!   and NaN inputs give NaN outputs — callers that must not see NaN (the BSDFs do) check `u`
//!   first;
//! * `f32` throughout; `libm` supplies `sqrt`, `sin`, `cos`, `pow`, … (`no_std`).

use core::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// Luminance lives in [`crate::vector`]; re-exported here for existing callers.
pub use crate::vector::{LUM_WEIGHTS, lum};

/// Maps `u ∈ [0,1)²` to the unit disk with Shirley and Chiu's concentric map (area
/// preserving, density 1/π; low distortion, so stratification survives).
///
/// # Examples
/// ```
/// use bdpm_core::sampling::sample_uniform_disk_concentric;
/// let [x, y] = sample_uniform_disk_concentric([0.9, 0.3]);
/// assert!(x * x + y * y <= 1.0 + 1e-6);
/// assert_eq!(sample_uniform_disk_concentric([0.5, 0.5]), [0.0, 0.0]);
/// ```
#[inline]
pub fn sample_uniform_disk_concentric(u: [f32; 2]) -> [f32; 2] {
    let ox = 2.0 * u[0] - 1.0;
    let oy = 2.0 * u[1] - 1.0;
    if ox == 0.0 && oy == 0.0 {
        return [0.0, 0.0];
    }
    let (r, theta) = if ox.abs() > oy.abs() {
        (ox, FRAC_PI_4 * (oy / ox))
    } else {
        (oy, FRAC_PI_2 - FRAC_PI_4 * (ox / oy))
    };
    [r * libm::cosf(theta), r * libm::sinf(theta)]
}

/// A cosine-distributed direction on the hemisphere around +z (Malley's method: a uniform
/// point on the concentric disk lifted to the hemisphere). Density [`cosine_hemisphere_pdf`].
///
/// `z` may come out exactly 0 at the rim of the disk; callers that need `z > 0` reject it.
///
/// # Examples
/// ```
/// use bdpm_core::sampling::sample_cosine_hemisphere;
/// let w = sample_cosine_hemisphere([0.25, 0.75]);
/// assert!(w[2] > 0.0);
/// assert!(((w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) - 1.0).abs() < 1e-6);
/// ```
#[inline]
pub fn sample_cosine_hemisphere(u: [f32; 2]) -> [f32; 3] {
    let [x, y] = sample_uniform_disk_concentric(u);
    let z = crate::simd::sqrt(max0(1.0 - x * x - y * y));
    [x, y, z]
}

/// Solid-angle density of [`sample_cosine_hemisphere`]: `max(0, cos θ)/π`.
///
/// # Examples
/// ```
/// use bdpm_core::sampling::cosine_hemisphere_pdf;
/// assert!((cosine_hemisphere_pdf(1.0) - 1.0 / core::f32::consts::PI).abs() < 1e-7);
/// assert_eq!(cosine_hemisphere_pdf(-0.5), 0.0);
/// ```
#[inline]
pub fn cosine_hemisphere_pdf(cos_theta: f32) -> f32 {
    if cos_theta > 0.0 {
        cos_theta * (1.0 / PI)
    } else {
        0.0
    }
}

/// A uniformly distributed direction on the hemisphere around +z (`z = u₀`). Density
/// [`uniform_hemisphere_pdf`].
///
/// # Examples
/// ```
/// use bdpm_core::sampling::sample_uniform_hemisphere;
/// assert!(sample_uniform_hemisphere([0.5, 0.1])[2] >= 0.0);
/// ```
#[inline]
pub fn sample_uniform_hemisphere(u: [f32; 2]) -> [f32; 3] {
    let z = u[0];
    let r = crate::simd::sqrt(max0(1.0 - z * z));
    let phi = 2.0 * PI * u[1];
    [r * libm::cosf(phi), r * libm::sinf(phi), z]
}

/// Solid-angle density of [`sample_uniform_hemisphere`]: `1/(2π)`.
///
/// # Examples
/// ```
/// use bdpm_core::sampling::uniform_hemisphere_pdf;
/// assert!((uniform_hemisphere_pdf() * 2.0 * core::f32::consts::PI - 1.0).abs() < 1e-6);
/// ```
#[inline]
pub fn uniform_hemisphere_pdf() -> f32 {
    1.0 / (2.0 * PI)
}

/// A uniformly distributed direction on the unit sphere (`z = 1 − 2u₀`, `φ = 2πu₁`). Density
/// [`uniform_sphere_pdf`].
///
/// # Examples
/// ```
/// use bdpm_core::sampling::sample_uniform_sphere;
/// let w = sample_uniform_sphere([0.9, 0.2]);
/// assert!(w[2] < 0.0);
/// ```
#[inline]
pub fn sample_uniform_sphere(u: [f32; 2]) -> [f32; 3] {
    let z = 1.0 - 2.0 * u[0];
    let r = crate::simd::sqrt(max0(1.0 - z * z));
    let phi = 2.0 * PI * u[1];
    [r * libm::cosf(phi), r * libm::sinf(phi), z]
}

/// Solid-angle density of [`sample_uniform_sphere`]: `1/(4π)`.
///
/// # Examples
/// ```
/// use bdpm_core::sampling::uniform_sphere_pdf;
/// assert!((uniform_sphere_pdf() * 4.0 * core::f32::consts::PI - 1.0).abs() < 1e-6);
/// ```
#[inline]
pub fn uniform_sphere_pdf() -> f32 {
    1.0 / (4.0 * PI)
}

/// A direction around +z with density `(n+1)/(2π)·cosⁿα` on the hemisphere `cos α > 0`
/// (the Phong lobe without the cosine factor; `n = 0` is the uniform hemisphere).
///
/// `cos α = u₀^{1/(n+1)}` and `φ = 2πu₁`. The distance from the axis is computed from
/// `1 − cos α = −expm1(ln u₀/(n+1))`, not from the rounded `cos α`, so narrow lobes
/// (`n` up to 10⁵ and beyond) keep their shape. `n` must be finite and `≥ 0` (the BSDFs check
/// it); `u₀ = 0` gives the rim `cos α = 0`.
///
/// # Examples
/// ```
/// use bdpm_core::sampling::sample_phong_lobe;
/// let w = sample_phong_lobe([0.5, 0.0], 1.0e5);
/// assert!(w[2] > 0.9999 && w[0] > 0.0);
/// ```
#[inline]
pub fn sample_phong_lobe(u: [f32; 2], n: f32) -> [f32; 3] {
    // one_minus_cos = 1 − u₀^{1/(n+1)}, accurate when it is tiny.
    let one_minus_cos = if u[0] > 0.0 {
        -libm::expm1f(libm::logf(u[0]) / (n + 1.0))
    } else {
        1.0
    };
    let cos_a = 1.0 - one_minus_cos;
    let sin_a = crate::simd::sqrt(max0(one_minus_cos * (2.0 - one_minus_cos)));
    let phi = 2.0 * PI * u[1];
    [sin_a * libm::cosf(phi), sin_a * libm::sinf(phi), cos_a]
}

/// Solid-angle density of [`sample_phong_lobe`] at angle `α` from the axis:
/// `(n+1)/(2π)·cosⁿα` for `cos α > 0`, else 0, in `f32`. (The Phong BSDF evaluates its lobe in
/// `f64` from the directions instead, because `cosⁿα` amplifies the rounding of `cos α` by
/// `n`; see [`crate::bsdf`].)
///
/// # Examples
/// ```
/// use bdpm_core::sampling::phong_lobe_pdf;
/// let p = phong_lobe_pdf(1.0, 10.0);
/// assert!((p - 11.0 / (2.0 * core::f32::consts::PI)).abs() < 1e-5);
/// assert_eq!(phong_lobe_pdf(-0.1, 10.0), 0.0);
/// ```
#[inline]
pub fn phong_lobe_pdf(cos_alpha: f32, n: f32) -> f32 {
    if cos_alpha > 0.0 {
        (n + 1.0) * (1.0 / (2.0 * PI)) * libm::powf(cos_alpha.min(1.0), n)
    } else {
        0.0
    }
}

/// A right-handed orthonormal frame `(s, t, n)`: `to_local` gives coordinates in which `n` is
/// +z (the BSDFs' shading frame), `to_world` takes them back.
///
/// [`Frame::from_normal`] is Duff et al. 2017's branchless construction; `n` must be a unit
/// vector (it is not normalised, and a non-unit or non-finite `n` gives a non-orthonormal or
/// NaN frame, never a panic).
///
/// # Examples
/// ```
/// use bdpm_core::sampling::Frame;
/// let f = Frame::from_normal([0.0, 0.6, 0.8]);
/// let l = f.to_local([0.0, 0.6, 0.8]);
/// assert!((l[2] - 1.0).abs() < 1e-6 && l[0].abs() < 1e-6 && l[1].abs() < 1e-6);
/// let w = f.to_world([0.3, -0.4, 0.5]);
/// let back = f.to_local(w);
/// assert!((back[0] - 0.3).abs() < 1e-6 && (back[1] + 0.4).abs() < 1e-6);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// First tangent.
    pub s: [f32; 3],
    /// Second tangent, `n × s`.
    pub t: [f32; 3],
    /// The normal (+z of the local frame).
    pub n: [f32; 3],
}

impl Frame {
    /// The frame of the unit normal `n` (Duff, Burgess, Christensen, Hery, Kensler, Liani,
    /// Villemin, JCGT 6(1) 2017, listing 3). `n.z = ±0` takes the sign of the zero.
    #[inline]
    pub fn from_normal(n: [f32; 3]) -> Self {
        let sign = 1.0f32.copysign(n[2]);
        let a = -1.0 / (sign + n[2]);
        let b = n[0] * n[1] * a;
        Self {
            s: [1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0]],
            t: [b, sign + n[1] * n[1] * a, -n[1]],
            n,
        }
    }

    /// Coordinates of `v` in this frame: `(v·s, v·t, v·n)`.
    #[inline]
    pub fn to_local(&self, v: [f32; 3]) -> [f32; 3] {
        [dot(v, self.s), dot(v, self.t), dot(v, self.n)]
    }

    /// The vector with local coordinates `v`: `v.x·s + v.y·t + v.z·n`.
    #[inline]
    pub fn to_world(&self, v: [f32; 3]) -> [f32; 3] {
        [
            v[0] * self.s[0] + v[1] * self.t[0] + v[2] * self.n[0],
            v[0] * self.s[1] + v[1] * self.t[1] + v[2] * self.n[1],
            v[0] * self.s[2] + v[1] * self.t[2] + v[2] * self.n[2],
        ]
    }
}

pub(crate) use crate::vector::dot;

/// `max(x, 0)`, with NaN → 0.
#[inline]
pub(crate) fn max0(x: f32) -> f32 {
    if x > 0.0 { x } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rng(state: &mut u64) -> f32 {
        // splitmix64 → 24 random bits.
        *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 40) as f32 * (1.0 / 16_777_216.0)
    }

    fn len(v: [f32; 3]) -> f32 {
        crate::simd::sqrt(dot(v, v))
    }

    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn warps_are_unit_and_in_range() {
        let mut s = 1u64;
        for _ in 0..10_000 {
            let u = [rng(&mut s), rng(&mut s)];
            let [x, y] = sample_uniform_disk_concentric(u);
            assert!(x * x + y * y <= 1.0 + 1e-6);
            for (w, zmin) in [
                (sample_cosine_hemisphere(u), 0.0),
                (sample_uniform_hemisphere(u), 0.0),
                (sample_uniform_sphere(u), -1.0),
                (sample_phong_lobe(u, 0.0), 0.0),
                (sample_phong_lobe(u, 1.0), 0.0),
                (sample_phong_lobe(u, 1.0e5), 0.0),
            ] {
                assert!((len(w) - 1.0).abs() < 2e-6, "{w:?}");
                assert!(w[2] >= zmin);
            }
        }
        // corners and edges
        for u in [
            [0.0, 0.0],
            [0.0, 0.999_999_94],
            [0.999_999_94, 0.0],
            [0.5, 0.5],
        ] {
            for w in [sample_cosine_hemisphere(u), sample_phong_lobe(u, 7.0)] {
                assert!(w.iter().all(|c| c.is_finite()));
            }
        }
    }

    /// Mean of cos θ under each density against its closed form (10⁵ samples, 6σ).
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn warp_moments() {
        let mut s = 7u64;
        let m = 100_000;
        let mut sums = [0.0f64; 4];
        for _ in 0..m {
            let u = [rng(&mut s), rng(&mut s)];
            sums[0] += f64::from(sample_cosine_hemisphere(u)[2]);
            sums[1] += f64::from(sample_uniform_hemisphere(u)[2]);
            sums[2] += f64::from(sample_uniform_sphere(u)[2]);
            sums[3] += f64::from(sample_phong_lobe(u, 10.0)[2]);
        }
        // E[cos] : cosine 2/3, uniform hemisphere 1/2, sphere 0, Phong n: (n+1)/(n+2).
        // Var[cos]: 1/18, 1/12, 1/3, (n+1)/(n+3) − ((n+1)/(n+2))².
        let want = [2.0 / 3.0, 0.5, 0.0, 11.0 / 12.0];
        let var = [
            1.0 / 18.0,
            1.0 / 12.0,
            1.0 / 3.0,
            11.0 / 13.0 - (11.0f64 / 12.0).powi(2),
        ];
        for k in 0..4 {
            let mean = sums[k] / m as f64;
            let sigma = (var[k] / m as f64).sqrt();
            assert!(
                (mean - want[k]).abs() < 6.0 * sigma,
                "{k}: {mean} vs {}",
                want[k]
            );
        }
    }

    #[test]
    fn frame_is_orthonormal() {
        let mut s = 3u64;
        let mut normals = vec![
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, -0.0],
            [0.0, -1.0, 0.0],
        ];
        for _ in 0..10_000 {
            normals.push(sample_uniform_sphere([rng(&mut s), rng(&mut s)]));
        }
        normals.push([0.0, 0.707_106_77, -0.707_106_77]);
        for n in normals {
            if dot(n, n) < 0.5 {
                continue;
            }
            let f = Frame::from_normal(n);
            for (a, b) in [(f.s, f.t), (f.s, f.n), (f.t, f.n)] {
                assert!(dot(a, b).abs() < 1e-5, "{n:?}");
            }
            for a in [f.s, f.t] {
                assert!((len(a) - 1.0).abs() < 1e-5, "{n:?}");
            }
            // right-handed: s × t = n
            let c = [
                f.s[1] * f.t[2] - f.s[2] * f.t[1],
                f.s[2] * f.t[0] - f.s[0] * f.t[2],
                f.s[0] * f.t[1] - f.s[1] * f.t[0],
            ];
            assert!(dot(c, n) > 0.9999, "{n:?}");
            let v = [0.3, -0.5, 0.81];
            let r = f.to_local(f.to_world(v));
            for k in 0..3 {
                assert!((r[k] - v[k]).abs() < 1e-5);
            }
        }
    }

    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn pdfs() {
        assert_eq!(cosine_hemisphere_pdf(f32::NAN), 0.0);
        assert_eq!(phong_lobe_pdf(f32::NAN, 3.0), 0.0);
        assert!(phong_lobe_pdf(1.5, 1.0e5).is_finite());
        assert!((lum([1.0; 3]) - 1.0).abs() < 1e-6);
        assert!((LUM_WEIGHTS.iter().sum::<f32>() - 1.0).abs() < 1e-6);
    }
}
