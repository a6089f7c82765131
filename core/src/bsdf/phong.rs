//! SmallVCM's Phong BSDF (`docs/scenes.md`), one-sided:
//!
//! `f = kd/π + ks·(n+2)/(2π)·cⁿ` for `wo.z > 0`, `wi.z > 0`, with `c = ⟨R(wo), wi⟩ = ⟨R(wi), wo⟩`
//! and the glossy term cut off where `c ≤ 10⁻³` ([`PHONG_LOBE_CUTOFF`]).
//!
//! Sampling: the diffuse lobe with probability `p_d = lum(kd)/(lum(kd)+lum(ks))`, else a cosⁿ
//! lobe around `R(wo)`; a glossy sample with `wi.z ≤ 0` or `c ≤ 10⁻³` is rejected. The pdf is
//! the marginal `p_d·cos θi/π + (1−p_d)·(n+1)/(2π)·cⁿ·[c > 10⁻³]` on `wi.z > 0`.
//!
//! The albedo is computed by [`lobe_cos_integral`]; see "A NOTE ON THE PHONG ALBEDO" in the
//! `bsdf` module doc.
//!
//! [`PHONG_LOBE_CUTOFF`]: super::PHONG_LOBE_CUTOFF

use core::f32::consts::PI;
use core::f64::consts::PI as PI64;

use super::{BsdfFlags, BsdfSample, PHONG_LOBE_CUTOFF, is_finite3, sanitize_rgb};
use crate::sampling::{Frame, lum, max0, sample_cosine_hemisphere, sample_phong_lobe};

/// Sanitised Phong parameters: channels finite and ≥ 0; `n` finite and ≥ 0, or the glossy lobe
/// is dropped (`ks = 0`).
#[derive(Clone, Copy, Debug)]
pub(super) struct Phong {
    kd: [f32; 3],
    ks: [f32; 3],
    n: f32,
    /// Probability of sampling the diffuse lobe.
    p_d: f32,
    /// `lum(kd) + lum(ks) == 0`.
    black: bool,
}

impl Phong {
    #[inline]
    pub(super) fn new(kd: [f32; 3], ks: [f32; 3], n: f32) -> Self {
        let n_ok = n.is_finite() && n >= 0.0;
        let kd = sanitize_rgb(kd);
        let ks = if n_ok { sanitize_rgb(ks) } else { [0.0; 3] };
        let n = if n_ok { n } else { 0.0 };
        let ld = lum(kd);
        let total = ld + lum(ks);
        let black = total.is_nan() || total <= 0.0;
        let p_d = if black { 0.0 } else { ld / total };
        Self {
            kd,
            ks,
            n,
            p_d,
            black,
        }
    }

    /// `c = ⟨R(wo), wi⟩/(|wo|·|wi|)` in `f64`, clamped to ≤ 1 (NaN stays NaN).
    ///
    /// Evaluated in `f64` and normalised because `cⁿ` amplifies errors of `c` by `n`: with `c`
    /// in `f32`, the rounding of `c` near 1 (6·10⁻⁸) and the norm of `f32` "unit" vectors
    /// (`|w| − 1` up to ~10⁻⁷, the same for every `wi` at a fixed `wo`) would bias `f` and `pdf`
    /// by up to `n·10⁻⁷` — 1 % at `n = 10⁵`. The expression is symmetric in `wo` and `wi` term
    /// by term, so `f` stays bit-reciprocal.
    #[inline]
    fn cos_lobe(wo: [f32; 3], wi: [f32; 3]) -> f64 {
        let o = [f64::from(wo[0]), f64::from(wo[1]), f64::from(wo[2])];
        let i = [f64::from(wi[0]), f64::from(wi[1]), f64::from(wi[2])];
        let d = -(o[0] * i[0]) - o[1] * i[1] + o[2] * i[2];
        let nn =
            (o[0] * o[0] + o[1] * o[1] + o[2] * o[2]) * (i[0] * i[0] + i[1] * i[1] + i[2] * i[2]);
        let c = d / crate::simd::sqrt64(nn);
        if c > 1.0 { 1.0 } else { c }
    }

