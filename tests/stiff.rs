//! Stiff and extreme cases of the weights and the transport: the three-zone validation
//! sphere at photon densities n̄ = 2, 20, 200 (weights against the closed form, measured
//! variance against the exact optimum of the variance model), the default frozen map on
//! inputs that used to panic, leaks of closed scenes, the diffuse-depth cap and strategies
//! that must never produce negative or non-finite pixels.
//!
//! Statistics: fixed seeds, error bars from independent runs, tolerances stated at each check.

#![allow(clippy::needless_range_loop)] // per-band formulas read best indexed by band
use bdpm_core::mis::Strategy;
use bdpm_core::transport::ZVertex;
use bdpm_host::accel::BuildQuality;
use bdpm_host::compare::{Entry, compare, variance_ratio};
use bdpm_host::render::{Prepared, RenderSettings};

use crate::support::{small_builtin as small, with_mixing};
use bdpm_host::scene::builtin::THREE_ZONE_ALBEDOS;
use bdpm_host::scene::{MaterialKind, Scene};

/// The three-zone sphere's model (docs/validation.md): bands of equal area φ = 1/3, z in
/// the 0.2 band, exact L0 from the centre, λ_k = a_k ā/π, n̄ = N·πr²·E with E = E₀/(1 − ā).
struct ThreeZone {
    a: [f64; 3],
    phi: [f64; 3],
    a_z: f64,
}

/// The variance of one camera sample under per-band weights `w` in the model of
/// `docs/method.md` §3.5 (photon noise at z_M, camera-sampling and photon noise of the w1 branch;
/// the correlated third term and the O(1) cross terms are dropped as there), up to the
/// weight-independent exact L0. Units: total flux 1, box kernel of area S = πr².
impl ThreeZone {
    fn variance(&self, nbar: f64, w: [f64; 3]) -> f64 {
        let pi = std::f64::consts::PI;
        let e = 1.0 / (4.0 * pi * (1.0 - self.abar()));
        let ns = nbar / e; // N·S
        let e_ind = self.abar() * e;
        let (mut photon, mut second, mut mean) = (0.0, 0.0, 0.0);
        for k in 0..3 {
            // DIFFUSE photons at z from band k: Poisson, mean N S a_k E φ_k, each (a_z/π)/(N S).
            let c = (self.a_z / pi).powi(2) * self.a[k] * e * self.phi[k] / ns;
            photon += (1.0 - w[k]).powi(2) * c;
            // Continuation into band k (probability φ_k): a_z (a_k/π)(E₀ + gathered).
            let m = self.a_z.powi(2) * (self.a[k] / pi).powi(2) * (e * e + e_ind / ns);
            second += self.phi[k] * w[k] * w[k] * m;
            mean += self.phi[k] * w[k] * self.a_z * self.a[k] * e / pi;
        }
        photon + second - mean * mean
    }
    /// Variance relative to fixed BDD M (w = 0).
    fn ratio(&self, nbar: f64, w: [f64; 3]) -> f64 {
        self.variance(nbar, w) / self.variance(nbar, [0.0; 3])
    }
}

impl ThreeZone {
    fn new() -> Self {
        Self {
            a: THREE_ZONE_ALBEDOS.map(f64::from),
            phi: [1.0 / 3.0; 3],
            a_z: f64::from(THREE_ZONE_ALBEDOS[2]),
        }
    }
    fn abar(&self) -> f64 {
        (0..3).map(|k| self.a[k] * self.phi[k]).sum()
    }
    /// Light paths for a density n̄ at radius r.
    fn paths(&self, nbar: f64, r: f64) -> u64 {
        let e = 1.0 / (4.0 * std::f64::consts::PI * (1.0 - self.abar()));
        (nbar / (std::f64::consts::PI * r * r * e)).round() as u64
    }
    /// `D_k` in π-scaled units: `1 + a_k(ā + n̄)`.
    fn d(&self, nbar: f64, k: usize) -> f64 {
        1.0 + self.a[k] * (self.abar() + nbar)
    }
    /// The unconstrained closed form w_k = 1/[(1 − 𝔅)(1 + a_k(ā + n̄))].
    fn unconstrained(&self, nbar: f64) -> [f64; 3] {
        let b: f64 = (0..3)
            .map(|j| self.phi[j] * nbar * self.a[j] / self.d(nbar, j))
            .sum();
        [0, 1, 2].map(|k| 1.0 / ((1.0 - b) * self.d(nbar, k)))
    }
    /// The box optimum by bisection: g = Σ φ_j n̄ a_j min(1, (1 + g)/D_j).
    fn boxed(&self, nbar: f64) -> [f64; 3] {
        let (mut lo, mut hi) = (
            0.0,
            (0..3).map(|j| self.phi[j] * nbar * self.a[j]).sum::<f64>(),
        );
        for _ in 0..200 {
            let g = 0.5 * (lo + hi);
            let f: f64 = (0..3)
                .map(|j| self.phi[j] * nbar * self.a[j] * ((1.0 + g) / self.d(nbar, j)).min(1.0))
                .sum();
            if f > g { lo = g } else { hi = g }
        }
        let g = 0.5 * (lo + hi);
        [0, 1, 2].map(|k| ((1.0 + g) / self.d(nbar, k)).min(1.0))
    }
}

