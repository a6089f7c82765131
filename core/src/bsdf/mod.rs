//! BSDFs: Lambertian, SmallVCM's Phong, the ideal mirror and the smooth dielectric, as one
//! closed enum [`Bsdf`] (no `dyn`, no allocation; pbrt's closed `BxDF` set).
//!
//! ## Frame and direction conventions
//!
//! Everything is in the **local shading frame**: +z is the normal (use
//! [`crate::sampling::Frame`] to get there), and `wo` and `wi` both point **away** from the
//! surface (pbrt). `wo` is the given direction (towards the camera on a camera path, towards
//! the previous vertex on a light path), `wi` the sampled or queried one. Directions are
//! expected to be unit vectors and are not renormalised (only Phong's lobe cosine divides by
//! `|wo||wi|`, see below); a finite non-unit direction gives finite, meaningless values.
//!
//! `docs/method.md` writes the BDF as `f(x, a; b)` with `a` the propagation direction of the light and
//! `b` the outgoing direction. With this API (`docs/method.md` rule 11):
//!
//! > `f(x, a; b) = bsdf.f(wo = b, wi = −a)`, and `|a·n| = |wi.z|`.
//!
//! So a photon j at z is weighed by `f(wo = v, wi = −u_j)`, the camera continuation samples
//! `wi` and travels along it (`u_c = −wi`), and the gather at y uses `f(wo = u, wi = −u_m)`.
//! Lambert and Phong are **one-sided**: zero unless `wo.z > 0` and `wi.z > 0` (back faces are
//! black, `docs/scenes.md`); a sign slip silently returns 0 or mirrors the lobe. The mirror reflects on
//! either side; the dielectric has the IOR inside (`z < 0`) and 1.0 outside.
//!
//! ## What the methods return
//!
//! * [`Bsdf::f`] — the BSDF value, RGB; 0 for delta BSDFs (their `f` is a distribution).
//! * [`Bsdf::pdf`] — the solid-angle density with which [`Bsdf::sample_f`] produces `wi`,
//!   **marginal over lobes** (the `q` of `docs/method.md` rule 9: it does not depend on which
//!   lobe a particular sample came from); 0 for delta BSDFs. Its integral is the probability
//!   that `sample_f` returns `Some` (< 1 for Phong near grazing, where lobe samples fall
//!   below the surface and are rejected). For the reverse pdf of a bidirectional estimator
//!   swap the arguments: `pdf(wi, wo)`.
//! * [`Bsdf::sample_f`] — `wi`, `f(wo, wi)`, `pdf(wo, wi)` and the lobe's [`BsdfFlags`], or
//!   `None` when the sample is rejected (below the surface, outside the Phong cut-off, black
//!   BSDF, unusable input). For a delta lobe `pdf` is the discrete probability of the lobe and
//!   `f` the matching weight, so that [`BsdfSample::weight`] `= f·|cos θi|/pdf` is the
//!   throughput in every case.
//! * [`Bsdf::albedo`] — the directional albedo `ρ(wo) = ∫ f(wo, wi)·|cos θi| dωi`, RGB, computed
//!   **deterministically** (never by Monte Carlo, `docs/method.md` rule 9): Lambert `kd`;
//!   mirror 1; dielectric 1 (reflection + refraction, no absorption); Phong `kd` plus the glossy
//!   part described below.
//! * [`Bsdf::f_normalized`] — the backward-normalised BDF `f̃ = f/ρ` of `docs/method.md` §1, **in
//!   luminance**: `f̃ = lum f(wo, wi) / lum ρ(wo)` (one scalar, as the weights use it), 0 where
//!   `lum ρ = 0`; `∫ f̃ |cos θi| dωi = 1`.
//! * [`Bsdf::lambda_prior`] — `λ_prior(wo) = ∫ (lum f)² |cos θi| dωi / ∫ lum f |cos θi| dωi`,
//!   the λ of the weights under isotropic illumination (`docs/method.md` §5.3, `docs/method.md`
//!   rule 12), in closed form / by the same deterministic quadrature.
//!
//! ## A NOTE ON THE PHONG ALBEDO
//!
//! The glossy part `ks·(n+2)/(2π)·∫ cⁿ cos θi dωi` (`c = ⟨R(wo), wi⟩`) has no closed form,
//! because the lobe is cut off by the horizon. It is computed by reducing it to one dimension
//! exactly and integrating that by fixed-order Gauss–Legendre, in `f64`:
//!
//! 1. In coordinates around `R(wo)` each ring `c = cos α` has `cos θi = μc + s₀ sin α cos φ`
//!    (`μ = cos θo`, `s₀ = sin θo`); its φ integral of `max(0, cos θi)` is elementary.
//! 2. Rings with `c ≥ s₀` lie wholly above the horizon and integrate in closed form to
//!    `μ(1 − max(s₀, ε)^{n+2})` (times `ks`), which is everything at normal incidence.
//! 3. The band of cut rings, `ε < c < s₀`, is one smooth 1-D integral after `c = s₀ cos β`:
//!    two 16-point panels in β (one resolves the shoulder of width ~`cos θo` at grazing
//!    incidence), truncated where `cosⁿβ < e^{−40}`, plus, for `n ≲ 56`, one 16-point panel in
//!    `ln c` for `c ∈ [ε, s₀/2]`: 32 or 48 evaluations, a fixed cost, no tables.
//!
//! **Measured error** (tests `phong::tests::albedo_against_reference*`), against an
//! independent 2-D integration of `cⁿ cos θi` over the sphere — rings around `R` on composite
//! 24-point Gauss–Legendre panels graded towards the lobe axis, the horizon kinks and the
//! cut-off, each ring integrated over its exact φ range above the horizon with 16 points
//! (against a finer rule at 7 test points it agrees to < 10⁻¹², test
//! `reference_quadrature_converged`): over
//! n ∈ {0, 0.17, 0.5, 1, 1.5, 2, 3.7, 5, 10, 33.3, 90, 300, 10³, 3·10³, 10⁴, 3·10⁴, 10⁵, 2·10⁵}
//! × θo ∈ {0°, 5°, …, 89°, 89.5°, 89.9°, 89.97°, 89.99°, 89.999°, 89.9999°, 90°} and 400 random
//! (n log-uniform in [1, 2·10⁵], θo mostly within 3° of grazing), the worst **relative** error
//! of the glossy integral is **3.4·10⁻⁹** (grid: 3.2·10⁻⁹ at n = 3·10⁴, θo = 89.999°) and the worst
//! absolute error of the glossy albedo per unit `ks` is 1.4·10⁻¹⁰ — below the `f32` rounding
//! of the returned `[f32; 3]`. Against brute-force quadrature of the actual `f` (θo up to
//! 89.9°, n up to 10⁵): `|ρ − ∫ f cos| ≤ 1.1·10⁻⁷`, `|∫ f̃ cos − 1| ≤ 4.2·10⁻⁷`.
//!
//! `f` and `pdf` of Phong evaluate `c = ⟨R(wo), wi⟩/(|wo||wi|)` and `cⁿ` in `f64`: with `c` in
//! `f32`, `cⁿ` would inherit a relative error of `n·10⁻⁷` from the rounding of `c` and from the
//! norm of `f32` "unit" vectors (1 % at `n = 10⁵`, and systematic at a fixed `wo`).
//!
//! ## Bad input
//!
//! Nothing panics, nothing allocates, nothing returns NaN:
//! * a direction with a NaN or ∞ component, or on/below the surface where the BSDF is
//!   one-sided, gives `f = 0`, `pdf = 0`, `albedo = 0`, `sample_f = None`; a zero direction is
//!   on the surface (`z = 0`) and behaves the same way;
//! * a colour channel of `kd`/`ks` that is NaN, ±∞, negative or subnormal counts as 0; a
//!   Phong exponent `n` that is NaN, ∞ or negative drops the glossy lobe (as if `ks = 0`);
//!   `n = 0` is a valid, uniform lobe; `n` up to 10⁵ and beyond is fine; parameters so large
//!   that `f` overflows `f32` give `f = 0` and `sample_f = None`;
//! * an IOR that is NaN, ∞ or ≤ 0 makes the dielectric black (`albedo = 0`, `sample_f = None`);
//! * `u` and `u_lobe` are clamped into `[0, 1)`; a NaN or ∞ one gives `sample_f = None`;
//! * a sample that is `Some` always has a finite `wi`, finite non-negative `f`, a finite
//!   `pdf > 0` and a finite [`BsdfSample::weight`].

