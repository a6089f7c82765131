//! `SceneView`: everything the transport kernels read, borrowed from the caller.
//!
//! An engine that embeds the kernels keeps its own arrays (triangles in its own order,
//! per-vertex shading normals, a material index per triangle, BSDFs, lights) and lends them
//! here together with the 8-wide BVH view built over the same triangles (whose primitive ids
//! are indices into these arrays). [`SceneView::new`] checks the lengths and indices once,
//! so the kernels index without further checks failing (they still never panic: a bad index
//! reads as "no surface").
//!
//! [`TransportFeatures`] is computed here once from the arrays ("leave out what a scene does
//! not need"): kernels skip shadow rays without delta lights, NEE without
//! area or environment lights, and caustic photons without specular materials.

use crate::bsdf::Bsdf;
use crate::bvh::WideBvhView;
use crate::camera::Camera;
use crate::error::CapacityError;
use crate::geometry::{Hit, Ray, Triangle};
use crate::light::{Light, LightDistribution, ResolvedLight, SHADOW_EPSILON};
use crate::sampling::Frame;
use crate::vector::{cross, dot, normalize_fast as normalize, sub};

/// No light (an entry of `light_of_triangle` for triangles that do not emit).
pub const NO_LIGHT: u32 = u32::MAX;

/// The arrays an engine lends to a [`SceneView`] (all indexed by the BVH's primitive ids).
///
/// # Examples
/// Two Lambertian planes and a point light (the arrays of the hidden setup):
/// ```
#[doc = include_str!("doc/two_planes.txt")]
/// assert_eq!(arrays.triangles.len(), 4);
/// let (mut emission_cdf, mut nee_cdf) = ([0.0f32; 1], [0.0f32; 1]);
/// let mut resolved = [bdpm_core::light::ResolvedLight::default(); 1];
/// let scene = SceneView::new(&bvh, arrays, camera, &mut emission_cdf, &mut nee_cdf, &mut resolved).unwrap();
/// // What the arrays contain decides what the kernels do: a point light → shadow rays;
/// // no mirror or glass → no caustic photons; no area light → no NEE.
/// assert!(scene.features.delta_lights);
/// assert!(!scene.features.specular && !scene.features.area_lights);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct SceneArrays<'a> {
    /// Triangles.
    pub triangles: &'a [Triangle],
    /// Per-vertex shading normals of each triangle (unit or not; normalised on use).
    pub shading_normals: &'a [[[f32; 3]; 3]],
    /// Material (index into `bsdfs`) of each triangle.
    pub material: &'a [u32],
    /// One BSDF per material.
    pub bsdfs: &'a [Bsdf],
    /// Lights.
    pub lights: &'a [Light],
    /// For each triangle, the index in `lights` of the triangle light it is, or [`NO_LIGHT`].
    pub light_of_triangle: &'a [u32],
}

/// Which kinds of transport a scene has (computed once by [`SceneView::new`]).
///
/// # Examples
/// ```
/// use bdpm_core::scene::{NO_LIGHT, TransportFeatures};
/// let f = TransportFeatures { delta_lights: true, environment: NO_LIGHT, ..Default::default() };
/// assert!(!f.specular && !f.area_lights);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct TransportFeatures {
    /// Some material is a mirror or dielectric (caustic photons exist).
    pub specular: bool,
    /// Some material has a glossy lobe.
    pub glossy: bool,
    /// Some light is a point or directional light (shadow-ray L0).
    pub delta_lights: bool,
    /// Some light is a triangle or environment light (NEE or DIRECT photons).
    pub area_lights: bool,
    /// Some light is an emitting triangle.
    pub triangle_lights: bool,
    /// Index of the first environment light, or [`NO_LIGHT`].
    pub environment: u32,
}

