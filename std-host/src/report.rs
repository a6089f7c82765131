//! Error against run time: error metrics against a reference image, the split-half
//! noise estimate when there is none, checkpoints on a schedule, CSV / JSON / SVG output.
//!
//! * **Metrics** over the image or a pixel window, on linear RGB (every channel of every
//!   pixel counts once): RMSE `√(mean (x − r)²)`, relative MSE `mean (x − r)²/(r² + ε)` with
//!   [`REL_MSE_EPSILON`] = 10⁻² (the usual guard for dark pixels), and MAE `mean |x − r|`;
//!   beside them two that separate speckles from blotches: the **block relative error**, the
//!   RMS over blocks of [`BLOCK_SIDE`]² pixels of `(m − m_r)/m_r` (m the block's mean
//!   luminance; blocks with `m_r ≤` [`BLOCK_MIN_MEAN`] left out) — low-frequency error that
//!   a few bright pixels hardly move —, and the **trimmed RMSE**, the RMSE without the
//!   [`TRIM_FRACTION`] of pixels with the largest squared error (outliers, fireflies).
//! * **Split-half estimate** without a reference: the render keeps the sums of its even and
//!   odd iterations apart (two independent half-images A, B with n_a, n_b iterations). For
//!   unbiased noise of per-iteration variance σ², `E[(A − B)²] = σ²(1/n_a + 1/n_b)` and the
//!   full mean has variance σ²/(n_a + n_b), so the RMSE estimate of the mean image is
//!   `√(mean (A − B)² / ((n_a + n_b)(1/n_a + 1/n_b)))`. It sees noise only, not bias.
//! * **Checkpoints**: `doubling` (iterations 1, 2, 4, 8, …), `every:N` iterations or
//!   `seconds:S`, plus always the last iteration.
//! * **Files** are written to a temporary sibling and renamed (as the images), so an
//!   interrupted run never leaves a half-written file in place of a good one.

use std::path::Path;

use plotters::prelude::*;
use serde::Serialize;

use crate::image_io::atomic_write_bytes;
use crate::output::OutputError;

/// ε of the relative MSE: `(x − r)²/(r² + ε)`.
pub const REL_MSE_EPSILON: f64 = 1e-2;

/// Edge in pixels of the blocks of the block relative error.
pub const BLOCK_SIDE: u32 = 32;

/// Reference block means at or below this are left out of the block relative error.
pub const BLOCK_MIN_MEAN: f64 = 1e-6;

/// Share of pixels (largest squared error first) the trimmed RMSE leaves out: 0.1 %.
pub const TRIM_FRACTION: f64 = 1e-3;

/// A window or checkpoint schedule that does not parse, or a plot that cannot be drawn.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// Not comma-separated pixel numbers.
    #[error("window '{text}': expected x0,y0,x1,y1 (pixels)")]
    WindowSyntax {
        /// The text given.
        text: String,
        /// The number that did not parse.
        #[source]
        source: std::num::ParseIntError,
    },
    /// Not four numbers.
    #[error("window '{text}': expected four numbers x0,y0,x1,y1")]
    WindowArity {
        /// The text given.
        text: String,
    },
    /// Empty or outside the image.
    #[error("window '{text}': expected x0 < x1 <= {width} and y0 < y1 <= {height}")]
    WindowBounds {
        /// The text given.
        text: String,
        /// The image width.
        width: u32,
        /// The image height.
        height: u32,
    },
    /// Not a schedule.
    #[error("checkpoints '{text}': expected doubling, every:N (N ≥ 1) or seconds:S (S > 0)")]
    Schedule {
        /// The text given.
        text: String,
    },
    /// No point with positive seconds and error.
    #[error("plot: no positive (seconds, error) points")]
    NothingToPlot,
    /// plotters failed to draw.
    #[error(transparent)]
    Plot(#[from] plotters::drawing::DrawingAreaErrorKind<std::io::Error>),
}

/// A pixel window `[x0, x1) × [y0, y1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Window {
    /// Left (inclusive).
    pub x0: u32,
    /// Top (inclusive).
    pub y0: u32,
    /// Right (exclusive).
    pub x1: u32,
    /// Bottom (exclusive).
    pub y1: u32,
}

impl Window {
    /// Parses `x0,y0,x1,y1` and checks it against a `w × h` image.
    ///
    /// # Errors
    /// A [`ReportError`] naming the value.
    pub fn parse(text: &str, w: u32, h: u32) -> Result<Self, ReportError> {
        let v: Vec<u32> = text
            .split(',')
            .map(|t| t.trim().parse::<u32>())
            .collect::<Result<_, _>>()
            .map_err(|source| ReportError::WindowSyntax {
                text: text.into(),
                source,
            })?;
        let [x0, y0, x1, y1] = v[..] else {
            return Err(ReportError::WindowArity { text: text.into() });
        };
        if !(x0 < x1 && y0 < y1 && x1 <= w && y1 <= h) {
            return Err(ReportError::WindowBounds {
                text: text.into(),
                width: w,
                height: h,
            });
        }
        Ok(Self { x0, y0, x1, y1 })
    }

