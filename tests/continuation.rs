//! The cost-aware parts of the mixture: the continuation roulette (`--continuation
//! roulette`), the cheap-weights memo (`--weights cached`) and the CAMIS baseline
//! (`--strategy camis`).
//!
//! * The roulette only changes how often the z_{M+1} continuation is traced, dividing what
//!   it gathers by the survival probability p, so it must keep the mixture's mean: checked
//!   on a bias-free sphere against fixed BDD (where every unbiased estimator has the same
//!   mean) with a cost chosen so that 0 < p < 1 really occurs, and on svcm-point as paired
//!   differences against the plain mixture at equal seeds (both have the same kernel bias).
//! * The memo makes the weight a function of (cell, direction bin) instead of the exact
//!   point, but one function that both sides of a join path call: w0 + w1 = 1 stays exact.
//! * Both stay deterministic across thread counts.
//!
//! Statistics as in `render.rs`: fixed seeds, error bars from independent runs, tolerance
//! 4 standard errors stated at each check.

use bdpm_core::bsdf::Bsdf;
use bdpm_core::mis::{BallTerm, Strategy};
use bdpm_core::photon::{Photon, PhotonKind};
use bdpm_core::scene::spawn_ray;
use bdpm_core::transport::mixed::Continuation;
use bdpm_core::transport::weight_cache::{CacheSlot, OriginSlot};
use bdpm_core::transport::{Mixing, ZVertex};
use bdpm_host::accel::BuildQuality;
use bdpm_host::render::{
    ContinuationRule, Prepared, RenderSettings, Weights, roulette_exchange_rate,
};

use crate::support::{small_builtin as small, with_mixing_opts};

/// Mean luminance of an image.
fn mean_lum(img: &[[f32; 3]]) -> f64 {
    img.iter()
        .map(|p| f64::from(bdpm_core::sampling::lum(*p)))
        .sum::<f64>()
        / img.len() as f64
}