/// Band of a triangle's material: 0 top, 1 middle, 2 bottom.
fn band(scene: &Scene, prim: u32) -> usize {
    let m = scene.material[prim as usize] as usize;
    match scene.desc.materials[m].kind {
        MaterialKind::Lambert { kd } if kd[0] > 0.8 => 0,
        MaterialKind::Lambert { kd } if kd[0] > 0.3 => 1,
        _ => 2,
    }
}

/// Mean and standard deviation of w1 per band over camera vertices and continuation
/// directions, from the default frozen map of `s`.
fn weights_per_band(
    scene: &Scene,
    prepared: &Prepared<'_>,
    s: &RenderSettings,
) -> [(f64, f64, u32); 3] {
    let mut store = prepared.build_frozen(s).unwrap();
    with_mixing(prepared, s, &mut store, |sv, mx| {
        let mut stack = vec![Default::default(); sv.bvh.stack_len()];
        let mut scratch = vec![Default::default(); 1 << 16];
        let mut acc = [(0.0f64, 0.0f64, 0u32); 3];
        for i in 0..64u32 {
            let ray = sv
                .camera
                .ray(0.5 + (i % 8) as f32 * 2.0, 0.5 + (i / 8) as f32 * 2.0);
            let hit = sv.bvh.intersect1(&ray, &mut stack);
            let sp = sv.surface(&ray, &hit).unwrap();
            let bsdf = sv.bsdf(sp.material);
            let wo = sp.frame.to_local([-ray.dir[0], -ray.dir[1], -ray.dir[2]]);
            let z = ZVertex { sp, bsdf, wo };
            let ctx = mx.context_at(sv, &z, &mut scratch).unwrap();
            for k in 0..64u32 {
                let u = [
                    ((k * 7) % 64) as f32 / 64.0 + 0.004,
                    (k as f32 + 0.5) / 64.0,
                ];
                let Some(smp) = bsdf.sample_f(wo, u, 0.5) else {
                    continue;
                };
                let r = sp.scatter(wo, smp.wi);
                let h = sv.bvh.intersect1(&r, &mut stack);
                let Some(y) = sv.surface(&r, &h) else {
                    continue;
                };
                let b = band(scene, y.prim);
                let w = mx.continuation_w1(sv, &ctx, &z, &y);
                acc[b].0 += w;
                acc[b].1 += w * w;
                acc[b].2 += 1;
            }
        }
        acc.map(|(s, s2, c)| {
            let m = s / f64::from(c);
            (m, (s2 / f64::from(c) - m * m).max(0.0).sqrt(), c)
        })
    })
}