    fn pixels(&self, w: u32) -> impl Iterator<Item = usize> + '_ {
        (self.y0..self.y1).flat_map(move |y| (self.x0..self.x1).map(move |x| (y * w + x) as usize))
    }
}

/// Error of an image against a reference.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ErrorMetrics {
    /// Root mean squared error.
    pub rmse: f64,
    /// Relative MSE (ε = [`REL_MSE_EPSILON`]).
    pub rel_mse: f64,
    /// Mean absolute error.
    pub mae: f64,
    /// RMS relative error of [`BLOCK_SIDE`]² block mean luminances (0 when no block counts).
    pub block_rel_error: f64,
    /// RMSE without the [`TRIM_FRACTION`] of pixels with the largest error.
    pub trimmed_rmse: f64,
}

/// Metrics of `image` against `reference` (both `w × h`, row-major) over `window` (or the
/// whole image). Reference pixels with a non-finite channel are left out (the CLI counts them
/// and says so in the CSV, [`non_finite_pixels`]).
pub fn errors(
    image: &[[f32; 3]],
    reference: &[[f32; 3]],
    w: u32,
    window: Option<Window>,
) -> ErrorMetrics {
    let h = (image.len() / w.max(1) as usize) as u32;
    let win = window.unwrap_or(Window {
        x0: 0,
        y0: 0,
        x1: w,
        y1: h,
    });
    let (mut se, mut rel, mut ae, mut n) = (0.0f64, 0.0f64, 0.0f64, 0usize);
    // Per-pixel squared error (summed over channels) for the trimmed RMSE, and per-block
    // luminance sums (image, reference) for the block error.
    let mut pixel_se: Vec<f64> = Vec::new();
    let bw = (win.x1.saturating_sub(win.x0)).div_ceil(BLOCK_SIDE) as usize;
    let bh = (win.y1.saturating_sub(win.y0)).div_ceil(BLOCK_SIDE) as usize;
    let mut blocks = vec![(0.0f64, 0.0f64); bw * bh];
    let lum = |c: &[f32; 3]| {
        0.2126 * f64::from(c[0]) + 0.7152 * f64::from(c[1]) + 0.0722 * f64::from(c[2])
    };
    for y in win.y0..win.y1 {
        for x in win.x0..win.x1 {
            let i = (y * w + x) as usize;
            let (Some(p), Some(r)) = (image.get(i), reference.get(i)) else {
                continue;
            };
            if !r.iter().all(|c| c.is_finite()) {
                continue;
            }
            let mut pse = 0.0;
            for c in 0..3 {
                let d = f64::from(p[c]) - f64::from(r[c]);
                se += d * d;
                pse += d * d;
                rel += d * d / (f64::from(r[c]).powi(2) + REL_MSE_EPSILON);
                ae += d.abs();
                n += 1;
            }
            pixel_se.push(pse);
            let b =
                ((y - win.y0) / BLOCK_SIDE) as usize * bw + ((x - win.x0) / BLOCK_SIDE) as usize;
            if let Some(acc) = blocks.get_mut(b) {
                acc.0 += lum(p);
                acc.1 += lum(r);
            }
        }
    }
    // Block error: the block's pixel count cancels in the ratio of sums.
    let (mut bsum, mut bcount) = (0.0f64, 0usize);
    for &(m, mr) in &blocks {
        if mr > BLOCK_MIN_MEAN * f64::from(BLOCK_SIDE * BLOCK_SIDE) && m.is_finite() {
            bsum += ((m - mr) / mr).powi(2);
            bcount += 1;
        }
    }
    // Trimmed RMSE: leave out the ⌊TRIM_FRACTION · pixels⌋ largest per-pixel errors.
    let trim = (TRIM_FRACTION * pixel_se.len() as f64) as usize;
    let kept = pixel_se.len() - trim;
    if trim > 0 && kept > 0 {
        pixel_se.select_nth_unstable_by(kept - 1, |a, b| a.total_cmp(b));
    }
    let trimmed: f64 = pixel_se.iter().take(kept).sum();
    let n = n.max(1) as f64;
    ErrorMetrics {
        rmse: (se / n).sqrt(),
        rel_mse: rel / n,
        mae: ae / n,
        block_rel_error: if bcount > 0 {
            (bsum / bcount as f64).sqrt()
        } else {
            0.0
        },
        trimmed_rmse: (trimmed / (3 * kept).max(1) as f64).sqrt(),
    }
}

