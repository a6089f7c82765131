//! A reference unidirectional path tracer, for cross-checks and as a baseline strategy.
//!
//! Direct light at every non-specular vertex: shadow-ray L0 for delta lights, NEE for area
//! and environment lights with the power heuristic against BSDF sampling (whose emission
//! hits carry the matching weight). Emission reached from the camera, or through specular
//! vertices, counts fully (NEE cannot sample through a specular surface). Light from delta
//! lights through specular surfaces (the caustics of `svcm-point`) is unreachable for a path
//! tracer — the gap photon mapping fills. Russian roulette from the third non-specular
//! vertex on, survival `min(0.95, max channel of the throughput)`; at most
//! [`MAX_REFERENCE_VERTICES`] vertices.

use super::{add_scaled, emission_found, emission_mis_weight, mul3, nee_area};
use crate::bvh::StackEntry;
use crate::direct::direct_delta;
use crate::geometry::{Hit, Ray};
use crate::rng::KeyedRng;
use crate::scene::SceneView;

/// The most vertices a reference path visits (a guard; roulette ends paths long before).
pub const MAX_REFERENCE_VERTICES: u32 = 1024;

/// Radiance of one path-traced sample along `ray` (RGB). `first_hit`, `stack` as for
/// [`super::trace_camera_sample`].
pub fn path_trace_sample(
    scene: &SceneView<'_>,
    rng: &mut KeyedRng,
    ray: Ray,
    first_hit: Option<Hit>,
    stack: &mut [StackEntry],
) -> [f32; 3] {
    let nee_on = scene.features.area_lights;
    let mut radiance = [0.0f32; 3];
    let mut throughput = [1.0f32; 3];
    // The solid-angle pdf of the non-specular BSDF sample that made this ray, or None (camera
    // ray or specular sample: emission counts fully).
    let mut bsdf_pdf: Option<f32> = None;
    let mut non_specular = 0u32;
    let mut ray = ray;
    let mut hit = match first_hit {
        Some(h) => h,
        None => scene.bvh.intersect1(&ray, stack),
    };
    for depth in 0..MAX_REFERENCE_VERTICES {
        if depth > 0 {
            hit = scene.bvh.intersect1(&ray, stack);
        }
        let surface = scene.surface(&ray, &hit);
        if let Some((index, light, distance, le)) = emission_found(scene, &ray, surface.as_ref()) {
            let w = match bsdf_pdf {
                None => 1.0,
                Some(pdf) => emission_mis_weight(scene, index, light, ray.dir, distance, pdf),
            };
            add_scaled(&mut radiance, throughput, le.map(|c| c * w));
        }
        let Some(sp) = surface else {
            break;
        };
        let bsdf = scene.bsdf(sp.material);
        let wo_world = [-ray.dir[0], -ray.dir[1], -ray.dir[2]];
        let wo = sp.frame.to_local(wo_world);
        if bsdf.is_delta() {
            let u = rng.next_2d();
            let Some(s) = bsdf.sample_f(wo, u, rng.next_f32()) else {
                break;
            };
            throughput = mul3(throughput, s.weight());
            bsdf_pdf = None;
            ray = sp.scatter(wo, s.wi);
            continue;
        }
        if !bsdf.flags().is_non_specular() || wo[2] <= 0.0 {
            break;
        }
        non_specular += 1;
        if scene.features.delta_lights {
            let l0 = direct_delta(
                scene.lights,
                scene.bvh,
                stack,
                sp.position,
                &sp.frame,
                &bsdf,
                wo_world,
            );
            add_scaled(&mut radiance, throughput, l0);
        }
        if nee_on {
            let l = nee_area(scene, stack, rng, &sp, &bsdf, wo, true);
            add_scaled(&mut radiance, throughput, l);
        }
        let u = rng.next_2d();
        let u_lobe = rng.next_f32();
        let u_rr = rng.next_f32();
        let Some(s) = bsdf.sample_f(wo, u, u_lobe) else {
            break;
        };
        throughput = mul3(throughput, s.weight());
        if non_specular >= 3 {
            let q = throughput[0]
                .max(throughput[1])
                .max(throughput[2])
                .min(0.95);
            if q.is_nan() || u_rr >= q {
                break;
            }
            throughput = throughput.map(|c| c / q);
        }
        bsdf_pdf = Some(s.pdf);
        ray = sp.scatter(wo, s.wi);
    }
    radiance
}
