//! The weight solver: variance-optimal MIS weights between BDD = M and BDD = M+1
//! (`docs/method.md` §3.7–§5.3 in the ρ-free q-form of `docs/method.md` rule 9 and the weight pseudo-code).
//!
//! Everything here is a pure function of numbers the transport code gathers from the frozen
//! map; nothing samples, allocates or reads global state, so a weight is a deterministic
//! function of the join path (`docs/method.md` §4). Sums accumulate in `f64`.
//!
//! Notation (rule 9, with η for the photon density of rule 16):
//!
//! ```text
//! f(u)  = lum f(z,u;v)                  the BSDF at z_M for light arriving along u
//! q(u)  = marginal pdf of the camera's continuation at z_M (no roulette on camera paths)
//! h(u)  = f(u)·|u·n_s(z)|/q(u)          the throughput factor of the continuation
//! D′(u) = κ f(u) + h(u)·(λ(y,u) + η(y,u))
//! 𝔅     = ν Σ_k e′_k f_k/D′_k,   𝔄′ = ν Σ_k e′_k κ f_k²/D′_k      (k: weighted frozen photons at z)
//! unconstrained   Ĝ = 𝔄′/(1 − 𝔅)                                  (guard: 𝔅 ≤ 1 − ε)
//! box             Ĝ = the unique root of Ĝ = ν Σ_k e′_k f_k min(1, (κ f_k + Ĝ)/D′_k)
//! w1(z,v,y) = (κ f(u) + Ĝ)/D′(u),  u = unit(z − y)  (box: min(1, ·) — part of the KKT solution)
//! ```
//!
//! * Zero-pdf rule (rule 9): where `f = 0` or `q = 0` the camera cannot produce the path, so
//!   w1 = 0 (strategy M owns it alone); [`denominator`] returns ∞ there and every formula
//!   gives 0 without a 0/0.
//! * The box root (rule 8): `F(Ĝ)` is concave, non-decreasing, `F(0) ≥ 0` and bounded by
//!   `F_max = ν Σ e′ f`, so `F(Ĝ) − Ĝ` has exactly one root on `[0, F_max]` **even when the
//!   noisy 𝔅̂ ≥ 1**. [`WeightContext::optimal_box`] finds it exactly by walking the sorted
//!   breakpoints `b_k = D′_k − κ f_k` (caller-lent scratch, `Err` when short);
//!   [`box_root_bisection`] is its scalar reference. No `1/(1 − 𝔅)` appears, and no plain
//!   fixed-point iteration (it needs O(1/(1 − 𝔅)) steps).
//! * The unconstrained form divides by `1 − 𝔅`, which the exact integrals keep in (0, 1] but
//!   photon sums can push to ≤ 0; with `𝔅 > 1 − ε` ([`B_GUARD`]) the context uses `1 − 𝔅 := ε`,
//!   so weights stay finite. The exact unconstrained optimum may exceed 1 towards dim
//!   directions (w0 < 0 is optimal there under exact inputs, `docs/method.md` §5.1), but with
//!   estimated inputs a negative w0 turns a photon into negative radiance and fireflies
//!   (§5.3), so [`Strategy::Optimal`] clips at 1: every strategy keeps `0 ≤ w1 ≤ 1`, hence
//!   `w0 ≥ 0` and a non-negative image. Clipping is deterministic, so it keeps
//!   `w0 + w1 = 1` and the mixture unbiased; it only gives up optimality where it binds
//!   (the box form, which is the optimum under the bound, gives up less).
//! * Baselines: "balance" `κf/(κf + hλ)` — the N_S → 0 limit (η = 0, Ĝ = 0) — and a constant.

use crate::error::CapacityError;

/// The numerical floor of `1 − 𝔅` in the unconstrained form: the exact `1 − 𝔅` lies in
/// (0, 1] but is `O(1/N_S)` for a fully lit lobe (`docs/method.md` §5.2), about 2·10⁻⁸ at
/// N_S = 10⁹, and `f64` sums resolve it to ~10⁻¹⁵.
pub const B_GUARD: f64 = 1e-12;

/// How the BDD = M and BDD = M+1 estimators are mixed.
///
/// # Examples
/// ```
/// use bdpm_core::mis::{Strategy, WeightContext};
/// let c = WeightContext::constant(0.25);
/// assert_eq!(c.strategy, Strategy::Constant(0.25));
/// assert_eq!(c.weight(1.0, 1.0, 1.0, 0.0, 0.0), 0.25);
/// assert_eq!(c.weight(0.0, 1.0, 1.0, 0.0, 0.0), 0.0); // zero-pdf rule
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Strategy {
    /// A fixed BDD (no mixing; w1 ≡ 0 at the given M).
    Fixed,
    /// The unconstrained optimum `min(1, (κf + Ĝ)/D′)`, `Ĝ = 𝔄′/(1 − 𝔅)` with the
    /// `1 − 𝔅 ≥ ε` guard, clipped at 1 (`docs/method.md` §5.3: "bound w1 ≤ 1 (clamp or box
    /// solution)") so that w0 = 1 − w1 never goes negative.
    Optimal,
    /// The box-constrained optimum `min(1, (κf + Ĝ_c)/D′)` (`docs/method.md` §5.3).
    OptimalBox,
    /// `κf/(κf + hλ)`: the N_S → 0 limit of the optimum.
    Balance,
    /// `w1 = C` wherever the camera can sample the direction (zero-pdf rule and Rule S still
    /// give 0).
    Constant(f32),
    /// The correlation-aware balance heuristic of Grittmann, Georgiev and Slusallek (EG 2021)
    /// between the two merges (at z_M and at z_{M+1}), without a frozen map
    /// ([`WeightContext::camis`]).
    Camis,
}

impl Strategy {
    /// True for the strategies whose context is a frozen-map ball sum (optimal, box).
    pub fn uses_frozen_map(&self) -> bool {
        matches!(self, Self::Optimal | Self::OptimalBox)
    }
}