    /// `cⁿ` where the lobe is on (`c > ε`), else 0.
    #[inline]
    fn lobe_power(&self, c: f64) -> f64 {
        if c > f64::from(PHONG_LOBE_CUTOFF) {
            libm::pow(c, f64::from(self.n))
        } else {
            0.0
        }
    }

    #[inline]
    fn valid_pair(wo: [f32; 3], wi: [f32; 3]) -> bool {
        wo[2] > 0.0 && wi[2] > 0.0 && is_finite3(wo) && is_finite3(wi)
    }

    /// `f` from `cⁿ` (already cut off).
    #[inline]
    fn f_from(&self, cn: f64) -> [f32; 3] {
        let d = 1.0 / PI;
        let g = ((f64::from(self.n) + 2.0) / (2.0 * PI64) * cn) as f32;
        [
            self.kd[0] * d + self.ks[0] * g,
            self.kd[1] * d + self.ks[1] * g,
            self.kd[2] * d + self.ks[2] * g,
        ]
    }

    /// The marginal pdf from `cⁿ` (already cut off) and `cos θi`.
    #[inline]
    fn pdf_from(&self, cn: f64, cos_i: f32) -> f32 {
        let glossy =
            (f64::from(1.0 - self.p_d) * (f64::from(self.n) + 1.0) / (2.0 * PI64) * cn) as f32;
        self.p_d * cos_i * (1.0 / PI) + glossy
    }

    #[inline]
    pub(super) fn f(&self, wo: [f32; 3], wi: [f32; 3]) -> [f32; 3] {
        if self.black || !Self::valid_pair(wo, wi) {
            return [0.0; 3];
        }
        self.f_from(self.lobe_power(Self::cos_lobe(wo, wi)))
    }

    #[inline]
    pub(super) fn pdf(&self, wo: [f32; 3], wi: [f32; 3]) -> f32 {
        if self.black || !Self::valid_pair(wo, wi) {
            return 0.0;
        }
        self.pdf_from(self.lobe_power(Self::cos_lobe(wo, wi)), wi[2])
    }

    /// [`Phong::f`] and [`Phong::pdf`] from one `cⁿ`.
    #[inline]
    pub(super) fn f_pdf(&self, wo: [f32; 3], wi: [f32; 3]) -> ([f32; 3], f32) {
        if self.black || !Self::valid_pair(wo, wi) {
            return ([0.0; 3], 0.0);
        }
        let cn = self.lobe_power(Self::cos_lobe(wo, wi));
        (self.f_from(cn), self.pdf_from(cn, wi[2]))
    }

    /// `f` and `pdf` of the sample are computed exactly as [`Phong::f`] and [`Phong::pdf`]
    /// compute them (same `cⁿ`, same arithmetic), so they equal `f(wo, wi)` and `pdf(wo, wi)`.
    #[inline]
    pub(super) fn sample_f(&self, wo: [f32; 3], u: [f32; 2], u_lobe: f32) -> Option<BsdfSample> {
        if self.black || !(wo[2] > 0.0 && is_finite3(wo)) {
            return None;
        }
        let (wi, lobe) = if u_lobe < self.p_d {
            (sample_cosine_hemisphere(u), BsdfFlags::DIFFUSE)
        } else {
            let r = [-wo[0], -wo[1], wo[2]];
            let local = sample_phong_lobe(u, self.n);
            (Frame::from_normal(r).to_world(local), BsdfFlags::GLOSSY)
        };
        if !(wi[2] > 0.0 && is_finite3(wi)) {
            return None;
        }
        let c = Self::cos_lobe(wo, wi);
        if lobe == BsdfFlags::GLOSSY && (c.is_nan() || c <= f64::from(PHONG_LOBE_CUTOFF)) {
            return None;
        }
        let cn = self.lobe_power(c);
        let pdf = self.pdf_from(cn, wi[2]);
        let f = self.f_from(cn);
        if !(pdf > 0.0 && pdf.is_finite() && is_finite3(f)) {
            return None;
        }
        Some(BsdfSample {
            wi,
            f,
            pdf,
            flags: lobe | BsdfFlags::REFLECTION,
        })
    }

