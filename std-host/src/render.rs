//! The render driver: iterations of a photon pass and a camera pass over a built scene, on
//! any number of threads, with bit-identical results for every thread count.
//!
//! One iteration t (`docs/method.md` §6):
//! 1. **Photon pass.** N_F light paths in chunks of [`LIGHT_CHUNK`] paths; a worker traces a
//!    chunk into its own buffer (each path has its own keyed stream), and on a capacity
//!    error retraces the chunk into a buffer of the exact size the core reported — photons are
//!    never dropped. Chunks are concatenated in path order, then split into the caustic map
//!    (CAUSTIC, and DIRECT photons of photon-owned lights) and the diffuse map (DIFFUSE); each
//!    gets a [`HashGrid`]. A map the scene cannot have (no specular material ⇒ no caustic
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

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use bdpm_core::bsdf::Bsdf;
use bdpm_core::bvh::{PacketStackEntry, StackEntry};
use bdpm_core::light::Light;
use bdpm_core::mis::{BallTerm, Strategy};
use bdpm_core::photon::{GridBlock, GridBuffers, HashGrid, Photon, PhotonKind};
use bdpm_core::rng::{Domain, KeyedRng};
use bdpm_core::scene::{NO_LIGHT, SceneArrays, SceneView};
use bdpm_core::transport::mixed::{density_ratio, frozen_entry, origin_entry};
use bdpm_core::transport::{
    AreaDirect, CameraConfig, FrozenEntry, FrozenMap, LightPassStats, LightPathConfig, Mixing,
    PhotonMaps, gathered_direct_or_caustic, path_trace_sample, trace_camera_sample,
    trace_light_paths,
};

use crate::accel::{BuildQuality, Bvh, WideBvh};
use crate::scene::{MaterialKind, Scene};

/// Parses a strategy name: `fixed`, `optimal`, `optimal-box`, `balance` or `constant:C`.
///
/// # Errors
/// A message naming the value and the accepted forms.
pub fn parse_strategy(text: &str) -> Result<Strategy, String> {
    match text {
        "fixed" => Ok(Strategy::Fixed),
        "optimal" => Ok(Strategy::Optimal),
        "optimal-box" => Ok(Strategy::OptimalBox),
        "balance" => Ok(Strategy::Balance),
        _ => match text.strip_prefix("constant:").map(str::parse::<f32>) {
            Some(Ok(c)) if (0.0..=1.0).contains(&c) => Ok(Strategy::Constant(c)),
            Some(Ok(c)) => Err(format!(
                "strategy '{text}': the constant weight {c} is outside [0, 1] (w0 = 1 - w1 would be negative)"
            )),
            _ => Err(format!(
                "strategy '{text}': expected fixed, optimal, optimal-box, balance or constant:C (C a number in [0, 1])"
            )),
        },
    }
}

/// The name [`parse_strategy`] reads back.
pub fn strategy_name(s: Strategy) -> String {
    match s {
        Strategy::Fixed => "fixed".into(),
        Strategy::Optimal => "optimal".into(),
        Strategy::OptimalBox => "optimal-box".into(),
        Strategy::Balance => "balance".into(),
        Strategy::Constant(c) => format!("constant:{c}"),
    }
}

/// Light paths per work item of the photon pass.
pub const LIGHT_CHUNK: u64 = 4096;

/// The estimator of a render.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// Bidirectional photon mapping with fixed BDD.
    Bdpm,
    /// The reference unidirectional path tracer.
    PathTracer,
}

/// Everything a render needs besides the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    /// The estimator.
    pub method: Method,
    /// Backward diffuse depth M.
    pub bdd: u32,
    /// Initial gather radius r_0 (scene units).
    pub radius: f32,
    /// Radius reduction exponent α ∈ (0, 1]; 1 keeps the radius fixed.
    pub alpha: f32,
    /// Light paths per iteration N_F.
    pub light_paths: u64,
    /// Camera samples per pixel per iteration N_B.
    pub samples_per_pixel: u32,
    /// Iteration budget.
    pub iterations: Option<u32>,
    /// Wall-time budget (at least one iteration runs).
    pub time: Option<Duration>,
    /// Worker threads (`≥ 1`).
    pub threads: usize,
    /// Seed of every random stream.
    pub seed: u64,
    /// Owner of area/environment direct light.
    pub area_direct: AreaDirect,
    /// BVH build preset.
    pub quality: BuildQuality,
    /// How BDD = M and M+1 are mixed ([`Strategy::Fixed`]: BDD = M alone).
    pub strategy: Strategy,
    /// Light paths N′ of the frozen map (pilot pass); 0 = the same as `light_paths`.
    pub frozen_paths: u64,
    /// Radius r′ of the frozen sums; 0 = twice `radius` (4× the photons per ball: smoother
    /// weights; any r′ keeps the image unbiased, it only changes how close to optimal the
    /// weights are).
    pub frozen_radius: f32,
    /// Seed of the pilot pass (`None`: `seed`). Fixing it lets independent renders share one
    /// frozen map (the image is unbiased conditional on it).
    pub frozen_seed: Option<u64>,
}