impl TransportFeatures {
    /// What the triangles' materials (`material`, indices into `bsdfs`; only the first
    /// `triangles` entries) and the `lights` contain — the one place this is decided, for the
    /// core's passes ([`SceneView::new`]) and for the host's summaries alike.
    pub fn of(bsdfs: &[Bsdf], material: &[u32], triangles: usize, lights: &[Light]) -> Self {
        let used = |m: usize| material.iter().take(triangles).any(|&x| x as usize == m);
        let mut features = TransportFeatures {
            environment: NO_LIGHT,
            ..TransportFeatures::default()
        };
        for (m, b) in bsdfs.iter().enumerate() {
            let flags = b.flags();
            if (flags.is_specular() || flags.contains(crate::bsdf::BsdfFlags::GLOSSY)) && used(m) {
                features.specular |= flags.is_specular();
                features.glossy |= flags.contains(crate::bsdf::BsdfFlags::GLOSSY);
            }
        }
        for (i, l) in lights.iter().enumerate() {
            if !l.is_valid() {
                continue;
            }
            if l.is_delta() {
                features.delta_lights = true;
            } else {
                features.area_lights = true;
            }
            if matches!(l, Light::Triangle { .. }) {
                features.triangle_lights = true;
            }
            if l.is_infinite() && !l.is_delta() && features.environment == NO_LIGHT {
                features.environment = i as u32;
            }
        }
        features
    }

    /// An environment light exists.
    pub fn has_environment(&self) -> bool {
        self.environment != NO_LIGHT
    }
}

/// Why a [`SceneView`] could not be made.
///
/// # Examples
/// ```
#[doc = include_str!("doc/two_planes.txt")]
/// use bdpm_core::scene::SceneViewError;
/// let bad_material = [0u32, 0, 1, 7]; // there are two BSDFs
/// let bad = SceneArrays { material: &bad_material, ..arrays };
/// let (mut e, mut n) = ([0.0f32; 1], [0.0f32; 1]);
/// let mut r = [bdpm_core::light::ResolvedLight::default(); 1];
/// let err = SceneView::new(&bvh, bad, camera, &mut e, &mut n, &mut r).unwrap_err();
/// assert_eq!(err, SceneViewError::Material { triangle: 3, material: 7 });
/// // CDF buffers shorter than the light list are a capacity error, not a panic.
/// let (mut e, mut n) = ([0.0f32; 0], [0.0f32; 1]);
/// assert!(matches!(
///     SceneView::new(&bvh, arrays, camera, &mut e, &mut n, &mut r),
///     Err(SceneViewError::Capacity(_))
/// ));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum SceneViewError {
    /// An array is shorter than the triangle count, or a CDF buffer shorter than the lights.
    Capacity(CapacityError),
    /// Triangle `triangle` names material `material`, which does not exist.
    Material {
        /// The triangle.
        triangle: u32,
        /// Its material index.
        material: u32,
    },
    /// Triangle `triangle` names light `light`, which does not exist or is not a triangle light.
    Light {
        /// The triangle.
        triangle: u32,
        /// Its light index.
        light: u32,
    },
}

impl core::fmt::Display for SceneViewError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SceneViewError::Capacity(e) => write!(f, "scene arrays: {e}"),
            SceneViewError::Material { triangle, material } => {
                write!(f, "triangle {triangle}: material {material} does not exist")
            }
            SceneViewError::Light { triangle, light } => {
                write!(
                    f,
                    "triangle {triangle}: light {light} is not a triangle light"
                )
            }
        }
    }
}

impl core::error::Error for SceneViewError {}