mod dielectric;
mod lambert;
mod mirror;
mod phong;
#[cfg(test)]
mod test_util;

pub use dielectric::fresnel_dielectric;

use crate::sampling::lum;

/// The Phong lobe is cut off where `⟨R(wo), wi⟩ ≤ 10⁻³` (SmallVCM's `EPS_PHONG`): `f`'s glossy
/// term and `pdf`'s lobe term are 0 there, and lobe samples there are rejected.
pub const PHONG_LOBE_CUTOFF: f32 = 1e-3;

/// The largest `f32` below 1: `u` is clamped to `[0, ONE_MINUS_EPSILON]` (defined in
/// [`crate::vector`]).
pub use crate::vector::ONE_MINUS_EPSILON;

/// Lobe kinds, as a bit set: reflection / transmission × diffuse / glossy / specular.
///
/// [`Bsdf::flags`] lists the lobes a BSDF can sample; a [`BsdfSample`] carries the lobe it came
/// from.
///
/// # Examples
/// ```
/// use bdpm_core::bsdf::{Bsdf, BsdfFlags};
/// let f = Bsdf::Dielectric { ior: 1.6 }.flags();
/// assert!(f.contains(BsdfFlags::SPECULAR | BsdfFlags::TRANSMISSION));
/// assert!(f.is_specular() && !f.intersects(BsdfFlags::DIFFUSE));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct BsdfFlags(u8);