/// The frozen map's default radius, in units of the render radius.
pub const FROZEN_RADIUS_FACTOR: f32 = 2.0;

impl RenderSettings {
    /// The scene's suggested settings (its `[render]` table), one thread, seed 1.
    pub fn from_scene(scene: &Scene) -> Self {
        let r = &scene.desc.render;
        Self {
            method: Method::Bdpm,
            bdd: r.bdd.max(1),
            radius: r.radius,
            alpha: 1.0,
            light_paths: u64::from(r.photons),
            samples_per_pixel: 1,
            iterations: Some(r.iterations.max(1)),
            time: None,
            threads: 1,
            seed: 1,
            area_direct: AreaDirect::Nee,
            quality: BuildQuality::Medium,
            strategy: Strategy::Fixed,
            frozen_paths: 0,
            frozen_radius: 0.0,
            frozen_seed: None,
        }
    }

    /// N′ actually used.
    pub fn frozen_paths_used(&self) -> u64 {
        if self.frozen_paths == 0 {
            self.light_paths
        } else {
            self.frozen_paths
        }
    }

    /// r′ actually used.
    pub fn frozen_radius_used(&self) -> f32 {
        if self.frozen_radius > 0.0 {
            self.frozen_radius
        } else {
            FROZEN_RADIUS_FACTOR * self.radius
        }
    }

    /// The radius of iteration `t` (0-based).
    pub fn radius_at(&self, t: u32) -> f32 {
        let e = (f64::from(self.alpha) - 1.0) / 2.0;
        (f64::from(self.radius) * (f64::from(t) + 1.0).powf(e)) as f32
    }

    /// Checks the values, naming the offending one.
    ///
    /// # Errors
    /// A message naming the setting and value.
    pub fn validate(&self) -> Result<(), String> {
        if self.bdd == 0 || self.bdd > 16 {
            return Err(format!("bdd {}: expected 1 to 16", self.bdd));
        }
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return Err(format!(
                "radius {}: expected a finite value > 0",
                self.radius
            ));
        }
        if !(self.alpha > 0.0 && self.alpha <= 1.0) {
            return Err(format!("alpha {}: expected 0 < alpha <= 1", self.alpha));
        }
        if self.method == Method::Bdpm && (self.light_paths == 0 || self.light_paths > 1 << 30) {
            return Err(format!(
                "photons {}: expected 1 to 2^30 light paths per iteration",
                self.light_paths
            ));
        }
        if self.samples_per_pixel == 0 || self.samples_per_pixel > 1 << 16 {
            return Err(format!(
                "spp {}: expected 1 to 65536",
                self.samples_per_pixel
            ));
        }
        if self.threads == 0 || self.threads > 1024 {
            return Err(format!("threads {}: expected 1 to 1024", self.threads));
        }
        if self.iterations == Some(0) {
            return Err("iterations 0: expected at least 1".into());
        }
        if self.iterations.is_none() && self.time.is_none() {
            return Err("no budget: give iterations or time".into());
        }
        if !(self.frozen_radius.is_finite() && self.frozen_radius >= 0.0) {
            return Err(format!(
                "frozen-radius {}: expected a finite value > 0 (0: default)",
                self.frozen_radius
            ));
        }
        if self.frozen_paths > 1 << 30 {
            return Err(format!(
                "frozen-photons {}: expected at most 2^30",
                self.frozen_paths
            ));
        }
        if let Strategy::Constant(c) = self.strategy
            && !(0.0..=1.0).contains(&c)
        {
            return Err(format!(
                "strategy constant:{c}: expected a weight in [0, 1] (w0 = 1 - w1 would be negative)"
            ));
        }
        if self.strategy != Strategy::Fixed && self.method == Method::PathTracer {
            return Err("strategy: mixing needs --method bdpm".into());
        }
        Ok(())
    }
}