/// The scene as the transport kernels see it.
///
/// # Examples
/// Lend the arrays and the BVH view once; then trace and shade through the view:
/// ```
#[doc = include_str!("doc/two_planes.txt")]
/// use bdpm_core::geometry::Ray;
/// let (mut emission_cdf, mut nee_cdf) = ([0.0f32; 1], [0.0f32; 1]);
/// let mut resolved = [bdpm_core::light::ResolvedLight::default(); 1];
/// let scene = SceneView::new(&bvh, arrays, camera, &mut emission_cdf, &mut nee_cdf, &mut resolved).unwrap();
/// let mut stack = vec![StackEntry::default(); scene.bvh.stack_len()];
/// let ray = Ray::new([0.25, 0.25, 0.9], [0.0, 0.0, -1.0]);
/// let hit = scene.bvh.intersect1(&ray, &mut stack);
/// let floor = scene.surface(&ray, &hit).unwrap();
/// assert_eq!((floor.material, floor.geometric_normal), (0, [0.0, 0.0, 1.0]));
/// assert!((floor.distance - 0.9).abs() < 1e-6);
/// assert_eq!(scene.bsdf(floor.material), Bsdf::Lambert { kd: [0.5; 3] });
/// ```
#[derive(Clone, Copy, Debug)]
pub struct SceneView<'a> {
    /// The 8-wide BVH over `arrays.triangles`.
    pub bvh: &'a WideBvhView<'a>,
    /// The lent arrays.
    pub arrays: SceneArrays<'a>,
    /// Light selection for emission, ∝ luminance power over all lights (`docs/method.md`
    /// rule 10).
    pub emission: LightDistribution<'a>,
    /// Light selection for next-event estimation, ∝ luminance power over the lights that are
    /// not delta lights.
    pub nee: LightDistribution<'a>,
    /// The camera.
    pub camera: Camera,
    /// What the scene contains.
    pub features: TransportFeatures,
    /// `arrays.lights` resolved once ([`ResolvedLight`]), in the caller-lent buffer: what
    /// the passes sample, so no light is re-validated per sample.
    pub lights: &'a [ResolvedLight],
}

/// A ray's hit surface, ready for shading.
///
/// # Examples
/// A surface point from a triangle and a position (how a photon's origin y is revisited):
/// ```
#[doc = include_str!("doc/two_planes.txt")]
/// let (mut e, mut n) = ([0.0f32; 1], [0.0f32; 1]);
/// let mut r = [bdpm_core::light::ResolvedLight::default(); 1];
/// let scene = SceneView::new(&bvh, arrays, camera, &mut e, &mut n, &mut r).unwrap();
/// let ceiling = scene.surface_at(2, [0.5, -0.5, 1.0]).unwrap();
/// assert_eq!(ceiling.geometric_normal, [0.0, 0.0, -1.0]);
/// assert_eq!((ceiling.prim, ceiling.material), (2, 1));
/// assert!(scene.surface_at(99, [0.0; 3]).is_none()); // no such triangle
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// Hit position (barycentric interpolation of the vertices).
    pub position: [f32; 3],
    /// Unit geometric normal, `cross(v1 − v0, v2 − v0)` normalised (the winding's side).
    pub geometric_normal: [f32; 3],
    /// Shading frame (interpolated shading normal; the geometric one where that fails).
    pub frame: Frame,
    /// Triangle index.
    pub prim: u32,
    /// Material index.
    pub material: u32,
    /// Distance from the ray origin (`t·|dir|`).
    pub distance: f32,
}

impl<'a> SceneView<'a> {
    /// Checks the arrays against each other and builds the two light distributions into the
    /// lent CDF buffers (each at least `arrays.lights.len()` long).
    ///
    /// # Errors
    /// [`SceneViewError::Capacity`] for short arrays or CDF buffers;
    /// [`SceneViewError::Material`] / [`SceneViewError::Light`] for indices out of range.
    pub fn new(
        bvh: &'a WideBvhView<'a>,
        arrays: SceneArrays<'a>,
        camera: Camera,
        emission_cdf: &'a mut [f32],
        nee_cdf: &'a mut [f32],
        resolved: &'a mut [ResolvedLight],
    ) -> Result<Self, SceneViewError> {
        let n = arrays.triangles.len();
        let available = resolved.len();
        let Some(resolved) = resolved.get_mut(..arrays.lights.len()) else {
            return Err(SceneViewError::Capacity(CapacityError {
                needed: arrays.lights.len(),
                available,
            }));
        };
        for (r, l) in resolved.iter_mut().zip(arrays.lights) {
            *r = l.resolved();
        }
        let resolved: &'a [ResolvedLight] = resolved;
        for len in [
            arrays.shading_normals.len(),
            arrays.material.len(),
            arrays.light_of_triangle.len(),
        ] {
            if len < n {
                return Err(SceneViewError::Capacity(CapacityError {
                    needed: n,
                    available: len,
                }));
            }
        }
        for (i, (&m, &l)) in arrays
            .material
            .iter()
            .zip(arrays.light_of_triangle)
            .take(n)
            .enumerate()
        {
            if m as usize >= arrays.bsdfs.len() {
                return Err(SceneViewError::Material {
                    triangle: i as u32,
                    material: m,
                });
            }
            if l != NO_LIGHT
                && !matches!(arrays.lights.get(l as usize), Some(Light::Triangle { .. }))
            {
                return Err(SceneViewError::Light {
                    triangle: i as u32,
                    light: l,
                });
            }
        }
        let emission = LightDistribution::new(arrays.lights, emission_cdf)
            .map_err(SceneViewError::Capacity)?;
        let nee = LightDistribution::new_filtered(arrays.lights, nee_cdf, |l| !l.is_delta())
            .map_err(SceneViewError::Capacity)?;
        let features = TransportFeatures::of(arrays.bsdfs, arrays.material, n, arrays.lights);
        Ok(Self {
            bvh,
            arrays,
            emission,
            nee,
            camera,
            features,
            lights: resolved,
        })
    }