fn mean_se(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

/// The camera's first vertices on a grid of `side`×`side` pixel centres that are
/// non-specular, with their view directions.
fn first_vertices(sv: &bdpm_core::scene::SceneView<'_>, side: u32) -> Vec<ZVertex> {
    let (w, h) = (sv.camera.width() as f32, sv.camera.height() as f32);
    let mut stack = vec![Default::default(); sv.bvh.stack_len()];
    let mut out = Vec::new();
    for j in 0..side {
        for i in 0..side {
            let ray = sv.camera.ray(
                (i as f32 + 0.5) / side as f32 * w,
                (j as f32 + 0.5) / side as f32 * h,
            );
            let hit = sv.bvh.intersect1(&ray, &mut stack);
            let Some(sp) = sv.surface(&ray, &hit) else {
                continue;
            };
            let bsdf = sv.bsdf(sp.material);
            if bsdf.is_delta() {
                continue;
            }
            let wo = sp.frame.to_local([-ray.dir[0], -ray.dir[1], -ray.dir[2]]);
            out.push(ZVertex { sp, bsdf, wo });
        }
    }
    out
}

/// Survival probabilities the roulette picks at the first vertices (Lambertian ones).
fn survivals(sv: &bdpm_core::scene::SceneView<'_>, mx: &Mixing<'_>) -> Vec<f64> {
    let mut scratch = vec![BallTerm::default(); 1 << 14];
    first_vertices(sv, 16)
        .iter()
        .filter(|z| matches!(z.bsdf, Bsdf::Lambert { .. }))
        .map(|z| mx.context_at(sv, z, &mut scratch).unwrap().survival)
        .collect()
}

#[test]
fn roulette_keeps_the_fixed_mean_on_the_bias_free_sphere() {
    // The two-albedo sphere (M = 1, 3-D balls on a sphere under uniform irradiance) has no
    // kernel bias, so fixed BDD and any unbiased mixture share one mean. The cost ratio is
    // the first of a ladder at which the roulette skips the continuation at a quarter to
    // three quarters of the probed vertices. 8 renders each, tolerance 4 combined standard
    // errors.
    let scene = small("two-albedo-sphere", 16);
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    let mut base = RenderSettings::from_scene(&scene);
    base.light_paths = 1_000;
    base.iterations = Some(4);
    base.threads = 2;
    let mut s = base.clone();
    s.strategy = Strategy::OptimalBox;
    s.frozen_seed = Some(99);
    let mut store = prepared.build_frozen(&s).unwrap();
    let lambda1 = with_mixing_opts(
        &prepared,
        &s,
        &mut store,
        Continuation::Always,
        None,
        |sv, mx| roulette_exchange_rate(sv, mx, 1.0).unwrap(),
    );
    assert!(lambda1 > 0.0, "λ at cost 1: {lambda1}");
    let floor = 1.0 / 16.0;
    let mut chosen = None;
    for cost in (0..48).map(|k| 0.02f32 * 1.1f32.powi(k)) {
        let roulette = Continuation::Roulette {
            floor,
            lambda: lambda1 * cost,
        };
        let p = with_mixing_opts(&prepared, &s, &mut store, roulette, None, |sv, mx| {
            survivals(sv, mx)
        });
        assert!(!p.is_empty());
        // Every choice is 0 or a power of two down to the floor.
        for &x in &p {
            assert!(
                x == 0.0 || ((f64::from(floor)..=1.0).contains(&x) && x.log2().fract() == 0.0),
                "survival {x}"
            );
        }
        let zero = p.iter().filter(|&&x| x == 0.0).count();
        eprintln!("cost {cost}: {zero} of {} vertices with p = 0", p.len());
        // On this sphere J(p) + λp is concave in p (the w1 branch's mean is most of its
        // second moment), so the roulette is all-or-nothing: look for a cost at which it
        // skips a good share of the vertices and keeps the rest.
        if zero * 4 >= p.len() && zero * 4 <= 3 * p.len() {
            chosen = Some(cost);
            break;
        }
    }
    let cost = chosen.expect("no cost ratio skips between a quarter and three quarters");
    let means = |s: &RenderSettings| -> Vec<f64> {
        (1..=8)
            .map(|seed| {
                let mut s = s.clone();
                s.seed = seed;
                mean_lum(&prepared.render(&s, |_| {}).unwrap().image)
            })
            .collect()
    };
    let fixed = mean_se(&means(&base));
    for weights in [Weights::Exact, Weights::Cached] {
        let mut r = s.clone();
        r.continuation = ContinuationRule::Roulette {
            floor,
            cost_ratio: cost,
        };
        r.weights = weights;
        let m = mean_se(&means(&r));
        let se = (fixed.1.powi(2) + m.1.powi(2)).sqrt();
        eprintln!(
            "roulette (cost {cost}, {weights:?}): {:.6} ± {:.6} vs fixed {:.6} ± {:.6}",
            m.0, m.1, fixed.0, fixed.1
        );
        assert!(
            (m.0 - fixed.0).abs() <= 4.0 * se,
            "{weights:?}: {} vs {}",
            m.0,
            fixed.0
        );
    }
}

#[test]
fn roulette_keeps_the_mixture_mean_at_equal_seeds_on_svcm_point() {
    // Paired runs: the same seed gives the same light paths to the plain mixture and to the
    // roulette, so their image means are correlated and the paired difference has a small
    // error bar. Both carry the same kernel bias; the roulette must add none. 8 seeds,
    // tolerance 4 standard errors of the mean difference. The roulette must really be active:
    // some first vertices skip the continuation (p = 0) and some keep it with 0 < p < 1,
    // where the 1/p scaling of what it gathers matters.
    let scene = small("svcm-point", 24);
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    let mut s = RenderSettings::from_scene(&scene);
    s.strategy = Strategy::OptimalBox;
    s.light_paths = 8_000;
    s.iterations = Some(2);
    s.threads = 2;
    s.frozen_seed = Some(7);
    // The plain mixture (the defaults are the roulette and the memo), against the roulette
    // with the same exact weights: only the continuation differs.
    s.continuation = ContinuationRule::Always;
    s.weights = Weights::Exact;
    let mut store = prepared.build_frozen(&s).unwrap();
    let (zero, fractional) = with_mixing_opts(
        &prepared,
        &s,
        &mut store,
        Continuation::Always,
        None,
        |sv, mx| {
            let lambda = roulette_exchange_rate(sv, mx, 1.0).unwrap();
            let roulette = Continuation::Roulette {
                floor: 1.0 / 16.0,
                lambda,
            };
            let rx = Mixing {
                continuation: roulette,
                ..*mx
            };
            let p = survivals(sv, &rx);
            let fractional = p.iter().filter(|&&x| x > 0.0 && x < 1.0).count();
            eprintln!(
                "{} vertices: {} at p = 0, {fractional} at 0 < p < 1",
                p.len(),
                p.iter().filter(|&&x| x == 0.0).count()
            );
            (p.iter().filter(|&&x| x == 0.0).count(), fractional)
        },
    );
    assert!(
        zero > 0 && fractional > 0,
        "{zero} vertices at p = 0, {fractional} at 0 < p < 1"
    );
    let mut r = s.clone();
    r.continuation = ContinuationRule::Roulette {
        floor: 1.0 / 16.0,
        cost_ratio: 1.0,
    };
    let diffs: Vec<f64> = (1..=8)
        .map(|seed| {
            let (mut a, mut b) = (s.clone(), r.clone());
            a.seed = seed;
            b.seed = seed;
            let ma = mean_lum(
                &prepared
                    .render_with_frozen(&a, &mut store, |_| {})
                    .unwrap()
                    .image,
            );
            let mb = mean_lum(
                &prepared
                    .render_with_frozen(&b, &mut store, |_| {})
                    .unwrap()
                    .image,
            );
            mb - ma
        })
        .collect();
    let (d, se) = mean_se(&diffs);
    eprintln!("roulette − mixture: {d:.6} ± {se:.6}");
    assert!(d.abs() <= 4.0 * se, "mean difference {d} ± {se}");
}

#[test]
fn memoised_weights_keep_w0_plus_w1_equal_to_one_on_join_paths() {
    // As `adaptive::one_join_path_gets_w0_plus_w1_equal_to_one_exactly`, with the memo on
    // and with the roulette: the camera side (continuation_w1) and the photon side (photon_w0
    // of a DIFFUSE photon whose origin is the continuation's hit) read the same memo entry.
    let scene = small("svcm-point", 32);
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    for strategy in [Strategy::OptimalBox, Strategy::Optimal] {
        let mut s = RenderSettings::from_scene(&scene);
        s.strategy = strategy;
        s.light_paths = 20_000;
        s.threads = 2;
        let mut store = prepared.build_frozen(&s).unwrap();
        let slots: Vec<CacheSlot> = (0..1 << 16).map(|_| CacheSlot::new()).collect();
        for roulette in [false, true] {
            let (checked, memo_entries) = with_mixing_opts(
                &prepared,
                &s,
                &mut store,
                Continuation::Always,
                Some(&slots),
                |sv, mx| {
                    let continuation = if roulette {
                        Continuation::Roulette {
                            floor: 1.0 / 16.0,
                            lambda: roulette_exchange_rate(sv, mx, 1.0).unwrap(),
                        }
                    } else {
                        Continuation::Always
                    };
                    if let Some(c) = &mx.cache {
                        c.clear();
                    }
                    let mx = Mixing {
                        continuation,
                        ..*mx
                    };
                    assert!(mx.cache.is_some());
                    let mut stack = vec![Default::default(); sv.bvh.stack_len()];
                    let mut scratch = vec![BallTerm::default(); 1 << 14];
                    let mut checked = 0;
                    for z in first_vertices(sv, 8) {
                        let ctx = mx.context_at(sv, &z, &mut scratch).unwrap();
                        // A second lookup reads the memo and gives the same context.
                        assert_eq!(mx.context_at(sv, &z, &mut scratch).unwrap(), ctx);
                        for k in 0..16u32 {
                            let u = [(k % 4) as f32 / 4.0 + 0.1, (k / 4) as f32 / 4.0 + 0.07];
                            let Some(smp) = z.bsdf.sample_f(z.wo, u, (k as f32 + 0.5) / 16.0)
                            else {
                                continue;
                            };
                            let r = spawn_ray(z.sp.position, z.sp.frame.to_world(smp.wi));
                            let h = sv.bvh.intersect1(&r, &mut stack);
                            let Some(y) = sv.surface(&r, &h) else {
                                continue;
                            };
                            let w1 = mx.continuation_w1(sv, &ctx, &z, &y);
                            let mut p = Photon::new(
                                z.sp.position,
                                z.sp.geometric_normal,
                                [0.0, 0.0, -1.0],
                                [1.0; 3],
                                y.position,
                                PhotonKind::Diffuse,
                            );
                            p.origin_prim = y.prim;
                            p.bounces = 1;
                            let w0 = mx.photon_w0(sv, &ctx, &z, &p);
                            assert!(w1.is_finite() && (0.0..=1.0).contains(&w1), "w1 {w1}");
                            assert_eq!(w0 + w1, 1.0, "{strategy:?} memo: w0 {w0} + w1 {w1}");
                            // The photon side through the per-photon origin memo (as the
                            // render's gathers read it): the entry it computes at the first
                            // gather and reads back at the next gives the same w0.
                            let slot = OriginSlot::new();
                            for _ in 0..2 {
                                let e = slot.get_or_compute(|| mx.origin_entry(sv, &p));
                                let w0m = mx.photon_w0_cached(sv, &ctx, &z, &p, Some(&e));
                                assert_eq!(w0m.to_bits(), w0.to_bits(), "origin memo");
                            }
                            // And the render's entry point, which also keeps the sums of a
                            // glossy origin's bin in the slot (the floor here).
                            let slot = OriginSlot::new();
                            for _ in 0..2 {
                                let w0m = mx.photon_w0_memo(sv, &ctx, &z, &p, &slot);
                                assert_eq!(w0m.to_bits(), w0.to_bits(), "origin memo");
                            }
                            if ctx.survival == 0.0 {
                                assert_eq!(w1, 0.0);
                            }
                            checked += 1;
                        }
                    }
                    (checked, mx.cache.as_ref().map_or(0, |c| c.occupied()))
                },
            );
            assert!(checked > 200, "{checked} join paths");
            assert!(memo_entries > 0, "the memo was never filled");
        }
    }
}

#[test]
fn roulette_and_memo_renders_are_deterministic_across_thread_counts() {
    let scene = small("svcm-point", 24);
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    for strategy in [Strategy::OptimalBox, Strategy::Camis] {
        let mut s = RenderSettings::from_scene(&scene);
        s.strategy = strategy;
        s.light_paths = 8_000;
        s.iterations = Some(2);
        s.continuation = ContinuationRule::Roulette {
            floor: 1.0 / 16.0,
            cost_ratio: 1.0,
        };
        s.weights = Weights::Cached;
        s.threads = 1;
        let a = prepared.render(&s, |_| {}).unwrap();
        s.threads = 2;
        let b = prepared.render(&s, |_| {}).unwrap();
        let bits = |img: &[[f32; 3]]| {
            img.iter()
                .flat_map(|p| p.map(f32::to_bits))
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&a.image), bits(&b.image), "{strategy:?}");
        if strategy == Strategy::OptimalBox {
            assert!(a.stats.roulette_lambda > 0.0);
            assert!(a.stats.memo_entries > 0 && a.stats.memo_slots > 0);
        }
    }
}