#[test]
fn three_zone_model_closed_forms_are_its_minimisers() {
    // The test's own model against itself: the closed form is the unconstrained minimiser of
    // the variance (gradient zero) and the box form is the minimiser on [0, 1]³ (KKT), so the
    // variance bounds used below are the model's exact optima.
    let m = ThreeZone::new();
    for nbar in [2.0, 20.0, 200.0] {
        let (wu, wb) = (m.unconstrained(nbar), m.boxed(nbar));
        let h = 1e-6;
        for k in 0..3 {
            let mut up = wu;
            up[k] += h;
            let mut dn = wu;
            dn[k] -= h;
            let g = (m.variance(nbar, up) - m.variance(nbar, dn)) / (2.0 * h);
            assert!(
                g.abs() <= 1e-3 * m.variance(nbar, wu),
                "n̄ {nbar}: gradient {g}"
            );
            let mut b = wb;
            b[k] = (b[k] - 1e-3).max(0.0);
            assert!(
                m.variance(nbar, b) >= m.variance(nbar, wb),
                "box not minimal"
            );
        }
        assert!(m.ratio(nbar, wu) <= m.ratio(nbar, wb) + 1e-12);
    }
}

#[test]
fn three_zone_optimal_box_reaches_the_exact_optimum_variance() {
    // The bar, on a scene the weights were not tuned on: with the default frozen map,
    // optimal-box's pixel variance relative to fixed BDD 1 must be within 10 % of the exact
    // box optimum's at n̄ = 2 and 20 and within 25 % at n̄ = 200 (the optimum under the bound
    // 0 ≤ w1 ≤ 1 that every strategy keeps; the unconstrained optimum is reported beside it).
    // The variance model is first checked against the renderer itself: fixed BDD 2 against
    // fixed BDD 1 must match the model's ratio within 4 batch standard errors + 5 %.
    // 64 renders per entry (16×16 pixels, one iteration, r = 0.2), 8 batches for the error
    // bars; the frozen map is the default one (a single pilot pass, as a user gets it), for
    // two pilot seeds.
    let model = ThreeZone::new();
    let scene = small("three-zone-sphere", 16);
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    // The weights themselves are under test, so the plain mixture: the default continuation
    // roulette takes p = 0 on this sphere (J(p) + λp is concave here, every vertex goes all
    // or nothing), which is fixed BDD 1 and says nothing about the weights.
    let entries =
        ["fixed:1", "fixed:2", "optimal-box+always+exact"].map(|e| Entry::parse(e, 1).unwrap());
    for (nbar, slack) in [(2.0, 1.10), (20.0, 1.10), (200.0, 1.25)] {
        for frozen_seed in [0x5EED, 77] {
            let mut base = RenderSettings::from_scene(&scene);
            base.light_paths = model.paths(nbar, 0.2);
            base.radius = 0.2;
            base.iterations = Some(1);
            base.threads = 2;
            base.frozen_seed = Some(frozen_seed);
            let ms = compare(&prepared, &base, &entries, 64, 8, |_| {}).unwrap();
            let (r2, e2) = variance_ratio(&ms[1], &ms[0]);
            let model2 = model.ratio(nbar, [1.0; 3]);
            let (rb, eb) = variance_ratio(&ms[2], &ms[0]);
            let exact_box = model.ratio(nbar, model.boxed(nbar));
            let exact_un = model.ratio(nbar, model.unconstrained(nbar));
            eprintln!(
                "n̄ {nbar} (N {}, pilot {frozen_seed}): fixed:2 {r2:.3} ± {e2:.3} (model {model2:.3}); optimal-box {rb:.3} ± {eb:.3}, exact box {exact_box:.3}, unconstrained {exact_un:.3}",
                base.light_paths
            );
            assert!(
                (r2 - model2).abs() <= 4.0 * e2 + 0.05 * model2,
                "n̄ {nbar}: the variance model does not describe the renderer ({r2} vs {model2})"
            );
            assert!(
                rb <= slack * exact_box,
                "n̄ {nbar}: optimal-box {rb} ± {eb} is not within {slack} of the exact box optimum {exact_box}"
            );
        }
    }
}