impl BsdfFlags {
    /// No lobe (a black or unusable BSDF).
    pub const EMPTY: BsdfFlags = BsdfFlags(0);
    /// `wi` on the side of `wo`.
    pub const REFLECTION: BsdfFlags = BsdfFlags(1);
    /// `wi` on the other side.
    pub const TRANSMISSION: BsdfFlags = BsdfFlags(2);
    /// A Lambertian lobe.
    pub const DIFFUSE: BsdfFlags = BsdfFlags(4);
    /// A glossy (Phong) lobe.
    pub const GLOSSY: BsdfFlags = BsdfFlags(8);
    /// A delta lobe (mirror, dielectric).
    pub const SPECULAR: BsdfFlags = BsdfFlags(16);

    /// The raw bits.
    #[inline]
    pub const fn bits(self) -> u8 {
        self.0
    }

    /// Every bit of `other` is set.
    #[inline]
    pub const fn contains(self, other: BsdfFlags) -> bool {
        self.0 & other.0 == other.0
    }

    /// Some bit of `other` is set.
    #[inline]
    pub const fn intersects(self, other: BsdfFlags) -> bool {
        self.0 & other.0 != 0
    }

    /// No bit is set.
    #[inline]
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The union.
    #[inline]
    pub const fn union(self, other: BsdfFlags) -> BsdfFlags {
        BsdfFlags(self.0 | other.0)
    }

    /// A specular (delta) lobe is set.
    #[inline]
    pub const fn is_specular(self) -> bool {
        self.intersects(BsdfFlags::SPECULAR)
    }

    /// A diffuse or glossy lobe is set.
    #[inline]
    pub const fn is_non_specular(self) -> bool {
        self.intersects(BsdfFlags(BsdfFlags::DIFFUSE.0 | BsdfFlags::GLOSSY.0))
    }
}

impl core::ops::BitOr for BsdfFlags {
    type Output = BsdfFlags;
    #[inline]
    fn bitor(self, rhs: BsdfFlags) -> BsdfFlags {
        self.union(rhs)
    }
}

impl core::ops::BitOrAssign for BsdfFlags {
    #[inline]
    fn bitor_assign(&mut self, rhs: BsdfFlags) {
        *self = self.union(rhs);
    }
}

