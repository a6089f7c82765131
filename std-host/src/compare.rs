//! Strategy comparison at equal sample count: R independent renders (seeds 1..=R) of each
//! strategy with the same settings, the per-pixel variance over the renders (luminance,
//! averaged over the image), the wall time per render, and the efficiency 1/(variance ×
//! time) — the inverse of the variance an equal-time budget would leave, since the variance
//! of a mean falls as 1/time. This is what `bdpm compare` prints and the README's "Does it
//! pay?" table holds; error against a reference image over time is `bdpm
//! converge`.
//!
//! Every strategy renders the same seeds, so the light and camera samples are the same
//! random numbers in all of them (common random numbers): the variance ratios are much more
//! precise than the variances. Their error bars come from splitting the R renders into
//! batches.

use std::time::{Duration, Instant};

use bdpm_core::mis::Strategy;
use bdpm_core::sampling::lum;

use crate::render::{
    ContinuationRule, FrozenStore, Prepared, RenderError, RenderSettings, SettingsError, Weights,
    continuation_name, parse_continuation, parse_strategy, parse_weights, strategy_name,
    weights_name,
};

/// An entry that does not parse, too few runs, or a failed render.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CompareError {
    /// `fixed:M` with M not in 1..=16.
    #[error("'{text}': expected fixed:M with M from 1 to 16")]
    FixedBdd {
        /// The text given.
        text: String,
    },
    /// Not a strategy name.
    #[error(transparent)]
    Strategy(#[from] SettingsError),
    /// Fewer than 4 runs per entry.
    #[error("runs {0}: expected at least 4")]
    Runs(u64),
    /// A render (or a frozen map) failed.
    #[error(transparent)]
    Render(#[from] RenderError),
}

/// One entry of a comparison: a strategy, its BDD and (optionally) how its continuation is
/// traced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Entry {
    /// The mixing strategy.
    pub strategy: Strategy,
    /// The BDD M (for a mixed strategy: mixes M and M+1).
    pub bdd: u32,
    /// The continuation rule (`None`: the base settings').
    pub continuation: Option<ContinuationRule>,
    /// How the optimal weights read the frozen map (`None`: the base settings').
    pub weights: Option<Weights>,
}

impl Entry {
    /// `fixed:M`, or a strategy name of [`parse_strategy`] with `default_bdd`, optionally
    /// followed by `+`-separated options: a continuation of [`parse_continuation`] and/or
    /// the weights of [`parse_weights`] (`optimal-box+roulette:0.1+cached`).
    ///
    /// # Errors
    /// [`CompareError::FixedBdd`] or [`CompareError::Strategy`], naming the text.
    pub fn parse(text: &str, default_bdd: u32) -> Result<Self, CompareError> {
        let mut parts = text.split('+');
        let head = parts.next().unwrap_or_default();
        let (mut continuation, mut weights) = (None, None);
        for part in parts {
            match parse_weights(part) {
                Ok(w) => weights = Some(w),
                Err(_) => continuation = Some(parse_continuation(part)?),
            }
        }
        if let Some(m) = head.strip_prefix("fixed:") {
            let bdd = m
                .parse::<u32>()
                .ok()
                .filter(|&b| (1..=16).contains(&b))
                .ok_or_else(|| CompareError::FixedBdd { text: text.into() })?;
            return Ok(Self {
                strategy: Strategy::Fixed,
                bdd,
                continuation,
                weights,
            });
        }
        Ok(Self {
            strategy: parse_strategy(head)?,
            bdd: default_bdd,
            continuation,
            weights,
        })
    }

    /// `fixed:M` or the strategy's name with its BDDs (`optimal-box (1/2)`), and its
    /// continuation when given (`optimal-box+roulette:0.1 (1/2)`).
    pub fn label(&self) -> String {
        let mut c = self
            .continuation
            .map_or(String::new(), |c| format!("+{}", continuation_name(c)));
        if let Some(w) = self.weights {
            c.push('+');
            c.push_str(weights_name(w));
        }
        match self.strategy {
            Strategy::Fixed => format!("fixed:{}", self.bdd),
            s => format!("{}{c} ({}/{})", strategy_name(s), self.bdd, self.bdd + 1),
        }
    }

    /// Applies the entry to a copy of `base`.
    pub fn settings(&self, base: &RenderSettings) -> RenderSettings {
        let mut s = base.clone();
        s.strategy = self.strategy;
        s.bdd = self.bdd;
        if let Some(c) = self.continuation {
            s.continuation = c;
        }
        if let Some(w) = self.weights {
            s.weights = w;
        }
        s
    }
}

/// What one entry measured.
#[derive(Clone, Debug, PartialEq)]
pub struct Measurement {
    /// The entry.
    pub entry: Entry,
    /// Mean over pixels of the per-pixel variance over the renders.
    pub variance: f64,
    /// Mean wall time of one render (frozen map excluded: built once, shared).
    pub seconds: f64,
    /// Mean process CPU time of one render (all threads; steadier than wall time on a
    /// loaded machine).
    pub cpu_seconds: f64,
    /// Wall time of the frozen map (0 for fixed strategies).
    pub frozen_seconds: f64,
    /// Mean luminance of the mean image (a check that the strategies agree).
    pub mean: f64,
    /// Per-batch variances (for error bars of ratios).
    pub batch_variances: Vec<f64>,
    /// Mean luminance of each render's image, by seed.
    pub run_means: Vec<f64>,
}

