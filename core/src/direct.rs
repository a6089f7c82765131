//! Exact direct light L0 from the delta lights (point and directional), by shadow rays
//! through the BVH — the owner of those lights' direct light in the renderer
//! (`docs/method.md` (ownership table): "… z_m → L, delta light: L0 shadow ray at z_m, S opaque").
//! Every triangle occludes, so mirror and glass are opaque to shadow rays, as the ownership
//! table requires (their light arrives as caustic photons instead).
//!
//! `L0(p; wo) = Σ_delta f(wo, wi) · |cos θ_i| · E_i · V(p, light_i)` with `E_i = I/d²` for a
//! point light and the irradiance for a directional one; `f` and `cos θ_i` in the shading
//! frame (`docs/method.md` rule 12: the same normal as the throughput).

use crate::bsdf::Bsdf;
use crate::bvh::{BvhView, StackEntry, WideBvhView};
use crate::geometry::Ray;
use crate::light::IncidentLight;
use crate::sampling::Frame;

/// Anything that answers shadow rays: both BVH views.
///
/// # Examples
/// ```
#[doc = include_str!("doc/two_planes.txt")]
/// use bdpm_core::direct::Occluder;
/// use bdpm_core::geometry::Ray;
/// fn blocked(o: &impl Occluder, ray: &Ray) -> bool {
///     let mut stack = vec![StackEntry::default(); o.stack_len()];
///     o.occluded(ray, &mut stack)
/// }
/// // Up from the floor: the ceiling is 1 away. Blocked within t < 2, free within t < 0.5.
/// let mut ray = Ray::new([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
/// (ray.tmin, ray.tmax) = (1e-3, 2.0);
/// assert!(blocked(&bvh, &ray));
/// ray.tmax = 0.5;
/// assert!(!blocked(&bvh, &ray));
/// ```
pub trait Occluder {
    /// True when something lies on `ray` within its interval.
    fn occluded(&self, ray: &Ray, stack: &mut [StackEntry]) -> bool;
    /// Stack entries `occluded` needs.
    fn stack_len(&self) -> usize;
}

impl Occluder for BvhView<'_> {
    #[inline]
    fn occluded(&self, ray: &Ray, stack: &mut [StackEntry]) -> bool {
        self.occluded1(ray, stack)
    }
    #[inline]
    fn stack_len(&self) -> usize {
        BvhView::stack_len(self)
    }
}

impl Occluder for WideBvhView<'_> {
    #[inline]
    fn occluded(&self, ray: &Ray, stack: &mut [StackEntry]) -> bool {
        self.occluded1(ray, stack)
    }
    #[inline]
    fn stack_len(&self) -> usize {
        WideBvhView::stack_len(self)
    }
}

/// L0 at `p` towards `wo` (world space, pointing away from the surface) from every delta
/// light in `lights`; area and environment lights are skipped (their direct light belongs to
/// DIRECT photons or NEE). `frame` is the shading frame at `p`. Non-finite input gives 0.
///
/// # Examples
/// ```
/// use bdpm_core::bsdf::Bsdf;
/// use bdpm_core::bvh::{BvhNode, BvhView, StackEntry};
/// use bdpm_core::direct::direct_delta;
/// use bdpm_core::geometry::Triangle;
/// use bdpm_core::light::Light;
/// use bdpm_core::sampling::Frame;
/// // An unoccluded Lambertian point under a point light 2 above it: L0 = kd/π · I/4.
/// let tris = [Triangle { v0: [9.0, 9.0, 9.0], v1: [9.5, 9.0, 9.0], v2: [9.0, 9.5, 9.0] }];
/// let nodes = [BvhNode::leaf(tris[0].bounds(), 0, 1)];
/// let mut scratch = [StackEntry::default(); 1];
/// let bvh = BvhView::new(&nodes, &tris, &[0], &mut scratch).unwrap();
/// let mut stack = vec![StackEntry::default(); bvh.stack_len()];
/// let lights = [Light::Point { position: [0.0, 0.0, 2.0], intensity: [4.0; 3] }];
/// let bsdf = Bsdf::Lambert { kd: [0.5; 3] };
/// let l0 = direct_delta(&lights, &bvh, &mut stack, [0.0; 3], &Frame::from_normal([0.0, 0.0, 1.0]), &bsdf, [0.0, 0.0, 1.0]);
/// assert!((l0[0] - 0.5 / core::f32::consts::PI).abs() < 1e-6);
/// ```
pub fn direct_delta<L: IncidentLight>(
    lights: &[L],
    occluder: &impl Occluder,
    stack: &mut [StackEntry],
    p: [f32; 3],
    frame: &Frame,
    bsdf: &Bsdf,
    wo: [f32; 3],
) -> [f32; 3] {
    let mut sum = [0.0f32; 3];
    let wo_local = frame.to_local(wo);
    for light in lights.iter().filter(|l| l.is_delta()) {
        let Some(s) = light.sample_incident(p, [0.5, 0.5]) else {
            continue;
        };
        let wi_local = frame.to_local(s.wi);
        let f = bsdf.f(wo_local, wi_local);
        if f.iter().all(|&c| c == 0.0) {
            continue;
        }
        if occluder.occluded(&light.shadow_ray(p, &s), stack) {
            continue;
        }
        let cos = wi_local[2].abs();
        for c in 0..3 {
            let v = f[c] * cos * s.value[c];
            if v.is_finite() {
                sum[c] += v;
            }
        }
    }
    sum
}