/// A sampled direction: `wi` (local frame, pointing away from the surface), `f(wo, wi)`, the
/// marginal `pdf(wo, wi)` (for a delta lobe: the discrete lobe probability, with `f` the
/// matching weight) and the sampled lobe.
///
/// # Examples
/// ```
/// use bdpm_core::bsdf::Bsdf;
/// let b = Bsdf::Lambert { kd: [0.5; 3] };
/// let s = b.sample_f([0.0, 0.0, 1.0], [0.3, 0.6], 0.5).unwrap();
/// assert!(s.wi[2] > 0.0);
/// assert!((s.weight()[0] - 0.5).abs() < 1e-6); // kd
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BsdfSample {
    /// The sampled direction (unit, local frame, away from the surface).
    pub wi: [f32; 3],
    /// `f(wo, wi)`, RGB (a delta lobe: `pdf/|cos θi|` × reflectance).
    pub f: [f32; 3],
    /// Marginal solid-angle pdf, or the discrete lobe probability for a delta lobe; `> 0`.
    pub pdf: f32,
    /// The lobe `wi` came from.
    pub flags: BsdfFlags,
}

impl BsdfSample {
    /// The throughput factor `f·|cos θi|/pdf`, RGB.
    #[inline]
    pub fn weight(&self) -> [f32; 3] {
        let k = self.wi[2].abs() / self.pdf;
        [self.f[0] * k, self.f[1] * k, self.f[2] * k]
    }
}

/// A BSDF in the local shading frame (see the module doc for conventions and bad-input rules).
///
/// # Examples
/// ```
/// use bdpm_core::bsdf::Bsdf;
/// // SmallVCM's glossy floor
/// let floor = Bsdf::Phong { kd: [0.1; 3], ks: [0.7; 3], n: 90.0 };
/// let wo = [0.6, 0.0, 0.8];
/// let wi = [-0.6, 0.0, 0.8]; // the mirror direction: the peak of the lobe
/// let f = floor.f(wo, wi);
/// assert!((f[0] - (0.1 / core::f32::consts::PI + 0.7 * 92.0 / (2.0 * core::f32::consts::PI))).abs() < 1e-3);
/// assert!(floor.pdf(wo, wi) > 0.0);
/// let rho = floor.albedo(wo);
/// assert!(rho[0] > 0.1 && rho[0] < 0.8);
/// assert_eq!(floor.f([0.0, 0.0, -1.0], wi), [0.0; 3]); // one-sided
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bsdf {
    /// `f = kd/π`, one-sided, cosine-sampled.
    Lambert {
        /// Diffuse reflectance (RGB; the albedo).
        kd: [f32; 3],
    },
    /// SmallVCM's Phong: `f = kd/π + ks·(n+2)/(2π)·max(0, ⟨R(wo), wi⟩)ⁿ`, one-sided, the lobe
    /// cut off at [`PHONG_LOBE_CUTOFF`]; diffuse lobe sampled with probability
    /// `lum(kd)/(lum(kd)+lum(ks))`, else a cosⁿ lobe around `R(wo)`.
    Phong {
        /// Diffuse reflectance (RGB).
        kd: [f32; 3],
        /// Glossy reflectance (RGB); the glossy albedo at normal incidence.
        ks: [f32; 3],
        /// Phong exponent, finite and `≥ 0`.
        n: f32,
    },
    /// Ideal mirror, reflectance 1, no Fresnel; two-sided (it reflects on the side of `wo`, so a
    /// shading normal tilted away from `wo` near a silhouette does not turn it black).
    Mirror,
    /// Smooth dielectric, `ior` inside (`z < 0`), 1.0 outside, Fresnel-weighted choice of
    /// reflection and refraction ([`fresnel_dielectric`], exact, unpolarised; total internal
    /// reflection from inside). Both branches have throughput 1. Refraction does **not** scale
    /// radiance by `1/η²`: camera and light paths share one throughput (exact for photons; for
    /// radiance the factors cancel on every path that starts and ends outside the glass).
    Dielectric {
        /// Index of refraction inside, finite and `> 0`.
        ior: f32,
    },
}

