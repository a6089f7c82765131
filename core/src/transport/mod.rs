//! Light transport: the light-path tracer that stores photons, the camera-path estimator of
//! bidirectional photon mapping with a fixed backward diffuse depth (BDD) M, and a reference
//! unidirectional path tracer.
//!
//! Who owns which light path follows `docs/method.md` (ownership table), with z_m the m-th
//! *non-specular* camera vertex (specular vertices are passed through and do not count
//! toward the BDD):
//!
//! | path (read from the camera) | owner in this module | weight |
//! |---|---|---|
//! | camera → L, camera → S+ → L | emission on the camera ray | 1 |
//! | … z_m → L, delta light (m ≤ M) | shadow-ray L0 at z_m, S opaque ([`crate::direct`]) | 1 |
//! | … z_m → L, area / environment light | [`AreaDirect::Nee`]: NEE + the BSDF-sampled emission hit, power-heuristic MIS; [`AreaDirect::Photons`]: DIRECT photons at z_m | 1 |
//! | … z_m → S+ → L | CAUSTIC photons at z_m | 1 |
//! | … z_M → D … → L | DIFFUSE photons at z_M | 1 |
//!
//! Stored but never gathered: DIRECT photons of delta lights (origin records for the weights,
//! `docs/method.md` rule 2), and DIRECT photons of area lights under [`AreaDirect::Nee`].
//!
//! The photon kernel is the box kernel `K = 1/(πr²)` over the 3-D ball `|x − z| ≤ r`
//! (`docs/method.md` §1; a 3-D ball cuts exactly πr² from a sphere, `docs/method.md` rule 13), with
//! the orientation test `n_photon · n_z > 0` on geometric normals (rule 12). Photon power is
//! per light path (W), so a gather is `T · Σ f(z, u_j; v) e_j / (N_F π r²)` (`docs/method.md` eq. 2).

pub mod camera_path;
pub mod light_path;
pub mod mixed;
pub mod reference;
pub mod weight_cache;

use crate::bsdf::Bsdf;
use crate::bvh::StackEntry;
use crate::light::ResolvedLight;
use crate::photon::{FLAG_DELTA_LIGHT, HashGrid, KindMask, Photon, PhotonKind, QueryFilter};
use crate::rng::KeyedRng;
use crate::scene::{SceneView, SurfacePoint};

pub use camera_path::{CameraConfig, trace_camera_sample};
pub use light_path::{LightPassStats, LightPathConfig, trace_light_paths};
pub use mixed::{FrozenEntry, FrozenMap, Mixing, ZVertex};
pub use reference::path_trace_sample;

/// The largest **non-specular** scattering count (diffuse depth) a light path reaches
/// (`Photon::bounces` is a byte): a path that would scatter a 256th time off a non-specular
/// surface ends there and is counted in [`LightPassStats::truncated`]. Specular scatterings
/// do not count, because they do not change which strategy a path belongs to: a full path
/// gathered at the m-th non-specular camera vertex z_m from a photon of diffuse depth d has
/// `d + m − 1` non-specular vertices between the light and z_1, whatever the BDD and
/// whatever the specular vertices on either side. Every gather keeps exactly the paths with
/// `d + m − 1 ≤ MAX_LIGHT_BOUNCES` ([`within_depth_cap`]), so every strategy (fixed BDD M or
/// M+1, the mixture) estimates the same truncated sum (`docs/method.md` rule 6). Light paths
/// otherwise end by Russian roulette only; with luminance-analog roulette the survival after
/// 255 diffuse scatterings is below 10⁻¹⁰ in every canonical scene (the best albedo is 0.8).
pub const MAX_LIGHT_BOUNCES: u8 = 255;

/// The most scatterings, specular ones included, a light path makes: a guard against
/// endless specular loops (a photon trapped between perfect mirrors), counted in
/// [`LightPassStats::truncated`] like the depth cap. Unlike that cap it is not consistent
/// across strategies, so it sits far above anything a scene with absorption reaches.
pub const MAX_LIGHT_SCATTERINGS: u32 = 16_384;

/// True when a DIFFUSE photon of diffuse depth `bounces` may be gathered at the `m`-th
/// non-specular camera vertex (`m ≥ 1`): `bounces + m − 1 ≤ MAX_LIGHT_BOUNCES`
/// (see [`MAX_LIGHT_BOUNCES`]).
#[inline]
pub fn within_depth_cap(bounces: u8, m: u32) -> bool {
    u32::from(bounces) + m.saturating_sub(1) <= u32::from(MAX_LIGHT_BOUNCES)
}