#[test]
fn three_zone_weights_match_the_box_closed_form() {
    // Mean w1 per band over 64 camera vertices × 64 continuations, default frozen map, against
    // the exact box weights. This is a regression guard, not the bar (the variance test above
    // is): the means are 2–5 % above the exact weights at n̄ = 2 and 20 (measured 0.529/0.772
    // and 0.317/0.550 against 0.516/0.746 and 0.302/0.523 — not explained yet; the 1/√256
    // noise of the frozen sums and the Jensen bias of 1/η̂ account for under 1 %), and 2–5 %
    // below at n̄ = 200. The tolerance, 8 % of the exact weight + 3 standard errors of the
    // mean, was set above those measurements: it catches a return of the old failure (the raw
    // sums missed by 2× and more at n̄ = 200), not a few per cent.
    let model = ThreeZone::new();
    let scene = small("three-zone-sphere", 16);
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    for nbar in [2.0, 20.0, 200.0] {
        let mut s = RenderSettings::from_scene(&scene);
        s.strategy = Strategy::OptimalBox;
        s.light_paths = model.paths(nbar, 0.2);
        s.radius = 0.2;
        s.threads = 2;
        let got = weights_per_band(&scene, &prepared, &s);
        let exact = model.boxed(nbar);
        for k in 0..3 {
            let (mean, sd, count) = got[k];
            let tol = 0.08 * exact[k] + 3.0 * sd / (count as f64).sqrt();
            eprintln!(
                "n̄ {nbar} band {k}: w1 {mean:.4} (sd {sd:.3}, {count}) vs exact {:.4}",
                exact[k]
            );
            assert!(
                (mean - exact[k]).abs() <= tol,
                "n̄ {nbar} band {k}: {mean} vs {}",
                exact[k]
            );
        }
    }
}

const WHITE_SPHERE: &str = r#"
name = "white-sphere"
meshes = []
[camera]
position = [0.0, 0.0, 0.0]
forward = [0.0, 0.0, -1.0]
up = [0.0, 1.0, 0.0]
hfov_deg = 90.0
width = 8
height = 8
[[materials]]
name = "wall"
type = "lambert"
kd = [1.0, 1.0, 1.0]
[[spheres]]
center = [0.0, 0.0, 0.0]
radius = 1.0
material = "wall"
subdivisions = 5
inside = true
[[lights]]
type = "point"
position = [0.0, 0.0, 0.0]
intensity = [1.0, 1.0, 1.0]
"#;

/// A closed unit box of ideal mirrors over an albedo-1 Lambertian floor, a point light inside.
const MIRROR_BOX: &str = r#"
name = "mirror-box"
spheres = []
[camera]
position = [0.5, 0.5, 0.9]
forward = [0.0, 0.0, -1.0]
up = [0.0, 1.0, 0.0]
hfov_deg = 60.0
width = 8
height = 8
[[materials]]
name = "floor"
type = "lambert"
kd = [1.0, 1.0, 1.0]
[[materials]]
name = "mirror"
type = "mirror"
[[meshes]]
material = "floor"
vertices = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]
quads = [[0, 1, 2, 3]]
[[meshes]]
material = "mirror"
vertices = [[0.0, 0.0, 1.0], [0.0, 1.0, 1.0], [1.0, 1.0, 1.0], [1.0, 0.0, 1.0]]
quads = [[0, 1, 2, 3]]
[[meshes]]
material = "mirror"
vertices = [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [1.0, 0.0, 0.0]]
quads = [[0, 1, 2, 3]]
[[meshes]]
material = "mirror"
vertices = [[0.0, 1.0, 0.0], [1.0, 1.0, 0.0], [1.0, 1.0, 1.0], [0.0, 1.0, 1.0]]
quads = [[0, 1, 2, 3]]
[[meshes]]
material = "mirror"
vertices = [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]]
quads = [[0, 1, 2, 3]]
[[meshes]]
material = "mirror"
vertices = [[1.0, 0.0, 0.0], [1.0, 0.0, 1.0], [1.0, 1.0, 1.0], [1.0, 1.0, 0.0]]
quads = [[0, 1, 2, 3]]
[[lights]]
type = "point"
position = [0.5, 0.5, 0.5]
intensity = [1.0, 1.0, 1.0]
"#;

