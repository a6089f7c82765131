//! [`ResolvedLight`]: a light validated once, with its derived quantities, and the
//! [`IncidentLight`] interface the direct-light estimators take.

use super::*;

/// A validated light with its derived quantities.
#[derive(Clone, Copy, Debug)]
pub(super) enum Resolved {
    Point {
        p: [f32; 3],
        i: [f32; 3],
    },
    Directional {
        d: [f32; 3],
        e: [f32; 3],
        c: [f32; 3],
        r: f32,
    },
    Triangle {
        v0: [f32; 3],
        e1: [f32; 3],
        e2: [f32; 3],
        n: [f32; 3],
        area: f32,
        l: [f32; 3],
    },
    Environment {
        l: [f32; 3],
        c: [f32; 3],
        r: f32,
    },
}

/// A [`Light`] validated once: its derived quantities (unit directions, a triangle's edges,
/// normal and area) computed when it is made, so the per-sample methods — the same as
/// [`Light`]'s, with the same arithmetic — do no validation. [`crate::scene::SceneView::new`]
/// resolves every light of a scene into caller-lent storage.
///
/// # Examples
/// ```
/// use bdpm_core::light::{Light, ResolvedLight};
/// let l = Light::Triangle { v0: [0.0; 3], v1: [1.0, 0.0, 0.0], v2: [0.0, 1.0, 0.0], radiance: [1.0; 3] };
/// let r = l.resolved();
/// assert_eq!(r.power(), l.power());
/// assert_eq!(r.sample_incident([0.2, 0.2, 1.0], [0.3, 0.4]), l.sample_incident([0.2, 0.2, 1.0], [0.3, 0.4]));
/// assert!(!ResolvedLight::default().is_valid());
/// ```
#[derive(Clone, Copy, Debug)]
pub struct ResolvedLight {
    pub(super) light: Light,
    pub(super) resolved: Option<Resolved>,
}

/// What a direct-light estimator needs of a light, implemented by [`Light`] (validated per
/// call) and [`ResolvedLight`] (validated once), so one estimator serves both
/// ([`crate::direct::direct_delta`]).
pub trait IncidentLight {
    /// As [`Light::is_delta`].
    fn is_delta(&self) -> bool;
    /// As [`Light::sample_incident`].
    fn sample_incident(&self, p: [f32; 3], u: [f32; 2]) -> Option<IncidentSample>;
    /// As [`Light::shadow_ray`].
    fn shadow_ray(&self, p: [f32; 3], s: &IncidentSample) -> Ray;
}

impl IncidentLight for Light {
    #[inline]
    fn is_delta(&self) -> bool {
        Light::is_delta(self)
    }
    #[inline]
    fn sample_incident(&self, p: [f32; 3], u: [f32; 2]) -> Option<IncidentSample> {
        Light::sample_incident(self, p, u)
    }
    #[inline]
    fn shadow_ray(&self, p: [f32; 3], s: &IncidentSample) -> Ray {
        Light::shadow_ray(self, p, s)
    }
}

impl IncidentLight for ResolvedLight {
    #[inline]
    fn is_delta(&self) -> bool {
        ResolvedLight::is_delta(self)
    }
    #[inline]
    fn sample_incident(&self, p: [f32; 3], u: [f32; 2]) -> Option<IncidentSample> {
        ResolvedLight::sample_incident(self, p, u)
    }
    #[inline]
    fn shadow_ray(&self, p: [f32; 3], s: &IncidentSample) -> Ray {
        ResolvedLight::shadow_ray(self, p, s)
    }
}

impl Default for ResolvedLight {
    /// An invalid light (emits nothing).
    fn default() -> Self {
        Light::Point {
            position: [0.0; 3],
            intensity: [0.0; 3],
        }
        .resolved()
    }
}

impl ResolvedLight {
    /// The light it was resolved from.
    #[inline]
    pub fn light(&self) -> &Light {
        &self.light
    }

    /// As [`Light::is_valid`].
    #[inline]
    pub fn is_valid(&self) -> bool {
        self.resolved.is_some()
    }

    /// As [`Light::is_delta`].
    #[inline]
    pub fn is_delta(&self) -> bool {
        matches!(self.light, Light::Point { .. } | Light::Directional { .. })
    }