/// The most vertices (specular ones included) a camera path visits: guards against endless
/// specular loops (a camera ray trapped between mirrors); never reached in the canonical
/// scenes at any BDD ≤ 16.
pub const MAX_CAMERA_VERTICES: u32 = 64;

/// Who owns the direct light of area and environment lights (`docs/method.md` rule 2).
///
/// # Examples
/// ```
/// use bdpm_core::transport::{AreaDirect, LightPathConfig};
/// let owner = AreaDirect::default();
/// assert_eq!(owner, AreaDirect::Nee);
/// // Under NEE the light pass need not store the area lights' DIRECT photons.
/// let cfg = LightPathConfig { direct_area: owner == AreaDirect::Photons, ..LightPathConfig::ALL };
/// assert!(!cfg.direct_area);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum AreaDirect {
    /// Next-event estimation plus the BSDF-sampled emission hit, power-heuristic MIS.
    #[default]
    Nee,
    /// DIRECT photons gathered at the camera vertices.
    Photons,
}

/// The photon maps of one iteration and their normalisation.
///
/// # Examples
/// ```
/// use bdpm_core::transport::PhotonMaps;
/// let m = PhotonMaps { caustic: None, diffuse: None, radius: 0.5, light_paths: 4 };
/// // 1/(N_F π r²)
/// assert!((m.scale() - 1.0 / (4.0 * core::f32::consts::PI * 0.25)).abs() < 1e-6);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct PhotonMaps<'a> {
    /// A grid holding (at least) the CAUSTIC photons and, under [`AreaDirect::Photons`], the
    /// DIRECT photons of non-delta lights; `None` when the scene has none.
    pub caustic: Option<&'a HashGrid<'a>>,
    /// A grid holding (at least) the DIFFUSE photons (may be the same grid as `caustic`).
    pub diffuse: Option<&'a HashGrid<'a>>,
    /// Gather radius r of this iteration.
    pub radius: f32,
    /// Number of light paths N_F traced for these maps.
    pub light_paths: u64,
}

impl PhotonMaps<'_> {
    /// `1/(N_F π r²)`: the kernel and the per-path normalisation; 0 when either is 0.
    #[inline]
    pub fn scale(&self) -> f32 {
        let s = core::f64::consts::PI * f64::from(self.radius) * f64::from(self.radius);
        let v = 1.0 / (s * self.light_paths as f64);
        if v.is_finite() { v as f32 } else { 0.0 }
    }
}

/// True when photon `p` of kind DIRECT or CAUSTIC is gathered at a camera vertex: CAUSTIC
/// always, DIRECT only for a non-delta light under [`AreaDirect::Photons`]
/// (`docs/method.md` (weight pseudo-code), `gathered(m)`).
#[inline]
pub fn gathered_direct_or_caustic(p: &Photon, area_direct: AreaDirect) -> bool {
    match p.kind() {
        PhotonKind::Caustic => true,
        PhotonKind::Direct => area_direct == AreaDirect::Photons && p.flags & FLAG_DELTA_LIGHT == 0,
        PhotonKind::Diffuse => false,
    }
}

/// `Σ w_j f(z, u_j; v)·e_j` over the photons of `grid` within `radius` of `sp` that pass the
/// orientation test, with `w_j = weight(index, photon)` (0 skips it) — the photon sum of `docs/method.md`
/// eq. (2) before the `1/(N_F π r²)` factor. `wo` is the local direction towards the camera.
#[inline]
pub fn gather_sum(
    grid: &HashGrid<'_>,
    radius: f32,
    kinds: KindMask,
    sp: &SurfacePoint,
    bsdf: &Bsdf,
    wo: [f32; 3],
    mut weight: impl FnMut(u32, &Photon) -> f32,
) -> [f32; 3] {
    let photons = grid.photons();
    let filter = QueryFilter {
        kinds,
        normal: Some((sp.geometric_normal, 0.0)),
    };
    let mut sum = [0.0f32; 3];
    grid.query(sp.position, radius, &filter, |i, _| {
        let Some(p) = photons.get(i as usize) else {
            return;
        };
        let w = weight(i, p);
        if w == 0.0 {
            return;
        }
        // `docs/method.md` rule 11: f(z, u_j; v) = eval(wo = v, wi = −u_j).
        let wi = sp
            .frame
            .to_local([-p.direction[0], -p.direction[1], -p.direction[2]]);
        let f = bsdf.f(wo, wi);
        for c in 0..3 {
            let v = w * f[c] * p.power[c];
            if v.is_finite() {
                sum[c] += v;
            }
        }
    });
    sum
}

