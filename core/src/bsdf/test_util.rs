//! Test machinery shared by the BSDF unit tests (compiled only for `cargo test`): a seeded
//! splitmix64 RNG, deterministic quadrature over the hemisphere, importance-sampled albedo and
//! the χ² goodness-of-fit test of `sample_f` against `pdf`.
//!
//! ## χ² test constants
//!
//! | constant | value | meaning |
//! |---|---|---|
//! | [`CHI2_SAMPLES`] | 10⁶ | `sample_f` calls per case (rejections are one more cell) |
//! | [`CHI2_ROWS`] × [`CHI2_COLS`] | 16 × 32 | cells in (row coordinate, φ) |
//! | [`CHI2_MIN_EXPECTED`] | 5 | cells with fewer expected samples are pooled (pbrt's rule) |
//! | [`CHI2_ZERO_CELL_MAX`] | 10⁻⁵ | a cell of expected count 0 may hold at most 10⁻⁵·N samples (pbrt's rule; `u = 0` exactly gives measure-zero rejections, e.g. the rim of the cosine hemisphere) |
//! | [`CHI2_ALPHA`] | 10⁻³ | significance over *all* cases together |
//! | [`CHI2_CASES`] | 57 | number of χ² tests (3 Lambert + 2 charts × 24 Phong + 6 narrow Phong); each is tested at `α/57` (Bonferroni) |
//! | [`CHI2_SUBCELLS`], [`CHI2_GAUSS`] | 8, 4 | expected counts: each cell on 8 × 8 sub-cells in the lobe chart (the lowest t-row graded geometrically in t towards its top: 8 + 40 sub-rows), 4 × 4 in the shading chart, with 4 × 4 Gauss–Legendre points each |
//! | [`CHI2_ADAPT_TOL`], [`CHI2_ADAPT_DEPTH`] | 10⁻⁸, 4 | sub-cells where the pdf is not smooth (all in the shading chart; those cut by the horizon in the lobe chart) are refined by quadrisection until the 4 quadrants agree with their parent to 10⁻⁸ (probability), at most 4 levels |
//!
//! The χ² quantile is Wilson–Hilferty's, `k (1 − 2/(9k) + z √(2/(9k)))³` with `z` the normal
//! quantile of `1 − α/57`, found by bisection on `erfc`.
//!
//! Two charts: the **shading chart** (rows uniform in `cos θi` ∈ [0, 1], φ around the normal)
//! and the **lobe chart** (φ around `R(wo)`, rows uniform in `t = c^{n+1}`, the lobe's own CDF
//! variable, plus two rows for `c ∈ [−1, −½)` and `[−½, 0)`), which resolves lobes of any width.

use super::Bsdf;
use crate::sampling::lum;

pub(crate) const CHI2_SAMPLES: usize = 1_000_000;
pub(crate) const CHI2_ROWS: usize = 16;
pub(crate) const CHI2_COLS: usize = 32;
pub(crate) const CHI2_MIN_EXPECTED: f64 = 5.0;
pub(crate) const CHI2_ALPHA: f64 = 1e-3;
pub(crate) const CHI2_CASES: f64 = 57.0;
pub(crate) const CHI2_SUBCELLS: usize = 8;
pub(crate) const CHI2_GAUSS: usize = 4;
pub(crate) const CHI2_ADAPT_TOL: f64 = 1e-8;
pub(crate) const CHI2_ZERO_CELL_MAX: f64 = 1e-5;
pub(crate) const CHI2_ADAPT_DEPTH: usize = 4;

const PI: f64 = core::f64::consts::PI;

/// splitmix64 (Steele, Lea, Flood 2014).
#[derive(Clone, Debug)]
pub(crate) struct SplitMix64(pub u64);

impl SplitMix64 {
    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1) with 24 bits.
    pub(crate) fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / 16_777_216.0)
    }
    /// Uniform in [0, 1) with 53 bits.
    pub(crate) fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }
}

pub(crate) fn normalize(v: [f32; 3]) -> [f32; 3] {
    crate::vector::normalize_or(v, [0.0, 0.0, 1.0])
}