impl Bsdf {
    /// The BSDF value `f(wo, wi)`, RGB; 0 for delta BSDFs and wherever the one-sided BSDFs
    /// are not defined.
    #[inline]
    pub fn f(&self, wo: [f32; 3], wi: [f32; 3]) -> [f32; 3] {
        let v = match *self {
            Bsdf::Lambert { kd } => lambert::f(sanitize_rgb(kd), wo, wi),
            Bsdf::Phong { kd, ks, n } => phong::Phong::new(kd, ks, n).f(wo, wi),
            Bsdf::Mirror | Bsdf::Dielectric { .. } => [0.0; 3],
        };
        if is_finite3(v) { v } else { [0.0; 3] }
    }

    /// The solid-angle density of [`Bsdf::sample_f`] at `wi`, marginal over lobes; 0 for
    /// delta BSDFs.
    #[inline]
    pub fn pdf(&self, wo: [f32; 3], wi: [f32; 3]) -> f32 {
        let p = match *self {
            Bsdf::Lambert { kd } => lambert::pdf(sanitize_rgb(kd), wo, wi),
            Bsdf::Phong { kd, ks, n } => phong::Phong::new(kd, ks, n).pdf(wo, wi),
            Bsdf::Mirror | Bsdf::Dielectric { .. } => 0.0,
        };
        if p.is_finite() { p } else { 0.0 }
    }

    /// `(f(wo, wi), pdf(wo, wi))` with one evaluation of the lobe (Phong's `cⁿ` once): the
    /// same bits as [`Bsdf::f`] and [`Bsdf::pdf`] called one after the other, at half the
    /// cost where a caller needs both (the weights need both at every photon).
    #[inline]
    pub fn f_pdf(&self, wo: [f32; 3], wi: [f32; 3]) -> ([f32; 3], f32) {
        let (v, p) = match *self {
            Bsdf::Lambert { kd } => {
                let kd = sanitize_rgb(kd);
                (lambert::f(kd, wo, wi), lambert::pdf(kd, wo, wi))
            }
            Bsdf::Phong { kd, ks, n } => phong::Phong::new(kd, ks, n).f_pdf(wo, wi),
            Bsdf::Mirror | Bsdf::Dielectric { .. } => ([0.0; 3], 0.0),
        };
        (
            if is_finite3(v) { v } else { [0.0; 3] },
            if p.is_finite() { p } else { 0.0 },
        )
    }

    /// Samples `wi` from `u ∈ [0,1)²` (the direction within a lobe) and `u_lobe ∈ [0,1)` (the
    /// choice of lobe: Phong's diffuse/glossy, the dielectric's reflect/refract).
    ///
    /// `None` when the sample is rejected or the input is unusable (module doc).
    #[inline]
    pub fn sample_f(&self, wo: [f32; 3], u: [f32; 2], u_lobe: f32) -> Option<BsdfSample> {
        let u = [clamp_u(u[0])?, clamp_u(u[1])?];
        let u_lobe = clamp_u(u_lobe)?;
        let s = match *self {
            Bsdf::Lambert { kd } => lambert::sample_f(sanitize_rgb(kd), wo, u),
            Bsdf::Phong { kd, ks, n } => phong::Phong::new(kd, ks, n).sample_f(wo, u, u_lobe),
            Bsdf::Mirror => mirror::sample_f(wo),
            Bsdf::Dielectric { ior } => dielectric::sample_f(ior, wo, u_lobe),
        }?;
        if s.pdf > 0.0
            && s.pdf.is_finite()
            && is_finite3(s.f)
            && is_finite3(s.wi)
            && is_finite3(s.weight())
        {
            Some(s)
        } else {
            None
        }
    }

    /// The lobes this BSDF can sample (empty for a black or unusable one).
    #[inline]
    pub fn flags(&self) -> BsdfFlags {
        match *self {
            Bsdf::Lambert { kd } => lambert::flags(sanitize_rgb(kd)),
            Bsdf::Phong { kd, ks, n } => phong::Phong::new(kd, ks, n).flags(),
            Bsdf::Mirror => BsdfFlags::SPECULAR | BsdfFlags::REFLECTION,
            Bsdf::Dielectric { ior } => {
                if dielectric::ior_ok(ior) {
                    BsdfFlags::SPECULAR | BsdfFlags::REFLECTION | BsdfFlags::TRANSMISSION
                } else {
                    BsdfFlags::EMPTY
                }
            }
        }
    }