/// The power heuristic `a²/(a² + b²)` (Veach 1997), 0 when both are 0.
#[inline]
pub fn power_heuristic(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    let s = a2 + b2;
    if s > 0.0 && s.is_finite() {
        a2 / s
    } else {
        0.0
    }
}

/// Next-event estimation of the area and environment lights at `sp`: one light chosen from
/// `scene.nee`, one point or direction on it, one shadow ray; weighted by the power
/// heuristic against the BSDF's sampling of the same direction when `mis` is set (else 1:
/// pure light sampling). Returns the radiance towards `wo` (local), RGB. Draws 3 numbers.
pub fn nee_area(
    scene: &SceneView<'_>,
    stack: &mut [StackEntry],
    rng: &mut KeyedRng,
    sp: &SurfacePoint,
    bsdf: &Bsdf,
    wo: [f32; 3],
    mis: bool,
) -> [f32; 3] {
    let u_light = rng.next_f32();
    let u = rng.next_2d();
    let Some((i, p_sel)) = scene.nee.sample(u_light) else {
        return [0.0; 3];
    };
    let Some(light) = scene.lights.get(i) else {
        return [0.0; 3];
    };
    let Some(s) = light.sample_incident(sp.position, u) else {
        return [0.0; 3];
    };
    let wi = sp.frame.to_local(s.wi);
    let f = bsdf.f(wo, wi);
    if f.iter().all(|&c| c <= 0.0) {
        return [0.0; 3];
    }
    if scene
        .bvh
        .occluded1(&light.shadow_ray(sp.position, &s), stack)
    {
        return [0.0; 3];
    }
    let p_light = p_sel * s.pdf;
    let w = if mis {
        power_heuristic(p_light, bsdf.pdf(wo, wi))
    } else {
        1.0
    };
    let k = wi[2].abs() * w / p_light;
    let out = [0, 1, 2].map(|c| f[c] * s.value[c] * k);
    if out.iter().all(|v| v.is_finite()) {
        out
    } else {
        [0.0; 3]
    }
}

/// The light a camera or BSDF segment along `ray` reaches, if it emits towards the ray: the
/// triangle light it hit (`surface`), or the environment when it escaped (`surface = None`).
/// Returns the light's index, the light, the distance (`+∞` for the environment) and the
/// radiance it sends back along the ray.
#[inline]
pub fn emission_found<'a>(
    scene: &SceneView<'a>,
    ray: &crate::geometry::Ray,
    surface: Option<&SurfacePoint>,
) -> Option<(u32, &'a ResolvedLight, f32, [f32; 3])> {
    let (index, light, distance) = match surface {
        None => {
            let env = scene.features.environment;
            if env == crate::scene::NO_LIGHT {
                return None;
            }
            (env, scene.lights.get(env as usize)?, f32::INFINITY)
        }
        Some(sp) => {
            let (i, l) = scene.light_of(sp.prim)?;
            (i, l, sp.distance)
        }
    };
    let le = light.emitted_radiance([-ray.dir[0], -ray.dir[1], -ray.dir[2]]);
    Some((index, light, distance, le))
}

/// The BSDF-sampled half of [`nee_area`]: the MIS weight of emission reached from a
/// non-specular vertex by a direction its BSDF sampled with solid-angle pdf `bsdf_pdf`,
/// for light `index` of `scene` reached along `dir` at `distance` (`+∞` for the
/// environment).
#[inline]
pub fn emission_mis_weight(
    scene: &SceneView<'_>,
    index: u32,
    light: &ResolvedLight,
    dir: [f32; 3],
    distance: f32,
    bsdf_pdf: f32,
) -> f32 {
    let p_light = scene.nee.pdf(index as usize) * light.pdf_incident_hit(dir, distance);
    power_heuristic(bsdf_pdf, p_light)
}

pub(crate) use crate::vector::{add_scaled, mul as mul3};
