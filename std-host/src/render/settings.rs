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
        "strategy '{text}': expected fixed, optimal, optimal-box, balance or constant:C (C a number in [0, 1])"
    )]
    UnknownStrategy {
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