/// A weighted frozen photon k in the ball around z_M: its `f_k`, `D′_k` and energy `e′_k`.
///
/// # Examples
/// ```
/// use bdpm_core::mis::{BallTerm, denominator};
/// // A Lambertian z (f = a/π, cosine sampling q = cos/π) and a y with λ = 0.1, η = 2.
/// let f = 0.5 / core::f64::consts::PI;
/// let t = BallTerm { f, d: denominator(1.0, f, 0.6, 0.6 / core::f64::consts::PI, 0.1, 2.0), e: 1.0, p: 0.0 };
/// assert!((t.d - (f + 0.5 * 2.1)).abs() < 1e-12);
/// // The zero-pdf rule: a direction the camera cannot sample has D′ = ∞ (weight 0).
/// assert!(denominator(1.0, f, 0.6, 0.0, 0.1, 2.0).is_infinite());
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BallTerm {
    /// `f_k = lum f(z, u_k; v)`.
    pub f: f64,
    /// `D′_k` ([`denominator`]); `+∞` for a direction the camera cannot sample.
    pub d: f64,
    /// `e′_k = lum(e_k)/ē′₀` (1 for luminance-analog photons).
    pub e: f64,
    /// The term's **lit-lobe excess** `p_k = l_k − b_k ≥ 0` in positive form
    /// ([`lit_excess`]; 0 when unknown, e.g. no frozen photons at y_k). `b_k = e′f/D′` is
    /// the term's share of 𝔅/ν and `l_k = e′q/(η|cos|)` its share of the lit part of the
    /// sampling lobe (`ν Σ l_k` estimates `∫_lit q`), so `ν Σ p_k` estimates the positive form
    /// of `1 − 𝔅` of a fully lit lobe without a subtraction ([`LobeNormalisation`]).
    pub p: f64,
}

/// `p = l − b = e′ (f/D′)(κq + |cos| λ)/(η |cos|)` — the lit-lobe excess of a term
/// ([`BallTerm::p`]), exactly `e′q/(η|cos|) − e′f/D′` with `D′ = f(κq + |cos|(λ + η))/q`, but
/// formed as a product of positive factors. 0 when `η`, `|cos|` or `D′` make it undefined.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn lit_excess(
    kappa: f64,
    f: f64,
    d: f64,
    cos: f64,
    q: f64,
    lambda: f64,
    eta: f64,
    e: f64,
) -> f64 {
    let c = cos.abs();
    let lam = if lambda.is_finite() && lambda > 0.0 {
        lambda
    } else {
        0.0
    };
    if !(eta > 0.0 && eta.is_finite() && c > 0.0 && d.is_finite() && d > 0.0 && q > 0.0) {
        return 0.0;
    }
    let p = e * (f / d) * (kappa * q + c * lam) / (eta * c);
    if p.is_finite() && p > 0.0 { p } else { 0.0 }
}

/// The self-normalisation of the ball sums at z_M (`docs/method.md` §5.3, "estimate 1 − 𝔅 with its
/// positive form"; see `docs/validation.md`, "Conditioning of the weights").
///
/// At high photon density the whole sampling lobe is lit, the exact `1 − 𝔅` is `O(1/N_S)`
/// and `𝔅̂ = ν Σ b_k` carries the Poisson noise of the number of frozen photons in the ball
/// (relative `1/√K`): the root of the box problem (slope `1 − β ≈ 1 − 𝔅`) and `1/(1 − 𝔅̂)`
/// amplify that noise by `1/(1 − 𝔅)` — 50× on the three-zone sphere at n̄ = 200. The same
/// photons also estimate the lit part of the lobe, `L̂ = ν Σ (b_k + p_k) ≈ ∫_lit q` (≤ 1:
/// `q` is a pdf), with the same count noise. Scaling ν by `(1 − δ̂)/L̂` makes the ball's lit
/// lobe integrate to `1 − δ̂` exactly, so the count noise cancels in the ratio, and
/// `1 − 𝔅̂ = δ̂ + ν_eff Σ p_k` is a sum of positive terms. `δ̂ = max(0, 1 − L̂ − 2σ_L)` is the
/// unlit (or unsampleable) part of the lobe, believed only where `L̂` falls short of 1 by
/// more than two standard deviations `σ_L = ν √(Σ (b_k + p_k)²)`: a lobe that is partly
/// dark keeps `1 − 𝔅 ≥ δ`, which is well-conditioned without the rescaling. A dark part
/// below `2σ_L` (an emitter's black face seen from z_M: 2.5 % of the lobe on the
/// two-albedo sphere, against `2σ_L ≈ 10 %` at 400 photons) is invisible to that test, so
/// the caller may pass a deterministic estimate `δ_geo` of the part no photon can come from
/// (`transport::mixed::dark_lobe_count`); then `δ̂ = max(δ_geo, 1 − L̂ − 2σ_L)`.
///
/// The rescaling is a ratio estimator, biased by up to `2σ_L` where a lobe is partly dark,
/// so it is used only where it is needed: where the raw `1 − 𝔅̂` is below four standard
/// deviations `4ν√(Σ b_k²)` of `𝔅̂` (the regime where the raw form breaks down). Elsewhere
/// the raw sums are kept (`lit = 0` marks that).
///
/// The weights stay deterministic functions of the frozen map and the join path, so the
/// image stays unbiased whatever this estimates; only how close to optimal they are changes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LobeNormalisation {
    /// `ν_eff = ν (1 − δ̂)/L̂` (ν itself when `L̂` is 0 or not finite).
    pub nu: f64,
    /// `δ̂`, the unlit part of the lobe believed.
    pub unlit: f64,
    /// `L̂`, the lit part of the lobe estimated with the raw ν; 0 when the raw sums are kept.
    pub lit: f64,
}

impl LobeNormalisation {
    /// No rescaling: the raw sums at `nu`.
    pub fn raw(nu: f64) -> Self {
        Self {
            nu,
            unlit: 0.0,
            lit: 0.0,
        }
    }

    /// `Some(δ̂)` when the rescaling applies, `None` for the raw sums.
    pub fn applied(&self) -> Option<f64> {
        (self.lit > 0.0).then_some(self.unlit)
    }

