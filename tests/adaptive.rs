//! The mixed BDD/BDD+1 renderer: the partition of unity on one join path through
//! the renderer's own weight functions, weights computed from a frozen map against the
//! closed form of the two-albedo sphere (`docs/method.md` §7.3, P3, with the cap as a third region),
//! the mean of every strategy on the bias-free validation spheres, and measured variance
//! ratios against the §7.3 table.
//!
//! Statistics as in `render.rs`: fixed seeds, error bars from independent runs (or from
//! independent frozen maps), tolerances stated at each check.

use bdpm_core::mis::Strategy;
use bdpm_core::photon::{FLAG_SPECULAR_ORIGIN, Photon, PhotonKind};
use bdpm_core::scene::spawn_ray;
use bdpm_core::transport::mixed::origin_entry;
use bdpm_core::transport::{AreaDirect, ZVertex};
use bdpm_host::accel::BuildQuality;
use bdpm_host::render::{ContinuationRule, FrozenStore, Method, Prepared, RenderSettings, Weights};
use bdpm_host::scene::{MaterialKind, Scene, triangle_area};

use crate::support::{small_builtin as small, with_mixing};

const STRATEGIES: [Strategy; 4] = [
    Strategy::Optimal,
    Strategy::OptimalBox,
    Strategy::Balance,
    Strategy::Constant(0.3),
];

#[test]
fn one_join_path_gets_w0_plus_w1_equal_to_one_exactly() {
    // svcm-point: a glossy floor z_M (Phong n = 90), continuations to diffuse walls, the
    // glossy floor itself, the mirror and the glass. For each third vertex y the camera side
    // (continuation_w1 of its hit record) and the photon side (photon_w0 of a DIFFUSE photon
    // whose recorded origin is that same y) must sum to exactly 1; a specular y gives w1 = 0
    // and a photon from it w0 = 1 (Rule S), whether or not the tracer flagged it.
    let scene = small("svcm-point", 32);
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    for strategy in STRATEGIES {
        let mut s = RenderSettings::from_scene(&scene);
        s.strategy = strategy;
        s.light_paths = 20_000;
        s.threads = 2;
        let mut store = prepared.build_frozen(&s).unwrap();
        with_mixing(&prepared, &s, &mut store, |sv, mx| {
            let mut stack = vec![Default::default(); sv.bvh.stack_len()];
            let mut scratch = vec![Default::default(); 4096];
            let (mut checked, mut specular, mut cached) = (0, 0, 0);
            for py in [20.0f32, 26.0, 30.0] {
                for px in [4.0f32, 12.0, 20.0, 28.0] {
                    let ray = sv.camera.ray(px, py);
                    let hit = sv.bvh.intersect1(&ray, &mut stack);
                    let Some(sp) = sv.surface(&ray, &hit) else {
                        continue;
                    };
                    let bsdf = sv.bsdf(sp.material);
                    if bsdf.is_delta() {
                        continue;
                    }
                    let wo = sp.frame.to_local([-ray.dir[0], -ray.dir[1], -ray.dir[2]]);
                    let z = ZVertex { sp, bsdf, wo };
                    let ctx = mx.context_at(sv, &z, &mut scratch).unwrap();
                    for k in 0..64u32 {
                        let u = [(k % 8) as f32 / 8.0 + 0.03, (k / 8) as f32 / 8.0 + 0.05];
                        let Some(smp) = bsdf.sample_f(wo, u, (k as f32 + 0.5) / 64.0) else {
                            continue;
                        };
                        let r = spawn_ray(sp.position, sp.frame.to_world(smp.wi));
                        let h = sv.bvh.intersect1(&r, &mut stack);
                        let Some(y) = sv.surface(&r, &h) else {
                            continue;
                        };
                        let w1 = mx.continuation_w1(sv, &ctx, &z, &y);
                        let mut p = Photon::new(
                            sp.position,
                            sp.geometric_normal,
                            [0.0, 0.0, -1.0],
                            [1.0; 3],
                            y.position,
                            PhotonKind::Diffuse,
                        );
                        p.origin_prim = y.prim;
                        p.bounces = 1;
                        let w0 = mx.photon_w0(sv, &ctx, &z, &p);
                        // The Lambertian-origin cache (`docs/method.md` rule 4) gives the same
                        // bits as the on-demand evaluation.
                        let entry = origin_entry(sv, &mx.frozen, &p);
                        if matches!(sv.bsdf(y.material), bdpm_core::bsdf::Bsdf::Lambert { .. }) {
                            assert_eq!(entry.weighted, 1);
                            cached += 1;
                        }
                        let w0c = mx.photon_w0_cached(sv, &ctx, &z, &p, Some(&entry));
                        assert_eq!(w0c.to_bits(), w0.to_bits(), "cache {w0c} vs {w0}");
                        assert!(w1.is_finite() && w0.is_finite());
                        assert_eq!(w0 + w1, 1.0, "{strategy:?}: w0 {w0} + w1 {w1}");
                        if sv.bsdf(y.material).is_delta() {
                            specular += 1;
                            assert_eq!(w1, 0.0);
                            p.flags |= FLAG_SPECULAR_ORIGIN;
                            assert_eq!(mx.photon_w0(sv, &ctx, &z, &p), 1.0);
                        }
                        if strategy == Strategy::OptimalBox {
                            assert!((0.0..=1.0).contains(&w1));
                        }
                        checked += 1;
                    }
                }
            }
            assert!(
                checked > 300 && specular > 0 && cached > 100,
                "{checked} paths, {specular} specular, {cached} cached"
            );
        });
    }
}

