//! Render sessions as the CLI runs them: a render with checkpoints, an optional reference
//! image, a progress bar, and the files beside the image (EXR, PNG, CSV, JSON); `converge`
//! (several strategies for the same budget, one CSV, an SVG plot); `reference` (a long
//! render to compare against). The files of one run are written as one set
//! ([`crate::output`]).

use std::path::{Path, PathBuf};
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;

use crate::compare::Entry;
use crate::image_io::{ImageError, RgbImage, encode_exr, encode_png, read_exr};
use crate::output::{OutputError, OutputSet};
use crate::render::{Prepared, RenderError, RenderOutput, RenderSettings, strategy_name};
use crate::report::{Checkpoint, Recorder, ReportError, Schedule, Window, plot_svg, to_csv};

/// A reference image that cannot be used (`--reference`).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReferenceError {
    /// It could not be read.
    #[error("--reference: {0}")]
    Read(#[source] ImageError),
    /// Its size is not the render's.
    #[error(
        "--reference {}: the image is {width}x{height}, the render is {render_width}x{render_height}",
        path.display()
    )]
    Size {
        /// The file.
        path: PathBuf,
        /// Its width.
        width: u32,
        /// Its height.
        height: u32,
        /// The render's width.
        render_width: u32,
        /// The render's height.
        render_height: u32,
    },
}

/// The outputs of a render could not be written ([`write_outputs`]); the old files are kept.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WriteError {
    /// The image could not be encoded.
    #[error(transparent)]
    Image(#[from] ImageError),
    /// The JSON summary could not be serialised.
    #[error("writing {}: {source}", path.display())]
    Json {
        /// The JSON file.
        path: PathBuf,
        /// serde_json's error.
        #[source]
        source: serde_json::Error,
    },
    /// A file could not be written.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// A reference image and where it came from.
#[derive(Clone, Debug)]
pub struct ReferenceImage {
    /// The file.
    pub path: PathBuf,
    /// Its pixels.
    pub image: RgbImage,
}

impl ReferenceImage {
    /// Reads `path` and checks it is `w × h`.
    ///
    /// # Errors
    /// A [`ReferenceError`]: the reader's error (missing, corrupt, truncated, no RGB
    /// channels), or a size mismatch, naming the file.
    pub fn load(path: &Path, w: u32, h: u32) -> Result<Self, ReferenceError> {
        let image = read_exr(path).map_err(ReferenceError::Read)?;
        if (image.width, image.height) != (w, h) {
            return Err(ReferenceError::Size {
                path: path.to_path_buf(),
                width: image.width,
                height: image.height,
                render_width: w,
                render_height: h,
            });
        }
        Ok(Self {
            path: path.to_path_buf(),
            image,
        })
    }
}

/// How a session reports.
#[derive(Clone, Debug)]
pub struct SessionOptions {
    /// Checkpoint schedule.
    pub schedule: Schedule,
    /// Optional pixel window for a second set of metrics.
    pub window: Option<Window>,
    /// No progress bar.
    pub quiet: bool,
    /// Label of the run (rows of the CSV).
    pub label: String,
}

fn progress_bar(s: &RenderSettings, start: u32, quiet: bool, label: &str) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let (len, unit) = match (s.iterations, s.time) {
        (_, Some(t)) => (t.as_millis().max(1) as u64, "ms"),
        (Some(n), None) => (u64::from(n.saturating_sub(start).max(1)), "iterations"),
        (None, None) => (1, "iterations"),
    };
    let pb = ProgressBar::new(len);
    let template = format!(
        "{label} {{spinner}} [{{elapsed_precise}}] {{bar:30}} {{pos}}/{{len}} {unit} (eta {{eta}}) {{msg}}"
    );
    if let Ok(style) = ProgressStyle::with_template(&template) {
        pb.set_style(style);
    }
    pb
}