    /// As [`Light::is_infinite`].
    #[inline]
    pub fn is_infinite(&self) -> bool {
        matches!(
            self.light,
            Light::Directional { .. } | Light::Environment { .. }
        )
    }

    /// As [`Light::power`].
    pub fn power(&self) -> [f32; 3] {
        match self.resolved {
            None => [0.0; 3],
            Some(Resolved::Point { i, .. }) => scale(i, 4.0 * PI),
            Some(Resolved::Directional { e, r, .. }) => scale(e, PI * r * r),
            Some(Resolved::Triangle { l, area, .. }) => scale(l, PI * area),
            Some(Resolved::Environment { l, r, .. }) => scale(l, 4.0 * PI * PI * r * r),
        }
    }

    /// As [`Light::sample_emission`].
    pub fn sample_emission(&self, u_pos: [f32; 2], u_dir: [f32; 2]) -> Option<EmissionSample> {
        if !(finite2(u_pos) && finite2(u_dir)) {
            return None;
        }
        let s = match self.resolved? {
            Resolved::Point { p, i } => EmissionSample {
                origin: p,
                dir: sample_uniform_sphere(u_dir),
                flux: scale(i, 4.0 * PI),
                pdf_pos: 1.0,
                pdf_dir: 1.0 / (4.0 * PI),
                is_delta_pos: true,
                is_delta_dir: false,
            },
            Resolved::Directional { d, e, c, r } => EmissionSample {
                origin: disc_origin(c, r, d, u_pos),
                dir: d,
                flux: scale(e, PI * r * r),
                pdf_pos: 1.0 / (PI * r * r),
                pdf_dir: 1.0,
                is_delta_pos: false,
                is_delta_dir: true,
            },
            Resolved::Triangle {
                v0,
                e1,
                e2,
                n,
                area,
                l,
            } => {
                let local = sample_cosine_hemisphere(u_dir);
                let cos = local[2];
                if cos <= 0.0 {
                    return None;
                }
                EmissionSample {
                    origin: triangle_point(v0, e1, e2, u_pos),
                    dir: Frame::from_normal(n).to_world(local),
                    flux: scale(l, PI * area),
                    pdf_pos: 1.0 / area,
                    pdf_dir: cos * (1.0 / PI),
                    is_delta_pos: false,
                    is_delta_dir: false,
                }
            }
            Resolved::Environment { l, c, r } => {
                let d = sample_uniform_sphere(u_dir);
                EmissionSample {
                    origin: disc_origin(c, r, d, u_pos),
                    dir: d,
                    flux: scale(l, 4.0 * PI * PI * r * r),
                    pdf_pos: 1.0 / (PI * r * r),
                    pdf_dir: 1.0 / (4.0 * PI),
                    is_delta_pos: false,
                    is_delta_dir: false,
                }
            }
        };
        let ok = finite3(s.origin)
            && finite3(s.dir)
            && finite3(s.flux)
            && s.pdf_pos > 0.0
            && s.pdf_pos.is_finite()
            && s.pdf_dir > 0.0
            && s.pdf_dir.is_finite();
        ok.then_some(s)
    }

    /// As [`Light::emission_ray`].
    pub fn emission_ray(&self, s: &EmissionSample) -> Ray {
        let tmin = match self.light {
            Light::Triangle { v0, v1, v2, .. } => {
                SHADOW_EPSILON
                    * max_abs(s.origin)
                        .max(max_abs(v0))
                        .max(max_abs(v1))
                        .max(max_abs(v2))
            }
            _ => 0.0,
        };
        Ray::segment(s.origin, s.dir, tmin, f32::INFINITY)
    }

