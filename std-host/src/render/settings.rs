//! Render settings: what a render is asked to do (method, BDD, radius schedule, budget,
//! strategy, frozen-map size), their validation ([`SettingsError`]), and strategy names.

use std::time::Duration;

use bdpm_core::mis::Strategy;
use bdpm_core::transport::AreaDirect;

use crate::accel::BuildQuality;
use crate::scene::Scene;

/// A setting refused by [`RenderSettings::validate`] or a strategy name refused by
/// [`parse_strategy`]. Each message starts with the setting's name as the CLI's flag spells
/// it without the dashes (`radius 0: expected a finite value > 0`).
///
/// # Examples
/// ```
/// use bdpm_host::render::{SettingsError, parse_strategy};
/// let e = parse_strategy("constant:2").unwrap_err();
/// assert!(matches!(e, SettingsError::StrategyWeight { weight, .. } if weight == 2.0));
/// // Any host error converts into `bdpm_host::Error`, with the same message.
/// let any = bdpm_host::Error::from(e);
/// assert!(any.to_string().starts_with("strategy 'constant:2': the constant weight 2"));
/// ```
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SettingsError {
    /// BDD outside 1..=16.
    #[error("bdd {0}: expected 1 to 16")]
    Bdd(u32),
    /// A radius that is not finite and positive.
    #[error("radius {0}: expected a finite value > 0")]
    Radius(f32),
    /// α outside (0, 1].
    #[error("alpha {0}: expected 0 < alpha <= 1")]
    Alpha(f32),
    /// Light paths per iteration outside 1..=2^30 (photon mapping).
    #[error("photons {0}: expected 1 to 2^30 light paths per iteration")]
    Photons(u64),
    /// Samples per pixel outside 1..=65536.
    #[error("spp {0}: expected 1 to 65536")]
    SamplesPerPixel(u32),
    /// Threads outside 1..=1024.
    #[error("threads {0}: expected 1 to 1024")]
    Threads(usize),
    /// An iteration budget of 0.
    #[error("iterations 0: expected at least 1")]
    ZeroIterations,
    /// Neither an iteration nor a time budget.
    #[error("no budget: give iterations or time")]
    NoBudget,
    /// A frozen-map radius that is negative or not finite.
    #[error("frozen-radius {0}: expected a finite value > 0 (0: default)")]
    FrozenRadius(f32),
    /// More than 2^30 frozen-map light paths.
    #[error("frozen-photons {0}: expected at most 2^30")]
    FrozenPhotons(u64),
    /// A constant weight outside [0, 1].
    #[error("strategy constant:{0}: expected a weight in [0, 1] (w0 = 1 - w1 would be negative)")]
    ConstantWeight(f32),
    /// A mixed strategy with the path tracer.
    #[error("strategy: mixing needs --method bdpm")]
    MixingNeedsBdpm,
    /// `constant:C` with C outside [0, 1].
    #[error(
        "strategy '{text}': the constant weight {weight} is outside [0, 1] (w0 = 1 - w1 would be negative)"
    )]
    StrategyWeight {
        /// The text given.
        text: String,
        /// Its weight.
        weight: f32,
    },
    /// Not a strategy name.
    #[error(
        "strategy '{text}': expected fixed, optimal, optimal-box, balance, camis or constant:C (C a number in [0, 1])"
    )]
    UnknownStrategy {
        /// The text given.
        text: String,
    },
    /// Not a continuation rule.
    #[error(
        "continuation '{text}': expected always, roulette, roulette:FLOOR or roulette:FLOOR:COST (FLOOR in (0, 1], COST >= 0)"
    )]
    Continuation {
        /// The text given.
        text: String,
    },
    /// Not a weights mode.
    #[error("weights '{text}': expected exact or cached")]
    Weights {
        /// The text given.
        text: String,
    },
}

/// Parses a strategy name: `fixed`, `optimal`, `optimal-box`, `balance` or `constant:C`.
///
/// # Errors
/// [`SettingsError::StrategyWeight`] or [`SettingsError::UnknownStrategy`], naming the value
/// and the accepted forms.
pub fn parse_strategy(text: &str) -> Result<Strategy, SettingsError> {
    match text {
        "fixed" => Ok(Strategy::Fixed),
        "optimal" => Ok(Strategy::Optimal),
        "optimal-box" => Ok(Strategy::OptimalBox),
        "balance" => Ok(Strategy::Balance),
        "camis" => Ok(Strategy::Camis),
        _ => match text.strip_prefix("constant:").map(str::parse::<f32>) {
            Some(Ok(c)) if (0.0..=1.0).contains(&c) => Ok(Strategy::Constant(c)),
            Some(Ok(c)) => Err(SettingsError::StrategyWeight {
                text: text.into(),
                weight: c,
            }),
            _ => Err(SettingsError::UnknownStrategy { text: text.into() }),
        },
    }
}

