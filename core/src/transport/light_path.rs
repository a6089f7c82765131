//! The photon pass: luminance-analog light paths that store a photon at every non-specular
//! hit.
//!
//! * Each path `i` draws from its own stream `KeyedRng(seed, domain, iteration, i)`, so a
//!   chunk of paths can be traced on any thread, in any order, and retraced bit for bit.
//! * The light is chosen ∝ luminance power and the photon starts with power
//!   `flux/p_select`, whose luminance is the same `ē′₀` for every path (`docs/method.md`
//!   rule 10).
//! * At each scattering the survival probability is `P = min(1, lum(e ⊙ w)/lum(e))` with
//!   `w = f·|cos|/pdf` the BSDF sample's throughput, and `e ← e ⊙ w/P` — so `lum(e)` stays
//!   constant whenever `P < 1` (rule 10). Paths end by roulette only (rule 6), up to the
//!   byte-sized [`MAX_LIGHT_BOUNCES`] cap on non-specular scatterings (consistent across
//!   strategies) and the [`MAX_LIGHT_SCATTERINGS`] guard against specular loops.
//! * A photon is stored at every hit of a non-specular surface from its front side (the side
//!   its one-sided BSDF reflects on; back-face hits are absorbed and store nothing), with its
//!   kind (DIRECT before any scattering, CAUSTIC after specular scatterings only, DIFFUSE
//!   after any non-specular one), diffuse depth (non-specular scatterings before it),
//!   light-path index, the triangle of its origin
//!   vertex, and flags (specular origin, delta light). [`LightPathConfig`] says which kinds
//!   the caller wants stored ("leave out what a scene does not need"); the others are
//!   traced through but not written.
//! * Output goes to a caller slice. When it is full, tracing goes on counting, and the call
//!   returns `Err(CapacityError { needed, available })` with the exact number needed: the
//!   caller retraces the chunk into a buffer that size, and gets the same photons.

use super::{MAX_LIGHT_BOUNCES, MAX_LIGHT_SCATTERINGS};
use crate::bvh::StackEntry;
use crate::error::CapacityError;
use crate::photon::{FLAG_DELTA_LIGHT, FLAG_SPECULAR_ORIGIN, NO_PRIM, Photon, PhotonKind};
use crate::rng::{Domain, KeyedRng};
use crate::sampling::lum;
use crate::scene::SceneView;

/// Which photons to store.
///
/// # Examples
/// ```
/// use bdpm_core::transport::LightPathConfig;
/// // A fixed-BDD render of a scene without mirror or glass needs only DIFFUSE photons.
/// let cfg = LightPathConfig { direct_delta: false, direct_area: false, caustic: false, diffuse: true };
/// assert_ne!(cfg, LightPathConfig::ALL);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LightPathConfig {
    /// DIRECT photons of delta lights (needed only as origin records for the MIS weights).
    pub direct_delta: bool,
    /// DIRECT photons of area and environment lights.
    pub direct_area: bool,
    /// CAUSTIC photons.
    pub caustic: bool,
    /// DIFFUSE photons.
    pub diffuse: bool,
}

impl LightPathConfig {
    /// Store every photon.
    pub const ALL: LightPathConfig = LightPathConfig {
        direct_delta: true,
        direct_area: true,
        caustic: true,
        diffuse: true,
    };

    #[inline]
    fn stores(&self, kind: PhotonKind, delta_light: bool) -> bool {
        match kind {
            PhotonKind::Direct if delta_light => self.direct_delta,
            PhotonKind::Direct => self.direct_area,
            PhotonKind::Caustic => self.caustic,
            PhotonKind::Diffuse => self.diffuse,
        }
    }
}

/// What a call of [`trace_light_paths`] did.
///
/// # Examples
/// Chunks traced on different threads add up:
/// ```
/// use bdpm_core::transport::LightPassStats;
/// let mut total = LightPassStats::default();
/// total.add(&LightPassStats { paths: 4096, photons: 2500, rays: 9000, truncated: 0 });
/// total.add(&LightPassStats { paths: 4096, photons: 2600, rays: 9100, truncated: 1 });
/// assert_eq!((total.paths, total.photons, total.truncated), (8192, 5100, 1));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct LightPassStats {
    /// Light paths traced.
    pub paths: u64,
    /// Photons stored (or, on a capacity error, that would have been).
    pub photons: u64,
    /// Rays traced (emission and scattering rays).
    pub rays: u64,
    /// Paths ended by a guard: [`MAX_LIGHT_BOUNCES`] non-specular scatterings, or
    /// [`MAX_LIGHT_SCATTERINGS`] scatterings in all.
    pub truncated: u64,
}

impl LightPassStats {
    /// Adds another chunk's counts.
    pub fn add(&mut self, o: &LightPassStats) {
        self.paths += o.paths;
        self.photons += o.photons;
        self.rays += o.rays;
        self.truncated += o.truncated;
    }
}