/// Renders with checkpoints (and a progress bar unless `quiet`).
///
/// # Errors
/// The render's error.
pub fn render_session(
    prepared: &Prepared<'_>,
    settings: &RenderSettings,
    reference: Option<&ReferenceImage>,
    opts: &SessionOptions,
) -> Result<(RenderOutput, Vec<Checkpoint>), RenderError> {
    render_session_from(prepared, settings, None, reference, opts)
}

/// [`render_session`] continuing `accum` ([`Prepared::render_from`]): a part of a split
/// render or a resumed one; `None` renders from iteration 0.
///
/// # Errors
/// The render's error.
pub fn render_session_from(
    prepared: &Prepared<'_>,
    settings: &RenderSettings,
    accum: Option<crate::accum::Accumulation>,
    reference: Option<&ReferenceImage>,
    opts: &SessionOptions,
) -> Result<(RenderOutput, Vec<Checkpoint>), RenderError> {
    let cam = &prepared.scene.desc.camera;
    let mut rec = Recorder::new(
        &opts.label,
        opts.schedule,
        reference.map(|r| r.image.pixels.as_slice()),
        opts.window,
        cam.width,
        if settings.method == crate::render::Method::Bdpm {
            settings.light_paths
        } else {
            0
        },
    );
    let (start, done) = accum.as_ref().map_or((0, 0), |a| (a.next(), a.count()));
    let pb = progress_bar(settings, start, opts.quiet, &opts.label);
    let timed = settings.time.is_some();
    let observe = |r: &crate::render::IterationReport<'_>| {
        if timed {
            pb.set_position(r.elapsed.as_millis() as u64);
        } else {
            pb.set_position(u64::from(r.iterations - done));
        }
        if let Some(row) = rec.observe(r) {
            let msg = match (row.reference, row.split_half_rmse) {
                (Some(e), _) => format!("it {} rmse {:.3e}", row.iterations, e.rmse),
                (None, Some(s)) => format!("it {} split-half rmse {s:.3e}", row.iterations),
                _ => format!("it {}", row.iterations),
            };
            pb.set_message(msg);
        }
    };
    let out = match accum {
        Some(a) => prepared.render_from(settings, a, observe)?,
        None => prepared.render(settings, observe)?,
    };
    pb.finish_and_clear();
    Ok((out, rec.rows))
}

/// Comment lines for a CSV: what was rendered, and with which reference.
pub fn describe(
    prepared: &Prepared<'_>,
    settings: &RenderSettings,
    reference: Option<&ReferenceImage>,
) -> Vec<String> {
    let cam = &prepared.scene.desc.camera;
    vec![
        format!(
            "scene {} ({}x{}), method {}, BDD {}, strategy {}, r {} alpha {}, {} light paths/iteration, {} spp, seed {}, {} threads",
            prepared.scene.source,
            cam.width,
            cam.height,
            crate::render::method_name(settings.method),
            settings.bdd,
            strategy_name(settings.strategy),
            settings.radius,
            settings.alpha,
            settings.light_paths,
            settings.samples_per_pixel,
            settings.seed,
            settings.threads
        ),
        match reference {
            Some(r) => format!(
                "reference {} ({}x{}); rel_mse epsilon {}; {} reference pixels not finite, left out of every metric",
                r.path.display(),
                r.image.width,
                r.image.height,
                crate::report::REL_MSE_EPSILON,
                crate::report::non_finite_pixels(&r.image.pixels)
            ),
            None => "no reference: errors are split-half estimates (noise only, no bias)".into(),
        },
    ]
}

/// Version of the JSON summary's layout (raised when a field changes meaning or goes).
pub const SUMMARY_SCHEMA: u32 = 1;

/// Seconds per pass, in the JSON summary.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PassSeconds {
    /// The whole render.
    pub total: f64,
    /// The BVH build.
    pub bvh_build: f64,
    /// Light passes.
    pub light_pass: f64,
    /// Grid builds.
    pub grid_build: f64,
    /// Camera passes.
    pub camera_pass: f64,
}

