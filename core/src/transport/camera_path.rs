//! The camera pass of BDPM with a fixed backward diffuse depth M (`docs/method.md` §2.2 with the
//! ownership table of `docs/method.md` (ownership table), summarised in the module note of
//! [`crate::transport`]).
//!
//! One call traces one camera sample from its primary ray: specular vertices are passed
//! through (they do not count toward M); at each non-specular vertex z_m, m = 1..M, it adds
//! the throughput times
//!
//! * L0 of the delta lights (shadow rays, specular surfaces opaque) — `docs/method.md` eq. (2),
//!   first sum;
//! * NEE of the area and environment lights with power-heuristic MIS, plus the
//!   BSDF-sampled half when the continuation from z_m hits the light directly
//!   (`docs/method.md` rule 7) — or, under [`AreaDirect::Photons`], their DIRECT photons;
//! * CAUSTIC photons, and at z_M only, DIFFUSE photons — `docs/method.md` eq. (2), second sum with
//!   w0 = 1.
//!
//! At z_M the path stops; when NEE owns some light it first traces the continuation from z_M
//! one segment, for the BSDF-sampled half of z_M's NEE only. Camera paths use no Russian
//! roulette (the BDD bounds their non-specular length; [`MAX_CAMERA_VERTICES`] bounds
//! specular chains).

use super::mixed::{Continuation, Mixing, ZVertex};
use super::{
    AreaDirect, MAX_CAMERA_VERTICES, PhotonMaps, add_scaled, emission_found, emission_mis_weight,
    gather_sum, gathered_direct_or_caustic, mul3, nee_area, within_depth_cap,
};
use crate::bsdf::Bsdf;
use crate::bvh::StackEntry;
use crate::direct::direct_delta;
use crate::error::CapacityError;
use crate::geometry::{Hit, Ray};
use crate::mis::{BallTerm, Strategy, WeightContext};
use crate::photon::{KindMask, PhotonKind};
use crate::rng::KeyedRng;
use crate::scene::SceneView;
use crate::scene::SurfacePoint;

/// Settings of the camera pass.
///
/// # Examples
/// ```
/// use bdpm_core::transport::{AreaDirect, CameraConfig};
/// let c = CameraConfig::default();
/// assert_eq!((c.bdd, c.area_direct), (1, AreaDirect::Nee));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CameraConfig {
    /// The backward diffuse depth M (`≥ 1`; 0 reads as 1).
    pub bdd: u32,
    /// Who owns the direct light of area and environment lights.
    pub area_direct: AreaDirect,
}

impl Default for CameraConfig {
    fn default() -> Self {
        Self {
            bdd: 1,
            area_direct: AreaDirect::Nee,
        }
    }
}

/// How the current ray was produced, for the emission it finds.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Came {
    /// From the camera, possibly through specular vertices only: emission counts fully.
    Camera,
    /// Sampled by the BSDF of a non-specular vertex with this solid-angle pdf: emission is
    /// the BSDF half of that vertex's NEE (when NEE owns the light).
    NonSpecular(f32),
    /// Through a specular vertex after a non-specular one: CAUSTIC photons own it.
    Specular,
}

/// What happens after z_M.
#[derive(Clone, Copy, Debug)]
enum Tail {
    /// Still walking towards z_M.
    Walking,
    /// z_M is done; the continuation is traced for the BSDF half of z_M's NEE only.
    NeeHalf,
    /// Mixed strategy: the continuation finds the third vertex; a non-specular one is
    /// z_{M+1}, gathered with weight w1(z_M, v, z_{M+1}).
    Mixed(WeightContext, ZVertex),
}