    /// The normalisation of `terms` at raw `nu`, with `known_unlit` (in `[0, 1]`; 0 when
    /// unknown) the part of the lobe known to be dark by other means.
    pub fn of(terms: &[BallTerm], nu: f64, known_unlit: f64) -> Self {
        let (mut l, mut l2, mut b, mut b2) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for t in terms {
            if t.d.is_finite() && t.d > 0.0 && t.f > 0.0 && t.e > 0.0 {
                let bk = t.e * t.f / t.d;
                let lk = bk + t.p;
                if lk.is_finite() {
                    l += lk;
                    l2 += lk * lk;
                    b += bk;
                    b2 += bk * bk;
                }
            }
        }
        let (lit, sigma) = (nu * l, nu * crate::simd::sqrt64(l2));
        // Nothing to normalise by, or well-conditioned already (the raw 1 − 𝔅̂ exceeds four
        // standard deviations of 𝔅̂): the raw sums are unbiased, keep them.
        let conditioned = 1.0 - nu * b > 4.0 * nu * crate::simd::sqrt64(b2);
        if !(lit > 0.0 && lit.is_finite() && sigma.is_finite()) || conditioned {
            return Self::raw(nu);
        }
        let known = if known_unlit.is_finite() {
            known_unlit.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let unlit = (1.0 - lit - 2.0 * sigma).clamp(0.0, 1.0).max(known);
        if unlit >= 1.0 {
            return Self::raw(nu);
        }
        Self {
            nu: nu * (1.0 - unlit) / lit,
            unlit,
            lit,
        }
    }
}

/// `D′ = κ f + h (λ + η)` with `h = f |cos|/q`; `+∞` when `f ≤ 0`, `q ≤ 0` or any input is
/// not finite (zero-pdf rule, `docs/method.md` rule 9).
#[inline]
pub fn denominator(kappa: f64, f: f64, cos: f64, q: f64, lambda: f64, eta: f64) -> f64 {
    if !(f > 0.0 && q > 0.0 && f.is_finite() && q.is_finite() && cos.is_finite()) {
        return f64::INFINITY;
    }
    let h = f * cos.abs() / q;
    let lam = if lambda.is_finite() && lambda > 0.0 {
        lambda
    } else {
        0.0
    };
    let eta = if eta.is_finite() && eta > 0.0 {
        eta
    } else {
        0.0
    };
    let d = kappa * f + h * (lam + eta);
    if d > 0.0 && d.is_finite() {
        d
    } else {
        f64::INFINITY
    }
}

/// `(η, λ)` from the raw frozen-map sums at (y, u) (`docs/method.md` (weight pseudo-code),
/// `radiance_at`, Option A): `η = ν s1`, `λ = s2/s1`; with no photons (`s1 = 0`) `η = 0` and
/// `λ = λ_prior`.
#[inline]
pub fn eta_lambda(nu: f64, s1: f64, s2: f64, lambda_prior: f64) -> (f64, f64) {
    let clean = |x: f64| if x.is_finite() && x > 0.0 { x } else { 0.0 };
    if s1 > 0.0 && s1.is_finite() {
        (clean(nu * s1), clean(s2 / s1))
    } else {
        (0.0, clean(lambda_prior))
    }
}

/// The per-(z_M, v) part of the weights: `Ĝ` and the strategy.
///
/// # Examples
/// ```
/// use bdpm_core::mis::{BallTerm, WeightContext};
/// let terms = [BallTerm { f: 1.0, d: 3.0, e: 1.0, p: 0.0 }; 10];
/// let mut scratch = [BallTerm::default(); 10];
/// let un = WeightContext::optimal(&terms, 0.1, 1.0);
/// let bx = WeightContext::optimal_box(&terms, 0.1, 1.0, &mut scratch).unwrap();
/// // Towards a dim direction the unconstrained (κf + Ĝ)/D′ exceeds 1: it is clipped, and the
/// // box weight saturates there too.
/// assert!((1.0 + un.g) / 1.0 > 1.0);
/// let (w_un, w_box) = (un.weight(1.0, 1.0, 1.0, 0.0, 0.0), bx.weight(1.0, 1.0, 1.0, 0.0, 0.0));
/// assert!(w_un == 1.0 && w_box == 1.0);
/// assert_eq!(WeightContext::balance(1.0).weight(1.0, 1.0, 1.0, 1.0, 5.0), 0.5);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WeightContext {
    /// The strategy.
    pub strategy: Strategy,
    /// `Ĝ` (0 for the baselines).
    pub g: f64,
    /// `κ` (1 for luminance-analog photons).
    pub kappa: f64,
    /// `𝔅` of the unconstrained form (informational; 0 for the others).
    pub b: f64,
    /// The survival probability `p` of the camera continuation at this z_M (1: always
    /// traced; 0: never, and w1 ≡ 0 — fixed BDD M at this z_M). The weights are the optimum for a continuation traced with probability `p`
    /// and divided by it (`docs/method.md` §3.9: the camera pdf becomes `p·q`, so
    /// `D′ = κf + h(λ + η)/p`); [`WeightContext::with_roulette`] chooses it.
    pub survival: f64,
    /// [`Strategy::Camis`]: the camera prefix's acceptance product up to z_M,
    /// `Π_m min(1, A_c p_m)` (`p_m` the area pdf of z_m, `A_c` the acceptance area); 1 for
    /// the others.
    pub prefix_acceptance: f64,
    /// [`Strategy::Camis`]: the acceptance area `A_c = π (d₁ tan 1°)²` (`d₁` the primary
    /// distance); 0 for the others.
    pub acceptance_area: f64,
    /// [`Strategy::Camis`]: `1/N`, the floor of a correlation ratio (N light paths), and
    /// whether z_M is the primary vertex (its merges are not correlated) as its sign: negative
    /// for a primary z_M. 0 for the others.
    pub correlation_floor: f64,
}

impl WeightContext {
    /// The unconstrained optimum over `terms` with `ν`: `Ĝ = 𝔄′/max(1 − 𝔅, B_GUARD)` (the raw
    /// sums; [`Self::optimal_normalised`] is what the renderer uses on photon estimates).
    pub fn optimal(terms: &[BallTerm], nu: f64, kappa: f64) -> Self {
        Self::unconstrained(terms, LobeNormalisation::raw(nu), kappa)
    }

    /// The unconstrained optimum over self-normalised ball sums ([`LobeNormalisation`]):
    /// `Ĝ = 𝔄′/(1 − 𝔅̂)` with `𝔄′, 𝔅̂` at `ν_eff` and `1 − 𝔅̂ = δ̂ + ν_eff Σ p_k` (positive form)
    /// where the normalisation applies, the raw form elsewhere; floored at [`B_GUARD`].
    /// `known_unlit` as in [`LobeNormalisation::of`].
    pub fn optimal_normalised(terms: &[BallTerm], nu: f64, kappa: f64, known_unlit: f64) -> Self {
        Self::unconstrained(terms, LobeNormalisation::of(terms, nu, known_unlit), kappa)
    }

    fn unconstrained(terms: &[BallTerm], norm: LobeNormalisation, kappa: f64) -> Self {
        let (mut b, mut a, mut p) = (0.0f64, 0.0f64, 0.0f64);
        for t in terms {
            if t.d.is_finite() && t.d > 0.0 {
                b += t.e * t.f / t.d;
                a += t.e * kappa * t.f * t.f / t.d;
                p += t.p;
            }
        }
        let (b, a) = (norm.nu * b, norm.nu * a);
        let one_minus_b = match norm.applied() {
            Some(unlit) => unlit + norm.nu * p,
            None => 1.0 - b,
        };
        let g = a / one_minus_b.max(B_GUARD);
        let g = if g.is_finite() && g > 0.0 { g } else { 0.0 };
        Self {
            strategy: Strategy::Optimal,
            g,
            kappa,
            b,
            survival: 1.0,
            prefix_acceptance: 1.0,
            acceptance_area: 0.0,
            correlation_floor: 0.0,
        }
    }