/// A closed level-4 icosphere of albedo 0.9 with a mirror sphere inside and a point light:
/// specular transport between diffuse bounces, and no diffuse surface with an edge (whose
/// gather-ball boundary loss differs between BDDs, see `docs/validation.md`).
const SPHERE_WITH_MIRROR: &str = r#"
name = "sphere-mirror"
meshes = []
[camera]
position = [0.0, 0.0, 0.6]
forward = [0.0, 0.0, -1.0]
up = [0.0, 1.0, 0.0]
hfov_deg = 90.0
width = 8
height = 8
[[materials]]
name = "wall"
type = "lambert"
kd = [0.9, 0.9, 0.9]
[[materials]]
name = "mirror"
type = "mirror"
[[spheres]]
center = [0.0, 0.0, 0.0]
radius = 1.0
material = "wall"
subdivisions = 4
inside = true
[[spheres]]
center = [0.0, -0.3, 0.0]
radius = 0.45
material = "mirror"
subdivisions = 3
[[lights]]
type = "point"
position = [0.0, 0.5, 0.0]
intensity = [1.0, 1.0, 1.0]
"#;

#[test]
fn the_diffuse_depth_cap_counts_only_non_specular_scatterings() {
    // In the closed mirror box over an albedo-1 floor no path ends by roulette; a path that
    // does not escape stops at the cap, and it must have made exactly MAX_LIGHT_BOUNCES = 255
    // non-specular scatterings whatever number of mirror bounces came between them: one
    // DIFFUSE photon (diffuse depth 1..=255) per floor hit after the first. Had specular
    // bounces been counted (the old guard), paths would stop after about a quarter of that.
    let mirror = scene_from(MIRROR_BOX, "mirror-box.toml");
    let out = render(&mirror, |s| {
        s.light_paths = 2000;
        s.radius = 0.05;
    });
    let l = out.stats.light;
    let diffuse = out.stats.photons_by_kind[2];
    let cap = u64::from(bdpm_core::transport::MAX_LIGHT_BOUNCES);
    eprintln!(
        "mirror box: {diffuse} DIFFUSE photons, {} paths, {} at the cap",
        l.paths, l.truncated
    );
    assert!(
        l.truncated >= l.paths - 2,
        "{} of {} paths at the cap",
        l.truncated,
        l.paths
    );
    assert!(
        diffuse >= cap * l.truncated && diffuse <= cap * l.paths,
        "{diffuse} DIFFUSE photons for {} capped paths: expected {cap} per path",
        l.truncated
    );
}

#[test]
fn fixed_bdd_1_and_2_agree_with_specular_transport() {
    // Fixed BDD 1 and 2 estimate the same (truncated) sum, also when mirror bounces come
    // between the diffuse ones. 32 paired renders (same seeds) at 8×8 pixels, 20 000 light
    // paths, r = 0.05; bar: the paired mean difference within 4 standard errors plus 0.5 %
    // for the kernel (on the unit sphere the r²/8 curvature effect is 0.03 %, and the two
    // BDDs gather at different vertices). Measured: −0.75 % ± 0.40 %.
    let scene = scene_from(SPHERE_WITH_MIRROR, "sphere-with-mirror.toml");
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    let entries = ["fixed:1", "fixed:2"].map(|e| Entry::parse(e, 1).unwrap());
    let mut base = RenderSettings::from_scene(&scene);
    base.light_paths = 20_000;
    base.radius = 0.05;
    base.iterations = Some(1);
    base.threads = 2;
    let ms = compare(&prepared, &base, &entries, 32, 4, |_| {}).unwrap();
    let (d, se) = bdpm_host::compare::paired_difference(&ms[1], &ms[0]);
    eprintln!(
        "sphere with mirror: fixed:1 {:.5}, fixed:2 − fixed:1 {d:+.5} ± {se:.5}",
        ms[0].mean
    );
    assert!(
        d.abs() <= 4.0 * se + 0.005 * ms[0].mean,
        "fixed:2 − fixed:1 = {d} ± {se} on a mean of {}",
        ms[0].mean
    );
}

