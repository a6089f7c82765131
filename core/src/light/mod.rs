//! Lights: point, directional, one-sided triangle and constant environment, as one closed
//! enum [`Light`]; photon emission sampling, incident-light sampling for next-event
//! estimation and exact direct light, and light selection ∝ luminance power
//! ([`LightDistribution`]).
//!
//! ## Units and what each light emits
//!
//! | light | parameter | [`Light::power`] (W) |
//! |---|---|---|
//! | [`Light::Point`] | intensity `I` (W·sr⁻¹), isotropic | `4π I` |
//! | [`Light::Directional`] | irradiance `E` (W·m⁻²) on a plane ⟂ `direction` | `E · πR²` |
//! | [`Light::Triangle`] | radiance `L` (W·sr⁻¹·m⁻²), one-sided, Lambertian | `π L A` |
//! | [`Light::Environment`] | radiance `L`, the same from every direction | `4π² R² L` |
//!
//! The two lights at infinity have no finite power; theirs is the flux **into the scene's
//! bounding sphere** (centre `c`, radius `R`), which is what their photons carry:
//!
//! * a directional light's photons start on a disc of radius `R` perpendicular to its
//!   direction, upstream of the sphere: flux `E·πR²`;
//! * an environment's photons pick a uniformly distributed direction `ω` (density `1/(4π)`)
//!   and a uniform point on the disc of radius `R` perpendicular to `ω` upstream of the
//!   sphere (density `1/(πR²)`): flux `L·4π·πR² = 4π²R²L`. This is `πL·4πR²` — the
//!   irradiance `πL` of a constant environment times the sphere's area — i.e. every
//!   direction's flux through the sphere's cross-section disc, summed over the whole sphere of
//!   directions.
//!
//! The discs lie at distance [`EMISSION_DISC_OFFSET`]`·R` from `c`, so every photon origin is
//! strictly outside the bounding sphere.
//!
//! ## Measures
//!
//! * [`EmissionSample`]: `pdf_pos` is per unit area (m⁻²) — of the triangle, or of the disc
//!   for directional and environment lights — and 1 for the point light's delta position;
//!   `pdf_dir` is per unit solid angle (sr⁻¹), and 1 for the directional light's delta
//!   direction. `flux = L·cos/(pdf_pos·pdf_dir)` is the photon's power weight, so that the
//!   mean of `flux` over the sample space is [`Light::power`] — divide by the number of light
//!   paths for the per-path power. Every light here emits a **constant** `flux`, so with the
//!   light chosen ∝ luminance power ([`LightDistribution`], `docs/method.md` rule 10) every
//!   photon's `flux / probability` has the same luminance, [`LightDistribution::total`]:
//!   photons start luminance-analog.
//! * [`IncidentSample`]: `pdf` is per unit solid angle at the receiving point (the triangle's
//!   area density times `d²/cos θ_light`), and 1 for the delta lights.
//!
//! ## Invalid input
//!
//! A light is *valid* ([`Light::is_valid`]) when all its numbers are finite, every emission
//! component is `≥ 0` and one is `> 0`, directions are non-zero, radii are `> 0`, and the
//! triangle's `cross(v1 − v0, v2 − v0)` has a non-zero finite length. An invalid light (NaN,
//! negative emission, zero-area triangle, zero direction, …) emits nothing: zero power, zero
//! radiance, zero pdfs, and `None` from every sampler. No input panics. Uniform numbers outside
//! `[0, 1)` give some sample or `None`; NaN ones give `None`.

mod distribution;
mod resolved;

pub use distribution::LightDistribution;
use resolved::Resolved;
pub use resolved::{IncidentLight, ResolvedLight};

use core::f32::consts::PI;

use crate::error::CapacityError;
use crate::geometry::{Ray, Triangle, WatertightRay, intersect_triangle1};
use crate::sampling::{
    Frame, lum, sample_cosine_hemisphere, sample_uniform_disk_concentric, sample_uniform_sphere,
};
use crate::vector::{
    ONE_MINUS_EPSILON, add, cross, dot, finite3, length, max_abs, normalize, scale, sub,
};

/// Relative epsilon of [`Light::shadow_ray`] and [`Light::emission_ray`]: segments start and
/// stop `SHADOW_EPSILON · s` away from their ends, `s` being the larger coordinate magnitude
/// of the point and of the light (see [`Light::shadow_ray`]). `10⁻⁴` is ~1700 `f32` ulps of
/// `s`: far above the rounding of a hit point and of the triangle test, and below any feature
/// of the canonical scenes.
pub const SHADOW_EPSILON: f32 = 1.0e-4;

/// Distance of the emission discs of directional and environment lights from the scene
/// centre, in units of the scene radius (`> 1`: photon origins lie outside the bounding
/// sphere).
pub const EMISSION_DISC_OFFSET: f32 = 1.001;

/// A light source (a closed set: no `dyn`, no allocation).
///
/// Construct the variants directly; the methods validate on every call (see the module
/// documentation: an invalid light emits nothing). Emission is linear RGB.
///
/// # Examples
/// ```
/// use bdpm_core::light::Light;
/// // svcm-point: 70 W in total.
/// let i = 70.0 / (4.0 * core::f32::consts::PI);
/// let light = Light::Point { position: [0.0, -0.5, 1.0], intensity: [i; 3] };
/// assert!((light.power()[1] - 70.0).abs() < 1e-4);
/// assert!(light.is_delta());
/// let s = light.sample_incident([0.0, -0.5, 0.0], [0.5, 0.5]).unwrap();
/// assert_eq!(s.wi, [0.0, 0.0, 1.0]);
/// assert_eq!(s.distance, 1.0);
/// assert!((s.value[0] - i).abs() < 1e-6);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Light {
    /// An isotropic point light.
    Point {
        /// Position.
        position: [f32; 3],
        /// Intensity, W·sr⁻¹.
        intensity: [f32; 3],
    },
    /// A directional (parallel) light at infinity.
    Directional {
        /// Direction in which the light travels (normalised on use; must be non-zero).
        direction: [f32; 3],
        /// Irradiance on a plane perpendicular to `direction`, W·m⁻².
        irradiance: [f32; 3],
        /// Centre of the scene's bounding sphere.
        scene_center: [f32; 3],
        /// Radius of the scene's bounding sphere (`> 0`).
        scene_radius: f32,
    },
    /// A one-sided Lambertian emitting triangle: it emits on the side of its geometric normal
    /// `cross(v1 − v0, v2 − v0)` only.
    Triangle {
        /// First vertex.
        v0: [f32; 3],
        /// Second vertex.
        v1: [f32; 3],
        /// Third vertex.
        v2: [f32; 3],
        /// Emitted radiance, W·sr⁻¹·m⁻².
        radiance: [f32; 3],
    },
    /// A constant environment: radiance `radiance` arrives from every direction.
    Environment {
        /// Radiance, W·sr⁻¹·m⁻².
        radiance: [f32; 3],
        /// Centre of the scene's bounding sphere.
        scene_center: [f32; 3],
        /// Radius of the scene's bounding sphere (`> 0`).
        scene_radius: f32,
    },
}