/// Photons stored per kind, in the JSON summary.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PhotonCounts {
    /// DIRECT photons.
    pub direct: u64,
    /// CAUSTIC photons.
    pub caustic: u64,
    /// DIFFUSE photons.
    pub diffuse: u64,
}

/// The `summary` of a render's JSON file (and of `bdpm render --json`): what was rendered,
/// how, what it cost and the last checkpoint. One type, serialised by serde.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RenderSummary {
    /// [`SUMMARY_SCHEMA`].
    pub schema: u32,
    /// The crate version of the binary.
    pub bdpm_version: &'static str,
    /// Target and SIMD features of the binary.
    pub isa: String,
    /// `builtin:NAME` or the scene file.
    pub scene: String,
    /// The reference image, if any.
    pub reference: Option<String>,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// `bdpm` or `pt`.
    pub method: &'static str,
    /// BDD M.
    pub bdd: u32,
    /// Gather radius r_0.
    pub radius: f32,
    /// Radius reduction exponent.
    pub alpha: f32,
    /// The strategy as `--strategy` names it.
    pub strategy: String,
    /// The continuation rule as `--continuation` names it.
    pub continuation: String,
    /// The weights as `--weights` names them.
    pub weights: &'static str,
    /// The roulette's exchange rate λ of the last iteration (0 without the roulette).
    pub roulette_lambda: f32,
    /// Weight-memo entries filled, of its slots (0 and 0 without the memo).
    pub memo_entries: usize,
    /// Weight-memo slots.
    pub memo_slots: usize,
    /// Frozen-map photons.
    pub frozen_photons: u64,
    /// Frozen-map light paths N′.
    pub frozen_paths: u64,
    /// Frozen-map radius r′.
    pub frozen_radius: f32,
    /// Frozen-map build time.
    pub frozen_build_seconds: f64,
    /// Camera samples retraced with a larger weight scratch.
    pub retraced_samples: u64,
    /// N per iteration.
    pub light_paths_per_iteration: u64,
    /// Samples per pixel per iteration.
    pub spp: u32,
    /// Worker threads.
    pub threads: usize,
    /// Seed.
    pub seed: u64,
    /// Iterations done.
    pub iterations: u32,
    /// Time per pass.
    pub seconds: PassSeconds,
    /// Photons per kind.
    pub photons: PhotonCounts,
    /// Light rays traced.
    pub light_rays: u64,
    /// Light paths ended by a guard.
    pub truncated_light_paths: u64,
    /// Light chunks retraced at the exact size.
    pub retraced_chunks: u64,
    /// Camera samples.
    pub camera_samples: u64,
    /// What the scene let the renderer leave out.
    pub left_out: Vec<String>,
    /// Stopped by a signal.
    pub interrupted: bool,
    /// The last checkpoint.
    pub last_checkpoint: Option<Checkpoint>,
}