    /// The box-constrained optimum over self-normalised ball sums ([`LobeNormalisation`]),
    /// with the root's slope `1 − β` in positive form; sorts `terms` in place.
    /// `known_unlit` as in [`LobeNormalisation::of`].
    pub fn optimal_box_normalised_in_place(
        terms: &mut [BallTerm],
        nu: f64,
        kappa: f64,
        known_unlit: f64,
    ) -> Self {
        let norm = LobeNormalisation::of(terms, nu, known_unlit);
        let (g, _) = box_root_core(terms, norm.nu, kappa, norm.applied());
        Self {
            strategy: Strategy::OptimalBox,
            g,
            kappa,
            b: 0.0,
            survival: 1.0,
            prefix_acceptance: 1.0,
            acceptance_area: 0.0,
            correlation_floor: 0.0,
        }
    }

    /// The box-constrained optimum by the sorted-breakpoint walk of `docs/method.md` rule 8
    /// (exact up to rounding). `scratch` must hold `terms.len()` entries; it is overwritten.
    ///
    /// # Errors
    /// `CapacityError { needed: terms.len(), available: scratch.len() }`.
    pub fn optimal_box(
        terms: &[BallTerm],
        nu: f64,
        kappa: f64,
        scratch: &mut [BallTerm],
    ) -> Result<Self, CapacityError> {
        let g = box_root_breakpoints(terms, nu, kappa, scratch)?;
        Ok(Self {
            strategy: Strategy::OptimalBox,
            g,
            kappa,
            b: 0.0,
            survival: 1.0,
            prefix_acceptance: 1.0,
            acceptance_area: 0.0,
            correlation_floor: 0.0,
        })
    }

    /// [`Self::optimal_box`] sorting `terms` in place (no scratch).
    pub fn optimal_box_in_place(terms: &mut [BallTerm], nu: f64, kappa: f64) -> Self {
        let (g, _) = box_root_core(terms, nu, kappa, None);
        Self {
            strategy: Strategy::OptimalBox,
            g,
            kappa,
            b: 0.0,
            survival: 1.0,
            prefix_acceptance: 1.0,
            acceptance_area: 0.0,
            correlation_floor: 0.0,
        }
    }

    /// The efficiency-aware continuation roulette (`docs/method.md` §3.9, in the spirit of
    /// efficiency-aware MIS): the optimal or box context for each candidate survival
    /// probability `p ∈ {1, 1/2, 1/4, …, floor}` and `p = 0` (w1 ≡ 0 here: fixed BDD M,
    /// which costs no continuation and no weights), keeping the one that minimises
    /// `J(p) + λ·p`: the variance left at z_M plus the continuation's cost priced at the
    /// exchange rate `λ` ([`RouletteModel::lambda`]). Minimising `Σ_z J_z + λ Σ_z p_z`
    /// vertex by vertex is how the whole image's cost × variance is minimised when `λ` is
    /// the image's variance per unit of cost (a Lagrange multiplier).
    ///
    /// `J(p) = ν Σ_k e′_k f_k [(1 − w_k)² κ f_k + w_k² (D′_k(p) − κ f_k)] − G²`, with
    /// `D′_k(p) = κ f_k + h_k(λ_k + η_k)/p` (the camera pdf is `p·q`, `docs/method.md` §3.9),
    /// `G = ν Σ_k e′_k f_k w_k`, is the weight-dependent part of the variance at z_M given
    /// the camera path (§3.5 with `I = L`: the photon noise of the w0 branch, the photon and
    /// sampling noise of the w1 branch inflated by `1/p`, minus the square of the w1 branch's
    /// mean), estimated from the ball terms with the weights optimal for that `p`; `J` of
    /// `w ≡ 0` is fixed BDD M's photon noise ([`fixed_noise`]). The box solution minimises
    /// `J` where it is convex (`𝔅 < 1`), so there `J(p) ≤ J_0` at every `p`. `terms` are
    /// the p = 1 terms of [`crate::transport::Mixing::context_at`]; they are rescaled and
    /// reordered in place. `strategy` is [`Strategy::Optimal`] or [`Strategy::OptimalBox`]
    /// (others return their plain context).
    pub fn with_roulette(
        strategy: Strategy,
        terms: &mut [BallTerm],
        nu: f64,
        kappa: f64,
        known_unlit: f64,
        model: RouletteModel,
    ) -> Self {
        let solve = |terms: &mut [BallTerm]| match strategy {
            Strategy::Optimal => Self::optimal_normalised(terms, nu, kappa, known_unlit),
            _ => Self::optimal_box_normalised_in_place(terms, nu, kappa, known_unlit),
        };
        if !strategy.uses_frozen_map() {
            return solve(terms);
        }
        // Work on the usable terms only: the solvers compact them to the front of the slice
        // and leave stale copies behind, which every later sum would count again.
        let usable = compact_usable(terms);
        let terms = &mut terms[..usable];
        let floor = if model.floor.is_finite() {
            model.floor.clamp(MIN_SURVIVAL, 1.0)
        } else {
            1.0
        };
        let lambda = if model.lambda.is_finite() {
            model.lambda.max(0.0)
        } else {
            0.0
        };
        // The normalisation of the p = 1 terms holds for every p: the rescaling below keeps
        // each term's b + p (its share of the lit lobe).
        let norm = LobeNormalisation::of(terms, nu, known_unlit);
        // p = 0: no continuation and w1 ≡ 0 here — fixed BDD M at this z_M, at its cost.
        let fixed = roulette_objective(terms, norm.nu, kappa, 0.0, Strategy::Fixed);
        let (mut best_p, mut best_e) = (0.0f64, fixed.max(0.0));
        let mut current = 1.0f64;
        let mut p = 1.0f64;
        loop {
            rescale_survival(terms, kappa, current, p);
            current = p;
            let ctx = solve(terms);
            let j = roulette_objective(terms, norm.nu, kappa, ctx.g, strategy);
            let e = j.max(0.0) + lambda * p;
            if e < best_e {
                (best_p, best_e) = (p, e);
            }
            if p <= floor {
                break;
            }
            p = (p * 0.5).max(floor);
        }
        if best_p == 0.0 {
            return Self {
                strategy,
                g: 0.0,
                kappa,
                b: 0.0,
                survival: 0.0,
                prefix_acceptance: 1.0,
                acceptance_area: 0.0,
                correlation_floor: 0.0,
            };
        }
        rescale_survival(terms, kappa, current, best_p);
        let mut ctx = solve(terms);
        ctx.survival = best_p;
        ctx
    }