#[test]
fn camis_weights_are_a_partition_of_unity_in_the_unit_interval() {
    // CAMIS needs no frozen map; its weight still is one function of (z, v, y) for both sides.
    let scene = small("svcm-point", 32);
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    let mut s = RenderSettings::from_scene(&scene);
    s.strategy = Strategy::Camis;
    s.threads = 2;
    let mut store = prepared.build_frozen(&s).unwrap();
    assert!(store.photons.is_empty(), "CAMIS built a frozen map");
    with_mixing_opts(
        &prepared,
        &s,
        &mut store,
        Continuation::Always,
        None,
        |sv, mx| {
            let mut stack = vec![Default::default(); sv.bvh.stack_len()];
            let (mut checked, mut positive) = (0, 0);
            for (i, z) in first_vertices(sv, 8).into_iter().enumerate() {
                // Primary and deeper z_M, dense and sparse prefixes.
                let prefix = [1.0, 1e-3, 0.0][i % 3];
                let ctx = bdpm_core::mis::WeightContext::camis(prefix, i % 2 == 0, 1e-4, 8_000);
                for k in 0..16u32 {
                    let u = [(k % 4) as f32 / 4.0 + 0.1, (k / 4) as f32 / 4.0 + 0.07];
                    let Some(smp) = z.bsdf.sample_f(z.wo, u, 0.5) else {
                        continue;
                    };
                    let r = spawn_ray(z.sp.position, z.sp.frame.to_world(smp.wi));
                    let h = sv.bvh.intersect1(&r, &mut stack);
                    let Some(y) = sv.surface(&r, &h) else {
                        continue;
                    };
                    let w1 = mx.continuation_w1(sv, &ctx, &z, &y);
                    let mut p = Photon::new(
                        z.sp.position,
                        z.sp.geometric_normal,
                        [0.0, 0.0, -1.0],
                        [1.0; 3],
                        y.position,
                        PhotonKind::Diffuse,
                    );
                    p.origin_prim = y.prim;
                    p.bounces = 1;
                    let w0 = mx.photon_w0(sv, &ctx, &z, &p);
                    assert!((0.0..=1.0).contains(&w1), "w1 {w1}");
                    assert_eq!(w0 + w1, 1.0, "camis: w0 {w0} + w1 {w1}");
                    if sv.bsdf(y.material).is_delta() {
                        assert_eq!(w1, 0.0);
                    }
                    if w1 > 0.0 {
                        positive += 1;
                    }
                    checked += 1;
                }
            }
            assert!(
                checked > 200 && positive > 0,
                "{checked} paths, {positive} with w1 > 0"
            );
        },
    );
}