/// Radiance of one camera sample along `ray` (RGB), estimated by BDPM with BDD = M
/// (`mixing = None`) or by the mixture of BDD = M and M+1 (`docs/method.md` eq. 2 with
/// `docs/method.md` (ownership table)): DIFFUSE photons at z_M scaled by `w0 = 1 − w1(z_M, v, y_j)`
/// (their origin y_j), and everything gathered at z_{M+1} — L0, NEE by light sampling only
/// (nothing is traced beyond z_{M+1}), DIRECT/CAUSTIC/DIFFUSE photons — scaled by
/// `w1(z_M, v, z_{M+1})`. Every DIFFUSE gather at the m-th non-specular vertex keeps the
/// photons with diffuse depth `d + m − 1 ≤ MAX_LIGHT_BOUNCES` ([`within_depth_cap`], rule 6),
/// so all strategies estimate the same truncated sum. Direct light,
/// DIRECT and CAUSTIC photons at z_1..z_M, and the BSDF half of z_M's NEE keep weight 1.
///
/// `first_hit` is the primary hit if the caller already traced it (e.g. as part of a packet;
/// it must be the closest hit of `ray`), else `None`. `stack` needs `scene.bvh.stack_len()`
/// entries (shorter: every ray misses). `rng` supplies the BSDF and NEE samples. `scratch`
/// holds the weight context's terms (unused without mixing).
///
/// # Errors
/// `CapacityError` when `scratch` is too short for the frozen photons around z_M; retry the
/// sample from a copy of `rng` taken before the call with a scratch of `needed` entries.
#[allow(clippy::too_many_arguments)]
pub fn trace_camera_sample(
    scene: &SceneView<'_>,
    maps: &PhotonMaps<'_>,
    cfg: &CameraConfig,
    mixing: Option<&Mixing<'_>>,
    rng: &mut KeyedRng,
    ray: Ray,
    first_hit: Option<Hit>,
    stack: &mut [StackEntry],
    scratch: &mut [BallTerm],
) -> Result<[f32; 3], CapacityError> {
    let bdd = cfg.bdd.max(1);
    let nee_on = cfg.area_direct == AreaDirect::Nee && scene.features.area_lights;
    let photon_direct = cfg.area_direct == AreaDirect::Photons;
    let scale = maps.scale();
    let direct_kinds =
        KindMask(KindMask::only(PhotonKind::Direct).0 | KindMask::only(PhotonKind::Caustic).0);
    let mut radiance = [0.0f32; 3];
    let mut throughput = [1.0f32; 3];
    let mut m = 0u32;
    let mut came = Came::Camera;
    let mut ray = ray;
    let mut hit = match first_hit {
        Some(h) => h,
        None => scene.bvh.intersect1(&ray, stack),
    };
    let mut tail = Tail::Walking;
    // CAMIS's camera prefix (`WeightContext::camis`): the acceptance product of the
    // non-specular vertices so far and the acceptance area from the primary distance.
    let camis = mixing.is_some_and(|mx| mx.strategy == Strategy::Camis);
    let primary_pdf = if camis {
        f64::from(scene.camera.direction_pdf(ray.dir))
    } else {
        0.0
    };
    let (mut prefix_acceptance, mut acceptance_area) = (1.0f64, 0.0f64);
    for depth in 0..MAX_CAMERA_VERTICES {
        if depth > 0 {
            hit = scene.bvh.intersect1(&ray, stack);
        }
        let surface = scene.surface(&ray, &hit);
        // Emission found by this segment (the ownership table, first and third rows; rule 7): weight
        // 1, also on the segment leaving z_M.
        if let Some((index, light, distance, le)) = emission_found(scene, &ray, surface.as_ref()) {
            let w = match came {
                Came::Camera => 1.0,
                Came::NonSpecular(pdf) if nee_on => {
                    emission_mis_weight(scene, index, light, ray.dir, distance, pdf)
                }
                _ => 0.0,
            };
            if w > 0.0 {
                add_scaled(&mut radiance, throughput, le.map(|c| c * w));
            }
        }
        let Some(sp) = surface else {
            break;
        };
        let bsdf = scene.bsdf(sp.material);
        let wo_world = [-ray.dir[0], -ray.dir[1], -ray.dir[2]];
        let wo = sp.frame.to_local(wo_world);
        match tail {
            Tail::Walking => {}
            Tail::NeeHalf => break,
            Tail::Mixed(ctx, z) => {
                // The third vertex: Rule S (specular ⇒ w1 = 0, nothing gathered); back faces
                // and black surfaces reflect nothing.
                if bsdf.is_delta() || !bsdf.flags().is_non_specular() || wo[2] <= 0.0 {
                    break;
                }
                let Some(mx) = mixing else {
                    break;
                };
                let w1 = mx.continuation_w1(scene, &ctx, &z, &sp) as f32;
                if w1 != 0.0 {
                    let t1 = throughput.map(|c| c * w1);
                    add_direct(
                        scene,
                        cfg,
                        stack,
                        rng,
                        &sp,
                        &bsdf,
                        wo,
                        false,
                        t1,
                        &mut radiance,
                    );
                    // DIRECT and CAUSTIC photons have diffuse depth 0: always within the cap.
                    if let Some(grid) = maps.caustic {
                        let s =
                            gather_sum(grid, maps.radius, direct_kinds, &sp, &bsdf, wo, |_, p| {
                                f32::from(u8::from(gathered_direct_or_caustic(p, cfg.area_direct)))
                            });
                        add_scaled(&mut radiance, t1, s.map(|c| c * scale));
                    }
                    if let Some(grid) = maps.diffuse {
                        let kinds = KindMask::only(PhotonKind::Diffuse);
                        let s = gather_sum(grid, maps.radius, kinds, &sp, &bsdf, wo, |_, p| {
                            f32::from(u8::from(within_depth_cap(p.bounces, bdd + 1)))
                        });
                        add_scaled(&mut radiance, t1, s.map(|c| c * scale));
                    }
                }
                break;
            }
        }
        if bsdf.is_delta() {
            let u = rng.next_2d();
            let Some(s) = bsdf.sample_f(wo, u, rng.next_f32()) else {
                break;
            };
            throughput = mul3(throughput, s.weight());
            if came != Came::Camera {
                came = Came::Specular;
            }
            ray = sp.scatter(wo, s.wi);
            continue;
        }
        if !bsdf.flags().is_non_specular() || wo[2] <= 0.0 {
            break;
        }
        m += 1;
        if camis {
            let cos = f64::from(wo[2].abs());
            if m == 1 {
                let tan = libm::tan(core::f64::consts::PI / 180.0);
                let d1 = f64::from(sp.distance);
                acceptance_area = core::f64::consts::PI * d1 * d1 * tan * tan;
                // A_c · p_area(z_1) with p_area = p_dir |cos|/d₁²: the distance cancels.
                prefix_acceptance =
                    (core::f64::consts::PI * tan * tan * primary_pdf * cos).min(1.0);
            } else if let Came::NonSpecular(pdf) = came {
                let d = f64::from(sp.distance);
                let p_area = f64::from(pdf) * cos / (d * d);
                let step = (acceptance_area * p_area).min(1.0);
                prefix_acceptance *= if step.is_finite() { step } else { 1.0 };
            }
        }
        // z_m: direct light (weight 1, m ≤ M).
        add_direct(
            scene,
            cfg,
            stack,
            rng,
            &sp,
            &bsdf,
            wo,
            true,
            throughput,
            &mut radiance,
        );
        // Photons: DIRECT (photon-owned lights) and CAUSTIC at every z_m …
        if let Some(grid) = maps.caustic
            && (scene.features.specular || photon_direct)
        {
            let s = gather_sum(grid, maps.radius, direct_kinds, &sp, &bsdf, wo, |_, p| {
                f32::from(u8::from(gathered_direct_or_caustic(p, cfg.area_direct)))
            });
            add_scaled(&mut radiance, throughput, s.map(|c| c * scale));
        }
        // … and DIFFUSE photons at z_M only: weight 1 for a fixed BDD, w0 = 1 − w1(z, v, y_j)
        // when mixing.
        if m == bdd {
            match mixing {
                None => {
                    if let Some(grid) = maps.diffuse {
                        let kinds = KindMask::only(PhotonKind::Diffuse);
                        let s = gather_sum(grid, maps.radius, kinds, &sp, &bsdf, wo, |_, p| {
                            f32::from(u8::from(within_depth_cap(p.bounces, m)))
                        });
                        add_scaled(&mut radiance, throughput, s.map(|c| c * scale));
                    }
                    if !nee_on {
                        break;
                    }
                    tail = Tail::NeeHalf;
                }
                Some(mx) => {
                    let z = ZVertex { sp, bsdf, wo };
                    let ctx = if camis {
                        WeightContext::camis(
                            prefix_acceptance,
                            m == 1,
                            acceptance_area,
                            maps.light_paths,
                        )
                    } else {
                        mx.context_at(scene, &z, scratch)?
                    };
                    if ctx.survival.is_nan() || ctx.survival <= 0.0 {
                        // The roulette chose fixed BDD M here (w1 ≡ 0): gather as fixed BDD M,
                        // no weights, no continuation beyond the BSDF half of z_M's NEE.
                        if let Some(grid) = maps.diffuse {
                            let kinds = KindMask::only(PhotonKind::Diffuse);
                            let s = gather_sum(grid, maps.radius, kinds, &sp, &bsdf, wo, |_, p| {
                                f32::from(u8::from(within_depth_cap(p.bounces, m)))
                            });
                            add_scaled(&mut radiance, throughput, s.map(|c| c * scale));
                        }
                        if !nee_on {
                            break;
                        }
                        tail = Tail::NeeHalf;
                    } else {
                        if let Some(grid) = maps.diffuse {
                            let kinds = KindMask::only(PhotonKind::Diffuse);
                            let s = gather_sum(grid, maps.radius, kinds, &sp, &bsdf, wo, |i, p| {
                                if !within_depth_cap(p.bounces, m) {
                                    return 0.0;
                                }
                                let w0 = match mx.origin_memo.and_then(|m| m.get(i as usize)) {
                                    Some(slot) => mx.photon_w0_memo(scene, &ctx, &z, p, slot),
                                    None => mx.photon_w0(scene, &ctx, &z, p),
                                };
                                w0 as f32
                            });
                            add_scaled(&mut radiance, throughput, s.map(|c| c * scale));
                        }
                        tail = Tail::Mixed(ctx, z);
                    }
                }
            }
        }
        let u = rng.next_2d();
        let Some(s) = bsdf.sample_f(wo, u, rng.next_f32()) else {
            break;
        };
        throughput = mul3(throughput, s.weight());
        // The continuation roulette (`mixed::Continuation`): drawn after the direction, so
        // a surviving continuation follows the same direction as without roulette (paired
        // comparisons at equal seeds stay correlated); a survivor carries 1/p.
        if let (Tail::Mixed(ctx, _), Some(mx)) = (&tail, mixing) {
            let p = ctx.survival as f32;
            if p < 1.0 && mx.continuation != Continuation::Always {
                if rng.next_f32() >= p {
                    break;
                }
                throughput = throughput.map(|c| c / p);
            }
        }
        came = Came::NonSpecular(s.pdf);
        ray = sp.scatter(wo, s.wi);
    }
    invariant!(
        radiance.iter().all(|&c| c >= 0.0),
        "camera sample radiance negative or NaN"
    );
    Ok(radiance)
}

/// Direct light at a camera vertex: L0 of the delta lights, and NEE of the area and
/// environment lights when NEE owns them (`mis`: with the BSDF-sampled half, else light
/// sampling only), times `throughput`, added to `radiance`.
#[allow(clippy::too_many_arguments)]
#[inline]
fn add_direct(
    scene: &SceneView<'_>,
    cfg: &CameraConfig,
    stack: &mut [StackEntry],
    rng: &mut KeyedRng,
    sp: &SurfacePoint,
    bsdf: &Bsdf,
    wo: [f32; 3],
    mis: bool,
    throughput: [f32; 3],
    radiance: &mut [f32; 3],
) {
    if scene.features.delta_lights {
        let wo_world = sp.frame.to_world(wo);
        let l0 = direct_delta(
            scene.lights,
            scene.bvh,
            stack,
            sp.position,
            &sp.frame,
            bsdf,
            wo_world,
        );
        add_scaled(radiance, throughput, l0);
    }
    if cfg.area_direct == AreaDirect::Nee && scene.features.area_lights {
        let l = nee_area(scene, stack, rng, sp, bsdf, wo, mis);
        add_scaled(radiance, throughput, l);
    }
}