    #[inline]
    pub(super) fn flags(&self) -> BsdfFlags {
        let mut fl = BsdfFlags::EMPTY;
        if self.p_d > 0.0 {
            fl |= BsdfFlags::DIFFUSE | BsdfFlags::REFLECTION;
        }
        if !self.black && self.p_d < 1.0 {
            fl |= BsdfFlags::GLOSSY | BsdfFlags::REFLECTION;
        }
        fl
    }

    /// `cos θo` of a usable `wo` (clamped to ≤ 1), or `None`.
    #[inline]
    fn mu(wo: [f32; 3]) -> Option<f64> {
        if wo[2] > 0.0 && is_finite3(wo) {
            Some(f64::from(wo[2].min(1.0)))
        } else {
            None
        }
    }

    /// `ρ(wo) = kd + ks·(n+2)/(2π)·I(n, cos θo)`.
    #[inline]
    pub(super) fn albedo(&self, wo: [f32; 3]) -> [f32; 3] {
        let Some(mu) = Self::mu(wo) else {
            return [0.0; 3];
        };
        if self.black {
            return [0.0; 3];
        }
        let g = if self.ks == [0.0; 3] {
            0.0
        } else {
            let n = f64::from(self.n);
            ((n + 2.0) / (2.0 * PI64) * lobe_cos_integral(n, mu)) as f32
        };
        [
            self.kd[0] + self.ks[0] * g,
            self.kd[1] + self.ks[1] * g,
            self.kd[2] + self.ks[2] * g,
        ]
    }

    /// `λ_prior(wo) = ∫ (lum f)² cos θi dωi / ∫ lum f cos θi dωi` with `lum f = d + s·cⁿ`:
    /// `(d²π + 2ds·I(n) + s²·I(2n)) / (dπ + s·I(n))`.
    #[inline]
    pub(super) fn lambda_prior(&self, wo: [f32; 3]) -> f32 {
        let Some(mu) = Self::mu(wo) else {
            return 0.0;
        };
        if self.black {
            return 0.0;
        }
        let n = f64::from(self.n);
        let d = f64::from(lum(self.kd)) / PI64;
        let s = f64::from(lum(self.ks)) * (n + 2.0) / (2.0 * PI64);
        let (i1, i2) = if s > 0.0 {
            (lobe_cos_integral(n, mu), lobe_cos_integral(2.0 * n, mu))
        } else {
            (0.0, 0.0)
        };
        let den = d * PI64 + s * i1;
        if den.is_nan() || den <= 0.0 {
            return 0.0;
        }
        let v = ((d * d * PI64 + 2.0 * d * s * i1 + s * s * i2) / den) as f32;
        if v.is_finite() { max0(v) } else { 0.0 }
    }
}

/// Positive nodes and weights of the 16-point Gauss–Legendre rule on `[−1, 1]` (the rule is
/// symmetric; checked against a Newton solve of `P₁₆` in the tests).
const GL16: [(f64, f64); 8] = [
    (0.09501250983763744, 0.18945061045506847),
    (0.2816035507792589, 0.1826034150449236),
    (0.45801677765722737, 0.16915651939500256),
    (0.6178762444026438, 0.14959598881657682),
    (0.755404408355003, 0.12462897125553395),
    (0.8656312023878318, 0.0951585116824929),
    (0.9445750230732326, 0.062253523938647776),
    (0.9894009349916499, 0.027152459411754058),
];

/// `∫_a^b g` by 16-point Gauss–Legendre.
#[inline]
fn gauss16(a: f64, b: f64, g: impl Fn(f64) -> f64) -> f64 {
    let h = 0.5 * (b - a);
    let m = 0.5 * (a + b);
    let mut s = 0.0;
    for &(x, w) in GL16.iter() {
        s += w * (g(m - h * x) + g(m + h * x));
    }
    s * h
}

/// Truncation depth of the lobe: parts of the integrand below `e^{−40}` of its peak are dropped.
const TAIL_EFOLDS: f64 = 40.0;