    /// The BSDF of a material (a black Lambert for an unknown index).
    #[inline]
    pub fn bsdf(&self, material: u32) -> Bsdf {
        match self.arrays.bsdfs.get(material as usize) {
            Some(b) => *b,
            None => Bsdf::Lambert { kd: [0.0; 3] },
        }
    }

    /// The triangle light a triangle is, if any.
    #[inline]
    pub fn light_of(&self, prim: u32) -> Option<(u32, &'a ResolvedLight)> {
        let l = *self.arrays.light_of_triangle.get(prim as usize)?;
        Some((l, self.lights.get(l as usize)?))
    }

    /// The surface at `hit` of `ray`; `None` on a miss or an unknown primitive.
    #[inline]
    pub fn surface(&self, ray: &Ray, hit: &Hit) -> Option<SurfacePoint> {
        if !hit.is_hit() {
            return None;
        }
        let tri = self.arrays.triangles.get(hit.prim as usize)?;
        let ns = self.arrays.shading_normals.get(hit.prim as usize)?;
        let material = *self.arrays.material.get(hit.prim as usize)?;
        let (u, v) = (hit.u, hit.v);
        let w = 1.0 - u - v;
        // Clamped into the triangle's bounding box: the interpolation rounds, and a hit at an
        // inner edge of a box must not land a hair outside the adjacent wall's plane (a ray
        // scattered from there would start outside the scene and escape).
        let position = [0, 1, 2].map(|a| {
            let x = w * tri.v0[a] + u * tri.v1[a] + v * tri.v2[a];
            let lo = tri.v0[a].min(tri.v1[a]).min(tri.v2[a]);
            let hi = tri.v0[a].max(tri.v1[a]).max(tri.v2[a]);
            x.max(lo).min(hi)
        });
        let e1 = sub(tri.v1, tri.v0);
        let e2 = sub(tri.v2, tri.v0);
        let ng = normalize(cross(e1, e2))?;
        let n = [0, 1, 2].map(|a| w * ns[0][a] + u * ns[1][a] + v * ns[2][a]);
        let n = normalize(n).unwrap_or(ng);
        // The side rule (module note "Shading normals"): the side a ray arrives on is decided
        // by the geometric normal; where the shading normal disagrees (grazing arrival on a
        // tessellated curve), the hit is shaded in the geometric frame, so a ray arriving on
        // the front is never taken for a back-face hit and absorbed.
        let ng_front = if dot(ng, n) < 0.0 { ng.map(|c| -c) } else { ng };
        let n = if dot(ray.dir, n) * dot(ray.dir, ng_front) <= 0.0 {
            ng_front
        } else {
            n
        };
        let len = crate::simd::sqrt(dot(ray.dir, ray.dir));
        Some(SurfacePoint {
            position,
            geometric_normal: ng,
            frame: Frame::from_normal(n),
            prim: hit.prim,
            material,
            distance: hit.t * len,
        })
    }
}

