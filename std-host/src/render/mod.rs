//! The render driver: iterations of a photon pass and a camera pass over a built scene, on
//! any number of threads, with bit-identical results for every thread count.
//!
//! One iteration t (`docs/method.md` §6):
//! 1. **Photon pass.** N_F light paths in chunks of [`LIGHT_CHUNK`] paths; a worker traces a
//!    chunk into its own buffer (each path has its own keyed stream), and on a capacity
//!    error retraces the chunk into a buffer of the exact size the core reported — photons are
//!    never dropped. Chunks are concatenated in path order, then split into the caustic map
//!    (CAUSTIC, and DIRECT photons of photon-owned lights) and the diffuse map (DIFFUSE); each
//!    gets a [`HashGrid`](bdpm_core::photon::HashGrid). A map the scene cannot have (no specular material ⇒ no caustic
//!    photons) is never allocated.
//! 2. **Camera pass.** 4×2 pixel tiles; primary rays go through the BVH as 8-ray packets,
//!    then each lane continues alone. N_B samples per pixel, each from its own keyed stream.
//! 3. **Accumulate.** Each pixel's per-iteration mean is added to an `f64` running sum in
//!    iteration order; which thread computed it does not matter, so the image bits depend
//!    only on the seed and the settings.
//!
//! The radius follows probabilistic progressive photon mapping (Knaus & Zwicker 2011):
//! `r_t = r_0 · (t+1)^((α−1)/2)`, as in SmallVCM; `α = 1` keeps it fixed (the default, and
//! what the MIS weights of `docs/method.md` assume within an iteration), SmallVCM uses `α = 0.75`.

use std::time::{Duration, Instant};

use bdpm_core::bsdf::Bsdf;
use bdpm_core::light::Light;
use bdpm_core::mis::{BallTerm, Strategy};
use bdpm_core::photon::Photon;
use bdpm_core::scene::{NO_LIGHT, SceneArrays, SceneView};
use bdpm_core::transport::mixed::density_ratio;
use bdpm_core::transport::weight_cache::{CacheSlot, OriginSlot, WeightCache};
use bdpm_core::transport::{
    AreaDirect, CameraConfig, FrozenMap, LightPathConfig, Mixing, PhotonMaps, path_trace_sample,
    trace_camera_sample,
};

use crate::accel::{AccelError, BuildQuality, Bvh, WideBvh};
use crate::scene::{MaterialKind, Scene};
use bdpm_core::photon::GridError;
use bdpm_core::scene::SceneViewError;
use bdpm_core::{BvhError, CapacityError};

mod camera_pass;
mod frozen;
mod light_pass;
mod maps;
mod parallel;
mod roulette;
mod settings;
mod stats;

pub use camera_pass::*;
pub use frozen::*;
pub use light_pass::*;
pub use maps::*;
pub use parallel::*;
pub use roulette::*;
pub use settings::*;
pub use stats::*;