/// How a mixed strategy traces the camera continuation from z_M (`--continuation`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContinuationRule {
    /// Always (the plain mixture).
    Always,
    /// The efficiency-aware roulette of `bdpm_core::transport::mixed::Continuation`, with
    /// the exchange rate `λ = cost_ratio · (1 + ROULETTE_OTHER_VARIANCE) · mean J_0` over
    /// the image's directly seen Lambertian points (`roulette_exchange_rate`).
    Roulette {
        /// Smallest positive survival probability.
        floor: f32,
        /// A continuation's cost relative to the camera path up to z_M.
        cost_ratio: f32,
    },
}

/// The default survival floor of `--continuation roulette`: a surviving continuation is
/// scaled by at most 16.
pub const ROULETTE_FLOOR: f32 = 1.0 / 16.0;

/// The default price of a continuation, in units of the camera path up to z_M, as the
/// roulette's exchange rate sees it. Its cost alone would say 0.5–1 (fixed BDD 2 costs
/// 1.5–2× fixed BDD 1 per sample on the canonical scenes: one incoherent ray, a shadow ray
/// and two gathers more), but the rate also carries the image's variance per vertex, which
/// `(1 + ROULETTE_OTHER_VARIANCE) · mean J_0` underestimates where the pixel noise is mostly
/// not fixed BDD M's photon noise (direct light, caustics, the glossy floor). In an
/// equal-time sweep (30 s, 2 threads, one script run a scene, `docs/weights.md`) a price of 4
/// beat 1 on all three canonical scenes (optimal-box ÷ better fixed BDD: svcm-point
/// 0.818 against 0.842, svcm-sun 1.018 / 0.934 / 0.992 against 1.148 / 1.011 / 1.045 over
/// three seeds, cornell-glossy 0.898 against 0.980); 2 and 8 lay between or level.
pub const ROULETTE_COST_RATIO: f32 = 4.0;

/// The pixel variance the mixture cannot change (direct light, caustics at z_1..z_M, the
/// pixel footprint), in units of fixed BDD M's photon noise at z_M: the image's variance per
/// vertex is taken as `(1 + this) · mean J_0`. On svcm-point the measured ratio of the
/// mixture's variance to fixed BDD 1's (0.67) against the ball sums' prediction of the
/// photon noise alone (0.22) puts it at about 1.4; 1 is the stated default.
pub const ROULETTE_OTHER_VARIANCE: f32 = 1.0;

/// Parses `--continuation`: `always`, `roulette` (floor [`ROULETTE_FLOOR`], cost
/// [`ROULETTE_COST_RATIO`]), `roulette:FLOOR` or `roulette:FLOOR:COST`.
///
/// # Errors
/// [`SettingsError::Continuation`], naming the value.
pub fn parse_continuation(text: &str) -> Result<ContinuationRule, SettingsError> {
    let bad = || SettingsError::Continuation { text: text.into() };
    if text == "always" {
        return Ok(ContinuationRule::Always);
    }
    let Some(rest) = text.strip_prefix("roulette") else {
        return Err(bad());
    };
    if !(rest.is_empty() || rest.starts_with(':')) {
        return Err(bad());
    }
    let mut fields = rest.split(':').skip(1);
    let floor = match fields.next() {
        None => ROULETTE_FLOOR,
        Some(f) => f
            .parse::<f32>()
            .ok()
            .filter(|f| *f > 0.0 && *f <= 1.0)
            .ok_or_else(bad)?,
    };
    let cost_ratio = match fields.next() {
        None => ROULETTE_COST_RATIO,
        Some(c) => c
            .parse::<f32>()
            .ok()
            .filter(|c| c.is_finite() && *c >= 0.0)
            .ok_or_else(bad)?,
    };
    if fields.next().is_some() {
        return Err(bad());
    }
    Ok(ContinuationRule::Roulette { floor, cost_ratio })
}

/// The name [`parse_continuation`] reads back.
pub fn continuation_name(c: ContinuationRule) -> String {
    match c {
        ContinuationRule::Always => "always".into(),
        ContinuationRule::Roulette { floor, cost_ratio } => {
            format!("roulette:{floor}:{cost_ratio}")
        }
    }
}