impl SceneView<'_> {
    /// The surface of triangle `prim` at `position` (a point on it, e.g. a stored light-path
    /// vertex): barycentrics by projection onto the triangle's plane, then the same shading
    /// normal and frame as [`Self::surface`]. `distance` is 0. `None` for an unknown or
    /// degenerate triangle or a non-finite position.
    ///
    /// This is the one record of a vertex y that both sides of the MIS weight use
    /// (`docs/method.md` rule 12): the camera side for its continuation's hit, the photon side
    /// for a photon's origin.
    pub fn surface_at(&self, prim: u32, position: [f32; 3]) -> Option<SurfacePoint> {
        if !position.iter().all(|c| c.is_finite()) {
            return None;
        }
        let tri = self.arrays.triangles.get(prim as usize)?;
        let ns = self.arrays.shading_normals.get(prim as usize)?;
        let material = *self.arrays.material.get(prim as usize)?;
        let e1 = sub(tri.v1, tri.v0);
        let e2 = sub(tri.v2, tri.v0);
        let d = sub(position, tri.v0);
        let (d00, d01, d11) = (dot(e1, e1), dot(e1, e2), dot(e2, e2));
        let (d20, d21) = (dot(d, e1), dot(d, e2));
        let den = d00 * d11 - d01 * d01;
        let (u, v) = if den > 0.0 && den.is_finite() {
            ((d11 * d20 - d01 * d21) / den, (d00 * d21 - d01 * d20) / den)
        } else {
            return None;
        };
        let (u, v) = (u.clamp(0.0, 1.0), v.clamp(0.0, 1.0));
        let w = 1.0 - u - v;
        let ng = normalize(cross(e1, e2))?;
        let n = [0, 1, 2].map(|a| w * ns[0][a] + u * ns[1][a] + v * ns[2][a]);
        let n = normalize(n).unwrap_or(ng);
        Some(SurfacePoint {
            position,
            geometric_normal: ng,
            frame: Frame::from_normal(n),
            prim,
            material,
            distance: 0.0,
        })
    }
}

/// A ray leaving the surface point `p` along `dir`, starting `SHADOW_EPSILON·|p|∞` away
/// (the margin of [`Light::shadow_ray`], relative to the coordinate magnitude). For a
/// scattering off a known surface use [`SurfacePoint::scatter`], which also keeps the ray on
/// the right side of the surface.
#[inline]
pub fn spawn_ray(p: [f32; 3], dir: [f32; 3]) -> Ray {
    let s = p[0].abs().max(p[1].abs()).max(p[2].abs());
    Ray::segment(p, dir, SHADOW_EPSILON * s, f32::INFINITY)
}

impl SurfacePoint {
    /// The geometric normal turned to the shading normal's side (the front of a one-sided
    /// BSDF).
    #[inline]
    pub fn front_geometric_normal(&self) -> [f32; 3] {
        let ng = self.geometric_normal;
        if dot(ng, self.frame.n) < 0.0 {
            ng.map(|c| -c)
        } else {
            ng
        }
    }