impl RenderSummary {
    /// The summary of `output`, rendered from `source` with `s`.
    pub fn new(
        source: &str,
        reference: Option<&ReferenceImage>,
        s: &RenderSettings,
        output: &RenderOutput,
        last_checkpoint: Option<&Checkpoint>,
        isa: String,
    ) -> Self {
        let st = &output.stats;
        Self {
            schema: SUMMARY_SCHEMA,
            bdpm_version: env!("CARGO_PKG_VERSION"),
            isa,
            scene: source.to_string(),
            reference: reference.map(|r| r.path.display().to_string()),
            width: output.width,
            height: output.height,
            method: crate::render::method_name(s.method),
            bdd: s.bdd,
            radius: s.radius,
            alpha: s.alpha,
            strategy: strategy_name(s.strategy),
            continuation: crate::render::continuation_name(s.continuation),
            weights: crate::render::weights_name(s.weights),
            roulette_lambda: st.roulette_lambda,
            memo_entries: st.memo_entries,
            memo_slots: st.memo_slots,
            frozen_photons: st.frozen_photons,
            frozen_paths: st.frozen_paths,
            frozen_radius: st.frozen_radius,
            frozen_build_seconds: st.frozen_build.as_secs_f64(),
            retraced_samples: st.retraced_samples,
            light_paths_per_iteration: s.light_paths,
            spp: s.samples_per_pixel,
            threads: s.threads,
            seed: s.seed,
            iterations: st.iterations,
            seconds: PassSeconds {
                total: st.total.as_secs_f64(),
                bvh_build: st.bvh_build.as_secs_f64(),
                light_pass: st.light_pass.as_secs_f64(),
                grid_build: st.grid_build.as_secs_f64(),
                camera_pass: st.camera_pass.as_secs_f64(),
            },
            photons: PhotonCounts {
                direct: st.photons_by_kind[0],
                caustic: st.photons_by_kind[1],
                diffuse: st.photons_by_kind[2],
            },
            light_rays: st.light.rays,
            truncated_light_paths: st.light.truncated,
            retraced_chunks: st.retraced_chunks,
            camera_samples: st.camera_samples,
            left_out: st.left_out.clone(),
            interrupted: st.interrupted,
            last_checkpoint: last_checkpoint.cloned(),
        }
    }
}

/// The files a render writes beside `out` (`.exr`, `.png`, `.csv`, `.json`).
#[derive(Clone, Debug)]
pub struct Written {
    /// Linear float RGB.
    pub exr: PathBuf,
    /// sRGB preview.
    pub png: PathBuf,
    /// Checkpoints.
    pub csv: PathBuf,
    /// Summary and checkpoints.
    pub json: PathBuf,
}

/// The extensions of a render's outputs, in the order they are written.
pub const RENDER_OUTPUTS: [&str; 4] = ["exr", "png", "csv", "json"];

/// The extension of the accumulation file written beside a render's outputs
/// ([`crate::accum`]).
pub const ACCUM_EXTENSION: &str = "accum";

/// [`RENDER_OUTPUTS`] and [`ACCUM_EXTENSION`].
pub const RENDER_OUTPUTS_WITH_ACCUM: [&str; 5] = ["exr", "png", "csv", "json", ACCUM_EXTENSION];

/// Writes the image, its preview, the checkpoints as CSV and the summary + checkpoints as
/// JSON beside `out`, as one set ([`crate::output::OutputSet`]): all four replace the old
/// files together, or none does. A render stopped by a signal is marked in both the CSV
/// (a comment line) and the JSON (`"interrupted": true`).
///
/// # Errors
/// A [`WriteError`] naming the file that could not be written; the old files are then kept.
pub fn write_outputs(
    out: &Path,
    output: &RenderOutput,
    rows: &[Checkpoint],
    comments: &[String],
    summary: serde_json::Value,
) -> Result<Written, WriteError> {
    write_outputs_with(out, output, rows, comments, summary, AccumOutput::Keep)
}

/// What [`write_outputs_with`] does with the accumulation file beside `out` (`.accum`).
#[derive(Clone, Debug)]
pub enum AccumOutput {
    /// Leave any existing one alone (`bdpm reference`).
    Keep,
    /// Write these bytes ([`crate::accum::encode_accum`]) in the set.
    Write(Vec<u8>),
    /// Remove an existing one when the set is committed: it would describe another render
    /// than the new image.
    RemoveStale,
}