/// Counts and timings of a render.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RenderStats {
    /// Iterations run.
    pub iterations: u32,
    /// BVH build (obvhs + collapse to 8-wide).
    pub bvh_build: Duration,
    /// Photon pass wall time, summed over iterations.
    pub light_pass: Duration,
    /// Grid builds, summed.
    pub grid_build: Duration,
    /// Camera pass wall time, summed.
    pub camera_pass: Duration,
    /// Whole render wall time.
    pub total: Duration,
    /// Light-pass counters, summed.
    pub light: LightPassStats,
    /// Chunks retraced after a capacity error.
    pub retraced_chunks: u64,
    /// Photons per kind, summed over iterations: DIRECT, CAUSTIC, DIFFUSE.
    pub photons_by_kind: [u64; 3],
    /// Largest caustic-map photon storage of an iteration, bytes (0: never allocated).
    pub caustic_map_bytes: usize,
    /// Largest diffuse-map photon storage of an iteration, bytes.
    pub diffuse_map_bytes: usize,
    /// Camera samples traced.
    pub camera_samples: u64,
    /// Frozen map: pilot pass, grid and per-photon caches (once).
    pub frozen_build: Duration,
    /// Photons in the frozen map.
    pub frozen_photons: u64,
    /// Light paths N′ of the frozen map.
    pub frozen_paths: u64,
    /// Radius r′ of the frozen map.
    pub frozen_radius: f32,
    /// Camera samples retraced with a larger weight scratch.
    pub retraced_samples: u64,
    /// What the scene let the renderer leave out, and why.
    pub left_out: Vec<String>,
    /// The render stopped early on a signal ([`crate::interrupt`]); the image holds the
    /// completed iterations.
    pub interrupted: bool,
}

/// A finished render.
#[derive(Clone, Debug)]
pub struct RenderOutput {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Mean radiance per pixel, row-major linear RGB.
    pub image: Vec<[f32; 3]>,
    /// Counts and timings.
    pub stats: RenderStats,
}