    /// The ray that continues a path scattered here into the local direction `wi` (of
    /// `self.frame`; `wo` is the local direction it arrived from, towards the viewer: its
    /// side is the one the sign of `wo.z` names, so the side `wi` must leave on follows from
    /// `wi.z` alone, and `wo` is not read).
    ///
    /// **Side rule for shading normals.** A BSDF sampled in the shading frame can return a
    /// reflection that points below the *geometric* surface (or a refraction above it) when
    /// the shading normal is tilted against the facet: traced as is, such a ray passes
    /// through the facet and leaves a closed scene (1.6 % of the paths of an albedo-1
    /// icosphere of level 5 escaped within 255 bounces). Like pbrt-v4 and Mitsuba, the side
    /// is decided by the geometric normal; unlike Mitsuba, which discards such samples (a
    /// loss of energy of the same size as the leak), the direction is mirrored across the
    /// facet's plane onto the side the scattering type requires, keeping the sample's
    /// throughput. The change only touches directions within the normals' tilt of the
    /// horizon, where the cosine factor is that tilt: its effect on any estimate is second
    /// order in the tilt (≤ 10⁻⁴ at level 5). Flat meshes (shading = geometric normal) are
    /// untouched.
    ///
    /// The origin is offset off the facet by `SHADOW_EPSILON·|p|∞` along the geometric
    /// normal on the ray's side, and the ray starts at t = 0: a start margin along the ray
    /// (what [`spawn_ray`] does) skips any surface nearer than the margin, which lets rays
    /// leaving a point near an inner edge or corner jump through the adjacent face.
    #[inline]
    pub fn scatter(&self, _wo: [f32; 3], wi: [f32; 3]) -> Ray {
        let ng = self.front_geometric_normal();
        let mut dir = self.frame.to_world(wi);
        // Reflection stays on wo's side of the facet, transmission crosses it. `ng` is on
        // the frame's +z side and `wo` on the facet side its sign of z says (the side rule
        // of `surface`), so the side `dir` must leave on is the one `wi`'s z names: the
        // front for wi.z ≥ 0, the back otherwise — also when the path arrived on the back
        // (a ray leaving glass, a mirror seen from behind).
        let want_front = wi[2] >= 0.0;
        let c = dot(dir, ng);
        if (c < 0.0 && want_front) || (c > 0.0 && !want_front) {
            dir = [0, 1, 2].map(|a| dir[a] - 2.0 * c * ng[a]);
        }
        let side = if dot(dir, ng) >= 0.0 { 1.0 } else { -1.0 };
        let p = self.position;
        let s = p[0].abs().max(p[1].abs()).max(p[2].abs()).max(1.0e-30);
        let off = SHADOW_EPSILON * s * side;
        let origin = [0, 1, 2].map(|a| p[a] + off * ng[a]);
        Ray::segment(origin, dir, 0.0, f32::INFINITY)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat facet at the origin, normal +z, shaded in its geometric frame, or in a frame
    /// tilted by `tilt` (radians, towards +x) as on a tessellated curve.
    fn facet(tilt: f32) -> SurfacePoint {
        SurfacePoint {
            position: [0.25, -0.5, 0.0],
            geometric_normal: [0.0, 0.0, 1.0],
            frame: Frame::from_normal([libm::sinf(tilt), 0.0, libm::cosf(tilt)]),
            prim: 0,
            material: 0,
            distance: 1.0,
        }
    }

    /// Where a scattered ray goes: `+1` above the facet, `-1` below, for its direction and
    /// for its origin.
    fn sides(r: &Ray) -> (f32, f32) {
        (r.dir[2].signum(), r.origin[2].signum())
    }

    #[test]
    fn scatter_keeps_reflection_on_the_arrival_side_and_sends_transmission_across() {
        for tilt in [0.0f32, 0.05, -0.05] {
            let sp = facet(tilt);
            // Arriving on the front (from above), and on the back (from below: a ray leaving
            // glass, a mirror seen from behind), at several angles.
            for (wo_z, wo_x) in [(0.9f32, 0.3f32), (0.5, -0.8), (-0.9, 0.3), (-0.5, -0.8)] {
                let wo = sp
                    .frame
                    .to_local(normalize([wo_x, 0.1, wo_z]).unwrap_or([0.0, 0.0, 1.0]));
                let arrival = wo[2].signum();
                // Reflection: the mirrored direction, on wo's side.
                let refl = [-wo[0], -wo[1], wo[2]];
                let r = sp.scatter(wo, refl);
                assert_eq!(sides(&r), (arrival, arrival), "tilt {tilt} wo {wo:?}");
                // Transmission (straight through, as for an index ratio of 1), and glass's
                // own refraction from either side: across the facet.
                let r = sp.scatter(wo, [-wo[0], -wo[1], -wo[2]]);
                assert_eq!(sides(&r), (-arrival, -arrival), "tilt {tilt} wo {wo:?}");
                let glass = Bsdf::Dielectric { ior: 1.5 };
                for u_lobe in [0.0f32, 0.999] {
                    let Some(s) = glass.sample_f(wo, [0.5, 0.5], u_lobe) else {
                        continue;
                    };
                    let r = sp.scatter(wo, s.wi);
                    let want = if s.wi[2] * wo[2] > 0.0 {
                        arrival
                    } else {
                        -arrival
                    };
                    assert_eq!(sides(&r), (want, want), "tilt {tilt} wo {wo:?} {s:?}");
                    // Refraction out of the glass (arriving from below) leaves it.
                    if wo[2] < 0.0 && s.wi[2] > 0.0 {
                        assert_eq!(sides(&r), (1.0, 1.0));
                    }
                }
            }
        }
    }
}