/// [`write_outputs`], and the accumulation file as `accum` says, in the same set.
///
/// # Errors
/// As [`write_outputs`].
pub fn write_outputs_with(
    out: &Path,
    output: &RenderOutput,
    rows: &[Checkpoint],
    comments: &[String],
    summary: serde_json::Value,
    accum: AccumOutput,
) -> Result<Written, WriteError> {
    let w = Written {
        exr: out.with_extension("exr"),
        png: out.with_extension("png"),
        csv: out.with_extension("csv"),
        json: out.with_extension("json"),
    };
    let mut comments = comments.to_vec();
    if output.stats.interrupted {
        comments.push(format!(
            "interrupted by a signal after {} iterations: the image holds the completed ones",
            output.stats.iterations
        ));
    }
    let encoding = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ImageError::Encode { path, source }
    };
    let exr = encode_exr(output.width, output.height, &output.image).map_err(encoding(&w.exr))?;
    let png = encode_png(output.width, output.height, &output.image).map_err(encoding(&w.png))?;
    let doc = json!({
        "summary": summary,
        "interrupted": output.stats.interrupted,
        "comments": comments,
        "checkpoints": rows,
    });
    let text = serde_json::to_string_pretty(&doc).map_err(|source| WriteError::Json {
        path: w.json.clone(),
        source,
    })?;
    let mut set = OutputSet::new();
    set.stage(&w.exr, &exr)?;
    set.stage(&w.png, &png)?;
    set.stage(&w.csv, to_csv(rows, &comments).as_bytes())?;
    set.stage(&w.json, text.as_bytes())?;
    let accum_path = out.with_extension(ACCUM_EXTENSION);
    match accum {
        AccumOutput::Keep => {}
        AccumOutput::Write(bytes) => set.stage(&accum_path, &bytes)?,
        AccumOutput::RemoveStale => set.remove_on_commit(&accum_path),
    }
    set.commit()?;
    Ok(w)
}

/// One strategy's result in a convergence study.
#[derive(Clone, Debug)]
pub struct Series {
    /// The entry.
    pub entry: Entry,
    /// Its checkpoints.
    pub rows: Vec<Checkpoint>,
    /// Its final image.
    pub output: RenderOutput,
}

/// Renders every entry with the same budget (`settings.time` or `settings.iterations`) and
/// records its checkpoints.
///
/// # Errors
/// A render's error.
pub fn converge(
    prepared: &Prepared<'_>,
    settings: &RenderSettings,
    entries: &[Entry],
    reference: Option<&ReferenceImage>,
    opts: &SessionOptions,
) -> Result<Vec<Series>, RenderError> {
    let mut out = Vec::new();
    for &entry in entries {
        let s = entry.settings(settings);
        let o = SessionOptions {
            label: entry.label(),
            ..opts.clone()
        };
        let (output, rows) = render_session(prepared, &s, reference, &o)?;
        out.push(Series {
            entry,
            rows,
            output,
        });
        if crate::interrupt::requested() {
            break;
        }
    }
    Ok(out)
}

/// The convergence plot: error (reference RMSE, else split-half RMSE) against wall seconds,
/// one line per strategy.
///
/// # Errors
/// [`ReportError::NothingToPlot`] if there is nothing to plot.
pub fn convergence_svg(
    scene: &str,
    series: &[Series],
    with_reference: bool,
) -> Result<String, ReportError> {
    let data: Vec<(String, Vec<(f64, f64)>)> = series
        .iter()
        .map(|s| {
            (
                s.entry.label(),
                s.rows
                    .iter()
                    .filter_map(|r| r.plotted_error().map(|e| (r.wall_seconds, e)))
                    .collect(),
            )
        })
        .collect();
    let y = if with_reference {
        "RMSE vs reference"
    } else {
        "split-half RMSE estimate"
    };
    plot_svg(&data, &format!("{scene}: error against time"), y)
}

/// A budget for `reference`: `time` seconds of BDPM with a shrinking radius (α = 2/3, so the
/// kernel bias vanishes as the iterations grow), from the scene's settings.
pub fn reference_settings(scene_settings: &RenderSettings, time: Duration) -> RenderSettings {
    let mut s = scene_settings.clone();
    s.alpha = 2.0 / 3.0;
    s.time = Some(time);
    s.iterations = None;
    s.seed = scene_settings.seed ^ 0x00C0_FFEE;
    s
}