/// A photon's starting state from [`Light::sample_emission`].
///
/// # Examples
/// ```
/// use bdpm_core::light::Light;
/// let light = Light::Triangle {
///     v0: [0.0, 0.0, 0.0], v1: [1.0, 0.0, 0.0], v2: [0.0, 1.0, 0.0], radiance: [2.0; 3],
/// };
/// let e = light.sample_emission([0.3, 0.4], [0.6, 0.2]).unwrap();
/// assert!(e.dir[2] > 0.0); // emits along +z, the side of cross(v1 − v0, v2 − v0)
/// // flux = L·cos/(pdf_pos·pdf_dir) = π·A·L
/// assert!((e.flux[0] - core::f32::consts::PI * 0.5 * 2.0).abs() < 1e-5);
/// assert!(!e.is_delta_pos && !e.is_delta_dir);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmissionSample {
    /// Where the photon starts (on the light, or on the emission disc outside the scene).
    pub origin: [f32; 3],
    /// Unit direction of travel.
    pub dir: [f32; 3],
    /// Power weight `L·cos/(pdf_pos·pdf_dir)`, W (mean over samples = [`Light::power`]).
    pub flux: [f32; 3],
    /// Density of `origin`, per unit area (1 for a delta position).
    pub pdf_pos: f32,
    /// Density of `dir`, per unit solid angle (1 for a delta direction).
    pub pdf_dir: f32,
    /// The position is a delta distribution (point light).
    pub is_delta_pos: bool,
    /// The direction is a delta distribution (directional light).
    pub is_delta_dir: bool,
}

/// Light arriving at a point, from [`Light::sample_incident`].
///
/// The direct-light estimate at `p` is `f(wo, wi)·|cos θ|·value/pdf` (times visibility along
/// [`Light::shadow_ray`]).
///
/// # Examples
/// ```
/// use bdpm_core::light::Light;
/// let sun = Light::Directional {
///     direction: [0.0, 0.0, -2.0], irradiance: [10.0, 4.0, 0.0],
///     scene_center: [0.0; 3], scene_radius: 2.0,
/// };
/// let s = sun.sample_incident([0.1, 0.2, 0.3], [0.0, 0.0]).unwrap();
/// assert_eq!(s.wi, [0.0, 0.0, 1.0]);
/// assert!(s.distance.is_infinite() && s.is_delta && s.pdf == 1.0);
/// assert_eq!(s.value, [10.0, 4.0, 0.0]);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IncidentSample {
    /// Unit direction from the point towards the light.
    pub wi: [f32; 3],
    /// Distance to the light along `wi` (`+∞` for directional and environment lights).
    pub distance: f32,
    /// Point light: `I/d²` (irradiance on a plane ⟂ `wi`); directional: `E`; triangle and
    /// environment: the radiance `L`.
    pub value: [f32; 3],
    /// Solid-angle density of `wi` (1 for delta lights).
    pub pdf: f32,
    /// Delta light (point or directional): `value` is not a radiance and `pdf` is 1.
    pub is_delta: bool,
}

impl Light {
    /// Validates the light and derives unit directions, normal and area.
    fn resolve(&self) -> Option<Resolved> {
        match *self {
            Light::Point {
                position,
                intensity,
            } => (finite3(position) && emission_ok(intensity)).then_some(Resolved::Point {
                p: position,
                i: intensity,
            }),
            Light::Directional {
                direction,
                irradiance,
                scene_center,
                scene_radius,
            } => {
                if !(emission_ok(irradiance) && sphere_ok(scene_center, scene_radius)) {
                    return None;
                }
                Some(Resolved::Directional {
                    d: normalize(direction)?,
                    e: irradiance,
                    c: scene_center,
                    r: scene_radius,
                })
            }
            Light::Triangle {
                v0,
                v1,
                v2,
                radiance,
            } => {
                if !(finite3(v0) && finite3(v1) && finite3(v2) && emission_ok(radiance)) {
                    return None;
                }
                let e1 = sub(v1, v0);
                let e2 = sub(v2, v0);
                let c = cross(e1, e2);
                let len = length(c);
                let area = 0.5 * len;
                if !(len > 0.0 && len.is_finite() && area > 0.0) {
                    return None;
                }
                let n = normalize(c)?;
                Some(Resolved::Triangle {
                    v0,
                    e1,
                    e2,
                    n,
                    area,
                    l: radiance,
                })
            }
            Light::Environment {
                radiance,
                scene_center,
                scene_radius,
            } => (emission_ok(radiance) && sphere_ok(scene_center, scene_radius)).then_some(
                Resolved::Environment {
                    l: radiance,
                    c: scene_center,
                    r: scene_radius,
                },
            ),
        }
    }

    /// The light validated once, with its derived quantities (what the scene view keeps,
    /// so per-sample calls skip the validation, cross product, area and normal).
    #[inline]
    pub fn resolved(&self) -> ResolvedLight {
        ResolvedLight {
            light: *self,
            resolved: self.resolve(),
        }
    }

    /// True when the light is usable (see the module documentation); an invalid light emits
    /// nothing.
    #[inline]
    pub fn is_valid(&self) -> bool {
        self.resolved().is_valid()
    }

    /// True for the delta lights (point and directional): they cannot be hit by a ray, their
    /// [`Light::pdf_incident`] is 0, and their direct light is an exact shadow-ray term.
    #[inline]
    pub fn is_delta(&self) -> bool {
        matches!(self, Light::Point { .. } | Light::Directional { .. })
    }

    /// True for the lights at infinity (directional and environment): incident samples have
    /// `distance = +∞`.
    #[inline]
    pub fn is_infinite(&self) -> bool {
        matches!(self, Light::Directional { .. } | Light::Environment { .. })
    }