    /// The BSDF is a distribution (mirror, dielectric): `f` and `pdf` are 0, only
    /// `sample_f` produces directions.
    #[inline]
    pub fn is_delta(&self) -> bool {
        matches!(self, Bsdf::Mirror | Bsdf::Dielectric { .. })
    }

    /// The directional albedo `ρ(wo) = ∫ f(wo, wi)·|cos θi| dωi`, RGB, deterministic (module
    /// doc, "A NOTE ON THE PHONG ALBEDO"). Lambert: `kd`; mirror and dielectric: 1; Phong:
    /// `kd + ks·G(n, θo)` with `G ≤ 1` (`G = 1 − 10^{−3(n+2)}` at normal incidence, `→ cos θo`
    /// as `n → ∞`). Costs one `f64` quadrature (32–48 elementary-function evaluations, about
    /// 2 µs) for Phong.
    #[inline]
    pub fn albedo(&self, wo: [f32; 3]) -> [f32; 3] {
        let v = match *self {
            Bsdf::Lambert { kd } => lambert::albedo(sanitize_rgb(kd), wo),
            Bsdf::Phong { kd, ks, n } => phong::Phong::new(kd, ks, n).albedo(wo),
            Bsdf::Mirror => mirror::albedo(wo),
            Bsdf::Dielectric { ior } => dielectric::albedo(ior, wo),
        };
        if is_finite3(v) { v } else { [0.0; 3] }
    }

    /// The backward-normalised BDF in luminance, `f̃(wo, wi) = lum f(wo, wi) / lum ρ(wo)`
    /// (`docs/method.md` §1), so that `∫ f̃ |cos θi| dωi = 1`; 0 where `lum ρ(wo) = 0` and for delta
    /// BSDFs (whose `f̃` is a distribution, like `f`).
    ///
    /// This computes `ρ(wo)` on every call; when many `wi` share one `wo`, compute
    /// `lum(albedo(wo))` once and divide `lum(f(wo, wi))` by it (the same arithmetic).
    #[inline]
    pub fn f_normalized(&self, wo: [f32; 3], wi: [f32; 3]) -> f32 {
        let f = lum(self.f(wo, wi));
        if f.is_nan() || f <= 0.0 {
            return 0.0;
        }
        let rho = lum(self.albedo(wo));
        if rho.is_nan() || rho <= 0.0 {
            return 0.0;
        }
        let v = f / rho;
        if v.is_finite() { v } else { 0.0 }
    }

    /// `λ_prior(wo) = ∫ (lum f)² |cos θi| dωi / ∫ lum f |cos θi| dωi` (`docs/method.md` §5.3, the λ of
    /// the weights at a vertex without photons), deterministic: Lambert `lum(kd)/π`; Phong by
    /// the albedo quadrature at exponents `n` and `2n`. 0 for delta and black BSDFs (the
    /// `0/0` guard of `docs/method.md` rule 12).
    #[inline]
    pub fn lambda_prior(&self, wo: [f32; 3]) -> f32 {
        match *self {
            Bsdf::Lambert { kd } => lambert::lambda_prior(sanitize_rgb(kd), wo),
            Bsdf::Phong { kd, ks, n } => phong::Phong::new(kd, ks, n).lambda_prior(wo),
            Bsdf::Mirror | Bsdf::Dielectric { .. } => 0.0,
        }
    }
}

pub(crate) use crate::vector::finite3 as is_finite3;

/// Each channel finite and `≥ f32::MIN_POSITIVE`, or 0.
#[inline]
fn sanitize_rgb(c: [f32; 3]) -> [f32; 3] {
    let s = |x: f32| {
        if x.is_finite() && x >= f32::MIN_POSITIVE {
            x
        } else {
            0.0
        }
    };
    [s(c[0]), s(c[1]), s(c[2])]
}