fn normalize64(v: [f64; 3]) -> [f64; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / l, v[1] / l, v[2] / l]
}

fn dot64(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross64(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn to64(v: [f32; 3]) -> [f64; 3] {
    [f64::from(v[0]), f64::from(v[1]), f64::from(v[2])]
}

fn to32(v: [f64; 3]) -> [f32; 3] {
    [v[0] as f32, v[1] as f32, v[2] as f32]
}

/// The unit direction at polar angle `theta_deg` (degrees) from +z and azimuth `phi` (rad).
pub(crate) fn dir_from_angles(theta_deg: f64, phi: f64) -> [f32; 3] {
    let t = theta_deg.to_radians();
    to32([t.sin() * phi.cos(), t.sin() * phi.sin(), t.cos()])
}

/// A uniformly random direction with z > 0.
pub(crate) fn random_upper_dir(rng: &mut SplitMix64) -> [f32; 3] {
    loop {
        let z = rng.f64();
        let phi = 2.0 * PI * rng.f64();
        let r = (1.0 - z * z).max(0.0).sqrt();
        let w = to32([r * phi.cos(), r * phi.sin(), z]);
        if w[2] > 0.0 {
            return w;
        }
    }
}

/// Nodes and weights of the m-point Gauss–Legendre rule on [−1, 1] (Newton on P_m).
pub(crate) fn gauss_legendre(m: usize) -> (Vec<f64>, Vec<f64>) {
    let mut xs = Vec::with_capacity(m);
    let mut ws = Vec::with_capacity(m);
    let legendre = |z: f64| {
        let (mut p0, mut p1) = (1.0, z);
        for k in 2..=m {
            let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
            p0 = p1;
            p1 = p2;
        }
        let dp = m as f64 * (z * p1 - p0) / (z * z - 1.0);
        (p1, dp)
    };
    for i in 0..m {
        let mut z = (PI * (i as f64 + 0.75) / (m as f64 + 0.5)).cos();
        for _ in 0..100 {
            let (p, dp) = legendre(z);
            let dz = p / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        let (_, dp) = legendre(z);
        xs.push(z);
        ws.push(2.0 / ((1.0 - z * z) * dp * dp));
    }
    (xs, ws)
}

/// The Phong exponent of a BSDF (0 for the others): sets the grading of the quadratures.
fn exponent_of(b: &Bsdf) -> f64 {
    match *b {
        Bsdf::Phong { n, .. } if n.is_finite() && n >= 0.0 => f64::from(n),
        _ => 0.0,
    }
}

/// `∫_{z>0} g(wi) dωi` over rings around `R(wo)` (see [`sphere_rings_axis`]).
pub(crate) fn sphere_rings(
    wo: [f32; 3],
    n: f64,
    sub: usize,
    q: usize,
    g: impl FnMut([f64; 3]) -> f64,
) -> f64 {
    let r = normalize64([-f64::from(wo[0]), -f64::from(wo[1]), f64::from(wo[2])]);
    sphere_rings_axis(r, n, sub, q, g)
}

/// `∫_{z>0} g(wi) dωi` over rings around the unit axis `r`: α (angle from `r`) on composite
/// Gauss–Legendre panels (`q` points, `sub` panels per interval), the intervals split at the
/// Phong cut-off `acos ε`, at the horizon kinks `π/2 ∓ θr` (graded geometrically towards them
/// from both sides, ratio 4, 10 levels), graded towards `α = π/2` from below (ratio 4, 8 levels)
/// and graded geometrically away from the lobe axis from `0.25/√(n+1)` (ratio 2); each ring integrated in φ over its exact range above the horizon
/// with a 16-point rule. `g` gets the direction in `f64`.
pub(crate) fn sphere_rings_axis(
    r: [f64; 3],
    n: f64,
    sub: usize,
    q: usize,
    mut g: impl FnMut([f64; 3]) -> f64,
) -> f64 {
    let mu = r[2];
    let s0 = (1.0 - mu * mu).max(0.0).sqrt();
    let (e1, e2) = if s0 > 1e-12 {
        let h = [r[0] / s0, r[1] / s0];
        let e1 = [-mu * h[0], -mu * h[1], s0];
        (e1, cross64(r, e1))
    } else {
        ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    };
    let theta_o = mu.clamp(-1.0, 1.0).acos();
    let mut edges = vec![0.0, PI, f64::from(super::PHONG_LOBE_CUTOFF).acos()];
    for kink in [PI / 2.0 - theta_o, PI / 2.0 + theta_o] {
        if kink > 0.0 && kink < PI {
            edges.push(kink);
            for j in 0..10 {
                let d = 0.2 * 0.25f64.powi(j);
                edges.push(kink - d);
                edges.push(kink + d);
            }
        }
    }
    // towards c = 0 (α = π/2), where a non-integer cⁿ has its branch point, just beyond the
    // cut-off acos ε
    for j in 0..8 {
        edges.push(PI / 2.0 - 0.2 * 0.25f64.powi(j));
    }
    let mut a = 0.25 / (n + 1.0).sqrt();
    while a < PI {
        edges.push(a);
        a *= 2.0;
    }
    edges.retain(|&e| (0.0..=PI).contains(&e));
    edges.sort_by(|x, y| x.total_cmp(y));
    edges.dedup_by(|x, y| (*x - *y).abs() < 1e-13);
    let (ax, aw) = gauss_legendre(q);
    let (px, pw) = gauss_legendre(16);
    let mut total = 0.0;
    for win in edges.windows(2) {
        for k in 0..sub {
            let lo = win[0] + (win[1] - win[0]) * k as f64 / sub as f64;
            let hi = win[0] + (win[1] - win[0]) * (k + 1) as f64 / sub as f64;
            let (hm, hh) = (0.5 * (lo + hi), 0.5 * (hi - lo));
            for (x, w) in ax.iter().zip(&aw) {
                let alpha = hm + hh * x;
                let (sa, ca) = alpha.sin_cos();
                let (aa, bb) = (mu * ca, s0 * sa);
                let phi0 = if aa >= bb {
                    PI
                } else if aa <= -bb {
                    continue;
                } else {
                    (-aa / bb).clamp(-1.0, 1.0).acos()
                };
                let mut ring = 0.0;
                for (y, v) in px.iter().zip(&pw) {
                    let phi = phi0 * y;
                    let (sp, cp) = phi.sin_cos();
                    let d = [
                        ca * r[0] + sa * (cp * e1[0] + sp * e2[0]),
                        ca * r[1] + sa * (cp * e1[1] + sp * e2[1]),
                        ca * r[2] + sa * (cp * e1[2] + sp * e2[2]),
                    ];
                    ring += v * g(d);
                }
                total += w * hh * sa * phi0 * ring;
            }
        }
    }
    total
}

/// `∫ cᵖ cos θi [c > ε] dωi` with `c = ⟨r, wi⟩`, `r = (√(1−μ²), 0, μ)`, by
/// [`sphere_rings_axis`] with `q`-point panels, `sub` per interval.
fn ring_lobe_cos_integral(p: f64, mu: f64, sub: usize, q: usize) -> f64 {
    let s0 = (1.0 - mu * mu).max(0.0).sqrt();
    let r = [s0, 0.0, mu];
    let eps = f64::from(super::PHONG_LOBE_CUTOFF);
    sphere_rings_axis(r, p, sub, q, |d| {
        let c = dot64(d, r);
        if c > eps && d[2] > 0.0 {
            c.powf(p) * d[2]
        } else {
            0.0
        }
    })
}

/// The independent reference for `lobe_cos_integral(p, μ)`: 24-point panels, 4 per interval.
pub(crate) fn reference_lobe_cos_integral(p: f64, mu: f64) -> f64 {
    ring_lobe_cos_integral(p, mu, 4, 24)
}

/// `∫ f(wo, wi) cos θi dωi` per channel, by [`sphere_rings`] over calls of `f`.
pub(crate) fn quadrature_albedo(b: &Bsdf, wo: [f32; 3]) -> [f64; 3] {
    let n = exponent_of(b);
    let mut out = [0.0; 3];
    for (c, o) in out.iter_mut().enumerate() {
        *o = sphere_rings(wo, n, 4, 16, |d| f64::from(b.f(wo, to32(d))[c]) * d[2]);
    }
    out
}

/// `∫ f̃(wo, wi) cos θi dωi` (should be 1), by [`sphere_rings`] over calls of `f_normalized`.
pub(crate) fn quadrature_f_normalized(b: &Bsdf, wo: [f32; 3]) -> f64 {
    sphere_rings(wo, exponent_of(b), 2, 16, |d| {
        f64::from(b.f_normalized(wo, to32(d))) * d[2]
    })
}

/// `∫ (lum f)² cos / ∫ lum f cos`, by [`sphere_rings`] over calls of `f`.
pub(crate) fn quadrature_lambda_prior(b: &Bsdf, wo: [f32; 3]) -> f64 {
    let n = exponent_of(b);
    let num = sphere_rings(wo, n, 4, 16, |d| {
        let l = f64::from(lum(b.f(wo, to32(d))));
        l * l * d[2]
    });
    let den = sphere_rings(wo, n, 4, 16, |d| f64::from(lum(b.f(wo, to32(d)))) * d[2]);
    if den > 0.0 { num / den } else { 0.0 }
}

/// Mean and standard error of an importance-sampled albedo.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Estimate {
    pub mean: [f64; 3],
    pub sigma: [f64; 3],
}

/// `ρ(wo)` as the mean of `f·|cos θi|/pdf` over `m` samples (rejections count 0).
pub(crate) fn importance_sampled_albedo(b: &Bsdf, wo: [f32; 3], m: usize, seed: u64) -> Estimate {
    let mut rng = SplitMix64(seed);
    let mut s1 = [0.0f64; 3];
    let mut s2 = [0.0f64; 3];
    for _ in 0..m {
        if let Some(s) = b.sample_f(wo, [rng.f32(), rng.f32()], rng.f32()) {
            let w = s.weight();
            for c in 0..3 {
                s1[c] += f64::from(w[c]);
                s2[c] += f64::from(w[c]) * f64::from(w[c]);
            }
        }
    }
    let mf = m as f64;
    let mut e = Estimate {
        mean: [0.0; 3],
        sigma: [0.0; 3],
    };
    for c in 0..3 {
        e.mean[c] = s1[c] / mf;
        let var = (s2[c] / mf - e.mean[c] * e.mean[c]).max(0.0);
        e.sigma[c] = (var / mf).sqrt();
    }
    e
}

/// `f(wo, wi) == f(wi, wo)` bit for bit on 10⁴ random pairs.
pub(crate) fn check_reciprocity(b: &Bsdf, seed: u64) {
    let mut rng = SplitMix64(seed);
    for _ in 0..10_000 {
        let wo = random_upper_dir(&mut rng);
        // half near the mirror direction, where the lobe is
        let wi = if rng.f32() < 0.5 {
            random_upper_dir(&mut rng)
        } else {
            let j = [0.05 * (rng.f32() - 0.5), 0.05 * (rng.f32() - 0.5), 0.0];
            let v = normalize([-wo[0] + j[0], -wo[1] + j[1], wo[2]]);
            if v[2] > 0.0 { v } else { wo }
        };
        assert_eq!(b.f(wo, wi), b.f(wi, wo), "{b:?} {wo:?} {wi:?}");
    }
}

/// (`∫ pdf(wo, wi) dωi` by quadrature, fraction of `m` samples that are `Some`).
pub(crate) fn pdf_integral_and_acceptance(
    b: &Bsdf,
    wo: [f32; 3],
    m: usize,
    seed: u64,
) -> (f64, f64) {
    let integral = sphere_rings(wo, exponent_of(b), 4, 16, |d| f64::from(b.pdf(wo, to32(d))));
    let mut rng = SplitMix64(seed);
    let mut ok = 0usize;
    for _ in 0..m {
        if b.sample_f(wo, [rng.f32(), rng.f32()], rng.f32()).is_some() {
            ok += 1;
        }
    }
    (integral, ok as f64 / m as f64)
}

// ---------------------------------------------------------------------------------------------
// χ²

/// A histogram chart: φ around `axis` (f64 orthonormal basis), rows in `c = ⟨axis, wi⟩`.
struct Chart {
    e1: [f64; 3],
    e2: [f64; 3],
    axis: [f64; 3],
    /// Row boundaries in c, increasing.
    c_edges: Vec<f64>,
    /// `Some(n)`: rows with c > 0 are uniform in t = c^{n+1} (lobe chart).
    lobe_n: Option<f64>,
}

impl Chart {
    fn basis(axis: [f64; 3]) -> ([f64; 3], [f64; 3]) {
        // Duff et al. in f64
        let sign = 1.0f64.copysign(axis[2]);
        let a = -1.0 / (sign + axis[2]);
        let b = axis[0] * axis[1] * a;
        (
            [
                1.0 + sign * axis[0] * axis[0] * a,
                sign * b,
                -sign * axis[0],
            ],
            [b, sign + axis[1] * axis[1] * a, -axis[1]],
        )
    }

    fn shading() -> Self {
        let axis = [0.0, 0.0, 1.0];
        let (e1, e2) = Self::basis(axis);
        Self {
            e1,
            e2,
            axis,
            c_edges: (0..=CHI2_ROWS)
                .map(|k| k as f64 / CHI2_ROWS as f64)
                .collect(),
            lobe_n: None,
        }
    }

    fn lobe(wo: [f32; 3], n: f64) -> Self {
        let axis = normalize64([-f64::from(wo[0]), -f64::from(wo[1]), f64::from(wo[2])]);
        let (e1, e2) = Self::basis(axis);
        let mut c_edges = vec![-1.0, -0.5, 0.0];
        for k in 1..=CHI2_ROWS {
            c_edges.push((k as f64 / CHI2_ROWS as f64).powf(1.0 / (n + 1.0)));
        }
        Self {
            e1,
            e2,
            axis,
            c_edges,
            lobe_n: Some(n),
        }
    }

    fn rows(&self) -> usize {
        self.c_edges.len() - 1
    }

    /// Cell of a direction, or None when it is outside the chart (c below the first edge).
    fn cell(&self, wi: [f32; 3]) -> Option<usize> {
        let d = normalize64(to64(wi));
        let one_minus_c = {
            let diff = [
                d[0] - self.axis[0],
                d[1] - self.axis[1],
                d[2] - self.axis[2],
            ];
            0.5 * dot64(diff, diff)
        };
        let c = 1.0 - one_minus_c;
        let row = match self.lobe_n {
            Some(n) if c > 0.0 => {
                // t = c^{n+1}, computed from 1 − c without rounding c
                let t = ((n + 1.0) * (-one_minus_c).ln_1p()).exp();
                2 + ((t * CHI2_ROWS as f64) as usize).min(CHI2_ROWS - 1)
            }
            Some(_) => {
                if c < -0.5 {
                    0
                } else {
                    1
                }
            }
            None => {
                if c.is_nan() || c < 0.0 {
                    return None;
                }
                ((c * CHI2_ROWS as f64) as usize).min(CHI2_ROWS - 1)
            }
        };
        let mut phi = dot64(d, self.e2).atan2(dot64(d, self.e1));
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        let col = ((phi / (2.0 * PI) * CHI2_COLS as f64) as usize).min(CHI2_COLS - 1);
        Some(row * CHI2_COLS + col)
    }

    /// The direction at chart coordinates (c, φ).
    fn dir(&self, c: f64, phi: f64) -> [f32; 3] {
        let s = (1.0 - c * c).max(0.0).sqrt();
        let (sp, cp) = phi.sin_cos();
        to32([
            s * cp * self.e1[0] + s * sp * self.e2[0] + c * self.axis[0],
            s * cp * self.e1[1] + s * sp * self.e2[1] + c * self.axis[1],
            s * cp * self.e1[2] + s * sp * self.e2[2] + c * self.axis[2],
        ])
    }

    /// `∫∫ pdf dc dφ` over `[c0, c1] × [p0, p1]` by the 4 × 4-point product Gauss rule.
    fn gauss_rect(
        &self,
        pdf: &dyn Fn([f32; 3]) -> f64,
        g: &(Vec<f64>, Vec<f64>),
        r: [f64; 4],
    ) -> f64 {
        let [c0, c1, p0, p1] = r;
        let (cm, ch, pm, ph) = (
            0.5 * (c0 + c1),
            0.5 * (c1 - c0),
            0.5 * (p0 + p1),
            0.5 * (p1 - p0),
        );
        let mut acc = 0.0;
        for (x, wx) in g.0.iter().zip(&g.1) {
            for (y, wy) in g.0.iter().zip(&g.1) {
                acc += wx * wy * pdf(self.dir(cm + ch * x, pm + ph * y));
            }
        }
        acc * ch * ph
    }

    /// Adaptive quadrature on a rectangle: accept the four quadrants' sum when it agrees with
    /// the parent to [`CHI2_ADAPT_TOL`], else recurse (at most [`CHI2_ADAPT_DEPTH`] levels).
    fn adapt(
        &self,
        pdf: &dyn Fn([f32; 3]) -> f64,
        g: &(Vec<f64>, Vec<f64>),
        r: [f64; 4],
        whole: f64,
        depth: usize,
    ) -> f64 {
        let [c0, c1, p0, p1] = r;
        let (cm, pm) = (0.5 * (c0 + c1), 0.5 * (p0 + p1));
        let quads = [
            [c0, cm, p0, pm],
            [cm, c1, p0, pm],
            [c0, cm, pm, p1],
            [cm, c1, pm, p1],
        ];
        let parts = quads.map(|q| self.gauss_rect(pdf, g, q));
        let sum: f64 = parts.iter().sum();
        if depth == 0 || (sum - whole).abs() <= CHI2_ADAPT_TOL {
            return sum;
        }
        quads
            .iter()
            .zip(parts)
            .map(|(q, w)| self.adapt(pdf, g, *q, w, depth - 1))
            .sum()
    }

    /// Sub-cell boundaries in c of a row: uniform, except the lowest t-row of the lobe chart,
    /// graded geometrically in t towards its top (where cⁿ lives).
    fn row_subedges(&self, row: usize) -> Vec<f64> {
        let (c0, c1) = (self.c_edges[row], self.c_edges[row + 1]);
        let uniform = |a: f64, b: f64, k: usize| -> Vec<f64> {
            (0..=k).map(|i| a + (b - a) * i as f64 / k as f64).collect()
        };
        match self.lobe_n {
            Some(n) if row == 2 => {
                let mut top: Vec<f64> = (0..=40)
                    .map(|j| c1 * 0.5f64.powf(j as f64 / (n + 1.0)))
                    .collect();
                top.reverse();
                let mut e = uniform(c0, top[0], CHI2_SUBCELLS);
                e.extend_from_slice(&top[1..]);
                e
            }
            Some(_) => uniform(c0, c1, CHI2_SUBCELLS),
            None => uniform(c0, c1, CHI2_SUBCELLS / 2),
        }
    }

    /// The rectangle may contain part of the horizon `wi.z = 0` (sign change among its
    /// corners, edge midpoints and centre).
    fn straddles_horizon(&self, r: [f64; 4]) -> bool {
        let [c0, c1, p0, p1] = r;
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for c in [c0, 0.5 * (c0 + c1), c1] {
            for p in [p0, 0.5 * (p0 + p1), p1] {
                let z = self.dir(c, p)[2];
                lo = lo.min(z);
                hi = hi.max(z);
            }
        }
        lo <= 0.0 && hi >= 0.0
    }

    /// Expected probability of each cell: ∫∫ pdf dc dφ over sub-cells (lobe chart: 8 × 8, the
    /// lowest t-row graded geometrically in t towards its top; shading chart: 4 × 4) with
    /// 4 × 4 Gauss points each.
    /// Sub-cells are refined adaptively ([`Chart::adapt`]) where the pdf is not smooth: all of
    /// them in the shading chart (the lobe may sit anywhere, even at the pole), those that
    /// straddle the horizon in the lobe chart (inside a narrow lobe the `f32` pdf has a
    /// staircase of relative height n·6·10⁻⁸ that refinement would only chase).
    fn expected(&self, b: &Bsdf, wo: [f32; 3]) -> Vec<f64> {
        let g = gauss_legendre(CHI2_GAUSS);
        let pdf = |d: [f32; 3]| f64::from(b.pdf(wo, d));
        let mut out = vec![0.0; self.rows() * CHI2_COLS];
        let dphi = 2.0 * PI / CHI2_COLS as f64;
        let n_phi_sub = if self.lobe_n.is_some() {
            CHI2_SUBCELLS
        } else {
            CHI2_SUBCELLS / 2
        };
        for row in 0..self.rows() {
            let ce = self.row_subedges(row);
            for col in 0..CHI2_COLS {
                let p0 = col as f64 * dphi;
                let mut acc = 0.0;
                for cw in ce.windows(2) {
                    for sp in 0..n_phi_sub {
                        let pa = p0 + dphi * sp as f64 / n_phi_sub as f64;
                        let pb = p0 + dphi * (sp + 1) as f64 / n_phi_sub as f64;
                        let r = [cw[0], cw[1], pa, pb];
                        let whole = self.gauss_rect(&pdf, &g, r);
                        acc += if self.lobe_n.is_none() || self.straddles_horizon(r) {
                            self.adapt(&pdf, &g, r, whole, CHI2_ADAPT_DEPTH)
                        } else {
                            whole
                        };
                    }
                }
                out[row * CHI2_COLS + col] = acc;
            }
        }
        out
    }
}

/// Φ⁻¹(1 − a) for small a, by bisection on `erfc`.
fn normal_upper_quantile(a: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 40.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        let tail = 0.5 * libm::erfc(mid / core::f64::consts::SQRT_2);
        if tail > a {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Wilson–Hilferty approximation of the (1 − a) quantile of χ² with k degrees of freedom.
fn chi2_quantile(k: f64, a: f64) -> f64 {
    let z = normal_upper_quantile(a);
    let h = 2.0 / (9.0 * k);
    k * (1.0 - h + z * h.sqrt()).powi(3)
}

/// χ² statistic and degrees of freedom after pooling; `Err` if more than
/// [`CHI2_ZERO_CELL_MAX`]·N samples fell into a cell of expected count 0.
fn chi2_statistic(obs: &[f64], exp: &[f64]) -> Result<(f64, usize), String> {
    let mut idx: Vec<usize> = (0..obs.len()).collect();
    idx.sort_by(|&a, &b| exp[a].total_cmp(&exp[b]));
    let (mut pooled_o, mut pooled_e, mut pooled_cells) = (0.0, 0.0, 0usize);
    let (mut chi2, mut terms) = (0.0, 0usize);
    for &i in &idx {
        if exp[i] <= 0.0 {
            if obs[i] > CHI2_ZERO_CELL_MAX * CHI2_SAMPLES as f64 {
                return Err(format!(
                    "{} samples in cell {i} of expected count 0",
                    obs[i]
                ));
            }
        } else if exp[i] < CHI2_MIN_EXPECTED {
            pooled_o += obs[i];
            pooled_e += exp[i];
            pooled_cells += 1;
        } else if pooled_e > 0.0 && pooled_e < CHI2_MIN_EXPECTED {
            pooled_o += obs[i];
            pooled_e += exp[i];
        } else {
            chi2 += (obs[i] - exp[i]).powi(2) / exp[i];
            terms += 1;
        }
    }
    if pooled_cells > 0 {
        chi2 += (pooled_o - pooled_e).powi(2) / pooled_e;
        terms += 1;
    }
    Ok((chi2, terms.saturating_sub(1)))
}

/// Draws [`CHI2_SAMPLES`] samples of `b` at `wo`, histograms them in every chart (plus one
/// cell for rejections, expected `N·(1 − ∫pdf)`) and asserts each χ² is below its quantile.
fn chi2_run(b: &Bsdf, wo: [f32; 3], charts: &[Chart], seed: u64, label: &str) {
    let expected: Vec<Vec<f64>> = charts.iter().map(|ch| ch.expected(b, wo)).collect();
    let mut counts: Vec<Vec<f64>> = charts
        .iter()
        .map(|ch| vec![0.0; ch.rows() * CHI2_COLS])
        .collect();
    let mut rejected = 0.0;
    let mut rng = SplitMix64(seed);
    for _ in 0..CHI2_SAMPLES {
        let Some(s) = b.sample_f(wo, [rng.f32(), rng.f32()], rng.f32()) else {
            rejected += 1.0;
            continue;
        };
        for (ch, cnt) in charts.iter().zip(counts.iter_mut()) {
            let cell = ch.cell(s.wi);
            assert!(
                cell.is_some(),
                "{label}: sample outside the chart {:?}",
                s.wi
            );
            if let Some(c) = cell {
                cnt[c] += 1.0;
            }
        }
    }
    let n = CHI2_SAMPLES as f64;
    for (k, (exp_p, cnt)) in expected.iter().zip(counts.iter()).enumerate() {
        let total_p: f64 = exp_p.iter().sum();
        let mut exp: Vec<f64> = exp_p.iter().map(|p| p * n).collect();
        let mut obs = cnt.clone();
        exp.push(n * (1.0 - total_p).max(0.0));
        obs.push(rejected);
        let res = chi2_statistic(&obs, &exp);
        assert!(res.is_ok(), "{label} chart {k}: {res:?}");
        if let Ok((chi2, dof)) = res {
            let q = chi2_quantile(dof as f64, CHI2_ALPHA / CHI2_CASES);
            println!(
                "χ² {label} chart {k}: {chi2:.1} (dof {dof}, limit {q:.1}); ∫pdf {total_p:.6}, \
                 accepted {:.6}",
                1.0 - rejected / n
            );
            assert!(chi2 < q, "{label} chart {k}: χ² {chi2} ≥ {q} (dof {dof})");
        }
    }
}

/// χ² in the shading chart.
pub(crate) fn chi2_shading_frame(b: &Bsdf, wo: [f32; 3], seed: u64, label: &str) {
    chi2_run(b, wo, &[Chart::shading()], seed, label);
}

/// χ² in the lobe chart around `R(wo)` with exponent `n`.
pub(crate) fn chi2_lobe_frame(b: &Bsdf, wo: [f32; 3], n: f32, seed: u64, label: &str) {
    chi2_run(b, wo, &[Chart::lobe(wo, f64::from(n))], seed, label);
}

/// χ² in both charts from the same samples.
pub(crate) fn chi2_both_frames(b: &Bsdf, wo: [f32; 3], n: f32, seed: u64, label: &str) {
    chi2_run(
        b,
        wo,
        &[Chart::shading(), Chart::lobe(wo, f64::from(n))],
        seed,
        label,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn wilson_hilferty_is_close() {
        // χ²_{0.999}(100) = 149.449, χ²_{0.99}(10) = 23.209 (tables)
        assert!((chi2_quantile(100.0, 1e-3) - 149.449).abs() < 0.3);
        assert!((chi2_quantile(10.0, 1e-2) - 23.209).abs() < 0.2);
        assert!((normal_upper_quantile(0.025) - 1.959_964).abs() < 1e-5);
    }

    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn reference_quadrature_converged() {
        // the reference at two resolutions
        for (p, mu) in [
            (1.0, 0.3),
            (90.0, 0.02),
            (1.0e5, 0.001),
            (0.5, 0.0),
            (1000.0, 0.9),
        ] {
            let r = reference_lobe_cos_integral(p, mu);
            let fine = ring_lobe_cos_integral(p, mu, 16, 30);
            assert!(((r - fine) / fine).abs() < 1e-12, "{p} {mu}: {r} vs {fine}");
        }
    }

    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn sphere_rings_integrates_known_functions() {
        for theta in [0.0, 30.0, 89.0, 89.999] {
            let wo = dir_from_angles(theta, 0.3);
            let area = sphere_rings(wo, 90.0, 4, 16, |_| 1.0);
            assert!((area - 2.0 * PI).abs() < 1e-10, "{area}");
            let cos = sphere_rings(wo, 90.0, 4, 16, |d| d[2]);
            assert!((cos - PI).abs() < 1e-10, "{cos}");
        }
    }
}