    /// Total emitted flux in W, per channel (the table of the module documentation; for the
    /// lights at infinity the flux into the scene's bounding sphere). `[0; 3]` for an invalid
    /// light; may be `+∞` if the inputs are huge.
    pub fn power(&self) -> [f32; 3] {
        self.resolved().power()
    }

    /// Samples a photon: its origin from `u_pos`, its direction from `u_dir` (both in
    /// `[0, 1)²`).
    ///
    /// * point: the position; a uniform direction on the sphere (`pdf_dir = 1/(4π)`),
    ///   `flux = 4π I`;
    /// * directional: a uniform point on the disc of radius `R` perpendicular to the
    ///   direction, [`EMISSION_DISC_OFFSET`]`·R` upstream of the scene centre
    ///   (`pdf_pos = 1/(πR²)`), `flux = E·πR²`;
    /// * triangle: a uniform point (`pdf_pos = 1/A`), a cosine-distributed direction about
    ///   the normal (`pdf_dir = cos/π`), `flux = π A L`;
    /// * environment: a uniform direction (`pdf_dir = 1/(4π)`), then a uniform point on the
    ///   disc of radius `R` perpendicular to it, upstream (`pdf_pos = 1/(πR²)`),
    ///   `flux = 4π² R² L`.
    ///
    /// `None` for an invalid light, NaN `u`, a direction on the triangle's plane (the rim of
    /// the cosine warp, measure zero) or a non-finite flux. Trace the photon with
    /// [`Light::emission_ray`].
    pub fn sample_emission(&self, u_pos: [f32; 2], u_dir: [f32; 2]) -> Option<EmissionSample> {
        self.resolved().sample_emission(u_pos, u_dir)
    }

    /// The ray of a photon from [`Light::sample_emission`]: `origin + t·dir` for
    /// `t > tmin`, where `tmin = SHADOW_EPSILON · max(|origin|∞, |v|∞)` over the triangle's
    /// vertices `v` for triangle lights (the origin lies on a surface that may be in the BVH)
    /// and 0 for the others (no surface at a point light; disc origins lie outside the scene).
    pub fn emission_ray(&self, s: &EmissionSample) -> Ray {
        self.resolved().emission_ray(s)
    }

    /// Samples the light arriving at `p` from `u ∈ [0, 1)²` (next-event estimation, or the
    /// exact direct light of a delta light).
    ///
    /// * point: towards the position, `value = I/d²`, `pdf = 1`;
    /// * directional: `wi = −direction`, `value = E`, `pdf = 1`, `distance = ∞`;
    /// * triangle: a uniform point `q` on the triangle, `value = L`,
    ///   `pdf = d²/(A·cos θ_q)` (solid angle);
    /// * environment: a uniform direction, `value = L`, `pdf = 1/(4π)`, `distance = ∞`.
    ///
    /// `None` for an invalid light, non-finite `p` or `u`, `p` at the point light, and for
    /// `p` behind or in the plane of a triangle light (it receives nothing there).
    pub fn sample_incident(&self, p: [f32; 3], u: [f32; 2]) -> Option<IncidentSample> {
        self.resolved().sample_incident(p, u)
    }

    /// The solid-angle density with which [`Light::sample_incident`] at `p` produces the
    /// direction `wi` (any non-zero length; normalised here) — for MIS when a BSDF-sampled
    /// ray from `p` reaches the light.
    ///
    /// * triangle: if the ray `p + t·wi`, `t > 0`, hits the triangle's emitting side (the
    ///   watertight test of [`crate::geometry`], so it agrees with the BVH), `d²/(A·cos θ)`
    ///   at the hit, else 0;
    /// * environment: `1/(4π)`;
    /// * delta lights: 0 (no direction can hit them).
    ///
    /// 0 for an invalid light or non-finite / zero input.
    pub fn pdf_incident(&self, p: [f32; 3], wi: [f32; 3]) -> f32 {
        self.resolved().pdf_incident(p, wi)
    }

    /// [`Light::pdf_incident`] for a ray already known to reach the light: `wi` the ray's
    /// direction (any non-zero length) and `distance` the distance to the hit, e.g. from the
    /// BVH hit of a triangle light (`t·|dir|`). Triangle: `distance²/(A·cos θ)` when `wi`
    /// arrives on the emitting side, else 0; environment: `1/(4π)`; delta or invalid lights,
    /// bad input: 0. Skips the ray–triangle test of [`Light::pdf_incident`].
    pub fn pdf_incident_hit(&self, wi: [f32; 3], distance: f32) -> f32 {
        self.resolved().pdf_incident_hit(wi, distance)
    }

    /// The shadow ray from `p` for the sample `s` (from [`Light::sample_incident`] at `p`):
    /// direction `s.wi`, open interval `(ε·s_p, d − ε·s_p)` for lights at distance `d`, and
    /// `(ε·s_p, ∞)` for the lights at infinity, with `ε =` [`SHADOW_EPSILON`] and
    ///
    /// `s_p = max(|p|∞, scale of the light)` — the light's scale being `|position|∞` (point),
    /// the largest vertex coordinate magnitude (triangle), or `|scene_center|∞ + R`
    /// (directional, environment).
    ///
    /// So the segment skips the surface `p` lies on and stops just short of an emitting
    /// triangle (which may be in the BVH); both margins are relative to the coordinate
    /// magnitudes, which bound the rounding of hit points and of the triangle test. A light
    /// closer than `2ε·s_p` gets an empty interval (never occluded, i.e. visible). Treat mirror
    /// and glass as opaque (`docs/method.md` rule 7).
    pub fn shadow_ray(&self, p: [f32; 3], s: &IncidentSample) -> Ray {
        self.resolved().shadow_ray(p, s)
    }

    /// Radiance leaving the light towards `wo` — the direction from the light towards the
    /// receiver, i.e. `−ray.dir` of a camera or BSDF ray that hit the triangle or escaped to
    /// the environment (`wo` any non-zero length).
    ///
    /// Triangle: `L` when `wo` is on the emitting side of the geometric normal, else 0.
    /// Environment: `L`. Delta lights, invalid lights and zero / non-finite `wo`: 0.
    pub fn emitted_radiance(&self, wo: [f32; 3]) -> [f32; 3] {
        self.resolved().emitted_radiance(wo)
    }
}

/// A uniform point on the triangle `v0 + b1·e1 + b2·e2` (the square-root warp).
#[inline]
fn triangle_point(v0: [f32; 3], e1: [f32; 3], e2: [f32; 3], u: [f32; 2]) -> [f32; 3] {
    let su = crate::simd::sqrt(u[0].clamp(0.0, 1.0));
    let b1 = u[1].clamp(0.0, 1.0) * su;
    let b2 = su - b1; // = (1 − u₁)·√u₀
    add(v0, add(scale(e1, b1), scale(e2, b2)))
}