    /// The correlation-aware balance heuristic (CAMIS: Grittmann, Georgiev, Slusallek,
    /// *Correlation-Aware Multiple Importance Sampling for Bidirectional Rendering
    /// Algorithms*, EG 2021) adapted to the two merges of the mixture: the merge at z_M
    /// (density `N·S·p_L(y → z_M)`) and the merge at z_{M+1} after the camera sampled it
    /// (`p_C(z_M → y)·N·S`), each merge count scaled by its correlation ratio
    /// `R_i = c_i/(c_i + ℓ_i − c_i ℓ_i)`, floored at `1/N`: `c_i` the camera prefix's
    /// acceptance product up to the merge vertex, `ℓ_i` the light suffix's. Here
    ///
    /// * `ℓ_i = 1` for both merges: the light subpath beyond the third vertex y is not an
    ///   argument of the weight (the photon side does not know it), so it is taken as fully
    ///   dense — then `R_i = max(c_i, 1/N)`;
    /// * a primary z_M has `R_M = 1` (primary merges are not correlated, as in CAMIS);
    /// * the light path's scattering pdf at y towards z_M is that of a cosine lobe
    ///   (`|cos_y|/π`; exact for Lambertian y; the incoming direction at y is unknown to the
    ///   camera side);
    /// * the acceptance area is CAMIS's `π (d₁ tan 1°)²` with `d₁` the primary distance.
    ///
    /// `prefix` is `c_M`, `area` is `A_c`, `light_paths` is N. See [`Self::camis_weight`].
    pub fn camis(prefix: f64, primary: bool, area: f64, light_paths: u64) -> Self {
        let floor = 1.0 / (light_paths.max(1) as f64);
        Self {
            strategy: Strategy::Camis,
            g: 0.0,
            kappa: 1.0,
            b: 0.0,
            survival: 1.0,
            prefix_acceptance: if prefix.is_finite() {
                prefix.clamp(0.0, 1.0)
            } else {
                1.0
            },
            acceptance_area: if area.is_finite() { area.max(0.0) } else { 0.0 },
            correlation_floor: if primary { -floor } else { floor },
        }
    }

    /// w1 of [`Self::camis`] for a direction with camera pdf `q` (solid angle) and `|cos|`
    /// at z_M, seen from y with `|cos_y|` at distance² `dist2`:
    /// `w1 = a/(a + |cos_z|)`, `a = π q R_{M+1}/R_M` (the two merge densities' ratio
    /// `p_C R_{M+1} / (p_L R_M)` with `p_C = q |cos_y|/d²`, `p_L = (|cos_y|/π) |cos_z|/d²`).
    /// 0 for zero-pdf directions and for the other strategies.
    pub fn camis_weight(&self, cos_z: f64, q: f64, cos_y: f64, dist2: f64) -> f64 {
        if self.strategy != Strategy::Camis
            || !(q > 0.0 && q.is_finite() && dist2 > 0.0 && dist2.is_finite())
        {
            return 0.0;
        }
        let floor = self.correlation_floor.abs();
        let accept_y = (self.acceptance_area * q * cos_y.abs() / dist2).min(1.0);
        let accept_y = if accept_y.is_finite() { accept_y } else { 1.0 };
        let r_next = (self.prefix_acceptance * accept_y).max(floor);
        let r_here = if self.correlation_floor < 0.0 {
            1.0
        } else {
            self.prefix_acceptance.max(floor)
        };
        let a = core::f64::consts::PI * q * r_next / r_here;
        let w = ratio(a, a + cos_z.abs());
        invariant!((0.0..=1.0).contains(&w), "camis weight outside [0, 1]");
        w.min(1.0)
    }

    /// The balance baseline `κf/(κf + hλ)`.
    pub fn balance(kappa: f64) -> Self {
        Self {
            strategy: Strategy::Balance,
            g: 0.0,
            kappa,
            b: 0.0,
            survival: 1.0,
            prefix_acceptance: 1.0,
            acceptance_area: 0.0,
            correlation_floor: 0.0,
        }
    }

    /// A constant `w1 = c` (and the fixed strategy, `c = 0`).
    pub fn constant(c: f32) -> Self {
        Self {
            strategy: Strategy::Constant(c),
            g: 0.0,
            kappa: 1.0,
            b: 0.0,
            survival: 1.0,
            prefix_acceptance: 1.0,
            acceptance_area: 0.0,
            correlation_floor: 0.0,
        }
    }

    /// `w1` for a direction with `f`, `|cos|`, `q` at z and `(λ, η)` at y. Zero-pdf directions
    /// give 0; the optimal, box and balance strategies stay in `[0, 1]`; a constant is
    /// returned as given (the host bounds it to `[0, 1]`).
    #[inline]
    pub fn weight(&self, f: f64, cos: f64, q: f64, lambda: f64, eta: f64) -> f64 {
        if self.survival.is_nan() || self.survival <= 0.0 {
            // The roulette chose fixed BDD M at this z_M: the continuation is never traced.
            return 0.0;
        }
        match self.strategy {
            Strategy::Fixed => 0.0,
            Strategy::Constant(c) => {
                if f > 0.0 && q > 0.0 && f.is_finite() && q.is_finite() {
                    f64::from(c)
                } else {
                    0.0
                }
            }
            // Needs the third vertex's geometry: `camis_weight`.
            Strategy::Camis => 0.0,
            Strategy::Balance => {
                let d = denominator(self.kappa, f, cos, q, lambda, 0.0);
                ratio(self.kappa * f, d)
            }
            Strategy::Optimal => {
                let d = denominator(self.kappa, f, cos, q * self.survival, lambda, eta);
                let w = ratio(self.kappa * f + self.g, d).min(1.0);
                invariant!((0.0..=1.0).contains(&w), "clipped weight outside [0, 1]");
                w
            }
            Strategy::OptimalBox => {
                let d = denominator(self.kappa, f, cos, q * self.survival, lambda, eta);
                let w = ratio(self.kappa * f + self.g, d).min(1.0);
                invariant!((0.0..=1.0).contains(&w), "box weight outside [0, 1]");
                w
            }
        }
    }
}