/// `I(p, μ) = ∫ cᵖ·cos θi dωi` over `{cos θi > 0, c > ε}`, where `c = ⟨r, wi⟩`, `r.z = μ ∈ [0, 1]`
/// and `ε` = [`PHONG_LOBE_CUTOFF`]. The glossy albedo of the Phong lobe is
/// `ks·(n+2)/(2π)·I(n, cos θo)`.
///
/// Method (deterministic, fixed cost — see the `bsdf` module doc). In lobe coordinates
/// `wi = (sin α cos φ, sin α sin φ, cos α)` around `r`, `cos θi = μ c + s₀ sin α cos φ` with
/// `s₀ = √(1 − μ²)`, and the φ integral of `max(0, A + B cos φ)` is exact:
/// * rings with `c ≥ s₀` lie wholly above the horizon: `2π μ ∫ c^{p+1} dc`, in closed form
///   `2πμ(1 − max(s₀, ε)^{p+2})/(p+2)`;
/// * rings with `ε < c < s₀` are cut by the horizon: `2(μ c φ₀ + √(s₀² − c²))` with
///   `φ₀ = π − atan2(√(s₀² − c²), μ c)`. With `c = s₀ cos β` the square-root edge at `c = s₀`
///   becomes smooth: `2 s₀^{p+2} ∫ cosᵖβ sin β [μ cos β (π − atan2(sin β, μ cos β)) + sin β] dβ`,
///   integrated by Gauss–Legendre over `[0, β_s]` and `[β_s, β_h]`, where `β_h` is the end of
///   the band, capped at 60° and at the point where `cosᵖβ < e^{−40}`, and
///   `β_s = clamp(4μ, β_h/16, β_h/2)` resolves the near-grazing shoulder of width ~μ;
/// * the low end of the band, `c ∈ [ε, s₀/2]`, is integrated in `w = ln c` (which removes the
///   branch point of `cᵖ` at `c = 0`, only `ε` beyond the end of the range), over at most 40
///   e-folds of `c^{p+1}`; skipped when `2^{−(p+2)} < e^{−40}`.
///
/// That is 32 or 48 evaluations of elementary functions in `f64`.
pub(super) fn lobe_cos_integral(p: f64, mu: f64) -> f64 {
    let eps = f64::from(PHONG_LOBE_CUTOFF);
    let mu = if mu > 0.0 { mu.min(1.0) } else { 0.0 };
    let s0 = crate::simd::sqrt64((1.0 - mu * mu).max(0.0));
    let m = s0.max(eps);
    let full = 2.0 * PI64 * mu * (1.0 - libm::pow(m, p + 2.0)) / (p + 2.0);
    if s0 <= eps {
        return full;
    }
    // The β band.
    let b_end = libm::acos(eps / s0);
    let b_tail = if p > 0.0 {
        libm::acos(libm::exp(-TAIL_EFOLDS / p))
    } else {
        b_end
    };
    let b_hi = b_end.min(b_tail).min(PI64 / 3.0);
    let b_s = (4.0 * mu).max(b_hi / 16.0).min(b_hi / 2.0);
    let h = |b: f64| {
        let sb = libm::sin(b);
        let cb = libm::cos(b);
        let psi = libm::atan2(sb, mu * cb);
        libm::pow(cb, p) * sb * (mu * cb * (PI64 - psi) + sb)
    };
    let mut part = 2.0 * libm::pow(s0, p + 2.0) * (gauss16(0.0, b_s, h) + gauss16(b_s, b_hi, h));
    // The low-c end in w = ln c.
    let c2 = 0.5 * s0;
    if c2 > eps && (p + 2.0) * core::f64::consts::LN_2 < TAIL_EFOLDS {
        let w_hi = libm::log(c2);
        let w_lo = libm::log(eps).max(w_hi - TAIL_EFOLDS / (p + 1.0));
        part += gauss16(w_lo, w_hi, |w| {
            let c = libm::exp(w);
            let sq = crate::simd::sqrt64((s0 * s0 - c * c).max(0.0));
            let phi0 = PI64 - libm::atan2(sq, mu * c);
            libm::exp((p + 1.0) * w) * 2.0 * (mu * c * phi0 + sq)
        });
    }
    full + part
}

#[cfg(test)]
mod tests {
    use super::super::Bsdf;
    use super::super::test_util::*;
    use super::*;