/// A uniform point on the disc of radius `r` perpendicular to the unit `d`, centred
/// `EMISSION_DISC_OFFSET·r` upstream of `c`.
#[inline]
fn disc_origin(c: [f32; 3], r: f32, d: [f32; 3], u: [f32; 2]) -> [f32; 3] {
    let f = Frame::from_normal(d);
    let [x, y] = sample_uniform_disk_concentric(u);
    let centre = sub(c, scale(d, EMISSION_DISC_OFFSET * r));
    add(centre, add(scale(f.s, x * r), scale(f.t, y * r)))
}

#[inline]
fn emission_ok(e: [f32; 3]) -> bool {
    finite3(e) && e.iter().all(|&c| c >= 0.0) && e.iter().any(|&c| c > 0.0)
}

#[inline]
fn sphere_ok(c: [f32; 3], r: f32) -> bool {
    finite3(c) && r > 0.0 && r.is_finite()
}

#[inline]
fn finite2(u: [f32; 2]) -> bool {
    u[0].is_finite() && u[1].is_finite()
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::needless_range_loop)] // tests: unwrap is the assertion
mod tests {
    use super::*;
    use crate::geometry::intersect_triangle1;

    /// splitmix64 → a uniform `f32` in `[0, 1)` (24 random bits).
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> f32 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^= z >> 31;
            (z >> 40) as f32 * (1.0 / 16_777_216.0)
        }

        fn u2(&mut self) -> [f32; 2] {
            [self.next(), self.next()]
        }
    }

    /// Mean and standard error of a sample (f64).
    #[derive(Default)]
    struct Stats {
        n: f64,
        sum: f64,
        sum2: f64,
    }

    impl Stats {
        fn push(&mut self, x: f64) {
            self.n += 1.0;
            self.sum += x;
            self.sum2 += x * x;
        }
        fn mean(&self) -> f64 {
            self.sum / self.n
        }
        fn sigma(&self) -> f64 {
            let m = self.mean();
            ((self.sum2 / self.n - m * m).max(0.0) / self.n).sqrt()
        }
    }

    fn tri_light() -> Light {
        Light::Triangle {
            v0: [-0.6, -0.4, 2.0],
            v1: [0.7, -0.5, 1.8],
            v2: [0.2, 0.7, 2.3],
            radiance: [17.0, 12.0, 4.0],
        }
    }

    fn tri_parts(l: &Light) -> ([f32; 3], [f32; 3], [f32; 3], [f32; 3], f32) {
        match *l {
            Light::Triangle { v0, v1, v2, .. } => {
                let c = cross(sub(v1, v0), sub(v2, v0));
                (v0, v1, v2, scale(c, 1.0 / length(c)), 0.5 * length(c))
            }
            _ => unreachable!(),
        }
    }

    fn lights() -> [Light; 5] {
        let i = 70.0 / (4.0 * PI);
        [
            Light::Point {
                position: [0.0, -0.5, 1.0],
                intensity: [i, 0.5 * i, 2.0 * i],
            },
            Light::Directional {
                direction: [-1.0, 1.5, -1.0],
                irradiance: [10.0, 4.0, 0.0],
                scene_center: [0.01, 0.02, -0.01],
                scene_radius: 2.2,
            },
            tri_light(),
            Light::Environment {
                radiance: [135.0 / 255.0, 206.0 / 255.0, 250.0 / 255.0],
                scene_center: [0.01, 0.02, -0.01],
                scene_radius: 2.2,
            },
            Light::Triangle {
                // a svcm-area light-box triangle (0,5,4), normal −z
                v0: [-0.25, 0.25, 1.26002],
                v1: [0.25, -0.25, 1.26002],
                v2: [-0.25, -0.25, 1.26002],
                radiance: [25.033_3; 3],
            },
        ]
    }

    /// Emission: the mean photon flux over n = 2·10⁵ samples (a `None` counts 0) equals
    /// `power()` within max(5σ, 10⁻⁵ relative), and every sample's flux is
    /// `L·cos/(pdf_pos·pdf_dir)`.
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn emission_mean_flux_is_power() {
        let n = 200_000;
        for (k, light) in lights().iter().enumerate() {
            let power = light.power();
            let mut rng = Rng(11 + k as u64);
            let mut st = [Stats::default(), Stats::default(), Stats::default()];
            for _ in 0..n {
                let s = light.sample_emission(rng.u2(), rng.u2());
                for c in 0..3 {
                    st[c].push(s.map_or(0.0, |s| f64::from(s.flux[c])));
                }
                let Some(s) = s else { continue };
                assert!((length(s.dir) - 1.0).abs() < 1e-5);
                let (l, cos) = match *light {
                    Light::Point { intensity, .. } => (intensity, 1.0),
                    Light::Directional { irradiance, .. } => (irradiance, 1.0),
                    Light::Triangle { radiance, .. } => (radiance, dot(tri_parts(light).3, s.dir)),
                    Light::Environment { radiance, .. } => (radiance, 1.0),
                };
                assert!(cos > 0.0);
                for c in 0..3 {
                    let want = l[c] * cos / (s.pdf_pos * s.pdf_dir);
                    assert!((s.flux[c] - want).abs() <= 1e-4 * want.abs() + 1e-6, "{k}");
                }
                assert_eq!(s.is_delta_pos, matches!(light, Light::Point { .. }));
                assert_eq!(s.is_delta_dir, matches!(light, Light::Directional { .. }));
            }
            for c in 0..3 {
                let want = f64::from(power[c]);
                let tol = (5.0 * st[c].sigma()).max(1e-5 * want);
                assert!(
                    (st[c].mean() - want).abs() <= tol,
                    "light {k} channel {c}: {} vs {want}",
                    st[c].mean()
                );
            }
        }
        // The stated closed forms.
        let [p, d, t, e, _] = lights();
        let (_, _, _, _, area) = tri_parts(&t);
        let close = |a: f32, b: f32| (a - b).abs() <= 1e-5 * b.abs();
        assert!(close(p.power()[0], 70.0));
        assert!(close(d.power()[0], 10.0 * PI * 2.2 * 2.2));
        assert!(close(t.power()[1], 12.0 * PI * area));
        assert!(close(
            e.power()[2],
            250.0 / 255.0 * 4.0 * PI * PI * 2.2 * 2.2
        ));
    }

    /// Lambert's formula: irradiance at `x` (normal `nx`) from a uniform Lambertian polygon
    /// of radiance 1, `½ Σ Θᵢ (nx·γᵢ)` (f64).
    fn lambert_irradiance(verts: &[[f32; 3]], x: [f64; 3], nx: [f64; 3]) -> f64 {
        let v = |p: [f32; 3]| [p[0] as f64 - x[0], p[1] as f64 - x[1], p[2] as f64 - x[2]];
        let d = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let mut sum = 0.0;
        for i in 0..verts.len() {
            let a = v(verts[i]);
            let b = v(verts[(i + 1) % verts.len()]);
            let c = [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ];
            let lc = d(c, c).sqrt();
            let theta = (d(a, b) / (d(a, a) * d(b, b)).sqrt())
                .clamp(-1.0, 1.0)
                .acos();
            sum += theta * d(nx, c) / lc;
        }
        0.5 * sum.abs()
    }

    /// Exact irradiance at a detector point.
    type Irradiance = Box<dyn Fn([f32; 3]) -> f64>;

    /// A square detector: centre, unit normal (its front side), half-size.
    struct Detector {
        c: [f32; 3],
        frame: Frame,
        h: f32,
    }

    impl Detector {
        fn area(&self) -> f64 {
            f64::from(2.0 * self.h).powi(2)
        }
        /// Does the photon ray cross the detector from its front side?
        fn hit(&self, o: [f32; 3], d: [f32; 3]) -> bool {
            let n = self.frame.n;
            let den = dot(d, n);
            if den >= 0.0 {
                return false;
            }
            let t = dot(sub(self.c, o), n) / den;
            if t <= 0.0 {
                return false;
            }
            let x = sub(add(o, scale(d, t)), self.c);
            dot(x, self.frame.s).abs() < self.h && dot(x, self.frame.t).abs() < self.h
        }
        /// Mean of `e(x)` over the detector, 32×32 midpoint rule.
        fn average(&self, e: impl Fn([f32; 3]) -> f64) -> f64 {
            let g = 32;
            let mut s = 0.0;
            for i in 0..g {
                for j in 0..g {
                    let a = ((i as f32 + 0.5) / g as f32 * 2.0 - 1.0) * self.h;
                    let b = ((j as f32 + 0.5) / g as f32 * 2.0 - 1.0) * self.h;
                    s += e(add(
                        self.c,
                        add(scale(self.frame.s, a), scale(self.frame.t, b)),
                    ));
                }
            }
            s / (g * g) as f64
        }
    }

    fn unit(v: [f32; 3]) -> [f32; 3] {
        scale(v, 1.0 / length(v))
    }

    /// Photons against a detector: the mean irradiance their flux deposits on a square patch
    /// (n = 10⁶ photons per light, 5σ) equals the analytic value — point: I·cosθ/d²
    /// averaged over the patch; directional: E·cos; environment: πL on one side (this checks
    /// the 4π²R²L convention); triangle: Lambert's polygon formula averaged over the patch.
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn photon_irradiance_on_a_detector() {
        let n = 1_000_000;
        let [point, sun, tri, env, _] = lights();
        let (v0, v1, v2, tn, _) = tri_parts(&tri);
        let centroid = scale(add(v0, add(v1, v2)), 1.0 / 3.0);
        let cases: [(Light, Detector, Irradiance); 4] = [
            (
                point,
                Detector {
                    c: [0.3, -0.2, -0.2],
                    frame: Frame::from_normal(unit([0.2, -0.1, 1.0])),
                    h: 0.3,
                },
                Box::new(move |x: [f32; 3]| {
                    let Light::Point {
                        position,
                        intensity,
                    } = point
                    else {
                        unreachable!()
                    };
                    let d = sub(position, x);
                    let n = unit([0.2, -0.1, 1.0]);
                    f64::from(intensity[0]) * f64::from(dot(unit(d), n)) / f64::from(dot(d, d))
                }),
            ),
            (
                sun,
                Detector {
                    c: [0.2, 0.1, -0.3],
                    frame: Frame::from_normal(unit([0.3, -0.2, 1.0])),
                    h: 0.4,
                },
                Box::new(|_| {
                    10.0 * f64::from(-dot(unit([-1.0, 1.5, -1.0]), unit([0.3, -0.2, 1.0])))
                }),
            ),
            (
                env,
                Detector {
                    c: [-0.4, 0.3, 0.5],
                    frame: Frame::from_normal(unit([0.5, 1.0, -0.2])),
                    h: 0.4,
                },
                Box::new(|_| std::f64::consts::PI * 135.0 / 255.0),
            ),
            (
                tri,
                Detector {
                    c: add(centroid, add(scale(tn, 1.2), [0.3, 0.2, 0.0])),
                    frame: Frame::from_normal(unit(add(scale(tn, -1.0), [0.2, 0.0, 0.1]))),
                    h: 0.35,
                },
                Box::new(move |x: [f32; 3]| {
                    let nx = unit(add(scale(tn, -1.0), [0.2, 0.0, 0.1]));
                    17.0 * lambert_irradiance(&[v0, v1, v2], x.map(f64::from), nx.map(f64::from))
                }),
            ),
        ];
        for (k, (light, det, e)) in cases.iter().enumerate() {
            let mut rng = Rng(100 + k as u64);
            let mut st = Stats::default();
            let inv_a = 1.0 / det.area();
            for _ in 0..n {
                let v = match light.sample_emission(rng.u2(), rng.u2()) {
                    Some(s) if det.hit(s.origin, s.dir) => f64::from(s.flux[0]) * inv_a,
                    _ => 0.0,
                };
                st.push(v);
            }
            let want = det.average(e);
            let sigma = st.sigma();
            assert!(
                (st.mean() - want).abs() < 5.0 * sigma,
                "light {k}: {} vs {want} (σ {sigma})",
                st.mean()
            );
            // The test has teeth: σ below 2% of the value.
            assert!(sigma < 0.02 * want, "light {k}: σ {sigma} vs {want}");
        }
    }

    /// Point light: `value·cos θ = I·cos θ/d²` exactly (to rounding) on a tilted plane.
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn point_light_irradiance_on_a_plane() {
        let light = Light::Point {
            position: [0.2, -0.3, 1.5],
            intensity: [3.0, 2.0, 1.0],
        };
        let n = unit([0.1, 0.2, 1.0]);
        let f = Frame::from_normal(n);
        let mut rng = Rng(5);
        for _ in 0..1000 {
            let a = (rng.next() - 0.5) * 4.0;
            let b = (rng.next() - 0.5) * 4.0;
            let x = add(scale(f.s, a), scale(f.t, b));
            let s = light.sample_incident(x, rng.u2()).unwrap();
            let d = sub([0.2, -0.3, 1.5], x);
            let d2 = f64::from(dot(d, d));
            let cos = f64::from(dot(d, n)) / d2.sqrt();
            for c in 0..3 {
                let want = f64::from([3.0f32, 2.0, 1.0][c]) * cos / d2;
                let got = f64::from(s.value[c]) * f64::from(dot(s.wi, n));
                assert!((got - want).abs() < 1e-5 * want, "{got} vs {want}");
            }
            assert!(s.is_delta && s.pdf == 1.0);
            assert!((f64::from(s.distance) - d2.sqrt()).abs() < 1e-5);
        }
        assert!(light.sample_incident([0.2, -0.3, 1.5], [0.5; 2]).is_none());
    }

    /// NEE on the triangle light: the irradiance estimate `mean(L cos/pdf)` at several points
    /// (n = 2·10⁵ each, 5σ) equals Lambert's formula; points behind the light get `None`.
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn triangle_nee_matches_lambert() {
        let light = tri_light();
        let (v0, v1, v2, tn, _) = tri_parts(&light);
        let centroid = scale(add(v0, add(v1, v2)), 1.0 / 3.0);
        let points = [
            (add(centroid, scale(tn, 0.05)), scale(tn, -1.0)),
            (
                add(centroid, add(scale(tn, 1.0), [0.5, -0.3, 0.0])),
                unit(add(scale(tn, -1.0), [0.3, 0.2, 0.0])),
            ),
            (
                add(centroid, add(scale(tn, 0.2), [2.0, 1.0, 0.0])),
                unit(add(scale(tn, -0.3), [-1.0, -0.5, 0.0])),
            ),
        ];
        for (k, &(p, np)) in points.iter().enumerate() {
            let mut rng = Rng(40 + k as u64);
            let mut st = Stats::default();
            for _ in 0..200_000 {
                let v = match light.sample_incident(p, rng.u2()) {
                    Some(s) => {
                        let c = dot(s.wi, np).max(0.0);
                        f64::from(s.value[0] * c / s.pdf)
                    }
                    None => 0.0,
                };
                st.push(v);
            }
            let want =
                17.0 * lambert_irradiance(&[v0, v1, v2], p.map(f64::from), np.map(f64::from));
            assert!(
                (st.mean() - want).abs() < 5.0 * st.sigma().max(1e-9 * want),
                "point {k}: {} vs {want}",
                st.mean()
            );
        }
        let behind = sub(centroid, scale(tn, 0.5));
        let mut rng = Rng(9);
        for _ in 0..100 {
            assert!(light.sample_incident(behind, rng.u2()).is_none());
        }
    }

    /// `pdf_incident` over the sphere of directions by stratified sampling (256 × 512 strata
    /// in (cos θ, φ), one jittered sample each), repeated 8 times with independent jitter:
    /// the mean is 1 within 5 standard errors of the 8 replicates (and within 10⁻²) from three
    /// points in front of the triangle (close, far, grazing), and exactly 0 from behind.
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn pdf_incident_integrates_to_one() {
        let light = tri_light();
        let (v0, v1, v2, tn, _) = tri_parts(&light);
        let centroid = scale(add(v0, add(v1, v2)), 1.0 / 3.0);
        let front = [
            add(centroid, scale(tn, 0.1)),
            add(centroid, add(scale(tn, 1.0), [0.4, 0.3, 0.0])),
            add(centroid, add(scale(tn, 0.3), [1.5, -1.0, 0.0])),
        ];
        let behind = sub(centroid, scale(tn, 0.3));
        let (nz, nphi, reps) = (256, 512, 8);
        for (k, &p) in front.iter().chain([behind].iter()).enumerate() {
            let mut rng = Rng(70 + k as u64);
            let mut replicates = Stats::default();
            for _ in 0..reps {
                let mut sum = 0.0f64;
                for i in 0..nz {
                    for j in 0..nphi {
                        let z = 1.0 - 2.0 * (i as f32 + rng.next()) / nz as f32;
                        let phi = 2.0 * PI * (j as f32 + rng.next()) / nphi as f32;
                        let r = (1.0 - z * z).max(0.0).sqrt();
                        let w = [r * phi.cos(), r * phi.sin(), z];
                        sum += f64::from(light.pdf_incident(p, w));
                    }
                }
                replicates.push(4.0 * std::f64::consts::PI * sum / (nz * nphi) as f64);
            }
            let (mean, se) = (replicates.mean(), replicates.sigma());
            if k < 3 {
                assert!((mean - 1.0).abs() < 5.0 * se, "{k}: {mean} se {se}");
                assert!((mean - 1.0).abs() < 1e-2, "{k}: {mean} se {se}");
            } else {
                assert_eq!(mean, 0.0);
            }
        }
    }

    /// `pdf_incident(p, wi)` equals the pdf `sample_incident` returned with `wi` (relative
    /// 10⁻³; samples kept off the edges, u ∈ [0.001, 0.999]); the delta lights have 0, the
    /// environment 1/(4π) for both.
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn pdf_incident_matches_sample_incident() {
        let mut rng = Rng(3);
        let [point, sun, tri, env, box_tri] = lights();
        for light in [tri, box_tri] {
            let (v0, v1, v2, tn, _) = tri_parts(&light);
            let centroid = scale(add(v0, add(v1, v2)), 1.0 / 3.0);
            for k in 0..2_000 {
                let off = [rng.next() - 0.5, rng.next() - 0.5, rng.next() - 0.5];
                let p = add(
                    centroid,
                    add(scale(tn, 0.05 + 2.0 * rng.next()), scale(off, 3.0)),
                );
                let u = [0.001 + 0.998 * rng.next(), 0.001 + 0.998 * rng.next()];
                let Some(s) = light.sample_incident(p, u) else {
                    continue;
                };
                let q = light.pdf_incident(p, s.wi);
                assert!((q - s.pdf).abs() <= 1e-3 * s.pdf, "{k}: {q} vs {}", s.pdf);
                // Unnormalised directions give the same density.
                let q2 = light.pdf_incident(p, scale(s.wi, 3.5));
                assert!((q2 - s.pdf).abs() <= 1e-3 * s.pdf);
                let q3 = light.pdf_incident_hit(scale(s.wi, 0.5), s.distance);
                assert!((q3 - s.pdf).abs() <= 1e-3 * s.pdf, "{q3} vs {}", s.pdf);
                assert_eq!(light.pdf_incident_hit(scale(s.wi, -1.0), s.distance), 0.0);
                assert_eq!(light.pdf_incident(p, scale(s.wi, -1.0)), 0.0);
            }
        }
        let p = [0.1, 0.2, 0.3];
        for light in [point, sun] {
            let s = light.sample_incident(p, rng.u2()).unwrap();
            assert_eq!(light.pdf_incident(p, s.wi), 0.0);
            assert_eq!(light.pdf_incident_hit(s.wi, 1.0), 0.0);
        }
        let s = env.sample_incident(p, rng.u2()).unwrap();
        assert_eq!(s.pdf, 1.0 / (4.0 * PI));
        assert_eq!(env.pdf_incident(p, s.wi), s.pdf);
        assert_eq!(env.pdf_incident_hit(s.wi, f32::INFINITY), s.pdf);
        assert!(s.distance.is_infinite());
    }

    /// Directional and environment photons start outside the bounding sphere, on a disc of
    /// radius R perpendicular to their direction, and cover it uniformly: the fraction within
    /// R/2 of the axis is 1/4 within 5σ (n = 10⁵) and the largest offset exceeds 0.99 R.
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn disc_emission_covers_the_scene() {
        let [_, sun, _, env, _] = lights();
        let c = [0.01f32, 0.02, -0.01];
        let r = 2.2f32;
        for light in [sun, env] {
            let mut rng = Rng(21);
            let n = 100_000;
            let (mut inner, mut max_off) = (0usize, 0.0f32);
            for _ in 0..n {
                let s = light.sample_emission(rng.u2(), rng.u2()).unwrap();
                if let Light::Directional { direction, .. } = light {
                    assert!(length(sub(s.dir, unit(direction))) < 1e-6);
                }
                let rel = sub(s.origin, c);
                assert!(length(rel) > r, "origin inside the sphere");
                let along = dot(rel, s.dir);
                assert!(along < -r, "disc not upstream");
                let off = length(sub(rel, scale(s.dir, along)));
                assert!(off <= r * (1.0 + 1e-5));
                inner += usize::from(off < 0.5 * r);
                max_off = max_off.max(off);
            }
            let f = inner as f64 / n as f64;
            let sigma = (0.25 * 0.75 / n as f64).sqrt();
            assert!((f - 0.25).abs() < 5.0 * sigma, "{f}");
            assert!(max_off > 0.99 * r);
        }
    }

    /// Selection ∝ luminance power: pdfs equal lum(power)/Σ, frequencies of 2·10⁵ draws within
    /// 5σ, zero / invalid lights never drawn, all-zero gives `None`, short CDF an `Err`.
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn light_distribution() {
        let ls = lights();
        let all = [
            ls[0],
            Light::Point {
                position: [0.0; 3],
                intensity: [0.0; 3],
            },
            ls[1],
            ls[2],
            Light::Point {
                position: [f32::NAN; 3],
                intensity: [1.0; 3],
            },
            ls[3],
            ls[4],
            Light::Point {
                position: [0.0; 3],
                intensity: [f32::INFINITY; 3],
            },
        ];
        let mut cdf = [0.0f32; 8];
        let dist = LightDistribution::new(&all, &mut cdf).unwrap();
        assert_eq!(dist.len(), 8);
        let w: Vec<f64> = all
            .iter()
            .map(|l| {
                let p = l.power();
                let y = 0.212671 * f64::from(p[0])
                    + 0.715160 * f64::from(p[1])
                    + 0.072169 * f64::from(p[2]);
                if y.is_finite() && y > 0.0 { y } else { 0.0 }
            })
            .collect();
        let total: f64 = w.iter().sum();
        assert!((f64::from(dist.total()) - total).abs() < 1e-5 * total);
        for (i, &wi) in w.iter().enumerate() {
            assert!((f64::from(dist.pdf(i)) - wi / total).abs() < 1e-6, "{i}");
        }
        for i in [1, 4, 7] {
            assert_eq!(dist.pdf(i), 0.0);
        }
        assert_eq!(dist.pdf(8), 0.0);
        let n = 200_000;
        let mut counts = [0usize; 8];
        let mut rng = Rng(8);
        for _ in 0..n {
            let (i, p) = dist.sample(rng.next()).unwrap();
            assert_eq!(p, dist.pdf(i));
            counts[i] += 1;
        }
        for i in 0..8 {
            let p = f64::from(dist.pdf(i));
            let sigma = (n as f64 * p * (1.0 - p)).sqrt();
            assert!(
                (counts[i] as f64 - n as f64 * p).abs() <= 5.0 * sigma,
                "{i}: {counts:?}"
            );
        }
        // u edge cases: clamped, NaN → None; the last drawable light gets u → 1.
        assert_eq!(dist.sample(1.0).map(|s| s.0), Some(6));
        assert_eq!(dist.sample(7.0).map(|s| s.0), Some(6));
        assert_eq!(dist.sample(-1.0).map(|s| s.0), Some(0));
        assert_eq!(dist.sample(f32::NAN), None);
        // Luminance-analog photons: flux/probability has luminance Σ lum(power).
        for i in [0, 2, 3, 5, 6] {
            let s = all[i].sample_emission([0.3, 0.6], [0.2, 0.7]).unwrap();
            let y = f64::from(lum(s.flux)) / f64::from(dist.pdf(i));
            assert!((y - total).abs() < 1e-4 * total, "{i}");
        }
        // All zero, empty, too short.
        let zero = [all[1], all[4]];
        let mut cdf2 = [0.5f32; 2];
        let d0 = LightDistribution::new(&zero, &mut cdf2).unwrap();
        assert_eq!(d0.sample(0.5), None);
        assert_eq!(d0.pdf(0), 0.0);
        assert_eq!(d0.total(), 0.0);
        let de = LightDistribution::new(&[], &mut []).unwrap();
        assert!(de.is_empty() && de.sample(0.3).is_none());
        let mut short = [0.0f32; 7];
        assert_eq!(
            LightDistribution::new(&all, &mut short),
            Err(CapacityError {
                needed: 8,
                available: 7
            })
        );
    }

    /// Invalid lights emit nothing; bad sample inputs give `None`; nothing panics.
    #[test]
    fn invalid_input() {
        let nan = f32::NAN;
        let inf = f32::INFINITY;
        let bad = [
            Light::Point {
                position: [0.0; 3],
                intensity: [1.0, -1.0, 1.0],
            },
            Light::Point {
                position: [inf, 0.0, 0.0],
                intensity: [1.0; 3],
            },
            Light::Directional {
                direction: [0.0; 3],
                irradiance: [1.0; 3],
                scene_center: [0.0; 3],
                scene_radius: 1.0,
            },
            Light::Directional {
                direction: [1.0e-40, 0.0, 0.0],
                irradiance: [1.0; 3],
                scene_center: [0.0; 3],
                scene_radius: 1.0,
            },
            Light::Directional {
                direction: [0.0, 0.0, -1.0],
                irradiance: [1.0; 3],
                scene_center: [0.0; 3],
                scene_radius: 0.0,
            },
            Light::Triangle {
                v0: [0.0; 3],
                v1: [1.0, 0.0, 0.0],
                v2: [2.0, 0.0, 0.0],
                radiance: [1.0; 3],
            },
            Light::Triangle {
                v0: [0.0; 3],
                v1: [1.0, 0.0, 0.0],
                v2: [0.0, 1.0, 0.0],
                radiance: [nan; 3],
            },
            Light::Triangle {
                v0: [0.0; 3],
                v1: [1.0, 0.0, 0.0],
                v2: [0.0, 1.0, 0.0],
                radiance: [0.0; 3],
            },
            Light::Environment {
                radiance: [1.0; 3],
                scene_center: [0.0; 3],
                scene_radius: nan,
            },
            Light::Environment {
                radiance: [1.0; 3],
                scene_center: [0.0; 3],
                scene_radius: -1.0,
            },
        ];
        let mut rng = Rng(1);
        for (k, l) in bad.iter().enumerate() {
            assert!(!l.is_valid(), "{k}");
            assert_eq!(l.power(), [0.0; 3], "{k}");
            assert!(l.sample_emission(rng.u2(), rng.u2()).is_none(), "{k}");
            assert!(
                l.sample_incident([0.1, 0.2, 0.3], rng.u2()).is_none(),
                "{k}"
            );
            assert_eq!(l.pdf_incident([0.1, 0.2, 0.3], [0.0, 0.0, 1.0]), 0.0, "{k}");
            assert_eq!(l.emitted_radiance([0.0, 0.0, 1.0]), [0.0; 3], "{k}");
        }
        for l in lights() {
            assert!(l.is_valid());
            assert!(l.sample_emission([nan, 0.5], [0.5; 2]).is_none());
            assert!(l.sample_emission([0.5; 2], [0.5, inf]).is_none());
            assert!(l.sample_incident([nan; 3], [0.5; 2]).is_none());
            assert!(l.sample_incident([0.0; 3], [nan; 2]).is_none());
            assert_eq!(l.pdf_incident([0.0; 3], [0.0; 3]), 0.0);
            assert_eq!(l.pdf_incident([nan; 3], [0.0, 0.0, 1.0]), 0.0);
            assert_eq!(l.emitted_radiance([nan; 3]), [0.0; 3]);
            // u outside [0,1) gives something or None, never a panic.
            for u in [[-3.0, 7.0], [1.0, 1.0], [0.0, 0.0], [f32::MAX, -f32::MAX]] {
                let _ = l.sample_emission(u, u);
                let _ = l.sample_incident([0.1, -0.2, 0.05], u);
            }
        }
    }

    /// Emitted radiance is one-sided for triangles, constant for the environment, zero for
    /// delta lights; shadow rays skip the receiving surface and stop short of the light.
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn emitted_radiance_and_shadow_rays() {
        let [point, sun, tri, env, _] = lights();
        let (v0, v1, v2, tn, _) = tri_parts(&tri);
        assert_eq!(tri.emitted_radiance(tn), [17.0, 12.0, 4.0]);
        assert_eq!(tri.emitted_radiance(scale(tn, -1.0)), [0.0; 3]);
        assert_eq!(
            env.emitted_radiance([0.3, -0.1, 0.2]),
            [135.0 / 255.0, 206.0 / 255.0, 250.0 / 255.0]
        );
        assert_eq!(point.emitted_radiance([0.0, 0.0, 1.0]), [0.0; 3]);
        assert_eq!(sun.emitted_radiance([0.0, 0.0, 1.0]), [0.0; 3]);
        assert!(point.is_delta() && sun.is_delta() && !tri.is_delta() && !env.is_delta());

        let light_tri = Triangle { v0, v1, v2 };
        // A receiving surface facing the light, p on it.
        let floor = Triangle {
            v0: [-3.0, -3.0, 0.0],
            v1: [3.0, -3.0, 0.0],
            v2: [0.0, 3.0, 0.0],
        };
        let mut rng = Rng(17);
        for _ in 0..2_000 {
            let p = [rng.next() - 0.5, rng.next() - 0.5, 0.0];
            for light in [point, sun, tri, env] {
                let Some(s) = light.sample_incident(p, rng.u2()) else {
                    continue;
                };
                let ray = light.shadow_ray(p, &s);
                assert!(ray.is_valid());
                assert!(ray.tmin > 0.0 && ray.tmin < 1e-3);
                let w = WatertightRay::new(&ray);
                assert!(
                    intersect_triangle1(&w, &floor, ray.tmin, ray.tmax).is_none(),
                    "self-hit"
                );
                if let Light::Triangle { .. } = light {
                    assert!(ray.tmax < s.distance && ray.tmax > 0.999 * s.distance);
                    assert!(intersect_triangle1(&w, &light_tri, ray.tmin, ray.tmax).is_none());
                    // ... while the unshortened segment reaches it (off-edge samples).
                    let hit = intersect_triangle1(&w, &light_tri, ray.tmin, 1.01 * s.distance);
                    assert!(hit.is_some_and(|h| (h.0 - s.distance).abs() < 1e-4));
                }
                if light.is_infinite() {
                    assert!(ray.tmax.is_infinite());
                }
            }
        }
        // Photon rays from the light triangle do not hit it again.
        for _ in 0..2_000 {
            let e = tri.sample_emission(rng.u2(), rng.u2()).unwrap();
            let ray = tri.emission_ray(&e);
            assert!(ray.tmin > 0.0);
            assert!(
                intersect_triangle1(&WatertightRay::new(&ray), &light_tri, ray.tmin, ray.tmax)
                    .is_none()
            );
        }
    }
}