/// The smallest survival probability [`WeightContext::with_roulette`] uses (its factor
/// `1/p` is at most 1024).
pub const MIN_SURVIVAL: f64 = 1.0 / 1024.0;

/// The cost model of [`WeightContext::with_roulette`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RouletteModel {
    /// The smallest positive survival probability (clamped to `[MIN_SURVIVAL, 1]`).
    pub floor: f64,
    /// The exchange rate: a continuation traced with probability `p` costs `lambda·p` in
    /// units of the variance `J` (≤ 0 or not finite: the continuation is free, `p = 1`
    /// wherever it lowers `J`).
    pub lambda: f64,
}

/// `J_0 = ν_eff Σ e′ κ f²`: the photon noise of fixed BDD M at z_M estimated from the ball
/// terms (with the self-normalisation of [`LobeNormalisation`]).
pub fn fixed_noise(terms: &[BallTerm], nu: f64, kappa: f64, known_unlit: f64) -> f64 {
    let norm = LobeNormalisation::of(terms, nu, known_unlit);
    let j = roulette_objective(terms, norm.nu, kappa, 0.0, Strategy::Fixed);
    if j.is_finite() { j.max(0.0) } else { 0.0 }
}

/// Rescales the terms' continuation part from survival `from` to `to`: `D′ − κf` scales by
/// `from/to`, and the lit excess `p` takes up the change of `b = e′f/D′`, so `b + p` stays.
fn rescale_survival(terms: &mut [BallTerm], kappa: f64, from: f64, to: f64) {
    if from == to || to.is_nan() || to <= 0.0 {
        return;
    }
    let s = from / to;
    for t in terms.iter_mut() {
        if !(t.d.is_finite() && t.d > 0.0 && t.f > 0.0 && t.e > 0.0) {
            continue;
        }
        let kf = kappa * t.f;
        let d = kf + (t.d - kf) * s;
        if !(d.is_finite() && d > 0.0) {
            continue;
        }
        let p = t.p + t.e * t.f * (1.0 / t.d - 1.0 / d);
        t.d = d;
        t.p = if p.is_finite() { p.max(0.0) } else { 0.0 };
    }
}

/// `J(p)` of [`WeightContext::with_roulette`] for the context `g` over `terms` at survival `p`.
fn roulette_objective(terms: &[BallTerm], nu: f64, kappa: f64, g: f64, strategy: Strategy) -> f64 {
    let (mut j, mut big_g) = (0.0f64, 0.0f64);
    for t in terms {
        if !(t.d.is_finite() && t.d > 0.0 && t.f > 0.0 && t.e > 0.0) {
            continue;
        }
        let kf = kappa * t.f;
        let w = ((kf + g) / t.d).min(1.0);
        let w = if strategy == Strategy::Optimal || strategy == Strategy::OptimalBox {
            w.max(0.0)
        } else {
            0.0
        };
        let ef = t.e * t.f;
        // `t.d − κf = h(λ + η)/p` already carries the survival's 1/p (the terms were
        // rescaled to `p`): the w1 branch's noise has one factor 1/p, as its pdf has one p.
        j += ef * ((1.0 - w) * (1.0 - w) * kf + w * w * (t.d - kf));
        big_g += ef * w;
    }
    let (j, big_g) = (nu * j, nu * big_g);
    let v = j - big_g * big_g;
    if v.is_finite() { v } else { f64::INFINITY }
}

/// `num/d` for `d ∈ (0, ∞]`, 0 for `d = ∞` or a non-finite result.
#[inline]
fn ratio(num: f64, d: f64) -> f64 {
    if d.is_nan() || d <= 0.0 || d.is_infinite() {
        return 0.0;
    }
    let w = num / d;
    let w = if w.is_finite() { w.max(0.0) } else { 0.0 };
    invariant!(w.is_finite() && w >= 0.0, "weight negative or not finite");
    w
}

/// `F(g) = ν Σ e′ f min(1, (κ f + g)/D′)` of the box problem.
#[inline]
pub fn box_map(terms: &[BallTerm], nu: f64, kappa: f64, g: f64) -> f64 {
    let mut s = 0.0f64;
    for t in terms {
        if t.d.is_finite() && t.d > 0.0 {
            s += t.e * t.f * ((kappa * t.f + g) / t.d).min(1.0);
        }
    }
    nu * s
}