#[test]
fn mirror_box_bdd_difference_is_the_gather_kernel_and_vanishes_with_r() {
    // The closed mirror box over an albedo-0.5 floor (no path near the cap), seen through a
    // narrow view (hfov 20°) so every z_1 lies in the floor's centre, far from the walls:
    // fixed BDD 1 gathers there without any boundary loss (its mean must not depend on r),
    // while fixed BDD 2 gathers at z_2 all over the floor, and the gather ball near a mirror
    // wall loses the part of its disc beyond the floor (up to 8r/3π of the light). So
    // BDD 2 − BDD 1 must be negative and shrink in proportion to r: the difference at
    // r = 0.02 must be 0.2× the one at r = 0.1 within 4 combined standard errors. (With a
    // wide view z_1 also lies near the walls, seen in the mirrors, and the sign flips.)
    // Measured: −3.4 % ± 0.2 % at r = 0.1, −0.9 % ± 0.3 % at r = 0.02.
    let text = MIRROR_BOX
        .replace("kd = [1.0, 1.0, 1.0]", "kd = [0.5, 0.5, 0.5]")
        .replace("hfov_deg = 60.0", "hfov_deg = 20.0");
    let scene = scene_from(&text, "mirror-box-narrow.toml");
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    let entries = ["fixed:1", "fixed:2"].map(|e| Entry::parse(e, 1).unwrap());
    let measure = |r: f32| {
        let mut base = RenderSettings::from_scene(&scene);
        base.light_paths = 20_000;
        base.radius = r;
        base.iterations = Some(1);
        base.threads = 2;
        let ms = compare(&prepared, &base, &entries, 32, 4, |_| {}).unwrap();
        let (d, se) = bdpm_host::compare::paired_difference(&ms[1], &ms[0]);
        eprintln!(
            "mirror box, narrow view, r {r}: fixed:1 {:.5}, fixed:2 − fixed:1 {d:+.5} ± {se:.5}",
            ms[0].mean
        );
        (ms[0].mean, d, se)
    };
    let (m_big, d_big, se_big) = measure(0.1);
    let (m_small, d_small, se_small) = measure(0.02);
    assert!(
        (m_big - m_small).abs() <= 0.005 * m_small,
        "BDD 1 depends on r: {m_big} vs {m_small}"
    );
    assert!(
        d_big < -4.0 * se_big,
        "no boundary loss at r = 0.1: {d_big} ± {se_big}"
    );
    let expected = 0.2 * d_big;
    let se = (se_small.powi(2) + (0.2 * se_big).powi(2)).sqrt();
    assert!(
        (d_small - expected).abs() <= 4.0 * se,
        "r = 0.02: {d_small} ± {se_small}, expected {expected} (0.2 × r = 0.1's)"
    );
}

fn scene_from(text: &str, name: &str) -> Scene {
    let desc = bdpm_host::scene::parse_toml(text, name).unwrap();
    Scene::from_desc(desc, name, Some(text), None).unwrap()
}

fn render(scene: &Scene, f: impl FnOnce(&mut RenderSettings)) -> bdpm_host::render::RenderOutput {
    let prepared = Prepared::new(scene, BuildQuality::Medium).unwrap();
    let mut s = RenderSettings::from_scene(scene);
    s.iterations = Some(1);
    s.threads = 2;
    f(&mut s);
    prepared.render(&s, |_| {}).unwrap()
}

fn assert_clean(label: &str, img: &[[f32; 3]]) {
    let bad = img
        .iter()
        .filter(|p| p.iter().any(|c| !(c.is_finite() && *c >= 0.0)))
        .count();
    assert_eq!(bad, 0, "{label}: {bad} pixels negative or not finite");
}

#[test]
fn frozen_size_bounds_are_ordered_for_every_input() {
    // The old clamp(2048, N) panicked for N < 2048 whenever the probe predicted more than
    // the target count per ball. Every decision must be in range, whatever N and the counts.
    use bdpm_host::render::{FROZEN_TARGET_COUNT, frozen_size_from_counts};
    for n in [1u64, 7, 1000, 2047, 2048, 100_000, 1 << 30] {
        for per_path in [
            0.0,
            1e-9,
            1e-3,
            0.128,
            1.0,
            255.0,
            1e6,
            f64::NAN,
            f64::INFINITY,
        ] {
            let (paths, r) =
                frozen_size_from_counts::<()>(n, 0.05, 4.0 * per_path, || Ok(per_path)).unwrap();
            assert!(
                paths >= 1 && r > 0.0 && r.is_finite(),
                "n {n} per path {per_path}"
            );
            assert!(paths <= n.max(1 << 17) * 16, "n {n}: {paths}");
            if per_path.is_finite() && per_path * n as f64 > FROZEN_TARGET_COUNT {
                assert!(
                    r <= 0.05 && paths <= n,
                    "n {n} per path {per_path}: ({paths}, {r})"
                );
            }
        }
    }
}