/// The pixels of `image` with a NaN or infinite channel.
pub fn non_finite_pixels(image: &[[f32; 3]]) -> usize {
    image
        .iter()
        .filter(|p| !p.iter().all(|c| c.is_finite()))
        .count()
}

/// The split-half RMSE estimate of the mean image from the sums of the even and odd
/// iterations (module note); `None` before the second iteration.
pub fn split_half_rmse(
    halves: [&[[f64; 3]]; 2],
    iterations: u32,
    w: u32,
    window: Option<Window>,
) -> Option<f64> {
    let n_a = f64::from(iterations.div_ceil(2));
    let n_b = f64::from(iterations / 2);
    if n_b < 1.0 {
        return None;
    }
    let h = (halves[0].len() / w.max(1) as usize) as u32;
    let win = window.unwrap_or(Window {
        x0: 0,
        y0: 0,
        x1: w,
        y1: h,
    });
    let (mut sq, mut n) = (0.0f64, 0usize);
    for i in win.pixels(w) {
        let (Some(a), Some(b)) = (halves[0].get(i), halves[1].get(i)) else {
            continue;
        };
        for c in 0..3 {
            let d = a[c] / n_a - b[c] / n_b;
            sq += d * d;
            n += 1;
        }
    }
    let mean_sq = sq / n.max(1) as f64;
    Some((mean_sq / ((n_a + n_b) * (1.0 / n_a + 1.0 / n_b))).sqrt())
}

/// When to record a checkpoint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Schedule {
    /// Iterations 1, 2, 4, 8, ….
    Doubling,
    /// Every N iterations.
    Every(u32),
    /// Every S seconds of wall time.
    Seconds(f64),
}

impl Schedule {
    /// Parses `doubling`, `every:N` or `seconds:S`.
    ///
    /// # Errors
    /// [`ReportError::Schedule`] naming the value.
    pub fn parse(text: &str) -> Result<Self, ReportError> {
        let bad = || ReportError::Schedule { text: text.into() };
        if text == "doubling" {
            return Ok(Self::Doubling);
        }
        if let Some(n) = text.strip_prefix("every:") {
            return n
                .parse::<u32>()
                .ok()
                .filter(|&n| n >= 1)
                .map(Self::Every)
                .ok_or_else(bad);
        }
        if let Some(s) = text.strip_prefix("seconds:") {
            return s
                .parse::<f64>()
                .ok()
                .filter(|s| s.is_finite() && *s > 0.0)
                .map(Self::Seconds)
                .ok_or_else(bad);
        }
        Err(bad())
    }

    /// True when iteration `it` (1-based) at `seconds` is a checkpoint, given the last
    /// checkpoint's time.
    pub fn due(&self, it: u32, seconds: f64, last_seconds: f64) -> bool {
        match *self {
            Self::Doubling => it.is_power_of_two(),
            Self::Every(n) => it.is_multiple_of(n),
            Self::Seconds(s) => seconds - last_seconds >= s,
        }
    }
}

/// One checkpoint of a render.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Checkpoint {
    /// Label of the run (strategy) — for `converge`, which writes several runs to one file.
    pub run: String,
    /// Iterations done.
    pub iterations: u32,
    /// Wall time, seconds since the render started.
    pub wall_seconds: f64,
    /// Process CPU time, seconds since the render started (all threads).
    pub cpu_seconds: f64,
    /// Light paths traced so far.
    pub light_paths: u64,
    /// Camera samples traced so far.
    pub camera_samples: u64,
    /// Error against the reference, if one was given.
    pub reference: Option<ErrorMetrics>,
    /// Error against the reference over the window, if both were given.
    pub window: Option<ErrorMetrics>,
    /// Split-half RMSE estimate (from the second iteration on).
    pub split_half_rmse: Option<f64>,
}

impl Checkpoint {
    /// The error a plot shows: reference RMSE if there is one, else the split-half estimate.
    pub fn plotted_error(&self) -> Option<f64> {
        self.reference.map(|e| e.rmse).or(self.split_half_rmse)
    }
}

const CSV_HEADER: &str = "run,iterations,wall_seconds,cpu_seconds,light_paths,camera_samples,rmse,rel_mse,mae,window_rmse,window_rel_mse,window_mae,split_half_rmse,block_rel_error,trimmed_rmse";

fn opt(v: Option<f64>) -> String {
    v.map_or(String::new(), |x| format!("{x:.9e}"))
}