/// What a render reports after each iteration (for checkpoints and progress).
#[derive(Debug)]
pub struct IterationReport<'a> {
    /// Iterations done so far.
    pub iterations: u32,
    /// Wall time since the render started.
    pub elapsed: Duration,
    /// Running per-pixel sums over the iterations so far (divide by `iterations`).
    pub sum: &'a [[f64; 3]],
    /// Per-pixel sums over the even-numbered (0, 2, 4, …) and the odd-numbered iterations —
    /// two independent half-images for the split-half noise estimate.
    pub halves: [&'a [[f64; 3]]; 2],
    /// Stats so far.
    pub stats: &'a RenderStats,
    /// This is the render's last iteration.
    pub last: bool,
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
    /// A message if the BVH cannot be built.
    pub fn new(scene: &'s Scene, quality: BuildQuality) -> Result<Self, String> {
        let start = Instant::now();
        let bvh = Bvh::build(&scene.triangles, quality).map_err(|e| e.to_string())?;
        let wide = WideBvh::from_bvh2(&bvh).map_err(|e| e.to_string())?;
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
    /// A message if the core rejects the scene.
    pub fn with_view<R>(&self, f: impl FnOnce(&SceneView<'_>) -> R) -> Result<R, String> {
        let view = self.wide.view().map_err(|e| e.to_string())?;
        let camera = self
            .scene
            .core_camera()
            .ok_or_else(|| format!("{}: the camera is invalid", self.scene.source))?;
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
        let sv = SceneView::new(&view, arrays, camera, &mut cdf_emission, &mut cdf_nee)
            .map_err(|e| format!("{}: {e}", self.scene.source))?;
        Ok(f(&sv))
    }

    /// Renders with `settings`, calling `on_iteration` after every iteration.
    ///
    /// # Errors
    /// A message for invalid settings or a scene the core rejects.
    pub fn render(
        &self,
        settings: &RenderSettings,
        mut on_iteration: impl FnMut(&IterationReport<'_>),
    ) -> Result<RenderOutput, String> {
        settings.validate()?;
        self.with_view(|sv| self.render_view(sv, settings, None, &mut on_iteration))?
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
    ) -> Result<RenderOutput, String> {
        settings.validate()?;
        self.with_view(|sv| self.render_view(sv, settings, Some(frozen), &mut on_iteration))?
    }

    /// The frozen map of `settings` (pilot pass keyed by `frozen_seed` or the seed).
    ///
    /// # Errors
    /// As [`Self::render`].
    pub fn build_frozen(&self, settings: &RenderSettings) -> Result<FrozenStore, String> {
        settings.validate()?;
        self.with_view(|sv| FrozenStore::build(sv, settings))?
    }

    fn render_view(
        &self,
        sv: &SceneView<'_>,
        settings: &RenderSettings,
        frozen: Option<&mut FrozenStore>,
        on_iteration: &mut impl FnMut(&IterationReport<'_>),
    ) -> Result<RenderOutput, String> {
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
        let mut sum = vec![[0.0f64; 3]; npix];
        let mut halves = [vec![[0.0f64; 3]; npix], vec![[0.0f64; 3]; npix]];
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
        let frozen_map = match store {
            Some(f) if !f.photons.is_empty() => Some(f.map()?),
            _ => None,
        };
        stats.frozen_build = fs.elapsed();
        let mut t = 0u32;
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
                        origin_cache: None,
                    });
                    // The exact Lambertian-origin shortcut (`docs/method.md` rule 4) pays when
                    // more photon lookups are expected (samples × photons per gather, probed
                    // at up to 256 photon positions) than there are photons. The weights are
                    // the same bits either way, so this choice cannot change the image.
                    let samples = npix as u64 * u64::from(settings.samples_per_pixel);
                    let per_gather = dgrid.as_ref().map_or(0.0, |g| {
                        let stride = (diffuse.len() / 256).max(1);
                        let (mut found, mut probes) = (0u64, 0u64);
                        for p in diffuse.iter().step_by(stride) {
                            g.query(
                                p.position,
                                radius,
                                &bdpm_core::photon::QueryFilter::ALL,
                                |_, _| found += 1,
                            );
                            probes += 1;
                        }
                        found as f64 / probes.max(1) as f64
                    });
                    let origin_cache: Vec<FrozenEntry> = match &mixing {
                        Some(mx) if samples as f64 * per_gather >= diffuse.len() as f64 => {
                            parallel_map(&diffuse, settings.threads, |p| {
                                origin_entry(sv, &mx.frozen, p)
                            })
                        }
                        _ => Vec::new(),
                    };
                    if let Some(mx) = mixing.as_mut()
                        && !origin_cache.is_empty()
                    {
                        mx.origin_cache = Some(&origin_cache);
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
            let half = &mut halves[(t % 2) as usize];
            for ((s, h), p) in sum.iter_mut().zip(half.iter_mut()).zip(&iter_img) {
                for c in 0..3 {
                    s[c] += f64::from(p[c]);
                    h[c] += f64::from(p[c]);
                }
            }
            t += 1;
            stats.iterations = t;
            stats.total = start.elapsed();
            let by_count = settings.iterations.is_some_and(|n| t >= n);
            let by_time = settings.time.is_some_and(|d| start.elapsed() >= d);
            let by_signal = crate::interrupt::requested();
            stats.interrupted = by_signal && !(by_count || by_time);
            let last = by_count || by_time || by_signal;
            on_iteration(&IterationReport {
                iterations: t,
                elapsed: stats.total,
                sum: &sum,
                halves: [&halves[0], &halves[1]],
                stats: &stats,
                last,
            });
            if last {
                break;
            }
        }
        let inv = 1.0 / f64::from(t);
        let image = sum.iter().map(|s| s.map(|c| (c * inv) as f32)).collect();
        stats.total = start.elapsed();
        Ok(RenderOutput {
            width: w,
            height: h,
            image,
            stats,
        })
    }
}

/// What this scene and these settings leave out, with the reason.
fn left_out(sv: &SceneView<'_>, s: &RenderSettings) -> Vec<String> {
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

/// Splits the photons into the caustic map (gathered DIRECT and CAUSTIC) and the diffuse
/// map, keeping path order. Photons neither map gathers are dropped here (none are stored
/// under a fixed strategy).
fn split_maps(photons: &[Photon], area_direct: AreaDirect) -> (Vec<Photon>, Vec<Photon>) {
    let n_caustic = photons
        .iter()
        .filter(|p| gathered_direct_or_caustic(p, area_direct))
        .count();
    let n_diffuse = photons
        .iter()
        .filter(|p| p.kind() == PhotonKind::Diffuse)
        .count();
    let mut caustic = Vec::with_capacity(n_caustic);
    let mut diffuse = Vec::with_capacity(n_diffuse);
    for p in photons {
        if p.kind() == PhotonKind::Diffuse {
            diffuse.push(*p);
        } else if gathered_direct_or_caustic(p, area_direct) {
            caustic.push(*p);
        }
    }
    (caustic, diffuse)
}

/// About this many frozen photons per ball on average by default: weights within ~6 % (the
/// sums' relative noise is 1/√count; on the three-zone sphere at n̄ = 200 the weights' noise
/// at 128 photons cost more variance than their mean's error), while the cost of every
/// weight — and of the caches, one query per frozen photon — grows with the count.
pub const FROZEN_TARGET_COUNT: f64 = 256.0;

/// Paths of the deterministic probe pass that sizes the default frozen map.
pub const FROZEN_PROBE_PATHS: u64 = 2048;

/// At most this many probe photons are used as query points when the probe counts the
/// photons per ball (evenly strided): the estimate needs a mean, not every photon, and a
/// query per probe photon would cost the square of the photons stored (an albedo-1 sphere
/// stores 255 per path).
pub const FROZEN_PROBE_QUERIES: usize = 512;

/// The smallest pilot pass the default frozen map is cut down to (or the render's own `N`
/// if that is smaller). Below it the radius shrinks instead, so that the map keeps photons
/// from many light paths.
pub const FROZEN_MIN_PATHS: u64 = 256;

/// The default frozen map (N′, r′): r′ = 2r and N′ = N, unless a probe pass (its own key:
/// `Domain::Pilot`, iteration `u32::MAX`, independent of every render sample) predicts more
/// than [`FROZEN_TARGET_COUNT`] photons per ball; then r′ = r, and if still too many, N′ is
/// reduced to the target but not below `min(N, FROZEN_MIN_PATHS)`; if even that many paths
/// put too many photons in a ball, r′ shrinks below r (photons per ball scale with r′² on a
/// surface). Any (N′, r′) keeps the image unbiased; they only set how noisy the weights are
/// and what the frozen caches cost. The validation scenes at r = 0.2 would otherwise put
/// ~8000 photons in every frozen ball, and an albedo-1 sphere at r = 1 every photon.
fn default_frozen_size(sv: &SceneView<'_>, s: &RenderSettings) -> Result<(u64, f32), String> {
    let n = s.light_paths;
    let (probe, _, _) = trace_light_pass(
        sv,
        &LightPathConfig::ALL,
        s.frozen_seed.unwrap_or(s.seed),
        Domain::Pilot,
        u32::MAX,
        FROZEN_PROBE_PATHS,
        s.threads,
    )?;
    if probe.is_empty() {
        return Ok((n, FROZEN_RADIUS_FACTOR * s.radius));
    }
    // Mean number of other probe photons within ρ of a probe photon, per light path.
    let stride = probe.len().div_ceil(FROZEN_PROBE_QUERIES).max(1);
    let count_at = |rho: f32| -> Result<f64, String> {
        let mut storage = GridStorage::new(probe.len());
        let grid = storage.build(&probe, rho)?;
        let (mut total, mut queries) = (0u64, 0u64);
        for p in probe.iter().step_by(stride) {
            grid.query(
                p.position,
                rho,
                &bdpm_core::photon::QueryFilter::ALL,
                |_, _| total += 1,
            );
            queries += 1;
        }
        let others = total.saturating_sub(queries) as f64;
        Ok(others / queries.max(1) as f64 / FROZEN_PROBE_PATHS as f64)
    };
    frozen_size_from_counts(
        n,
        s.radius,
        count_at(FROZEN_RADIUS_FACTOR * s.radius)?,
        || count_at(s.radius),
    )
}

/// The decision of the default frozen-map size from the probe's photons per ball and light path
/// at r′ = 2r (`per_path_wide`) and at r (`per_path_at_r`, asked only when needed). Never
/// panics: every bound is ordered (`min ≤ max`) whatever `N` is.
///
/// # Errors
/// The error of `per_path_at_r`.
pub fn frozen_size_from_counts<E>(
    n: u64,
    radius: f32,
    per_path_wide: f64,
    per_path_at_r: impl FnOnce() -> Result<f64, E>,
) -> Result<(u64, f32), E> {
    let wide = FROZEN_RADIUS_FACTOR * radius;
    let at_wide = per_path_wide * n as f64;
    if at_wide <= FROZEN_TARGET_COUNT {
        // Too few photons per ball for resolved weights: more pilot paths, up to
        // FROZEN_MAX_FACTOR·N but never past FROZEN_GROW_PATHS (a one-time cost, small for
        // small N; the weights' noise is 1/√count, their cost grows with the count).
        if per_path_wide > 0.0 && per_path_wide.is_finite() {
            let want = (FROZEN_TARGET_COUNT / per_path_wide).ceil();
            let cap = (n as f64 * FROZEN_MAX_FACTOR).min(FROZEN_GROW_PATHS as f64);
            let paths = want.min(cap).max(n as f64) as u64;
            return Ok((paths.max(1), wide));
        }
        return Ok((n, wide));
    }
    let per_path = per_path_at_r()?;
    if per_path * n as f64 <= FROZEN_TARGET_COUNT {
        return Ok((n, radius));
    }
    let floor = FROZEN_MIN_PATHS.min(n).max(1);
    let paths = ((FROZEN_TARGET_COUNT / per_path) as u64).clamp(floor, n.max(floor));
    let count = per_path * paths as f64;
    if count <= FROZEN_TARGET_COUNT {
        return Ok((paths, radius));
    }
    let shrink = (FROZEN_TARGET_COUNT / count).sqrt() as f32;
    let r = radius * shrink;
    Ok((paths, if r > 0.0 && r.is_finite() { r } else { radius }))
}

/// The default frozen map grows to at most this many times the render's light paths when
/// its balls would hold fewer than [`FROZEN_TARGET_COUNT`] photons.
pub const FROZEN_MAX_FACTOR: f64 = 16.0;

/// ... and past at most this many light paths (a render with more paths keeps N′ = N).
pub const FROZEN_GROW_PATHS: u64 = 1 << 17;

/// A frozen map with its per-photon caches, owned; [`FrozenStore::map`] lends the grid.
#[derive(Debug)]
pub struct FrozenStore {
    /// Pilot photons, in path order.
    pub photons: Vec<Photon>,
    /// One cache entry per photon.
    pub cache: Vec<FrozenEntry>,
    /// Radius r′ of the sums.
    pub radius: f32,
    /// Light paths N′.
    pub paths: u64,
    storage: GridStorage,
}

impl FrozenStore {
    /// Traces the pilot pass (`Domain::Pilot`, every photon kind), builds its grid and the
    /// leave-one-out caches of `docs/method.md` rule 15.
    ///
    /// # Errors
    /// A message if a pass or the grid fails.
    pub fn build(sv: &SceneView<'_>, settings: &RenderSettings) -> Result<Self, String> {
        let (paths, radius) = if settings.frozen_paths == 0 && settings.frozen_radius == 0.0 {
            default_frozen_size(sv, settings)?
        } else {
            (settings.frozen_paths_used(), settings.frozen_radius_used())
        };
        let (photons, _, _) = trace_light_pass(
            sv,
            &LightPathConfig::ALL,
            settings.frozen_seed.unwrap_or(settings.seed),
            Domain::Pilot,
            0,
            paths,
            settings.threads,
        )?;
        let photons = bucket_order(photons, radius)?;
        let mut storage = GridStorage::new(photons.len());
        let cache = if photons.is_empty() {
            Vec::new()
        } else {
            let grid = storage.build(&photons, radius)?;
            let e0 = sv.emission.total();
            let stack_len = sv.bvh.stack_len();
            parallel_map_with(
                &photons,
                settings.threads,
                || vec![StackEntry::default(); stack_len],
                |stack, p| frozen_entry(sv, &grid, radius, e0, settings.area_direct, p, stack),
            )
        };
        Ok(Self {
            photons,
            cache,
            radius,
            paths,
            storage,
        })
    }

    /// The grid over the photons (rebuilt into the owned buffers; deterministic) and the
    /// caches.
    ///
    /// # Errors
    /// The grid's error as a message.
    pub fn map(&mut self) -> Result<(HashGrid<'_>, &[FrozenEntry]), String> {
        let Self {
            photons,
            cache,
            radius,
            storage,
            ..
        } = self;
        Ok((storage.build(photons, *radius)?, cache))
    }
}

/// `photons` reordered into the bucket order of a grid of `radius` (photons the grid rejects,
/// with non-finite positions, are dropped), so that a grid built over the result reads each
/// bucket's records sequentially ([`HashGrid::slot_photons`]). Deterministic.
///
/// # Errors
/// The grid's error as a message.
pub fn bucket_order(photons: Vec<Photon>, radius: f32) -> Result<Vec<Photon>, String> {
    if photons.is_empty() {
        return Ok(photons);
    }
    let mut storage = GridStorage::new(photons.len());
    let grid = storage.build(&photons, radius)?;
    Ok(grid.slot_photons().map(|i| photons[i as usize]).collect())
}

/// Owned buffers of one hash grid.
#[derive(Debug, Default)]
pub struct GridStorage {
    cell_end: Vec<u32>,
    blocks: Vec<GridBlock>,
}

impl GridStorage {
    /// Buffers for `n` photons (nothing allocated for 0).
    pub fn new(n: usize) -> Self {
        if n == 0 {
            return Self::default();
        }
        let req = HashGrid::requirements(n);
        Self {
            cell_end: vec![0; req.table_len],
            // Zeroed by the allocator (lazily, page by page), not by a fill loop.
            blocks: bytemuck::zeroed_vec(req.blocks),
        }
    }

    /// Builds the grid over `photons` in these buffers.
    ///
    /// # Errors
    /// The core's grid error as a message.
    pub fn build<'a>(
        &'a mut self,
        photons: &'a [Photon],
        radius: f32,
    ) -> Result<HashGrid<'a>, String> {
        HashGrid::build(
            photons,
            radius,
            GridBuffers {
                cell_end: &mut self.cell_end,
                blocks: &mut self.blocks,
            },
        )
        .map_err(|e| e.to_string())
    }
}

/// The photon pass of iteration `t` on `threads` workers: photons in path order, the summed
/// counters and the number of retraced chunks.
///
/// # Errors
/// A message if the core rejects the stack (does not happen with the view's own length).
pub fn light_pass(
    sv: &SceneView<'_>,
    cfg: &LightPathConfig,
    settings: &RenderSettings,
    t: u32,
    threads: usize,
) -> Result<(Vec<Photon>, LightPassStats, u64), String> {
    trace_light_pass(
        sv,
        cfg,
        settings.seed,
        Domain::LightPath,
        t,
        settings.light_paths,
        threads,
    )
}

/// Traces `paths` light paths of `(seed, domain, t)` in chunks on `threads` workers.
///
/// # Errors
/// A message if the core rejects the stack.
pub fn trace_light_pass(
    sv: &SceneView<'_>,
    cfg: &LightPathConfig,
    seed: u64,
    domain: Domain,
    t: u32,
    paths: u64,
    threads: usize,
) -> Result<(Vec<Photon>, LightPassStats, u64), String> {
    let chunks = paths.div_ceil(LIGHT_CHUNK) as usize;
    type ChunkResult = Option<(Vec<Photon>, LightPassStats)>;
    let results: Mutex<Vec<ChunkResult>> = Mutex::new(vec![None; chunks]);
    let next = AtomicUsize::new(0);
    let retraced = AtomicUsize::new(0);
    let failure: Mutex<Option<String>> = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..threads.min(chunks.max(1)) {
            s.spawn(|| {
                let mut stack = vec![StackEntry::default(); sv.bvh.stack_len()];
                // Start at 4 photons per path; grown to the exact need on overflow.
                let mut buf: Vec<Photon> = Vec::new();
                loop {
                    let c = next.fetch_add(1, Ordering::Relaxed);
                    if c >= chunks {
                        break;
                    }
                    let first = c as u64 * LIGHT_CHUNK;
                    let count = LIGHT_CHUNK.min(paths - first);
                    if buf.is_empty() {
                        buf = vec![bytemuck::Zeroable::zeroed(); (count as usize) * 4];
                    }
                    let mut r = trace_light_paths(
                        sv, cfg, seed, domain, t, first, count, &mut stack, &mut buf,
                    );
                    if let Err(e) = r
                        && e.needed > buf.len()
                    {
                        retraced.fetch_add(1, Ordering::Relaxed);
                        buf.resize(e.needed, bytemuck::Zeroable::zeroed());
                        r = trace_light_paths(
                            sv, cfg, seed, domain, t, first, count, &mut stack, &mut buf,
                        );
                    }
                    match r {
                        Ok(st) => {
                            let out = buf[..st.photons as usize].to_vec();
                            if let Ok(mut g) = results.lock() {
                                g[c] = Some((out, st));
                            }
                        }
                        Err(e) => {
                            if let Ok(mut f) = failure.lock() {
                                *f = Some(format!("photon pass: {e}"));
                            }
                            break;
                        }
                    }
                }
            });
        }
    });
    if let Some(e) = failure.into_inner().map_err(|e| e.to_string())? {
        return Err(e);
    }
    let results = results.into_inner().map_err(|e| e.to_string())?;
    let total: usize = results
        .iter()
        .map(|r| r.as_ref().map_or(0, |(p, _)| p.len()))
        .sum();
    let mut photons = Vec::with_capacity(total);
    let mut stats = LightPassStats::default();
    for r in results.into_iter().flatten() {
        photons.extend_from_slice(&r.0);
        stats.add(&r.1);
    }
    Ok((photons, stats, retraced.into_inner() as u64))
}