/// Area fractions and albedos of the validation sphere's regions (wall albedos by material,
/// the emitting cap as albedo 0), and the irradiance per unit flux E/Φ = 1/(A(1 − ā)).
fn regions(scene: &Scene) -> (Vec<(f64, f64)>, f64) {
    let mut by_albedo: Vec<(f64, f64)> = Vec::new();
    let mut area = 0.0;
    for (t, &m) in scene.triangles.iter().zip(&scene.material) {
        let a = f64::from(triangle_area(t));
        area += a;
        let alb = match scene.desc.materials[m as usize].kind {
            MaterialKind::Lambert { kd } => f64::from(kd[0]),
            _ => 0.0,
        };
        match by_albedo.iter_mut().find(|(x, _)| *x == alb) {
            Some(e) => e.1 += a,
            None => by_albedo.push((alb, a)),
        }
    }
    let abar: f64 = by_albedo.iter().map(|(a, w)| a * w).sum::<f64>() / area;
    let phi = by_albedo.iter().map(|&(a, w)| (a, w / area)).collect();
    (phi, 1.0 / (area * (1.0 - abar)))
}

/// P3 with any number of regions: w_k = 1/[(1 − 𝔅)(1 + a_k(1 + n̄))].
fn predicted(phi: &[(f64, f64)], nbar: f64, a_k: f64) -> f64 {
    let b: f64 = phi
        .iter()
        .map(|&(a, p)| p * nbar * a / (1.0 + a * (1.0 + nbar)))
        .sum();
    1.0 / ((1.0 - b) * (1.0 + a_k * (1.0 + nbar)))
}

/// The box optimum by an independent bisection (π-scaled units).
fn predicted_box(phi: &[(f64, f64)], nbar: f64, a_k: f64) -> f64 {
    let d = |a: f64| 1.0 + a * (1.0 + nbar);
    let (mut lo, mut hi) = (0.0, phi.iter().map(|&(a, p)| p * nbar * a).sum::<f64>());
    for _ in 0..200 {
        let g = 0.5 * (lo + hi);
        let f: f64 = phi
            .iter()
            .map(|&(a, p)| p * nbar * a * ((1.0 + g) / d(a)).min(1.0))
            .sum();
        if f > g { lo = g } else { hi = g }
    }
    ((1.0 + 0.5 * (lo + hi)) / d(a_k)).min(1.0)
}