#[test]
fn inputs_that_used_to_panic_render_clean_images() {
    // Three inputs that used to exit 101 in the default frozen-map size (the furnace at
    // N = 1000, r = 1; the mirror box with an albedo-1 floor at r = 0.05, N = 2000; an
    // albedo-1 sphere, whose probe stored 255 photons per path and cost their square).
    let furnace = small("furnace-sphere", 8);
    let out = render(&furnace, |s| {
        s.strategy = Strategy::OptimalBox;
        s.light_paths = 1000;
        s.radius = 1.0;
    });
    assert_clean("furnace r = 1", &out.image);
    let mirror = scene_from(MIRROR_BOX, "mirror-box.toml");
    let out = render(&mirror, |s| {
        s.strategy = Strategy::OptimalBox;
        s.light_paths = 2000;
        s.radius = 0.05;
    });
    assert_clean("mirror box", &out.image);
    let white = scene_from(WHITE_SPHERE, "white-sphere.toml");
    let out = render(&white, |s| {
        s.strategy = Strategy::OptimalBox;
        s.light_paths = 300;
        s.radius = 1.0;
    });
    assert_clean("albedo-1 sphere r = 1", &out.image);
}

#[test]
fn closed_scenes_do_not_leak_light_paths() {
    // In a closed albedo-1 sphere (level-5 icosphere, smooth shading normals) roulette never
    // ends a path, so every path that does not escape reaches the 255-bounce cap: escapes =
    // paths − truncated. Bar: under 1e-4 of the paths per 255 bounces (20 000 paths: at most
    // one escape; before the side rule 1.55 % escaped). The closed mirror box (flat faces;
    // its loss came from rays leaving points at inner edges) at most 5e-4 (before: 1.05 %).
    let white = scene_from(WHITE_SPHERE, "white-sphere.toml");
    let out = render(&white, |s| {
        s.light_paths = 20_000;
        s.radius = 0.05;
    });
    let l = out.stats.light;
    eprintln!(
        "albedo-1 sphere: {} of {} paths escaped",
        l.paths - l.truncated,
        l.paths
    );
    assert!((l.paths - l.truncated) as f64 <= 1e-4 * l.paths as f64 + 1.0);
    let mirror = scene_from(MIRROR_BOX, "mirror-box.toml");
    let out = render(&mirror, |s| {
        s.light_paths = 10_000;
        s.radius = 0.05;
    });
    let l = out.stats.light;
    eprintln!(
        "mirror box: {} of {} paths escaped",
        l.paths - l.truncated,
        l.paths
    );
    assert!((l.paths - l.truncated) as f64 <= 5e-4 * l.paths as f64);
}

#[test]
fn no_strategy_writes_a_negative_or_non_finite_pixel_on_any_canonical_scene() {
    // Every built-in scene, every mixing strategy (and the fixed BDDs), one iteration at
    // 24×24 pixels with 20 000 light paths: no pixel may be negative or non-finite. Run by
    // .ci/run again with the core's `debug-checks`, where a negative camera sample panics.
    for name in bdpm_host::scene::builtin::NAMES {
        let scene = small(name, 24);
        let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
        for strategy in [
            Strategy::Fixed,
            Strategy::Optimal,
            Strategy::OptimalBox,
            Strategy::Balance,
            Strategy::Camis,
            Strategy::Constant(1.0),
        ] {
            let mut s = RenderSettings::from_scene(&scene);
            s.iterations = Some(1);
            s.threads = 2;
            s.light_paths = 20_000;
            s.strategy = strategy;
            let out = prepared.render(&s, |_| {}).unwrap();
            assert_clean(&format!("{name} {strategy:?}"), &out.image);
            if strategy == Strategy::OptimalBox {
                // The defaults are the roulette and the memo; the plain mixture too.
                s.continuation = bdpm_host::render::ContinuationRule::Always;
                s.weights = bdpm_host::render::Weights::Exact;
                let out = prepared.render(&s, |_| {}).unwrap();
                assert_clean(&format!("{name} {strategy:?} always exact"), &out.image);
            }
        }
    }
}