/// Per-thread buffers of the camera pass.
#[derive(Debug, Default)]
pub struct Worker {
    /// Traversal stack.
    pub stack: Vec<StackEntry>,
    /// Weight-context terms (grown on demand).
    pub terms: Vec<BallTerm>,
    /// Samples retraced with a larger `terms`.
    pub retraced: u64,
}

/// The camera pass of iteration `t`: fills `out` (row-major) with each pixel's mean over its
/// N_B samples of `sample(rng, primary ray, primary hit, worker)`. Rows of 4×2 tiles are
/// handed to workers; every pixel's value depends only on its keyed streams. Returns the
/// workers' summed `retraced` counts.
pub fn camera_pass<F>(
    sv: &SceneView<'_>,
    settings: &RenderSettings,
    t: u32,
    out: &mut [[f32; 3]],
    sample: F,
) -> u64
where
    F: Fn(
            &mut KeyedRng,
            bdpm_core::geometry::Ray,
            bdpm_core::geometry::Hit,
            &mut Worker,
        ) -> [f32; 3]
        + Sync,
{
    let cam = sv.camera;
    let (w, h) = (cam.width(), cam.height());
    let spp = settings.samples_per_pixel;
    let (tiles_x, _) = cam.tiles_4x2();
    let rows: Vec<(usize, &mut [[f32; 3]])> = out.chunks_mut(2 * w as usize).enumerate().collect();
    let rows = Mutex::new(rows);
    let inv_spp = 1.0 / spp as f32;
    let retraced = AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..settings.threads {
            s.spawn(|| {
                let mut wk = Worker {
                    stack: vec![StackEntry::default(); sv.bvh.stack_len()],
                    terms: vec![BallTerm::default(); 256],
                    retraced: 0,
                };
                let mut pstack = vec![PacketStackEntry::default(); sv.bvh.stack_len()];
                while let Some((ty, row)) = rows.lock().ok().and_then(|mut r| r.pop()) {
                    row.fill([0.0; 3]);
                    for tx in 0..tiles_x {
                        for si in 0..spp {
                            let mut rngs: [Option<KeyedRng>; 8] = Default::default();
                            let mut jitter = [[0.5f32; 2]; 8];
                            for lane in 0..8u32 {
                                let (x, y) = (tx * 4 + lane % 4, ty as u32 * 2 + lane / 4);
                                if x >= w || y >= h {
                                    continue;
                                }
                                let pixel = u64::from(y) * u64::from(w) + u64::from(x);
                                let mut rng = KeyedRng::new(
                                    settings.seed,
                                    Domain::CameraPath,
                                    t,
                                    pixel * u64::from(spp) + u64::from(si),
                                );
                                jitter[lane as usize] = rng.next_2d();
                                rngs[lane as usize] = Some(rng);
                            }
                            let packet = cam.packet_4x2(tx, ty as u32, &jitter);
                            let hits = sv.bvh.intersect8(&packet, &mut pstack, &mut wk.stack);
                            for (lane, rng) in rngs.iter_mut().enumerate() {
                                let Some(rng) = rng.as_mut() else {
                                    continue;
                                };
                                let x = tx as usize * 4 + lane % 4;
                                let local_y = lane / 4;
                                let v = sample(rng, packet.ray(lane), hits.hit(lane), &mut wk);
                                let px = &mut row[local_y * w as usize + x];
                                for c in 0..3 {
                                    px[c] += v[c] * inv_spp;
                                }
                            }
                        }
                    }
                }
                retraced.fetch_add(wk.retraced as usize, Ordering::Relaxed);
            });
        }
    });
    retraced.into_inner() as u64
}

/// `f` over `items` on `threads` workers, results in item order.
pub fn parallel_map<T: Sync, R: Send + Default + Clone>(
    items: &[T],
    threads: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    parallel_map_with(items, threads, || (), |_, a| f(a))
}

/// [`parallel_map`] with per-worker scratch made by `init` (e.g. a traversal stack).
pub fn parallel_map_with<T: Sync, S, R: Send + Default + Clone>(
    items: &[T],
    threads: usize,
    init: impl Fn() -> S + Sync,
    f: impl Fn(&mut S, &T) -> R + Sync,
) -> Vec<R> {
    let mut out = vec![R::default(); items.len()];
    let chunk = items.len().div_ceil(threads.max(1)).max(1);
    std::thread::scope(|s| {
        for (src, dst) in items.chunks(chunk).zip(out.chunks_mut(chunk)) {
            let (f, init) = (&f, &init);
            s.spawn(move || {
                let mut scratch = init();
                for (a, b) in src.iter().zip(dst) {
                    *b = f(&mut scratch, a);
                }
            });
        }
    });
    out
}