/// The checkpoints as CSV (`#` comment lines first: what was rendered, which reference).
pub fn to_csv(rows: &[Checkpoint], comments: &[String]) -> String {
    let mut s = String::new();
    for c in comments {
        s.push_str(&format!("# {c}\n"));
    }
    s.push_str(CSV_HEADER);
    s.push('\n');
    for r in rows {
        s.push_str(&format!(
            "{},{},{:.6},{:.6},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.run.replace(',', ";"),
            r.iterations,
            r.wall_seconds,
            r.cpu_seconds,
            r.light_paths,
            r.camera_samples,
            opt(r.reference.map(|e| e.rmse)),
            opt(r.reference.map(|e| e.rel_mse)),
            opt(r.reference.map(|e| e.mae)),
            opt(r.window.map(|e| e.rmse)),
            opt(r.window.map(|e| e.rel_mse)),
            opt(r.window.map(|e| e.mae)),
            opt(r.split_half_rmse),
            opt(r.reference.map(|e| e.block_rel_error)),
            opt(r.reference.map(|e| e.trimmed_rmse)),
        ));
    }
    s
}

/// Writes `text` to `path` atomically.
///
/// # Errors
/// An [`OutputError`] naming the file.
pub fn write_text(path: &Path, text: &str) -> Result<(), OutputError> {
    atomic_write_bytes(path, text.as_bytes())
}

/// A log–log SVG plot of error against seconds, one line (with markers) per series, a legend
/// and axis labels, through `plotters`' SVG backend.
///
/// # Errors
/// [`ReportError::NothingToPlot`], or [`ReportError::Plot`] if the drawing fails.
pub fn plot_svg(
    series: &[(String, Vec<(f64, f64)>)],
    title: &str,
    y_label: &str,
) -> Result<String, ReportError> {
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|(_, v)| v.iter().copied())
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
        .collect();
    if pts.is_empty() {
        return Err(ReportError::NothingToPlot);
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in &pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let (x0, x1) = (x0 / 1.5, x1 * 1.5);
    let (y0, y1) = (y0 / 1.5, y1 * 1.5);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (800, 560)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("wall time (s)")
            .y_desc(y_label)
            .draw()?;
        for (i, (name, v)) in series.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            let data: Vec<(f64, f64)> = v
                .iter()
                .copied()
                .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
                .collect();
            chart
                .draw_series(LineSeries::new(data.clone(), color.stroke_width(2)))?
                .label(name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            chart.draw_series(data.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        root.present()?;
    }
    Ok(svg)
}

/// Records checkpoints of one render from its per-iteration reports.
#[derive(Debug)]
pub struct Recorder<'a> {
    /// Label written in each row's `run` column.
    pub run: String,
    schedule: Schedule,
    reference: Option<&'a [[f32; 3]]>,
    window: Option<Window>,
    width: u32,
    light_paths_per_iteration: u64,
    cpu_start: cpu_time::ProcessTime,
    last_seconds: f64,
    /// The checkpoints so far.
    pub rows: Vec<Checkpoint>,
}

impl<'a> Recorder<'a> {
    /// A recorder for a `width`-wide render with `light_paths_per_iteration` light paths per
    /// iteration (0 for the path tracer), comparing against `reference` if given (same size,
    /// checked by the caller). Start it right before the render: CPU time counts from here.
    pub fn new(
        run: &str,
        schedule: Schedule,
        reference: Option<&'a [[f32; 3]]>,
        window: Option<Window>,
        width: u32,
        light_paths_per_iteration: u64,
    ) -> Self {
        Self {
            run: run.into(),
            schedule,
            reference,
            window,
            width,
            light_paths_per_iteration,
            cpu_start: cpu_time::ProcessTime::now(),
            last_seconds: 0.0,
            rows: Vec::new(),
        }
    }

    /// Looks at one iteration's report; records a checkpoint when the schedule says so, and
    /// always at the last iteration. Returns the new row, if any.
    pub fn observe(&mut self, r: &crate::render::IterationReport<'_>) -> Option<&Checkpoint> {
        let secs = r.elapsed.as_secs_f64();
        if !(r.last || self.schedule.due(r.iterations, secs, self.last_seconds)) {
            return None;
        }
        self.last_seconds = secs;
        let (reference, window) = match self.reference {
            Some(refimg) => {
                let mean = r.accum.mean_image();
                (
                    Some(errors(&mean, refimg, self.width, None)),
                    self.window
                        .map(|w| errors(&mean, refimg, self.width, Some(w))),
                )
            }
            None => (None, None),
        };
        self.rows.push(Checkpoint {
            run: self.run.clone(),
            iterations: r.iterations,
            wall_seconds: secs,
            cpu_seconds: self.cpu_start.elapsed().as_secs_f64(),
            light_paths: self.light_paths_per_iteration * u64::from(r.iterations),
            camera_samples: r.stats.camera_samples,
            reference,
            window,
            split_half_rmse: r.accum.split_half_rmse(self.window),
        });
        self.rows.last()
    }
}