#[test]
fn two_albedo_sphere_weights_from_the_frozen_map_match_the_closed_form() {
    // `docs/method.md` §7.5: camera at the centre looking down (z_M in the 0.1 half), M = 1, r = 0.2,
    // 3-D balls, DIRECT photons own the cap's direct light (as in §7.3's brute force), and
    // N for n̄ ∈ {2, 20, 200}. The weights for y in the top (0.9) and bottom (0.1) halves are
    // averaged over 16 camera vertices × 48 y each, for 4 independent frozen maps of
    // N′ = 40 000 paths (r′ = 0.2); tolerance 4 standard errors of the mean over the maps
    // plus 1 % (the level-5 tessellation and the 3-D ball on facets).
    let scene = small("two-albedo-sphere", 16);
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    let (phi, e_per_flux) = regions(&scene);
    let area = std::f64::consts::PI * 0.2 * 0.2;
    for nbar in [2.0, 20.0, 200.0] {
        let n = (nbar / (area * e_per_flux)).round() as u64;
        // The unconstrained form is checked where this frozen map resolves 1 − 𝔅 (exact
        // 0.85 and 0.23 at n̄ = 2, 20); at n̄ = 200 (exact 0.03 against the 2·𝔅/√K ≈ 0.1
        // statistical floor of 400 frozen photons) it is floor-limited by design, so only the
        // box form is compared there.
        //
        // At n̄ = 200 the self-normalised sums (`mis::LobeNormalisation`) apply; the emitting
        // cap (2.5 % of z_M's lobe, dark) is below their own 2σ_L and is known to them only
        // through the frozen photons' dark counts (`mixed::dark_lobe_count`).
        let strategies: &[Strategy] = if nbar > 100.0 {
            &[Strategy::OptimalBox]
        } else {
            &[Strategy::Optimal, Strategy::OptimalBox]
        };
        for &strategy in strategies {
            let mut per_map: Vec<[f64; 2]> = Vec::new();
            for fseed in 1..=4u64 {
                let mut s = RenderSettings::from_scene(&scene);
                s.strategy = strategy;
                s.light_paths = n;
                s.radius = 0.2;
                s.frozen_paths = 40_000;
                s.frozen_radius = 0.2;
                s.frozen_seed = Some(fseed);
                s.area_direct = AreaDirect::Photons;
                s.threads = 2;
                let mut store = prepared.build_frozen(&s).unwrap();
                let means = with_mixing(&prepared, &s, &mut store, |sv, mx| {
                    let mut stack = vec![Default::default(); sv.bvh.stack_len()];
                    let mut scratch = vec![Default::default(); 1 << 14];
                    let mut acc = [(0.0f64, 0u32); 2];
                    for i in 0..16u32 {
                        let ray = sv
                            .camera
                            .ray(1.5 + (i % 4) as f32 * 4.0, 1.5 + (i / 4) as f32 * 4.0);
                        let hit = sv.bvh.intersect1(&ray, &mut stack);
                        let sp = sv.surface(&ray, &hit).unwrap();
                        let bsdf = sv.bsdf(sp.material);
                        let wo = sp.frame.to_local([-ray.dir[0], -ray.dir[1], -ray.dir[2]]);
                        let z = ZVertex { sp, bsdf, wo };
                        let ctx = mx.context_at(sv, &z, &mut scratch).unwrap();
                        for k in 0..96u32 {
                            let u = [
                                ((k * 7) % 96) as f32 / 96.0 + 0.002,
                                (k as f32 + 0.5) / 96.0,
                            ];
                            let Some(smp) = bsdf.sample_f(wo, u, 0.5) else {
                                continue;
                            };
                            let r = spawn_ray(sp.position, sp.frame.to_world(smp.wi));
                            let h = sv.bvh.intersect1(&r, &mut stack);
                            let Some(y) = sv.surface(&r, &h) else {
                                continue;
                            };
                            let m = sv.arrays.material[y.prim as usize] as usize;
                            let region = match scene.desc.materials[m].kind {
                                MaterialKind::Lambert { kd } if kd[0] > 0.5 => 0,
                                MaterialKind::Lambert { .. } => 1,
                                _ => continue, // the cap
                            };
                            let w = mx.continuation_w1(sv, &ctx, &z, &y);
                            acc[region].0 += w;
                            acc[region].1 += 1;
                        }
                    }
                    acc.map(|(s, c)| s / f64::from(c))
                });
                per_map.push(means);
            }
            for (region, a_k) in [(0usize, 0.9f64), (1, 0.1)] {
                let v: Vec<f64> = per_map.iter().map(|m| m[region]).collect();
                let mean = v.iter().sum::<f64>() / v.len() as f64;
                let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64;
                let se = (var / v.len() as f64).sqrt();
                let expected = if strategy == Strategy::Optimal {
                    // The unconstrained optimum, clipped at 1 like the strategy.
                    predicted(&phi, nbar, a_k).min(1.0)
                } else {
                    predicted_box(&phi, nbar, a_k)
                };
                let tol = 4.0 * se + 0.01 * expected;
                eprintln!(
                    "n̄ {nbar} (N {n}) {strategy:?} a_y {a_k}: w1 {mean:.4} ± {se:.4}, predicted {expected:.4}"
                );
                assert!(
                    (mean - expected).abs() <= tol,
                    "{mean} vs {expected} ± {tol}"
                );
            }
        }
    }
}