/// Traces light paths `first .. first + count` of `(seed, domain, iteration)` and writes their
/// photons, in path order, to `out`. `stack` needs `scene.bvh.stack_len()` entries.
///
/// # Errors
/// `CapacityError { needed, available }` when `out` is too short: `needed` is the exact
/// number of photons these paths store, `available = out.len()`; the first `available`
/// photons are written (retrace with a buffer of `needed` to get them all). A short `stack`
/// is also reported as a `CapacityError` (with `needed` the stack length) before any work.
#[allow(clippy::too_many_arguments)]
pub fn trace_light_paths(
    scene: &SceneView<'_>,
    cfg: &LightPathConfig,
    seed: u64,
    domain: Domain,
    iteration: u32,
    first: u64,
    count: u64,
    stack: &mut [StackEntry],
    out: &mut [Photon],
) -> Result<LightPassStats, CapacityError> {
    if stack.len() < scene.bvh.stack_len() {
        return Err(CapacityError {
            needed: scene.bvh.stack_len(),
            available: stack.len(),
        });
    }
    let mut stats = LightPassStats::default();
    let mut n = 0usize;
    for path in first..first.saturating_add(count) {
        let mut rng = KeyedRng::new(seed, domain, iteration, path);
        trace_one(
            scene,
            cfg,
            &mut rng,
            path as u32,
            stack,
            out,
            &mut n,
            &mut stats,
        );
        stats.paths += 1;
    }
    stats.photons = n as u64;
    if n > out.len() {
        return Err(CapacityError {
            needed: n,
            available: out.len(),
        });
    }
    Ok(stats)
}

#[allow(clippy::too_many_arguments)]
fn trace_one(
    scene: &SceneView<'_>,
    cfg: &LightPathConfig,
    rng: &mut KeyedRng,
    path: u32,
    stack: &mut [StackEntry],
    out: &mut [Photon],
    n: &mut usize,
    stats: &mut LightPassStats,
) {
    let u_light = rng.next_f32();
    let u_pos = rng.next_2d();
    let u_dir = rng.next_2d();
    let Some((li, p_sel)) = scene.emission.sample(u_light) else {
        return;
    };
    let Some(light) = scene.lights.get(li) else {
        return;
    };
    let Some(em) = light.sample_emission(u_pos, u_dir) else {
        return;
    };
    let mut power = em.flux.map(|c| c / p_sel);
    if !power.iter().all(|c| c.is_finite()) || lum(power) <= 0.0 {
        return;
    }
    let delta_light = light.is_delta();
    let mut ray = light.emission_ray(&em);
    let mut origin = em.origin;
    let mut origin_prim = NO_PRIM;
    let mut origin_specular = false;
    let mut kind = PhotonKind::Direct;
    let mut bounces: u8 = 0;
    let mut scatterings: u32 = 0;
    loop {
        stats.rays += 1;
        let hit = scene.bvh.intersect1(&ray, stack);
        let Some(sp) = scene.surface(&ray, &hit) else {
            return;
        };
        let bsdf = scene.bsdf(sp.material);
        let wo = sp.frame.to_local([-ray.dir[0], -ray.dir[1], -ray.dir[2]]);
        let flags = bsdf.flags();
        if flags.is_non_specular() && wo[2] > 0.0 && cfg.stores(kind, delta_light) {
            let mut flag_bits = 0u16;
            if origin_specular {
                flag_bits |= FLAG_SPECULAR_ORIGIN;
            }
            if delta_light {
                flag_bits |= FLAG_DELTA_LIGHT;
            }
            if let Some(slot) = out.get_mut(*n) {
                *slot = Photon {
                    position: sp.position,
                    normal: sp.geometric_normal,
                    direction: ray.dir,
                    power,
                    origin,
                    path,
                    origin_prim,
                    kind: kind as u8,
                    bounces,
                    flags: flag_bits,
                };
            }
            invariant!(
                sp.position.iter().all(|c| c.is_finite()) && power.iter().all(|&c| c >= 0.0),
                "stored photon with a non-finite position, a negative or NaN power"
            );
            *n += 1;
        }
        let specular = bsdf.is_delta();
        if (bounces == MAX_LIGHT_BOUNCES && !specular) || scatterings >= MAX_LIGHT_SCATTERINGS {
            stats.truncated += 1;
            return;
        }
        let u = rng.next_2d();
        let u_lobe = rng.next_f32();
        let u_rr = rng.next_f32();
        let Some(s) = bsdf.sample_f(wo, u, u_lobe) else {
            return;
        };
        let w = s.weight();
        let next = [power[0] * w[0], power[1] * w[1], power[2] * w[2]];
        let survive = (lum(next) / lum(power)).min(1.0);
        if survive.is_nan() || u_rr >= survive {
            return;
        }
        power = next.map(|c| c / survive);
        if !power.iter().all(|c| c.is_finite()) {
            return;
        }
        kind = match (kind, specular) {
            (PhotonKind::Diffuse, _) | (_, false) => PhotonKind::Diffuse,
            _ => PhotonKind::Caustic,
        };
        if !specular {
            bounces += 1;
        }
        scatterings += 1;
        origin = sp.position;
        origin_prim = sp.prim;
        origin_specular = specular;
        ray = sp.scatter(wo, s.wi);
    }
}