/// Renders `runs` seeds of every entry and measures them. `batches` splits the runs for
/// error bars (at least 2 runs per batch).
///
/// # Errors
/// [`CompareError::Runs`], or a render's error (invalid settings included).
pub fn compare(
    prepared: &Prepared<'_>,
    base: &RenderSettings,
    entries: &[Entry],
    runs: u64,
    batches: usize,
    mut progress: impl FnMut(&str),
) -> Result<Vec<Measurement>, CompareError> {
    if runs < 4 {
        return Err(CompareError::Runs(runs));
    }
    let batches = batches.clamp(1, (runs / 2) as usize);
    let mut out = Vec::new();
    for &entry in entries {
        let mut s = entry.settings(base);
        s.frozen_seed = Some(base.frozen_seed.unwrap_or(0x5EED));
        let fs = Instant::now();
        let mut store: Option<FrozenStore> = if entry.strategy == Strategy::Fixed {
            None
        } else {
            Some(prepared.build_frozen(&s)?)
        };
        let frozen_seconds = fs.elapsed().as_secs_f64();
        let mut images: Vec<Vec<f64>> = Vec::with_capacity(runs as usize);
        let mut time = Duration::ZERO;
        let mut cpu = Duration::ZERO;
        for seed in 1..=runs {
            s.seed = seed;
            let t0 = Instant::now();
            let c0 = cpu_time::ProcessTime::now();
            let img = match store.as_mut() {
                Some(f) => prepared.render_with_frozen(&s, f, |_| {})?,
                None => prepared.render(&s, |_| {})?,
            };
            time += t0.elapsed();
            cpu += c0.elapsed();
            images.push(img.image.iter().map(|p| f64::from(lum(*p))).collect());
            progress(&format!("{} run {seed}/{runs}", entry.label()));
        }
        let per = runs as usize / batches;
        let batch_variances: Vec<f64> = (0..batches)
            .map(|b| pixel_variance(&images[b * per..(b + 1) * per]))
            .collect();
        let npx = images[0].len().max(1);
        let mean = images.iter().flatten().sum::<f64>() / (images.len() * npx) as f64;
        let run_means = images
            .iter()
            .map(|i| i.iter().sum::<f64>() / npx as f64)
            .collect();
        out.push(Measurement {
            entry,
            variance: pixel_variance(&images),
            seconds: time.as_secs_f64() / runs as f64,
            cpu_seconds: cpu.as_secs_f64() / runs as f64,
            frozen_seconds,
            mean,
            batch_variances,
            run_means,
        });
    }
    Ok(out)
}

/// Mean over pixels of the per-pixel sample variance over `images`.
pub fn pixel_variance(images: &[Vec<f64>]) -> f64 {
    let n = images.len() as f64;
    let Some(first) = images.first() else {
        return 0.0;
    };
    let px = first.len();
    if px == 0 || images.len() < 2 {
        return 0.0;
    }
    (0..px)
        .map(|p| {
            let m = images.iter().map(|i| i[p]).sum::<f64>() / n;
            images.iter().map(|i| (i[p] - m).powi(2)).sum::<f64>() / (n - 1.0)
        })
        .sum::<f64>()
        / px as f64
}

/// The mean of `a` minus the mean of `b` over the same seeds, with the standard error of the
/// paired differences (common random numbers make it far smaller than either mean's).
pub fn paired_difference(a: &Measurement, b: &Measurement) -> (f64, f64) {
    let d: Vec<f64> = a
        .run_means
        .iter()
        .zip(&b.run_means)
        .map(|(x, y)| x - y)
        .collect();
    let n = d.len() as f64;
    if d.len() < 2 {
        return (a.mean - b.mean, f64::NAN);
    }
    let m = d.iter().sum::<f64>() / n;
    let var = d.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

/// The ratio `a/b` of two measurements' variances with its batch standard error.
pub fn variance_ratio(a: &Measurement, b: &Measurement) -> (f64, f64) {
    let r: Vec<f64> = a
        .batch_variances
        .iter()
        .zip(&b.batch_variances)
        .map(|(x, y)| x / y)
        .collect();
    let n = r.len() as f64;
    let m = r.iter().sum::<f64>() / n;
    if r.len() < 2 {
        return (a.variance / b.variance, f64::NAN);
    }
    let var = r.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (a.variance / b.variance, (var / n).sqrt())
}

/// A markdown table: variance relative to the first entry (± batch error), time per render,
/// and efficiency relative to the first entry.
pub fn table(ms: &[Measurement]) -> String {
    let mut s = String::from(
        "| strategy | variance vs first (equal samples) | s / render | CPU s / render | efficiency vs first (equal time) | efficiency (CPU time) | mean | mean − first (paired) |\n|---|---|---|---|---|---|---|---|\n",
    );
    let Some(first) = ms.first() else {
        return s;
    };
    for m in ms {
        let (r, se) = variance_ratio(m, first);
        let eff = (first.variance * first.seconds) / (m.variance * m.seconds);
        let eff_cpu = (first.variance * first.cpu_seconds) / (m.variance * m.cpu_seconds);
        let (d, dse) = paired_difference(m, first);
        s.push_str(&format!(
            "| {} | {:.3} ± {:.3} | {:.3} | {:.3} | {:.2} | {:.2} | {:.5} | {:+.2e} ± {:.1e} |\n",
            m.entry.label(),
            r,
            se,
            m.seconds,
            m.cpu_seconds,
            eff,
            eff_cpu,
            m.mean,
            d,
            dse
        ));
    }
    s
}