/// Mean luminance of the image of each render with seeds 1..=runs.
fn image_means(
    prepared: &Prepared<'_>,
    s: &RenderSettings,
    store: Option<&mut FrozenStore>,
    runs: u64,
) -> Vec<f64> {
    let mut store = store;
    (1..=runs)
        .map(|seed| {
            let mut s = s.clone();
            s.seed = seed;
            let out = match store.as_deref_mut() {
                Some(f) => prepared.render_with_frozen(&s, f, |_| {}).unwrap(),
                None => prepared.render(&s, |_| {}).unwrap(),
            };
            out.image
                .iter()
                .map(|p| f64::from(bdpm_core::sampling::lum(*p)))
                .sum::<f64>()
                / out.image.len() as f64
        })
        .collect()
}

fn mean_se(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

#[test]
fn every_strategy_keeps_the_fixed_bdd_mean_on_the_bias_free_spheres() {
    // `docs/method.md` rule 1: without kernel bias (uniform irradiance, 3-D balls on a sphere)
    // any deterministic weights give the fixed-BDD mean. Furnace and two-albedo spheres, M = 1,
    // NEE and DIRECT-photon ownership; 8 renders each; tolerance 4 combined standard errors.
    for (name, owner) in [
        ("furnace-sphere", AreaDirect::Nee),
        ("two-albedo-sphere", AreaDirect::Photons),
    ] {
        let scene = small(name, 16);
        let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
        let mut base = RenderSettings::from_scene(&scene);
        // n̄ ≈ 20 per gather disc (the default r = 0.2): the regime of `docs/method.md` §7.3.
        base.light_paths = 1_000;
        base.iterations = Some(4);
        base.threads = 2;
        base.area_direct = owner;
        let fixed = mean_se(&image_means(&prepared, &base, None, 8));
        for strategy in [
            Strategy::Optimal,
            Strategy::OptimalBox,
            Strategy::Balance,
            Strategy::Camis,
            Strategy::Constant(1.0),
        ] {
            let mut s = base.clone();
            s.strategy = strategy;
            s.frozen_seed = Some(99);
            let mut store = prepared.build_frozen(&s).unwrap();
            let m = mean_se(&image_means(&prepared, &s, Some(&mut store), 8));
            let se = (fixed.1.powi(2) + m.1.powi(2)).sqrt();
            eprintln!(
                "{name} {owner:?} {strategy:?}: {:.6} ± {:.6} vs fixed {:.6} ± {:.6}",
                m.0, m.1, fixed.0, fixed.1
            );
            assert!(
                (m.0 - fixed.0).abs() <= 4.0 * se,
                "{strategy:?}: {} vs {}",
                m.0,
                fixed.0
            );
        }
    }
}

#[test]
fn mixed_renders_are_deterministic_across_thread_counts() {
    let scene = small("svcm-point", 24);
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    let mut s = RenderSettings::from_scene(&scene);
    s.strategy = Strategy::OptimalBox;
    s.light_paths = 8_000;
    s.iterations = Some(2);
    s.threads = 1;
    let a = prepared.render(&s, |_| {}).unwrap();
    s.threads = 2;
    let b = prepared.render(&s, |_| {}).unwrap();
    let bits = |img: &[[f32; 3]]| {
        img.iter()
            .flat_map(|p| p.map(f32::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&a.image), bits(&b.image));
    assert!(a.stats.frozen_photons > 0);
    assert!(!a.stats.left_out.iter().any(|l| l.contains("frozen map")));
    let _ = Method::Bdpm;
}

#[test]
fn variance_ratios_on_the_two_albedo_sphere_match_the_table() {
    // `docs/method.md` §7.3, n̄ = 20 (N = 1040, r = 0.2, M = 1, DIRECT photons own the cap): the
    // variance of a pixel relative to the optimal weights is 1.198 for w1 ≡ 0 (BDD 1),
    // 5.03 for w1 ≡ 1 (BDD 2), 1.876 for w1 ≡ ½ and 1.014 for the box optimum. Every
    // strategy renders the same R = 480 seeds (common random numbers) with one shared
    // frozen map (N′ = 40 000, r′ = 0.2); per-pixel variances over the seeds are averaged
    // over the 64 pixels. Error bars: the ratio in 12 batches of 40 seeds, standard error of
    // the batch mean. Tolerance: 4 standard errors plus 8 % (the frozen-map weights are
    // estimates; at n̄ = 20 they sit about 1 standard error of 5 % above the exact ones, which
    // moves the ratios by a few per cent).
    let scene = small("two-albedo-sphere", 8);
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    let mut s = RenderSettings::from_scene(&scene);
    s.light_paths = 1040;
    s.radius = 0.2;
    s.iterations = Some(1);
    s.area_direct = AreaDirect::Photons;
    s.frozen_paths = 40_000;
    s.frozen_radius = 0.2;
    s.frozen_seed = Some(7);
    s.threads = 2;
    s.strategy = Strategy::Optimal;
    // The table is of the plain mixture with exact weights (not the default roulette/memo).
    s.continuation = ContinuationRule::Always;
    s.weights = Weights::Exact;
    let mut store = prepared.build_frozen(&s).unwrap();
    let runs = 480u64;
    let batches = 12usize;
    let images = |strategy: Strategy, store: &mut FrozenStore| -> Vec<Vec<f64>> {
        let mut s = s.clone();
        s.strategy = strategy;
        (1..=runs)
            .map(|seed| {
                s.seed = seed;
                let out = if strategy == Strategy::Fixed {
                    prepared.render(&s, |_| {}).unwrap()
                } else {
                    prepared.render_with_frozen(&s, store, |_| {}).unwrap()
                };
                out.image
                    .iter()
                    .map(|p| f64::from(bdpm_core::sampling::lum(*p)))
                    .collect()
            })
            .collect()
    };
    // Mean over pixels of the per-pixel variance over the runs of one batch.
    let batch_var = |imgs: &[Vec<f64>]| -> f64 {
        let n = imgs.len() as f64;
        let px = imgs[0].len();
        (0..px)
            .map(|p| {
                let m = imgs.iter().map(|i| i[p]).sum::<f64>() / n;
                imgs.iter().map(|i| (i[p] - m).powi(2)).sum::<f64>() / (n - 1.0)
            })
            .sum::<f64>()
            / px as f64
    };
    let reference = images(Strategy::Optimal, &mut store);
    let per = runs as usize / batches;
    for (strategy, expected) in [
        (Strategy::Fixed, 1.198),
        (Strategy::Constant(1.0), 5.03),
        (Strategy::Constant(0.5), 1.876),
        (Strategy::OptimalBox, 1.014),
    ] {
        let other = images(strategy, &mut store);
        let ratios: Vec<f64> = (0..batches)
            .map(|b| {
                let r = b * per..(b + 1) * per;
                batch_var(&other[r.clone()]) / batch_var(&reference[r])
            })
            .collect();
        let (m, se) = mean_se(&ratios);
        let tol = 4.0 * se + 0.08 * expected;
        eprintln!(
            "Var({strategy:?})/Var(optimal) = {m:.3} ± {se:.3}, table {expected}, tolerance {tol:.3}"
        );
        assert!(
            (m - expected).abs() <= tol,
            "{strategy:?}: {m} vs {expected} ± {tol}"
        );
    }
}

#[test]
fn furnace_weights_are_one_over_one_plus_a_and_one_over_one_plus_a_squared_with_exact_l0() {
    // `docs/method.md` §7.2 / P1: uniform irradiance, one albedo a = 0.5 ⇒ w1* = 1/(1 + a) = 2/3 for
    // every photon density, with DIRECT photons owning the cap's light. With a point light at
    // the centre and exact L0 (`docs/method.md` rule 17; DIRECT photons of a delta light are
    // not gathered, so λ = a²/π) ⇒ w1* = 1/(1 + a²) = 0.8. Weights averaged over 16 camera
    // vertices × 96 directions for 4 frozen maps; tolerance 4 standard errors + 1 %. At
    // n̄ ≈ 2 (N = 100): P1 holds for every n̄, and there 1 − 𝔅 ≈ 0.5, so the weights are not
    // dominated by the photon-count noise of 𝔅̂ (at n̄ = 20, 1 − 𝔅 ≈ 0.1 and a 3 % count
    // fluctuation moves w1 by 25 %: the catastrophic difference of `docs/method.md` §5.3).
    use bdpm_host::scene::LightDesc;
    let base = small("furnace-sphere", 16);
    let mut desc = base.desc.clone();
    desc.spheres[0].cap = None;
    desc.lights = vec![LightDesc::Point {
        position: [0.0; 3],
        intensity: [1.0 / (4.0 * std::f32::consts::PI); 3],
    }];
    let point = Scene::from_desc(desc, "test:furnace-point-light", None, None).unwrap();
    for (scene, owner, expected) in [
        (&base, AreaDirect::Photons, 1.0 / 1.5),
        (&point, AreaDirect::Nee, 1.0 / 1.25),
    ] {
        let prepared = Prepared::new(scene, BuildQuality::Medium).unwrap();
        for strategy in [Strategy::Optimal, Strategy::OptimalBox] {
            let mut per_map = Vec::new();
            for fseed in 1..=4u64 {
                let mut s = RenderSettings::from_scene(scene);
                s.strategy = strategy;
                s.light_paths = 100;
                s.radius = 0.2;
                s.frozen_paths = 20_000;
                s.frozen_radius = 0.2;
                s.frozen_seed = Some(fseed);
                s.area_direct = owner;
                s.threads = 2;
                let mut store = prepared.build_frozen(&s).unwrap();
                let m = with_mixing(&prepared, &s, &mut store, |sv, mx| {
                    let mut stack = vec![Default::default(); sv.bvh.stack_len()];
                    let mut scratch = vec![Default::default(); 1 << 14];
                    let (mut sum, mut n) = (0.0f64, 0u32);
                    for i in 0..16u32 {
                        let ray = sv
                            .camera
                            .ray(1.5 + (i % 4) as f32 * 4.0, 1.5 + (i / 4) as f32 * 4.0);
                        let hit = sv.bvh.intersect1(&ray, &mut stack);
                        let sp = sv.surface(&ray, &hit).unwrap();
                        let bsdf = sv.bsdf(sp.material);
                        let wo = sp.frame.to_local([-ray.dir[0], -ray.dir[1], -ray.dir[2]]);
                        let z = ZVertex { sp, bsdf, wo };
                        let ctx = mx.context_at(sv, &z, &mut scratch).unwrap();
                        for k in 0..96u32 {
                            let u = [
                                ((k * 7) % 96) as f32 / 96.0 + 0.002,
                                (k as f32 + 0.5) / 96.0,
                            ];
                            let Some(smp) = bsdf.sample_f(wo, u, 0.5) else {
                                continue;
                            };
                            let r = spawn_ray(sp.position, sp.frame.to_world(smp.wi));
                            let h = sv.bvh.intersect1(&r, &mut stack);
                            let Some(y) = sv.surface(&r, &h) else {
                                continue;
                            };
                            if !matches!(sv.bsdf(y.material), bdpm_core::bsdf::Bsdf::Lambert { kd } if kd[0] > 0.0)
                            {
                                continue; // the emitting cap
                            }
                            sum += mx.continuation_w1(sv, &ctx, &z, &y);
                            n += 1;
                        }
                    }
                    sum / f64::from(n)
                });
                per_map.push(m);
            }
            let (mean, se) = mean_se(&per_map);
            eprintln!(
                "{} {owner:?} {strategy:?}: w1 {mean:.4} ± {se:.4}, expected {expected:.4}",
                scene.source
            );
            assert!(
                (mean - expected).abs() <= 4.0 * se + 0.01 * expected,
                "{mean} vs {expected}"
            );
        }
    }
}