/// Why a scene could not be prepared or rendered.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// The settings are invalid (checked before any work).
    #[error(transparent)]
    Settings(#[from] SettingsError),
    /// The BVH could not be built.
    #[error(transparent)]
    Accel(#[from] AccelError),
    /// The core rejected the BVH.
    #[error(transparent)]
    Bvh(#[from] BvhError),
    /// The scene's camera is invalid (does not happen for a loaded scene).
    #[error("{scene}: the camera is invalid")]
    Camera {
        /// The scene's source.
        scene: String,
    },
    /// The core rejected the scene arrays.
    #[error("{scene}: {source}")]
    SceneView {
        /// The scene's source.
        scene: String,
        /// The core's error.
        #[source]
        source: SceneViewError,
    },
    /// A photon grid could not be built.
    #[error(transparent)]
    Grid(#[from] GridError),
    /// The core refused a light-path chunk (does not happen: chunks are retraced at the
    /// size it reports).
    #[error("photon pass: {0}")]
    PhotonPass(#[source] CapacityError),
    /// A frozen ball too large for the roulette probe's scratch (more than 2^24 photons).
    #[error("roulette probe: {0}")]
    RouletteProbe(#[source] CapacityError),
    /// [`Prepared::render_from`] was given sums it cannot continue.
    #[error("continuing a render: {0}")]
    Continue(String),
}

/// A scene with its acceleration structure and core arrays, ready to render many times.
#[derive(Debug)]
pub struct Prepared<'s> {
    /// The scene.
    pub scene: &'s Scene,
    /// The 8-wide BVH.
    pub wide: WideBvh,
    /// Core BSDFs per material.
    pub bsdfs: Vec<Bsdf>,
    /// Core lights.
    pub lights: Vec<Light>,
    /// Triangle → light index.
    pub light_of_triangle: Vec<u32>,
    /// BVH build time.
    pub build_time: Duration,
}

impl<'s> Prepared<'s> {
    /// Builds the BVH and the core arrays.
    ///
    /// # Errors
    /// [`RenderError::Accel`] if the BVH cannot be built.
    pub fn new(scene: &'s Scene, quality: BuildQuality) -> Result<Self, RenderError> {
        let start = Instant::now();
        let bvh = Bvh::build(&scene.triangles, quality)?;
        let wide = WideBvh::from_bvh2(&bvh)?;
        let build_time = start.elapsed();
        let lights = scene.core_lights();
        let mut light_of_triangle = vec![NO_LIGHT; scene.triangles.len()];
        let mut next = scene.desc.lights.len() as u32;
        for &t in &scene.emitters {
            let m = scene.material[t as usize] as usize;
            if matches!(scene.desc.materials[m].kind, MaterialKind::Emitter { .. }) {
                light_of_triangle[t as usize] = next;
                next += 1;
            }
        }
        Ok(Self {
            scene,
            wide,
            bsdfs: scene.core_bsdfs(),
            lights,
            light_of_triangle,
            build_time,
        })
    }

    /// Calls `f` with the core's view of the scene (for benchmarks and embedders that drive
    /// the passes themselves).
    ///
    /// # Errors
    /// A [`RenderError`] if the core rejects the scene.
    pub fn with_view<R>(&self, f: impl FnOnce(&SceneView<'_>) -> R) -> Result<R, RenderError> {
        let view = self.wide.view()?;
        let camera = self
            .scene
            .core_camera()
            .ok_or_else(|| RenderError::Camera {
                scene: self.scene.source.clone(),
            })?;
        let arrays = SceneArrays {
            triangles: &self.scene.triangles,
            shading_normals: &self.scene.normals,
            material: &self.scene.material,
            bsdfs: &self.bsdfs,
            lights: &self.lights,
            light_of_triangle: &self.light_of_triangle,
        };
        let mut cdf_emission = vec![0.0f32; self.lights.len()];
        let mut cdf_nee = vec![0.0f32; self.lights.len()];
        let mut resolved = vec![bdpm_core::light::ResolvedLight::default(); self.lights.len()];
        let sv = SceneView::new(
            &view,
            arrays,
            camera,
            &mut cdf_emission,
            &mut cdf_nee,
            &mut resolved,
        )
        .map_err(|source| RenderError::SceneView {
            scene: self.scene.source.clone(),
            source,
        })?;
        Ok(f(&sv))
    }

    /// Renders with `settings`, calling `on_iteration` after every iteration.
    ///
    /// # Errors
    /// A [`RenderError`]: invalid settings or a scene the core rejects.
    pub fn render(
        &self,
        settings: &RenderSettings,
        mut on_iteration: impl FnMut(&IterationReport<'_>),
    ) -> Result<RenderOutput, RenderError> {
        settings.validate()?;
        self.with_view(|sv| self.render_view(sv, settings, None, None, &mut on_iteration))?
    }

    /// Renders the global iterations from `accum.next()` up to `settings.iterations` (the
    /// index the render stops before; `None`: until `settings.time`), adding them to `accum`
    /// — a part of a split render, or the continuation of an interrupted one. Every
    /// iteration is a function of (seed, iteration index), and the sums are exact
    /// ([`crate::accum`]), so a render split into parts gives the bits of the whole.
    ///
    /// # Errors
    /// As [`Self::render`], and [`RenderError::Continue`] if `accum` is not the camera's size
    /// or has already reached `settings.iterations`.
    pub fn render_from(
        &self,
        settings: &RenderSettings,
        accum: crate::accum::Accumulation,
        mut on_iteration: impl FnMut(&IterationReport<'_>),
    ) -> Result<RenderOutput, RenderError> {
        settings.validate()?;
        let cam = &self.scene.desc.camera;
        if (accum.width(), accum.height()) != (cam.width, cam.height) {
            return Err(RenderError::Continue(format!(
                "the sums are {}x{}, the scene renders {}x{}",
                accum.width(),
                accum.height(),
                cam.width,
                cam.height
            )));
        }
        if let Some(end) = settings.iterations
            && accum.next() >= end
        {
            return Err(RenderError::Continue(format!(
                "the next iteration is {}, the render ends before {end}: nothing to render",
                accum.next()
            )));
        }
        self.with_view(|sv| self.render_view(sv, settings, None, Some(accum), &mut on_iteration))?
    }

    /// [`Self::render`] reusing a frozen map built by [`Self::build_frozen`] (for many renders
    /// that share one; the settings' strategy must not be fixed for it to be read).
    ///
    /// # Errors
    /// As [`Self::render`].
    pub fn render_with_frozen(
        &self,
        settings: &RenderSettings,
        frozen: &mut FrozenStore,
        mut on_iteration: impl FnMut(&IterationReport<'_>),
    ) -> Result<RenderOutput, RenderError> {
        settings.validate()?;
        self.with_view(|sv| self.render_view(sv, settings, Some(frozen), None, &mut on_iteration))?
    }

    /// The frozen map of `settings` (pilot pass keyed by `frozen_seed` or the seed).
    ///
    /// # Errors
    /// As [`Self::render`].
    pub fn build_frozen(&self, settings: &RenderSettings) -> Result<FrozenStore, RenderError> {
        settings.validate()?;
        self.with_view(|sv| FrozenStore::build(sv, settings))?
    }

    fn render_view(
        &self,
        sv: &SceneView<'_>,
        settings: &RenderSettings,
        frozen: Option<&mut FrozenStore>,
        accum: Option<crate::accum::Accumulation>,
        on_iteration: &mut impl FnMut(&IterationReport<'_>),
    ) -> Result<RenderOutput, RenderError> {
        let start = Instant::now();
        let camera = sv.camera;
        let (w, h) = (camera.width(), camera.height());
        let mut stats = RenderStats {
            bvh_build: self.build_time,
            left_out: left_out(sv, settings),
            ..RenderStats::default()
        };
        let light_cfg = LightPathConfig {
            // DIRECT photons of delta lights are never gathered; the weights read them from
            // the frozen map only (origins are recorded by triangle, not by photon).
            direct_delta: false,
            direct_area: settings.area_direct == AreaDirect::Photons,
            caustic: sv.features.specular,
            diffuse: true,
        };
        let cam_cfg = CameraConfig {
            bdd: settings.bdd,
            area_direct: settings.area_direct,
        };
        let npix = (w as usize) * (h as usize);
        // Exact sums (`crate::accum`): any split of the iterations adds up to the same bits.
        let mut acc = accum.unwrap_or_else(|| crate::accum::Accumulation::new(w, h, 0));
        let mut iter_img = vec![[0.0f32; 3]; npix];
        // The frozen map (`docs/method.md` §4, `docs/method.md` rule 15): a pilot pass in its own key
        // domain, every kind stored, never added to the image.
        let mixed = settings.method == Method::Bdpm && settings.strategy != Strategy::Fixed;
        let fs = Instant::now();
        let mut own_store = if mixed && frozen.is_none() {
            Some(FrozenStore::build(sv, settings)?)
        } else {
            None
        };
        let store: Option<&mut FrozenStore> = match (mixed, frozen) {
            (false, _) => None,
            (true, Some(f)) => Some(f),
            (true, None) => own_store.as_mut(),
        };
        let frozen_radius = store
            .as_ref()
            .map_or(settings.frozen_radius_used(), |f| f.radius);
        stats.frozen_radius = if mixed { frozen_radius } else { 0.0 };
        let e0 = sv.emission.total();
        stats.frozen_photons = store.as_ref().map_or(0, |f| f.photons.len() as u64);
        let frozen_paths = store.as_ref().map_or(0, |f| f.paths);
        stats.frozen_paths = frozen_paths;
        // CAMIS reads no frozen map: an empty one stands in (its weights never query it).
        let camis = settings.strategy == Strategy::Camis;
        let frozen_map = match store {
            Some(f) if !f.photons.is_empty() || camis => Some(f.map()?),
            _ => None,
        };
        stats.frozen_build = fs.elapsed();
        // The cheap-weights memo (`bdpm_core::transport::weight_cache`), kept across
        // iterations and emptied whenever ν changes (a shrinking radius).
        let memo_slots: Vec<CacheSlot> = match (&frozen_map, settings.weights) {
            (Some(_), Weights::Cached) if settings.strategy.uses_frozen_map() => (0
                ..weight_cache_slots(
                    stats.frozen_photons,
                    u64::from(sv.camera.width()) * u64::from(sv.camera.height()),
                ))
                .map(|_| CacheSlot::new())
                .collect(),
            _ => Vec::new(),
        };
        let memo = WeightCache::new(&memo_slots, WEIGHT_CACHE_CELL_FACTOR * frozen_radius);
        let mut memo_tag: Option<(u64, u32)> = None;
        let mut t = acc.next();
        loop {
            let radius = settings.radius_at(t);
            match settings.method {
                Method::Bdpm => {
                    let ls = Instant::now();
                    let (photons, lstats, retraced) =
                        light_pass(sv, &light_cfg, settings, t, settings.threads)?;
                    stats.light.add(&lstats);
                    stats.retraced_chunks += retraced;
                    let (caustic, diffuse): (Vec<Photon>, Vec<Photon>) =
                        split_maps(&photons, settings.area_direct);
                    let caustic = bucket_order(caustic, radius)?;
                    let diffuse = bucket_order(diffuse, radius)?;
                    for p in &photons {
                        stats.photons_by_kind[(p.kind as usize).min(2)] += 1;
                    }
                    drop(photons);
                    stats.light_pass += ls.elapsed();
                    stats.caustic_map_bytes = stats
                        .caustic_map_bytes
                        .max(caustic.capacity() * std::mem::size_of::<Photon>());
                    stats.diffuse_map_bytes = stats
                        .diffuse_map_bytes
                        .max(diffuse.capacity() * std::mem::size_of::<Photon>());
                    let gs = Instant::now();
                    let mut cbuf = GridStorage::new(caustic.len());
                    let mut dbuf = GridStorage::new(diffuse.len());
                    let cgrid = if caustic.is_empty() {
                        None
                    } else {
                        Some(cbuf.build(&caustic, radius)?)
                    };
                    let dgrid = if diffuse.is_empty() {
                        None
                    } else {
                        Some(dbuf.build(&diffuse, radius)?)
                    };
                    stats.grid_build += gs.elapsed();
                    let maps = PhotonMaps {
                        caustic: cgrid.as_ref(),
                        diffuse: dgrid.as_ref(),
                        radius,
                        light_paths: settings.light_paths,
                    };
                    let mut mixing = frozen_map.as_ref().map(|(g, cache)| Mixing {
                        strategy: settings.strategy,
                        frozen: FrozenMap {
                            grid: g,
                            cache,
                            radius: frozen_radius,
                            light_paths: frozen_paths,
                            e0,
                            area_direct: settings.area_direct,
                        },
                        nu: density_ratio(
                            settings.light_paths,
                            radius,
                            frozen_paths,
                            frozen_radius,
                        ),
                        origin_memo: None,
                        continuation: bdpm_core::transport::mixed::Continuation::Always,
                        cache: memo,
                    });
                    if let Some(mx) = mixing.as_mut() {
                        mx.continuation = continuation_for(sv, mx, settings)?;
                        stats.roulette_lambda = match mx.continuation {
                            bdpm_core::transport::mixed::Continuation::Roulette {
                                lambda, ..
                            } => lambda,
                            _ => 0.0,
                        };
                    }
                    // The memo's contexts depend on ν and the roulette's λ: empty it when
                    // either changes (every iteration with a shrinking radius).
                    if let (Some(mx), Some(m)) = (&mixing, &memo) {
                        let lambda = match mx.continuation {
                            bdpm_core::transport::mixed::Continuation::Roulette {
                                lambda, ..
                            } => lambda,
                            _ => 0.0,
                        };
                        let tag = (mx.nu.to_bits(), lambda.to_bits());
                        if memo_tag != Some(tag) {
                            if memo_tag.is_some() {
                                m.clear();
                            }
                            memo_tag = Some(tag);
                        }
                    }
                    // The per-photon origin memo (`OriginSlot`, `docs/method.md` rule 4): each
                    // photon's origin entry is computed at its first weighted gather, from the
                    // memo with `--weights cached`, exactly otherwise. The weights are the same
                    // bits as without it. Computing every entry before the pass instead was
                    // 10 % faster on svcm-point and 15 % slower on svcm-sun (paired runs):
                    // photons that no weighted vertex gathers cost nothing here.
                    let origin_memo: Vec<OriginSlot> = if mixing.is_some() {
                        (0..diffuse.len()).map(|_| OriginSlot::new()).collect()
                    } else {
                        Vec::new()
                    };
                    if let Some(mx) = mixing.as_mut() {
                        mx.origin_memo = Some(&origin_memo);
                    }
                    // Without a single pilot photon `mixing` is None: every weight would be 0,
                    // and the pass runs as fixed BDD = M.
                    let cs = Instant::now();
                    stats.retraced_samples +=
                        camera_pass(sv, settings, t, &mut iter_img, |rng, ray, hit, wk| {
                            let saved = rng.clone();
                            loop {
                                match trace_camera_sample(
                                    sv,
                                    &maps,
                                    &cam_cfg,
                                    mixing.as_ref(),
                                    rng,
                                    ray,
                                    Some(hit),
                                    &mut wk.stack,
                                    &mut wk.terms,
                                ) {
                                    Ok(v) => break v,
                                    // Deterministic retry: same stream, room for every term
                                    // (`needed` grows, so this ends).
                                    Err(e) if e.needed > wk.terms.len() => {
                                        wk.retraced += 1;
                                        wk.terms.resize(e.needed, BallTerm::default());
                                        *rng = saved.clone();
                                    }
                                    Err(_) => break [0.0; 3],
                                }
                            }
                        });
                    stats.camera_pass += cs.elapsed();
                }
                Method::PathTracer => {
                    let cs = Instant::now();
                    camera_pass(sv, settings, t, &mut iter_img, |rng, ray, hit, wk| {
                        path_trace_sample(sv, rng, ray, Some(hit), &mut wk.stack)
                    });
                    stats.camera_pass += cs.elapsed();
                }
            }
            stats.camera_samples += npix as u64 * u64::from(settings.samples_per_pixel);
            acc.add_iteration(&iter_img);
            t += 1;
            stats.iterations = acc.count();
            stats.total = start.elapsed();
            let by_count = settings.iterations.is_some_and(|n| t >= n);
            let by_time = settings.time.is_some_and(|d| start.elapsed() >= d);
            let by_signal = crate::interrupt::requested();
            stats.interrupted = by_signal && !(by_count || by_time);
            let last = by_count || by_time || by_signal;
            on_iteration(&IterationReport {
                iterations: acc.count(),
                elapsed: stats.total,
                accum: &acc,
                stats: &stats,
                last,
            });
            if last {
                break;
            }
        }
        let image = acc.mean_image();
        if let Some(m) = &memo {
            stats.memo_entries = m.occupied();
            stats.memo_slots = memo_slots.len();
        }
        stats.total = start.elapsed();
        Ok(RenderOutput {
            width: w,
            height: h,
            image,
            stats,
            accum: acc,
        })
    }
}

/// What this scene and these settings leave out, with the reason.
pub(crate) fn left_out(sv: &SceneView<'_>, s: &RenderSettings) -> Vec<String> {
    let mut v = Vec::new();
    if s.method == Method::PathTracer {
        v.push("photon pass and photon maps (reference path tracer)".into());
    } else {
        if !sv.features.specular {
            v.push("caustic photons and the caustic map (no mirror or glass)".into());
        }
        v.push(
            "DIRECT photons of point/directional lights (only the MIS weights read them)".into(),
        );
        if s.strategy == Strategy::Fixed {
            v.push("frozen map and weight solver (fixed BDD)".into());
        }
    }
    if !sv.features.delta_lights {
        v.push("L0 shadow rays (no point or directional light)".into());
    }
    if !sv.features.area_lights {
        v.push("next-event estimation (no area or environment light)".into());
    }
    v
}