/// The name [`parse_strategy`] reads back.
pub fn strategy_name(s: Strategy) -> String {
    match s {
        Strategy::Fixed => "fixed".into(),
        Strategy::Optimal => "optimal".into(),
        Strategy::OptimalBox => "optimal-box".into(),
        Strategy::Balance => "balance".into(),
        Strategy::Camis => "camis".into(),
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
    /// Whether a mixed strategy always traces the camera continuation from z_M or by
    /// efficiency-aware roulette (unbiased either way).
    pub continuation: ContinuationRule,
    /// How the optimal strategies evaluate their frozen-map inputs: exactly per call, or
    /// memoised at canonical points (`bdpm_core::transport::weight_cache`).
    pub weights: Weights,
}

/// How the optimal weights read the frozen map (`--weights`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Weights {
    /// A ball query per context and per third vertex, at the exact point.
    Exact,
    /// Memoised at the centres of cells of edge [`WEIGHT_CACHE_CELL_FACTOR`] · r′ and of
    /// direction bins, computed once per key (per render with a fixed radius).
    Cached,
}

/// The memo's cell edge in units of the frozen radius r′.
pub const WEIGHT_CACHE_CELL_FACTOR: f32 = 1.0;

/// Slots of the weights memo: four per frozen photon or per pixel, whichever is more (a
/// power of two, 2¹⁶ to 2²²; 32 bytes each). The keys are (triangle, cell, direction bin)
/// of the vertices the camera pass meets — the first vertices scale with the image, the
/// third vertices with the surfaces the frozen map covers. A full table only means
/// recomputation, never a different weight (on svcm-sun, sized by photons alone, it was
/// 76 % full after 10 iterations).
pub fn weight_cache_slots(frozen_photons: u64, pixels: u64) -> usize {
    (frozen_photons.max(pixels).saturating_mul(4) as usize)
        .clamp(1 << 16, 1 << 22)
        .next_power_of_two()
}

/// Parses `--weights`: `exact` or `cached`.
///
/// # Errors
/// [`SettingsError::Weights`], naming the value.
pub fn parse_weights(text: &str) -> Result<Weights, SettingsError> {
    match text {
        "exact" => Ok(Weights::Exact),
        "cached" => Ok(Weights::Cached),
        _ => Err(SettingsError::Weights { text: text.into() }),
    }
}

/// The name [`parse_weights`] reads back.
pub fn weights_name(w: Weights) -> &'static str {
    match w {
        Weights::Exact => "exact",
        Weights::Cached => "cached",
    }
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
            continuation: ContinuationRule::Roulette {
                floor: ROULETTE_FLOOR,
                cost_ratio: ROULETTE_COST_RATIO,
            },
            weights: Weights::Cached,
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
    /// A [`SettingsError`] naming the setting and value.
    pub fn validate(&self) -> Result<(), SettingsError> {
        if self.bdd == 0 || self.bdd > 16 {
            return Err(SettingsError::Bdd(self.bdd));
        }
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return Err(SettingsError::Radius(self.radius));
        }
        if !(self.alpha > 0.0 && self.alpha <= 1.0) {
            return Err(SettingsError::Alpha(self.alpha));
        }
        if self.method == Method::Bdpm && (self.light_paths == 0 || self.light_paths > 1 << 30) {
            return Err(SettingsError::Photons(self.light_paths));
        }
        if self.samples_per_pixel == 0 || self.samples_per_pixel > 1 << 16 {
            return Err(SettingsError::SamplesPerPixel(self.samples_per_pixel));
        }
        if self.threads == 0 || self.threads > 1024 {
            return Err(SettingsError::Threads(self.threads));
        }
        if self.iterations == Some(0) {
            return Err(SettingsError::ZeroIterations);
        }
        if self.iterations.is_none() && self.time.is_none() {
            return Err(SettingsError::NoBudget);
        }
        if !(self.frozen_radius.is_finite() && self.frozen_radius >= 0.0) {
            return Err(SettingsError::FrozenRadius(self.frozen_radius));
        }
        if self.frozen_paths > 1 << 30 {
            return Err(SettingsError::FrozenPhotons(self.frozen_paths));
        }
        if let Strategy::Constant(c) = self.strategy
            && !(0.0..=1.0).contains(&c)
        {
            return Err(SettingsError::ConstantWeight(c));
        }
        if self.strategy != Strategy::Fixed && self.method == Method::PathTracer {
            return Err(SettingsError::MixingNeedsBdpm);
        }
        Ok(())
    }
}

/// The estimator as the CLI names it (`--method`): `bdpm` or `pt`.
pub fn method_name(m: Method) -> &'static str {
    match m {
        Method::Bdpm => "bdpm",
        Method::PathTracer => "pt",
    }
}