/// The box root by bisection on `[0, F_max]` (the scalar reference of the breakpoint walk):
/// 200 halvings or until the bracket stops shrinking.
pub fn box_root_bisection(terms: &[BallTerm], nu: f64, kappa: f64) -> f64 {
    let mut hi = 0.0f64;
    for t in terms {
        if t.d.is_finite() && t.d > 0.0 {
            hi += t.e * t.f;
        }
    }
    hi *= nu;
    if !(hi > 0.0 && hi.is_finite()) {
        return 0.0;
    }
    let mut lo = 0.0f64;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if box_map(terms, nu, kappa, mid) > mid {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The box root by the sorted breakpoints (`docs/method.md` rule 8, step 4).
///
/// On `[b_(i), b_(i+1))` with `b_k = D′_k − κ f_k`, the terms with `b_k ≤ g` are saturated
/// (`min = 1`), so `F(g) = α_i + β_i g` with `α_i = ν[Σ_sat e′f + Σ_unsat e′ f κ f/D′]`,
/// `β_i = ν Σ_unsat e′ f/D′`; the root is in the first interval where `F(b_(i+1)) ≤ b_(i+1)`,
/// at `g = α_i/(1 − β_i)` clipped into the interval. That interval is found by bisection over
/// the sorted breakpoints with `F` evaluated directly (O(m log m) in all), and α_i, β_i are
/// summed directly for it: no running sums, whose subtractions lose all precision when one
/// term dominates.
///
/// # Errors
/// `CapacityError` when `scratch` is shorter than `terms`.
pub fn box_root_breakpoints(
    terms: &[BallTerm],
    nu: f64,
    kappa: f64,
    scratch: &mut [BallTerm],
) -> Result<f64, CapacityError> {
    let Some(s) = scratch.get_mut(..terms.len()) else {
        return Err(CapacityError {
            needed: terms.len(),
            available: scratch.len(),
        });
    };
    s.copy_from_slice(terms);
    Ok(box_root_in_place(s, nu, kappa))
}

/// [`box_root_breakpoints`] working in `terms` itself (reordered and compacted; no scratch).
pub fn box_root_in_place(terms: &mut [BallTerm], nu: f64, kappa: f64) -> f64 {
    box_root_core(terms, nu, kappa, None).0
}

/// Moves the terms a solver can use (finite positive `D′`, positive finite `f` and `e′`) to
/// the front of `terms`, in order, and returns how many there are.
fn compact_usable(terms: &mut [BallTerm]) -> usize {
    let mut m = 0usize;
    for i in 0..terms.len() {
        let t = terms[i];
        if t.d.is_finite()
            && t.d > 0.0
            && t.f > 0.0
            && t.e > 0.0
            && t.f.is_finite()
            && t.e.is_finite()
        {
            terms[m] = t;
            m += 1;
        }
    }
    m
}

/// The breakpoint walk; with `unlit = Some(δ̂)` (self-normalised sums, `ν Σ (b + p) = 1 − δ̂`)
/// the slope on the root's interval is formed as `1 − β = δ̂ + ν(Σ_sat (b + p) + Σ_unsat p)`,
/// a sum of positive terms, instead of by the subtraction `1 − ν Σ_unsat b`. Returns the root
/// and how many usable terms were compacted to the front of `terms`.
fn box_root_core(terms: &mut [BallTerm], nu: f64, kappa: f64, unlit: Option<f64>) -> (f64, usize) {
    // Keep the usable terms at the front.
    let m = compact_usable(terms);
    let s = &mut terms[..m];
    if m == 0 || !(nu > 0.0 && nu.is_finite()) {
        return (0.0, m);
    }
    let bp = |t: &BallTerm| (t.d - kappa * t.f).max(0.0);
    sort_by_key(s, bp);
    invariant!(
        s.windows(2).all(|w| bp(&w[0]) <= bp(&w[1])),
        "box-root breakpoints are not sorted"
    );
    // G(g) = F(g) − g is concave with G(0) ≥ 0 and a single root: find the first breakpoint
    // with G ≤ 0 by bisection over the sorted breakpoints, evaluating F directly each time
    // (running sums updated by subtraction lose everything to rounding when one term
    // dominates: a fuzz finding).
    let g_at = |g: f64| box_map(s, nu, kappa, g) - g;
    let (mut lo_i, mut hi_i) = (0usize, m); // first index with G(b) ≤ 0 lies in [lo_i, hi_i]
    while lo_i < hi_i {
        let mid = lo_i + (hi_i - lo_i) / 2;
        if g_at(bp(&s[mid])) <= 0.0 {
            hi_i = mid;
        } else {
            lo_i = mid + 1;
        }
    }
    let j = lo_i; // terms [0, j) are saturated on the root's interval
    let lo = if j == 0 { 0.0 } else { bp(&s[j - 1]) };
    let hi = if j < m { bp(&s[j]) } else { f64::INFINITY };
    let (mut a_sat, mut a_un, mut b_un) = (0.0f64, 0.0f64, 0.0f64);
    let mut positive = 0.0f64; // Σ_sat (b + p) + Σ_unsat p
    for (k, t) in s.iter().enumerate() {
        if k < j {
            a_sat += t.e * t.f;
            positive += t.e * t.f / t.d + t.p;
        } else {
            a_un += t.e * t.f * kappa * t.f / t.d;
            b_un += t.e * t.f / t.d;
            positive += t.p;
        }
    }
    let (alpha, beta) = (nu * (a_sat + a_un), (nu * b_un).max(0.0));
    let slope = match unlit {
        Some(d) => d + nu * positive,
        None => 1.0 - beta,
    };
    // On [lo, hi]: F(g) = α + β g, root g = α/(1 − β).
    let g = if slope > 0.0 { alpha / slope } else { hi };
    let g = g.clamp(lo, hi.min(f64::MAX));
    let g = if g.is_finite() { g } else { 0.0 };
    invariant!(
        g >= 0.0 && g.is_finite(),
        "box root is negative or not finite"
    );
    (g, m)
}

/// Sorts `s` by `key` ascending (heap sort; insertion sort below 16 entries).
fn sort_by_key(s: &mut [BallTerm], key: impl Fn(&BallTerm) -> f64) {
    let n = s.len();
    if n < 16 {
        for i in 1..n {
            let mut j = i;
            while j > 0 && key(&s[j - 1]) > key(&s[j]) {
                s.swap(j - 1, j);
                j -= 1;
            }
        }
        return;
    }
    let sift = |s: &mut [BallTerm], mut root: usize, end: usize| loop {
        let mut child = 2 * root + 1;
        if child >= end {
            break;
        }
        if child + 1 < end && key(&s[child]) < key(&s[child + 1]) {
            child += 1;
        }
        if key(&s[root]) < key(&s[child]) {
            s.swap(root, child);
            root = child;
        } else {
            break;
        }
    };
    for start in (0..n / 2).rev() {
        sift(s, start, n);
    }
    for end in (1..n).rev() {
        s.swap(0, end);
        sift(s, 0, end);
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64) / ((1u64 << 53) as f64)
    }

    #[test]
    fn breakpoints_equal_bisection_and_are_a_root() {
        let mut seed = 7u64;
        let mut scratch = vec![BallTerm::default(); 300];
        for case in 0..500 {
            let n = 1 + (lcg(&mut seed) * 200.0) as usize;
            let nu = 10f64.powf(-3.0 + 6.0 * lcg(&mut seed));
            let terms: Vec<BallTerm> = (0..n)
                .map(|_| {
                    let f = 10f64.powf(-2.0 + 3.0 * lcg(&mut seed));
                    let h = lcg(&mut seed) * 2.0;
                    let lam = lcg(&mut seed);
                    let eta = 10f64.powf(-3.0 + 4.0 * lcg(&mut seed));
                    BallTerm {
                        f,
                        d: f + h * (lam + eta),
                        e: 1.0,
                        p: 0.0,
                    }
                })
                .collect();
            let a = box_root_breakpoints(&terms, nu, 1.0, &mut scratch).unwrap();
            let b = box_root_bisection(&terms, nu, 1.0);
            let fa = box_map(&terms, nu, 1.0, a);
            assert!(
                (fa - a).abs() <= 1e-9 * (1.0 + a),
                "case {case}: F({a}) = {fa}"
            );
            assert!((a - b).abs() <= 1e-9 * (1.0 + a), "case {case}: {a} vs {b}");
        }
    }

    /// Random ball terms with consistent `d` and lit-lobe excess `p` (as the renderer forms
    /// them from f, |cos|, q, λ, η).
    fn random_terms(seed: &mut u64, n: usize) -> Vec<BallTerm> {
        (0..n)
            .map(|_| {
                let f = 10f64.powf(-2.0 + 3.0 * lcg(seed));
                let cos = 0.05 + 0.95 * lcg(seed);
                let q = 10f64.powf(-1.0 + 2.0 * lcg(seed));
                let lam = lcg(seed);
                let eta = 10f64.powf(-3.0 + 3.0 * lcg(seed));
                let d = denominator(1.0, f, cos, q, lam, eta);
                BallTerm {
                    f,
                    d,
                    e: 1.0,
                    p: lit_excess(1.0, f, d, cos, q, lam, eta, 1.0),
                }
            })
            .collect()
    }

    #[test]
    fn rescaled_survival_keeps_each_terms_lit_share() {
        // b + p (a term's share of the lit lobe) does not depend on the survival, and
        // D′ − κf scales as 1/p.
        let mut seed = 11u64;
        let terms = random_terms(&mut seed, 64);
        let mut t = terms.clone();
        rescale_survival(&mut t, 1.0, 1.0, 0.25);
        for (a, b) in terms.iter().zip(&t) {
            let share = |x: &BallTerm| x.e * x.f / x.d + x.p;
            assert!(
                (share(a) - share(b)).abs() <= 1e-12 * share(a),
                "{a:?} → {b:?}"
            );
            assert!(((b.d - b.f) - 4.0 * (a.d - a.f)).abs() <= 1e-12 * (a.d - a.f) * 4.0);
        }
        rescale_survival(&mut t, 1.0, 0.25, 1.0);
        for (a, b) in terms.iter().zip(&t) {
            assert!((a.d - b.d).abs() <= 1e-12 * a.d && (a.p - b.p).abs() <= 1e-9 * (a.p + 1e-300));
        }
    }

    #[test]
    fn roulette_survival_follows_the_exchange_rate() {
        // For each random ball: λ = 0 never does worse than fixed BDD M; a huge λ skips the
        // continuation; the chosen p is 0 or a power of two down to the floor; and p never
        // grows with λ (the minimiser of J(p) + λp over a fixed set is monotone in λ). With
        // the objective's single 1/p (camera pdf p·q), interior choices 0 < p < 1 occur.
        let mut seed = 5u64;
        let mut interior = 0;
        for case in 0..200 {
            let n = 2 + (lcg(&mut seed) * 120.0) as usize;
            let nu = 10f64.powf(-2.0 + 3.0 * lcg(&mut seed));
            let terms = random_terms(&mut seed, n);
            let j0 = fixed_noise(&terms, nu, 1.0, 0.0);
            let mut last = 1.0f64;
            for k in 0..40 {
                let lambda = if k == 0 {
                    0.0
                } else {
                    j0 * 1e-3 * 1.3f64.powi(k)
                };
                let model = RouletteModel {
                    floor: 1.0 / 64.0,
                    lambda,
                };
                let mut t = terms.clone();
                let ctx =
                    WeightContext::with_roulette(Strategy::OptimalBox, &mut t, nu, 1.0, 0.0, model);
                let p = ctx.survival;
                assert!(
                    p == 0.0 || ((1.0 / 64.0..=1.0).contains(&p) && p.log2().fract() == 0.0),
                    "case {case}: survival {p}"
                );
                assert!(
                    p <= last,
                    "case {case}: p grew from {last} to {p} at λ {lambda}"
                );
                last = p;
                if p > 0.0 && p < 1.0 {
                    interior += 1;
                }
                if k == 0 && p > 0.0 {
                    // J at the chosen p, from the rescaled terms the context was solved on.
                    let mut t1 = terms.clone();
                    let usable = compact_usable(&mut t1);
                    let t1 = &mut t1[..usable];
                    rescale_survival(t1, 1.0, 1.0, p);
                    let norm = LobeNormalisation::of(t1, nu, 0.0);
                    let j = roulette_objective(t1, norm.nu, 1.0, ctx.g, Strategy::OptimalBox);
                    assert!(
                        j <= j0 * (1.0 + 1e-9) + 1e-300,
                        "case {case}: J {j} > J0 {j0}"
                    );
                }
            }
            let mut t = terms.clone();
            let huge = RouletteModel {
                floor: 1.0 / 64.0,
                lambda: 1e300,
            };
            let ctx =
                WeightContext::with_roulette(Strategy::OptimalBox, &mut t, nu, 1.0, 0.0, huge);
            assert_eq!(ctx.survival, 0.0);
            assert_eq!(ctx.weight(1.0, 1.0, 1.0, 0.1, 0.1), 0.0);
        }
        assert!(interior > 0, "no interior survival in any case");
    }

    #[test]
    fn camis_weight_is_a_bounded_ratio_of_merge_densities() {
        let primary = WeightContext::camis(1.0, true, 1e-3, 1000);
        let sparse = WeightContext::camis(1e-9, false, 1e-3, 1000);
        let mut last = 0.0;
        for k in 0..50 {
            let q = 1e-3 * 1.3f64.powi(k);
            let w = primary.camis_weight(0.5, q, 0.7, 0.3);
            assert!((0.0..=1.0).contains(&w));
            // A larger camera pdf makes the z_{M+1} merge the denser one.
            assert!(w >= last, "w1 fell from {last} to {w} at q {q}");
            last = w;
            // A sparse prefix (correlated merges at its floor 1/N) never gets more weight
            // on the continuation than the primary one.
            assert!(sparse.camis_weight(0.5, q, 0.7, 0.3) <= 1.0);
        }
        for bad in [f64::NAN, f64::INFINITY, -1.0, 0.0] {
            assert_eq!(primary.camis_weight(0.5, bad, 0.7, 0.3), 0.0);
            assert_eq!(primary.camis_weight(0.5, 1.0, 0.7, bad), 0.0);
            let w = primary.camis_weight(bad, 1.0, bad, 0.3);
            assert!((0.0..=1.0).contains(&w), "{w}");
        }
        assert_eq!(
            WeightContext::balance(1.0).camis_weight(0.5, 1.0, 0.7, 0.3),
            0.0
        );
        let nan = WeightContext::camis(f64::NAN, false, f64::NAN, 0);
        assert!((0.0..=1.0).contains(&nan.camis_weight(0.5, 1.0, 0.7, 0.3)));
    }

    #[test]
    fn short_scratch_is_an_error() {
        let t = [BallTerm {
            f: 1.0,
            d: 2.0,
            e: 1.0,
            p: 0.0,
        }; 3];
        let mut s = [BallTerm::default(); 2];
        assert_eq!(
            box_root_breakpoints(&t, 1.0, 1.0, &mut s),
            Err(CapacityError {
                needed: 3,
                available: 2
            })
        );
    }
}