    /// (kd, ks, n) of the χ² cases: SmallVCM's floor, a broad lobe, a medium lobe, a narrow
    /// lobe, n = 0 and a coloured mix.
    const CASES: [([f32; 3], [f32; 3], f32); 6] = [
        ([0.1; 3], [0.7; 3], 90.0),
        ([0.5; 3], [0.4; 3], 1.0),
        ([0.2, 0.3, 0.1], [0.6, 0.5, 0.7], 10.0),
        ([0.05; 3], [0.9; 3], 1000.0),
        ([0.3; 3], [0.3; 3], 0.0),
        ([0.0; 3], [0.8, 0.2, 0.4], 300.0),
    ];
    /// θo of the χ² cases (degrees; 88° is grazing: half of the n = 90 lobe is below the
    /// horizon).
    const THETAS: [f64; 4] = [0.0, 40.0, 75.0, 88.0];

    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn gl16_table_matches_newton() {
        let (x, w) = gauss_legendre(16);
        for (k, &(xn, wn)) in GL16.iter().enumerate() {
            // x is sorted descending from the Newton solver's start values; find the match.
            let j = x.iter().position(|&v| (v - xn).abs() < 1e-12);
            assert!(j.is_some(), "node {k}");
            if let Some(j) = j {
                assert!((w[j] - wn).abs() < 1e-14, "weight {k}");
            }
        }
    }

    /// χ² in the shading chart and the lobe chart (same samples) for `CASES[range]` × `THETAS`.
    fn chi2_cases(range: core::ops::Range<usize>, seed0: u64) {
        let mut seed = seed0;
        for (kd, ks, n) in CASES[range].iter().copied() {
            for theta in THETAS {
                seed += 1;
                let b = Bsdf::Phong { kd, ks, n };
                let wo = dir_from_angles(theta, 2.0);
                chi2_both_frames(
                    &b,
                    wo,
                    n,
                    seed,
                    &format!("phong {kd:?} {ks:?} n={n} θo={theta}"),
                );
            }
        }
    }

    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn chi2_phong_a() {
        chi2_cases(0..3, 0x5eed);
    }

    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn chi2_phong_b() {
        chi2_cases(3..6, 0xfeed);
    }

    /// Very narrow lobes, histogrammed in the lobe's own quantile chart.
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn chi2_phong_narrow_lobes() {
        let mut seed = 0xabc;
        for n in [1.0e4f32, 1.0e5] {
            for theta in [0.0, 60.0, 89.5] {
                seed += 1;
                let b = Bsdf::Phong {
                    kd: [0.1; 3],
                    ks: [0.8; 3],
                    n,
                };
                let wo = dir_from_angles(theta, 0.4);
                chi2_lobe_frame(&b, wo, n, seed, &format!("phong/narrow n={n} θo={theta}"));
            }
        }
    }

    /// ρ against the independent 2-D reference (rings in α with their exact φ range, many
    /// panels): n from 0 to 10⁵ (and 2·10⁵ for λ_prior), θo up to 90° − 10⁻⁴°.
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn albedo_against_reference() {
        let ns = [
            0.0, 0.17, 0.5, 1.0, 1.5, 2.0, 3.7, 5.0, 10.0, 33.3, 90.0, 300.0, 1000.0, 3000.0,
            1.0e4, 3.0e4, 1.0e5, 2.0e5,
        ];
        let thetas: [f64; 17] = [
            0.0, 5.0, 30.0, 45.0, 60.0, 75.0, 80.0, 85.0, 88.0, 89.0, 89.5, 89.9, 89.97, 89.99,
            89.999, 89.9999, 90.0,
        ];
        let mut worst_rel = 0.0f64;
        let mut worst_abs = 0.0f64;
        let mut at = (0.0, 0.0);
        for &n in &ns {
            for &t in &thetas {
                let mu = t.to_radians().cos().max(0.0);
                let reference = reference_lobe_cos_integral(n, mu);
                let fast = lobe_cos_integral(n, mu);
                let norm = (n + 2.0) / (2.0 * core::f64::consts::PI);
                let abs = ((fast - reference) * norm).abs();
                let rel = if reference > 0.0 {
                    ((fast - reference) / reference).abs()
                } else {
                    abs
                };
                if rel > worst_rel {
                    worst_rel = rel;
                    at = (n, t);
                }
                worst_abs = worst_abs.max(abs);
            }
        }
        println!(
            "Phong glossy albedo: worst relative error {worst_rel:.2e} (at n={}, θo={}°), \
             worst absolute error of (n+2)/(2π)·I {worst_abs:.2e}",
            at.0, at.1
        );
        assert!(worst_rel < 1e-8, "{worst_rel} at {at:?}");
        assert!(worst_abs < 1e-9, "{worst_abs}");
    }