    /// As [`Light::sample_incident`].
    pub fn sample_incident(&self, p: [f32; 3], u: [f32; 2]) -> Option<IncidentSample> {
        if !(finite3(p) && finite2(u)) {
            return None;
        }
        let s = match self.resolved? {
            Resolved::Point { p: q, i } => {
                let d = sub(q, p);
                let dist2 = dot(d, d);
                let dist = crate::simd::sqrt(dist2);
                if !(dist2 > 0.0 && dist2.is_finite()) {
                    return None;
                }
                IncidentSample {
                    wi: scale(d, 1.0 / dist),
                    distance: dist,
                    value: scale(i, 1.0 / dist2),
                    pdf: 1.0,
                    is_delta: true,
                }
            }
            Resolved::Directional { d, e, .. } => IncidentSample {
                wi: scale(d, -1.0),
                distance: f32::INFINITY,
                value: e,
                pdf: 1.0,
                is_delta: true,
            },
            Resolved::Triangle {
                v0,
                e1,
                e2,
                n,
                area,
                l,
            } => {
                let q = triangle_point(v0, e1, e2, u);
                let d = sub(q, p);
                let dist2 = dot(d, d);
                let dist = crate::simd::sqrt(dist2);
                if !(dist2 > 0.0 && dist2.is_finite()) {
                    return None;
                }
                let wi = scale(d, 1.0 / dist);
                let cos = -dot(n, wi);
                if cos <= 0.0 {
                    return None;
                }
                IncidentSample {
                    wi,
                    distance: dist,
                    value: l,
                    pdf: dist2 / (area * cos),
                    is_delta: false,
                }
            }
            Resolved::Environment { l, .. } => IncidentSample {
                wi: sample_uniform_sphere(u),
                distance: f32::INFINITY,
                value: l,
                pdf: 1.0 / (4.0 * PI),
                is_delta: false,
            },
        };
        let ok = finite3(s.wi) && finite3(s.value) && s.pdf > 0.0 && s.pdf.is_finite();
        ok.then_some(s)
    }

    /// As [`Light::pdf_incident`].
    pub fn pdf_incident(&self, p: [f32; 3], wi: [f32; 3]) -> f32 {
        if !finite3(p) {
            return 0.0;
        }
        let Some(w) = normalize(wi) else {
            return 0.0;
        };
        match self.resolved {
            Some(Resolved::Triangle {
                v0,
                e1,
                e2,
                n,
                area,
                ..
            }) => {
                let cos = -dot(n, w);
                if cos <= 0.0 {
                    return 0.0;
                }
                let ray = Ray::new(p, w);
                let tri = Triangle {
                    v0,
                    v1: add(v0, e1),
                    v2: add(v0, e2),
                };
                match intersect_triangle1(&WatertightRay::new(&ray), &tri, 0.0, f32::INFINITY) {
                    Some((t, _, _)) => {
                        let pdf = t * t / (area * cos);
                        if pdf.is_finite() { pdf } else { 0.0 }
                    }
                    None => 0.0,
                }
            }
            Some(Resolved::Environment { .. }) => 1.0 / (4.0 * PI),
            _ => 0.0,
        }
    }

    /// As [`Light::pdf_incident_hit`].
    pub fn pdf_incident_hit(&self, wi: [f32; 3], distance: f32) -> f32 {
        let Some(w) = normalize(wi) else {
            return 0.0;
        };
        match self.resolved {
            Some(Resolved::Triangle { n, area, .. }) => {
                let cos = -dot(n, w);
                if !(cos > 0.0 && distance >= 0.0) {
                    return 0.0;
                }
                let pdf = distance * distance / (area * cos);
                if pdf.is_finite() { pdf } else { 0.0 }
            }
            Some(Resolved::Environment { .. }) => 1.0 / (4.0 * PI),
            _ => 0.0,
        }
    }

    /// As [`Light::shadow_ray`].
    pub fn shadow_ray(&self, p: [f32; 3], s: &IncidentSample) -> Ray {
        let light_scale = match self.light {
            Light::Point { position, .. } => max_abs(position),
            Light::Triangle { v0, v1, v2, .. } => max_abs(v0).max(max_abs(v1)).max(max_abs(v2)),
            Light::Directional {
                scene_center,
                scene_radius,
                ..
            }
            | Light::Environment {
                scene_center,
                scene_radius,
                ..
            } => max_abs(scene_center) + scene_radius.abs(),
        };
        let eps = SHADOW_EPSILON * max_abs(p).max(light_scale);
        let tmax = if s.distance.is_finite() {
            (s.distance - eps).max(eps)
        } else {
            f32::INFINITY
        };
        Ray::segment(p, s.wi, eps, tmax)
    }

    /// As [`Light::emitted_radiance`].
    pub fn emitted_radiance(&self, wo: [f32; 3]) -> [f32; 3] {
        if normalize(wo).is_none() {
            return [0.0; 3];
        }
        match self.resolved {
            Some(Resolved::Triangle { n, l, .. }) if dot(n, wo) > 0.0 => l,
            Some(Resolved::Environment { l, .. }) => l,
            _ => [0.0; 3],
        }
    }
}