/// `u` clamped into `[0, 1)`; `None` if not finite.
#[inline]
fn clamp_u(u: f32) -> Option<f32> {
    if u.is_finite() {
        Some(u.clamp(0.0, ONE_MINUS_EPSILON))
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::test_util::*;
    use super::*;

    fn all_bsdfs_with_bad_params() -> Vec<Bsdf> {
        let bad = [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -1.0,
            -0.0,
            0.0,
            1e-45,
            1e30,
        ];
        let mut v = vec![
            Bsdf::Mirror,
            Bsdf::Lambert { kd: [0.5; 3] },
            Bsdf::Phong {
                kd: [0.1; 3],
                ks: [0.7; 3],
                n: 90.0,
            },
        ];
        for &x in &bad {
            v.push(Bsdf::Lambert { kd: [x, 0.5, x] });
            v.push(Bsdf::Lambert { kd: [x; 3] });
            v.push(Bsdf::Phong {
                kd: [x, 0.1, 0.1],
                ks: [0.7, x, 0.7],
                n: 90.0,
            });
            v.push(Bsdf::Phong {
                kd: [x; 3],
                ks: [x; 3],
                n: x,
            });
            v.push(Bsdf::Phong {
                kd: [0.1; 3],
                ks: [0.7; 3],
                n: x,
            });
            v.push(Bsdf::Dielectric { ior: x });
        }
        for n in [0.0, 1e5, 1e7, 1e30, f32::MAX] {
            v.push(Bsdf::Phong {
                kd: [0.1; 3],
                ks: [0.7; 3],
                n,
            });
            v.push(Bsdf::Phong {
                kd: [0.0; 3],
                ks: [3e38; 3],
                n,
            });
        }
        v.push(Bsdf::Dielectric { ior: 1.6 });
        v.push(Bsdf::Dielectric { ior: 1.0 });
        v.push(Bsdf::Dielectric { ior: 1e-30 });
        v
    }

    fn bad_dirs() -> Vec<[f32; 3]> {
        let mut v = vec![
            [0.0, 0.0, 0.0],
            [0.0, 0.0, -0.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
            [0.6, 0.0, 0.8],
            [0.6, 0.0, -0.8],
            [0.0, 0.0, 1e-45],
            [0.0, 0.0, -1e-45],
            [1.0, 0.0, 1e-30],
            [3.0, 4.0, 12.0],
            [1e30, 1e30, 1e30],
            [f32::MAX, f32::MAX, f32::MAX],
        ];
        for x in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            v.push([x, 0.0, 1.0]);
            v.push([0.0, x, 1.0]);
            v.push([0.0, 0.0, x]);
            v.push([x; 3]);
        }
        v
    }

    #[test]
    fn bad_inputs_never_nan_never_panic() {
        let us = [
            0.0,
            0.5,
            ONE_MINUS_EPSILON,
            1.0,
            -0.5,
            2.0,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ];
        let dirs = bad_dirs();
        for b in all_bsdfs_with_bad_params() {
            let _ = b.flags();
            for &wo in &dirs {
                let rho = b.albedo(wo);
                assert!(
                    rho.iter().all(|x| x.is_finite() && *x >= 0.0),
                    "{b:?} {wo:?}"
                );
                let lp = b.lambda_prior(wo);
                assert!(lp.is_finite() && lp >= 0.0, "{b:?} {wo:?}");
                for &wi in &dirs {
                    let f = b.f(wo, wi);
                    assert!(
                        f.iter().all(|x| x.is_finite() && *x >= 0.0),
                        "{b:?} {wo:?} {wi:?}"
                    );
                    let p = b.pdf(wo, wi);
                    assert!(p.is_finite() && p >= 0.0);
                    // f_pdf is f and pdf in one call, to the bit (NaN-free above).
                    let (f2, p2) = b.f_pdf(wo, wi);
                    assert_eq!(f2.map(f32::to_bits), f.map(f32::to_bits), "{b:?}");
                    assert_eq!(p2.to_bits(), p.to_bits(), "{b:?}");
                    let fnorm = b.f_normalized(wo, wi);
                    assert!(fnorm.is_finite() && fnorm >= 0.0);
                }
                for &u0 in &us {
                    for &u1 in &[0.25, u0] {
                        for &ul in &[0.3, u0] {
                            if let Some(s) = b.sample_f(wo, [u0, u1], ul) {
                                assert!(
                                    !(u0.is_nan() || ul.is_nan() || u0.is_infinite()),
                                    "NaN/∞ u accepted"
                                );
                                assert!(is_finite3(s.wi) && is_finite3(s.f));
                                assert!(s.f.iter().all(|x| *x >= 0.0));
                                assert!(s.pdf > 0.0 && s.pdf.is_finite(), "{b:?} {wo:?} {s:?}");
                                let w = s.weight();
                                assert!(is_finite3(w), "{b:?} {wo:?} {s:?}");
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn bad_params_are_black_or_dropped() {
        let wo = [0.0, 0.6, 0.8];
        let wi = [0.3, -0.6, 0.74];
        // A NaN channel is 0; the rest stay.
        let b = Bsdf::Lambert {
            kd: [f32::NAN, 0.5, -1.0],
        };
        assert_eq!(b.albedo(wo), [0.0, 0.5, 0.0]);
        // NaN exponent drops the lobe, keeps the diffuse part.
        let b = Bsdf::Phong {
            kd: [0.2; 3],
            ks: [0.7; 3],
            n: f32::NAN,
        };
        assert_eq!(b.albedo(wo), [0.2; 3]);
        assert_eq!(b.flags(), BsdfFlags::DIFFUSE | BsdfFlags::REFLECTION);
        // All black: nothing.
        let b = Bsdf::Phong {
            kd: [-1.0; 3],
            ks: [f32::NAN; 3],
            n: 10.0,
        };
        assert_eq!(b.f(wo, wi), [0.0; 3]);
        assert!(b.sample_f(wo, [0.5, 0.5], 0.5).is_none());
        assert!(b.flags().is_empty());
        let b = Bsdf::Dielectric { ior: f32::NAN };
        assert!(b.sample_f(wo, [0.5, 0.5], 0.5).is_none());
        assert_eq!(b.albedo(wo), [0.0; 3]);
        // u is clamped: u = 1 behaves as 1 − ε.
        let b = Bsdf::Lambert { kd: [0.5; 3] };
        assert_eq!(
            b.sample_f(wo, [1.0, 1.0], 1.0),
            b.sample_f(
                wo,
                [ONE_MINUS_EPSILON, ONE_MINUS_EPSILON],
                ONE_MINUS_EPSILON
            )
        );
    }

    /// `docs/method.md` rule 11: a synthetic join path seen from the camera side (photon j at z,
    /// weight direction û) and from the light side uses the same f value.
    #[test]
    fn direction_convention_round_trip() {
        let floor = Bsdf::Phong {
            kd: [0.1; 3],
            ks: [0.7; 3],
            n: 90.0,
        };
        // Local frame at z: v towards the camera, y_j the photon's origin above the surface.
        let v = normalize([0.3, 0.1, 0.9]);
        let y = [-0.9, -0.2, 1.0];
        let u_j = normalize([-y[0], -y[1], -y[2]]); // unit(z − y), light-flow direction
        let f_photon = floor.f(v, [-u_j[0], -u_j[1], -u_j[2]]);
        // camera continuation: sample wi towards y, u_c = −wi = u_j
        let wi = normalize(y);
        let f_cont = floor.f(v, wi);
        assert_eq!(f_photon, f_cont);
        assert!(f_cont[0] > 0.0);
    }

    #[test]
    fn flags_and_delta() {
        assert!(Bsdf::Mirror.is_delta());
        assert!(Bsdf::Dielectric { ior: 1.5 }.is_delta());
        assert!(!Bsdf::Lambert { kd: [1.0; 3] }.is_delta());
        let f = Bsdf::Phong {
            kd: [0.1; 3],
            ks: [0.7; 3],
            n: 90.0,
        }
        .flags();
        assert!(f.contains(BsdfFlags::DIFFUSE | BsdfFlags::GLOSSY | BsdfFlags::REFLECTION));
        assert!(f.is_non_specular() && !f.is_specular());
        assert!(Bsdf::Mirror.flags().is_specular());
        assert_eq!(Bsdf::Lambert { kd: [0.0; 3] }.flags(), BsdfFlags::EMPTY);
    }
}