    /// The same on random (n, μ), log-uniform n in [1, 2·10⁵], μ concentrated near grazing.
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn albedo_against_reference_random() {
        let mut rng = SplitMix64(0x0a1b);
        let mut worst = 0.0f64;
        for k in 0..400 {
            let n = 10f64.powf(rng.f64() * 5.3);
            let r = rng.f64();
            let mu = match k % 4 {
                0 => r,
                1 => 0.1 * r,
                2 => 0.01 * r,
                _ => 0.05 * 10f64.powf(-6.0 * r),
            };
            let reference = reference_lobe_cos_integral(n, mu);
            let rel = ((lobe_cos_integral(n, mu) - reference) / reference).abs();
            worst = worst.max(rel);
        }
        println!("Phong glossy albedo, 400 random (n, μ): worst relative error {worst:.2e}");
        assert!(worst < 1e-8, "{worst}");
    }

    /// ρ, f̃ and λ_prior of the actual `f` against brute-force quadrature of calls of `f`
    /// ([`sphere_rings`]: rings around R(wo), exact φ range above the horizon), for the χ²
    /// cases plus n = 10⁴ and 10⁵, θo up to 89.9°.
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn albedo_f_normalized_lambda_prior_of_f() {
        let mut params = CASES.to_vec();
        params.push(([0.1; 3], [0.8; 3], 1.0e4));
        params.push(([0.0; 3], [0.9; 3], 1.0e5));
        let (mut e_rho, mut e_fn, mut e_lp) = (0.0f64, 0.0f64, 0.0f64);
        for (kd, ks, n) in params {
            for theta in [0.0, 30.0, 60.0, 80.0, 87.0, 89.0, 89.9] {
                let b = Bsdf::Phong { kd, ks, n };
                let wo = dir_from_angles(theta, 0.9);
                let rho = b.albedo(wo);
                let q = quadrature_albedo(&b, wo);
                for (r, qc) in rho.iter().zip(q) {
                    e_rho = e_rho.max((f64::from(*r) - qc).abs());
                }
                let lp = f64::from(b.lambda_prior(wo));
                let lq = quadrature_lambda_prior(&b, wo);
                e_lp = e_lp.max(((lp - lq) / lq).abs());
                if theta == 0.0 || theta == 60.0 || theta == 89.0 {
                    e_fn = e_fn.max((quadrature_f_normalized(&b, wo) - 1.0).abs());
                }
            }
        }
        println!(
            "Phong vs quadrature of f: |ρ − ∫f cos| ≤ {e_rho:.2e}, |∫f̃ cos − 1| ≤ {e_fn:.2e}, \
             relative λ_prior error ≤ {e_lp:.2e}"
        );
        assert!(e_rho < 1e-6, "{e_rho}");
        assert!(e_fn < 1e-6, "{e_fn}");
        assert!(e_lp < 1e-6, "{e_lp}");
    }

    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn furnace_phong() {
        // kd + ks ≤ 1 (per channel, up to 1 exactly): ρ ≤ 1 everywhere, by quadrature (the
        // albedo itself) and by importance sampling (mean of f·cos/pdf, rejections count 0).
        let params = [
            ([0.0; 3], [1.0; 3], 0.0),
            ([0.0; 3], [1.0; 3], 1.0),
            ([0.3; 3], [0.7; 3], 10.0),
            ([0.1; 3], [0.9; 3], 90.0),
            ([0.5; 3], [0.5; 3], 1000.0),
            ([0.0; 3], [1.0; 3], 1.0e5),
        ];
        let mut seed = 77;
        for (kd, ks, n) in params {
            let b = Bsdf::Phong { kd, ks, n };
            for k in 0..=90 {
                let theta = f64::from(k).min(89.99);
                let wo = dir_from_angles(theta, 0.0);
                let rho = b.albedo(wo);
                assert!(
                    rho.iter().all(|&r| r <= 1.0 + 1e-6),
                    "n={n} θ={theta} {rho:?}"
                );
            }
            for theta in [0.0, 45.0, 80.0, 89.0] {
                seed += 1;
                let wo = dir_from_angles(theta, 0.0);
                let rho = b.albedo(wo);
                let est = importance_sampled_albedo(&b, wo, 100_000, seed);
                for c in 0..3 {
                    assert!(est.mean[c] <= 1.0 + 5.0 * est.sigma[c]);
                    assert!(
                        (est.mean[c] - f64::from(rho[c])).abs() < 5.0 * est.sigma[c] + 1e-5,
                        "n={n} θ={theta}: IS {est:?} vs ρ {rho:?}"
                    );
                }
            }
        }
        // At normal incidence the glossy part is exactly ks(1 − ε^{n+2}).
        let b = Bsdf::Phong {
            kd: [0.0; 3],
            ks: [1.0; 3],
            n: 1.0,
        };
        let r = b.albedo([0.0, 0.0, 1.0]);
        assert!((r[0] - (1.0 - 1e-9)).abs() < 1e-6);
    }

    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn reciprocity_phong() {
        for (k, (kd, ks, n)) in CASES.into_iter().enumerate() {
            check_reciprocity(&Bsdf::Phong { kd, ks, n }, 100 + k as u64);
        }
    }

    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn pdf_integrates_to_acceptance_phong() {
        let mut seed = 3;
        for (kd, ks, n) in CASES {
            for theta in [0.0, 60.0, 85.0, 89.5] {
                seed += 1;
                let b = Bsdf::Phong { kd, ks, n };
                let wo = dir_from_angles(theta, 0.0);
                let m = 200_000;
                let (integral, accepted) = pdf_integral_and_acceptance(&b, wo, m, seed);
                assert!(integral <= 1.0 + 1e-4, "{integral}");
                let sigma = (accepted * (1.0 - accepted) / m as f64).sqrt();
                assert!(
                    (integral - accepted).abs() < 5.0 * sigma + 2e-4,
                    "n={n} θ={theta}: ∫pdf {integral} vs accepted {accepted}"
                );
            }
        }
    }

    /// Sampling consistency the χ² cannot see: f and pdf of a sample are those of eval.
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn sample_matches_eval() {
        let mut rng = SplitMix64(99);
        for (kd, ks, n) in CASES {
            let b = Bsdf::Phong { kd, ks, n };
            for _ in 0..2000 {
                let wo = random_upper_dir(&mut rng);
                if let Some(s) = b.sample_f(wo, [rng.f32(), rng.f32()], rng.f32()) {
                    assert_eq!(s.pdf, b.pdf(wo, s.wi));
                    assert_eq!(s.f, b.f(wo, s.wi));
                    assert_eq!(b.f_pdf(wo, s.wi), (s.f, s.pdf));
                    assert!(s.wi[2] > 0.0);
                }
                // And f_pdf is f and pdf at any pair, lobe or not.
                let wi = random_upper_dir(&mut rng);
                assert_eq!(b.f_pdf(wo, wi), (b.f(wo, wi), b.pdf(wo, wi)));
            }
        }
    }

    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn lobe_probabilities_follow_luminance() {
        let p = Phong::new([0.1; 3], [0.7; 3], 90.0);
        assert!((p.p_d - 0.125).abs() < 1e-6);
        let p = Phong::new([0.0; 3], [0.7; 3], 90.0);
        assert_eq!(p.p_d, 0.0);
        assert_eq!(
            Bsdf::Phong {
                kd: [0.0; 3],
                ks: [0.7; 3],
                n: 90.0
            }
            .flags(),
            BsdfFlags::GLOSSY | BsdfFlags::REFLECTION
        );
    }
}
