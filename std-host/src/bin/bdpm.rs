//! The `bdpm` command line.
// The doc comments below are clap's help text, where `roulette[:FLOOR]` is option syntax,
// not an intra-doc link.
#![allow(rustdoc::broken_intra_doc_links)]

use std::path::PathBuf;
use std::process::ExitCode;

use bdpm_host::accel::BuildQuality;
use bdpm_host::bench_rays::{Kernel, MeshChoice, RayKind, Setup, measure};
use bdpm_host::error::{CompareError, MemoryError, OutputError, ReportError, SettingsError};
use bdpm_host::{interrupt, preview};
use clap::{Parser, Subcommand};

/// What a command failed on: a flag the CLI itself refuses, a host error about a flag (the
/// flag's dashes added), or any other host error as it is.
#[derive(Debug, thiserror::Error)]
enum CliError {
    /// A host error, printed as it is.
    #[error(transparent)]
    Host(#[from] bdpm_host::Error),
    /// A setting or strategy refused: the host names it without the dashes.
    #[error("--{0}")]
    Settings(#[source] SettingsError),
    /// `--window` or `--checkpoints` refused.
    #[error("--{0}")]
    Report(#[source] ReportError),
    /// `--max-memory` refused.
    #[error("--{0}")]
    MaxMemory(#[source] MemoryError),
    /// An entry of `--strategies` refused.
    #[error("--strategies {0}")]
    Strategies(#[source] CompareError),
    /// An output of `--out` (or the default) cannot be written.
    #[error("--out: {0}")]
    Out(#[source] OutputError),
    /// `scenes --export` of a name that is neither a built-in scene nor a file.
    #[error(
        "--export '{0}': not a built-in scene ({names}) and no such file",
        names = bdpm_host::scene::builtin::NAMES.join(", ")
    )]
    Export(String),
    /// `-D` or `--lenient` with a scene that is not Mitsuba XML.
    #[error("{0}: -D and --lenient apply to Mitsuba XML scenes (.xml files)")]
    XmlOnly(String),
    /// `bench-rays --mesh` that is neither a built-in mesh nor a file.
    #[error("--mesh '{0}': expected sphere, soup, cornell or an existing OBJ file")]
    Mesh(String),
    /// `bench-rays --count 0`.
    #[error("--count 0: need at least one ray")]
    NoRays,
    /// `bench-rays --threads` out of range.
    #[error("--threads {0}: expected 1 to 1024")]
    Threads(usize),
    /// `bench-rays --embree-threads` out of range.
    #[cfg(feature = "embree")]
    #[error("--embree-threads {0}: expected 0 (Embree's default) to 1024")]
    EmbreeThreads(usize),
    /// `compare --side` out of range.
    #[error("--side {0}: expected 4 to 4096")]
    Side(u32),
    /// `--time` out of range.
    #[error("--time {0}: expected seconds in (0, 1e7) (1e7 s is about 115 days)")]
    Time(f64),
    /// `--frozen-photons 0`.
    #[error("--frozen-photons 0: expected at least 1")]
    FrozenPhotons,
    /// `--frozen-radius` not finite and positive.
    #[error("--frozen-radius {0}: expected a finite value > 0")]
    FrozenRadius(f32),
    /// `reference` without `--time`.
    #[error("reference: give --time SECONDS (the render's length)")]
    ReferenceTime,
    /// JSON output could not be made.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// `converge`/`reference` given a range or a part.
    #[error("{0}: renders iterations 0..N only; --iterations A..B and --part are for `render`")]
    RangeNotHere(&'static str),
    /// `--part` without an iteration budget to split.
    #[error(
        "--part: needs the whole render's iterations (--iterations N or A..B), not only --time"
    )]
    PartNeedsIterations,
    /// `--resume` of a time-budget render without a new `--time`.
    #[error(
        "--resume {}: it was a --time render (no iteration target); give --time SECONDS for this session",
        path.display()
    )]
    ResumeNeedsTime {
        /// The file.
        path: PathBuf,
    },
    /// `--resume` with a scene that is not the one the sums were rendered from.
    #[error(
        "--resume {}: the scene or this binary differs from the one it was rendered with ({differences})",
        path.display()
    )]
    ResumeMismatch {
        /// The file.
        path: PathBuf,
        /// What differs.
        differences: String,
    },
}

/// Every host error type reaches [`CliError::Host`] through [`bdpm_host::Error`].
macro_rules! from_host {
    ($($t:ty),* $(,)?) => {
        $(impl From<$t> for CliError {
            fn from(e: $t) -> Self {
                Self::Host(e.into())
            }
        })*
    };
}

from_host!(
    bdpm_host::error::BenchError,
    bdpm_host::error::BvhError,
    bdpm_host::error::CompareError,
    bdpm_host::error::MemoryError,
    bdpm_host::error::OutputError,
    bdpm_host::error::PreviewError,
    bdpm_host::error::ReferenceError,
    bdpm_host::error::RenderError,
    bdpm_host::error::ReportError,
    bdpm_host::error::SceneError,
    bdpm_host::error::SignalError,
    bdpm_host::error::WriteError,
    bdpm_host::error::XmlError,
    bdpm_host::error::DefineError,
    bdpm_host::error::AccumError,
    bdpm_host::error::MergeError,
    bdpm_host::error::PartError,
    toml::ser::Error,
);

/// Writes one line to standard output. A closed pipe (`bdpm check x | head -1`) ends the
/// process quietly with status 0, as other command-line tools do, instead of the panic of
/// `println!`; any other write error is reported on stderr with status 1.
macro_rules! say {
    ($($t:tt)*) => {
        emit(format_args!("{}\n", format_args!($($t)*)))
    };
}

/// [`say!`] without the newline.
macro_rules! say_raw {
    ($($t:tt)*) => {
        emit(format_args!($($t)*))
    };
}

fn emit(args: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(args).and_then(|()| out.flush()) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("bdpm: writing to standard output: {e}");
        std::process::exit(1);
    }
}

#[derive(Parser)]
#[command(
    name = "bdpm",
    version,
    about = "Bidirectional photon mapping with variance-optimal BDD/BDD+1 MIS weights"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene with bidirectional photon mapping (or the reference path tracer) and
    /// write a linear float RGB EXR plus a PNG preview beside it.
    Render(RenderArgs),
    /// Add the accumulation files of the parts of one render exactly (the image has the bits
    /// of a single render of all their iterations) and write the image, PNG, a checkpoint
    /// row (CSV, JSON) and the merged sums beside --out.
    Merge {
        /// The parts' accumulation files (`NAME.accum`).
        #[arg(required = true)]
        parts: Vec<PathBuf>,
        /// Output EXR; `.png`, `.csv`, `.json` and `.accum` go beside it.
        #[arg(long)]
        out: PathBuf,
        /// Reference image to report the merged image's error against.
        #[arg(long)]
        reference: Option<PathBuf>,
        /// Merge an incomplete set (iterations missing), marking it incomplete.
        #[arg(long)]
        allow_gaps: bool,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Render each strategy for the same budget (--time or --iterations) and report error
    /// against time: one CSV, an SVG plot (log–log, one line per strategy) and a table.
    Converge {
        /// Entries, comma separated: fixed:M, optimal, optimal-box, balance, camis, constant:C;
        /// a mixed entry may add +always / +roulette[:FLOOR[:COST]] and +exact / +cached.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "fixed:1,fixed:2,balance,camis,optimal-box"
        )]
        strategies: Vec<String>,
        #[command(flatten)]
        render: RenderArgs,
    },
    /// Make a long reference render (BDPM with a shrinking radius, alpha = 2/3) for --time
    /// seconds; writes the EXR and a JSON sidecar saying how it was made.
    Reference {
        #[command(flatten)]
        render: RenderArgs,
    },
    /// Compare strategies at equal sample count: R independent renders each, per-pixel
    /// variance, time per render and efficiency (1/(variance × time)), as a markdown table.
    Compare {
        /// Built-in scene name or scene file (TOML or Mitsuba XML).
        #[arg(long, default_value = "svcm-point")]
        scene: String,
        /// The scene as a positional argument (instead of --scene).
        #[arg(value_name = "SCENE", conflicts_with = "scene")]
        scene_arg: Option<String>,
        #[command(flatten)]
        xml: XmlArgs,
        /// Entries, comma separated: fixed:M, optimal, optimal-box, balance, camis, constant:C;
        /// a mixed entry may add +always / +roulette[:FLOOR[:COST]] and +exact / +cached.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "fixed:1,fixed:2,balance,camis,optimal,optimal-box"
        )]
        strategies: Vec<String>,
        /// BDD M of the mixed entries (they mix M and M+1).
        #[arg(long, allow_negative_numbers = true, default_value_t = 1)]
        bdd: u32,
        /// Independent renders per entry.
        #[arg(long, allow_negative_numbers = true, default_value_t = 16)]
        runs: u64,
        /// Iterations per render.
        #[arg(long, allow_negative_numbers = true, default_value_t = 1)]
        iterations: u32,
        /// Light paths per iteration (default: the scene's).
        #[arg(long, allow_negative_numbers = true)]
        photons: Option<u64>,
        /// Gather radius (default: the scene's).
        #[arg(long, allow_negative_numbers = true)]
        radius: Option<f32>,
        /// Image side (square; default: the scene's size).
        #[arg(long, allow_negative_numbers = true)]
        side: Option<u32>,
        /// Worker threads (default: all cores).
        #[arg(long, allow_negative_numbers = true)]
        threads: Option<usize>,
        /// Owner of area/environment direct light.
        #[arg(long, value_enum, default_value = "nee")]
        direct: DirectArg,
        /// Continuation of the mixed entries without a `+...` suffix: roulette[:FLOOR[:COST]]
        /// or always.
        #[arg(long, default_value = "roulette")]
        continuation: String,
        /// Frozen-map inputs of the optimal weights: cached or exact.
        #[arg(long, default_value = "cached")]
        weights: String,
        /// Light paths of the frozen map (default: sized by the probe).
        #[arg(long, allow_negative_numbers = true)]
        frozen_photons: Option<u64>,
        /// Radius of the frozen map's sums (default: sized by the probe).
        #[arg(long, allow_negative_numbers = true)]
        frozen_radius: Option<f32>,
    },
    /// Trace the primary rays of a scene and write a normal-shaded EXR + PNG (geometry
    /// preview: albedo × eye-light cosine; `bdpm render` is the renderer).
    Preview {
        /// Built-in scene name (see `bdpm scenes`) or scene file (TOML or Mitsuba XML).
        #[arg(long, default_value = "svcm-point")]
        scene: String,
        /// The scene as a positional argument (instead of --scene).
        #[arg(value_name = "SCENE", conflicts_with = "scene")]
        scene_arg: Option<String>,
        /// Output path; `.exr` and `.png` are written beside each other (default:
        /// `<scene name>-preview.exr` in the current directory).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// List the built-in scenes, or print one as a scene file (`--export NAME > scene.toml`;
    /// a TOML or Mitsuba XML file exports the description it loads to).
    Scenes {
        /// Print this built-in scene or scene file as TOML instead of listing.
        #[arg(long)]
        export: Option<String>,
        #[command(flatten)]
        xml: XmlArgs,
    },
    /// Load a scene (built-in name, TOML or Mitsuba XML file), validate it and print what it
    /// contains.
    Check {
        /// Built-in name or scene file.
        scene: String,
        #[command(flatten)]
        xml: XmlArgs,
    },
    /// Measure ray throughput (Mrays/s) of every traversal kernel on one mesh and ray set.
    BenchRays {
        /// `sphere`, `soup`, `cornell` or the path of an OBJ file.
        #[arg(long, default_value = "sphere")]
        mesh: String,
        /// Ray set.
        #[arg(long, value_enum, default_value = "primary")]
        rays: RayKind,
        /// Thread counts to measure, comma separated.
        #[arg(long, value_delimiter = ',', default_value = "1")]
        threads: Vec<usize>,
        /// Image side of the primary rays.
        #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u32).range(4..=8192))]
        side: u32,
        /// Number of incoherent rays.
        #[arg(long, allow_negative_numbers = true, default_value_t = 1 << 20)]
        count: usize,
        /// obvhs build preset.
        #[arg(long, value_enum, default_value = "medium")]
        quality: BuildQuality,
        /// Timed passes per kernel (the best is reported).
        #[arg(long, allow_negative_numbers = true, default_value_t = 3)]
        passes: usize,
        /// Kernels to measure, comma separated (default: all).
        #[arg(long, value_enum, value_delimiter = ',')]
        kernels: Vec<Kernel>,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// Build threads of Embree's device (`threads=N`; 0 = Embree's default, all hardware
        /// threads). Traversal is single-threaded per `--threads` thread either way.
        #[cfg(feature = "embree")]
        #[arg(long, default_value_t = bdpm_host::bench_rays::EMBREE_BUILD_THREADS)]
        embree_threads: usize,
    },
}

/// Options of Mitsuba XML scenes.
#[derive(clap::Args, Clone, Default)]
struct XmlArgs {
    /// Mitsuba XML parameter NAME=VALUE (overrides the file's `default` elements; repeatable).
    #[arg(short = 'D', value_name = "NAME=VALUE")]
    define: Vec<String>,
    /// Mitsuba XML: replace what bdpm does not support by a stated substitute and warn,
    /// instead of refusing the scene.
    #[arg(long)]
    lenient: bool,
}

#[derive(clap::Args)]
struct RenderArgs {
    /// Built-in scene name (see `bdpm scenes`) or scene file (TOML or Mitsuba XML)
    /// [default: svcm-point; with --resume: the one the sums name].
    #[arg(long)]
    scene: Option<String>,
    /// The scene as a positional argument (instead of --scene).
    #[arg(value_name = "SCENE", conflicts_with = "scene")]
    scene_arg: Option<String>,
    #[command(flatten)]
    xml: XmlArgs,
    /// Estimator: `bdpm` (photon mapping, fixed BDD) or `pt` (reference path tracer).
    #[arg(long, value_enum, default_value = "bdpm")]
    method: MethodArg,
    /// Backward diffuse depth M (default: the scene's).
    #[arg(long, allow_negative_numbers = true)]
    bdd: Option<u32>,
    /// Gather radius r_0 in scene units (default: the scene's).
    #[arg(long, allow_negative_numbers = true)]
    radius: Option<f32>,
    /// Radius reduction exponent alpha in (0, 1]: r_t = r_0 (t+1)^((alpha-1)/2); 1 = fixed.
    #[arg(long, allow_negative_numbers = true, default_value_t = 1.0)]
    alpha: f32,
    /// Light paths per iteration (default: the scene's).
    #[arg(long, allow_negative_numbers = true)]
    photons: Option<u64>,
    /// Camera samples per pixel per iteration.
    #[arg(long, allow_negative_numbers = true, default_value_t = 1)]
    spp: u32,
    /// Iterations: N (0..N) or a range A..B of global iterations (default: the scene's N,
    /// unless --time is given). A range writes its exact sums to NAME.accum for `bdpm merge`.
    #[arg(long, allow_negative_numbers = true)]
    iterations: Option<String>,
    /// Render only part K of N of --iterations (N equal ranges; K from 1), or `auto`: K and N
    /// from a Slurm array (SLURM_ARRAY_TASK_ID, SLURM_ARRAY_TASK_COUNT) or a Kubernetes
    /// Indexed Job (JOB_COMPLETION_INDEX, with --part-count or BDPM_PART_COUNT).
    #[arg(long)]
    part: Option<String>,
    /// N for `--part auto` (overrides SLURM_ARRAY_TASK_COUNT and BDPM_PART_COUNT).
    #[arg(long, allow_negative_numbers = true)]
    part_count: Option<u32>,
    /// Continue the render whose sums are in this accumulation file (an interrupted render
    /// or part) from its next iteration to its target, with its settings; the result has
    /// the bits of an uninterrupted render.
    #[arg(long, conflicts_with_all = [
        "method", "bdd", "radius", "alpha", "photons", "spp", "iterations", "part",
        "part_count", "seed", "direct", "strategy", "frozen_photons", "frozen_radius",
        "continuation", "weights", "quality",
    ])]
    resume: Option<PathBuf>,
    /// Also write the exact sums (NAME.accum) of a full render (always written for a range,
    /// a part, a resumed or an interrupted render).
    #[arg(long)]
    accum: bool,
    /// Wall-time budget in seconds (stops after the iteration that crosses it).
    #[arg(long, allow_negative_numbers = true)]
    time: Option<f64>,
    /// Worker threads (default: all cores).
    #[arg(long, allow_negative_numbers = true)]
    threads: Option<usize>,
    /// Seed of every random stream.
    #[arg(long, allow_negative_numbers = true, default_value_t = 1)]
    seed: u64,
    /// Owner of the direct light of area and environment lights.
    #[arg(long, value_enum, default_value = "nee")]
    direct: DirectArg,
    /// Mixing of BDD = M and M+1: fixed, optimal, optimal-box, balance or constant:C.
    #[arg(long, default_value = "fixed")]
    strategy: String,
    /// Light paths of the frozen map (pilot pass; default: --photons).
    #[arg(long, allow_negative_numbers = true)]
    frozen_photons: Option<u64>,
    /// Radius of the frozen map's sums (default: 2 × --radius).
    #[arg(long, allow_negative_numbers = true)]
    frozen_radius: Option<f32>,
    /// Camera continuation of an optimal strategy: roulette[:FLOOR[:COST]] (at each z_M the
    /// survival p in {0, 1, 1/2, ..., FLOOR} minimising the variance left plus COST times
    /// the continuation's price; FLOOR 1/16 and COST 4 by default; survivors divided by p,
    /// unbiased) or always (the plain mixture: traced at every z_M).
    #[arg(long, default_value = "roulette")]
    continuation: String,
    /// Frozen-map inputs of the optimal weights: cached (memoised at cell and direction-bin
    /// centres; one function for both sides, cheaper) or exact (a ball query per call).
    #[arg(long, default_value = "cached")]
    weights: String,
    /// obvhs build preset.
    #[arg(long, value_enum, default_value = "medium")]
    quality: BuildQuality,
    /// Output EXR (default: `<scene name>.exr` in the current directory); the PNG preview
    /// goes beside it (`.png`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    json: bool,
    /// Reference image (EXR: RGB or RGBA, half or float, any compression) to report the
    /// error against at every checkpoint.
    #[arg(long)]
    reference: Option<PathBuf>,
    /// Pixel window x0,y0,x1,y1 for a second set of error metrics.
    #[arg(long)]
    window: Option<String>,
    /// Checkpoint schedule: doubling, every:N or seconds:S (the last iteration always).
    #[arg(long, default_value = "doubling")]
    checkpoints: String,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Refuse a render whose memory estimate exceeds this (512M, 8G, …; default: 75 % of
    /// physical memory).
    #[arg(long)]
    max_memory: Option<String>,
}

impl RenderArgs {
    /// The scene named (`svcm-point` by default).
    fn scene(&self) -> &str {
        self.scene.as_deref().unwrap_or(DEFAULT_SCENE)
    }
}

/// The scene of `render` without `--scene`.
const DEFAULT_SCENE: &str = "svcm-point";

/// Which global iterations a render covers.
#[derive(Clone, Copy, Debug)]
struct Plan {
    /// The first iteration.
    start: u32,
    /// A range or part was asked for (`--iterations A..B`, `--part`).
    partial: bool,
    /// The part, if any.
    part: Option<bdpm_host::accum::PartOf>,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum MethodArg {
    Bdpm,
    Pt,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum DirectArg {
    /// Next-event estimation with MIS.
    Nee,
    /// DIRECT photons.
    Photons,
}

fn main() -> ExitCode {
    // Before anything runs a kernel: a binary built for AVX2 on a CPU without it would die on
    // an illegal instruction instead of saying why.
    let missing = bdpm_host::isa::missing_features();
    if !missing.is_empty() {
        eprintln!(
            "bdpm: {}",
            bdpm_host::isa::unsupported_cpu_message(&missing)
        );
        return ExitCode::from(2);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Preview {
            scene,
            scene_arg,
            out,
        } => preview::run(&scene_arg.unwrap_or(scene), out.as_deref())
            .map(|out| {
                say!(
                    "wrote {} and {}",
                    out.with_extension("exr").display(),
                    out.with_extension("png").display()
                )
            })
            .map_err(CliError::from),
        Command::Render(args) => with_signals(|| render(&args.positional())),
        Command::Merge {
            parts,
            out,
            reference,
            allow_gaps,
            json,
        } => merge(&parts, &out, reference.as_deref(), allow_gaps, json),
        Command::Converge { strategies, render } => {
            with_signals(|| converge(&strategies, &render.positional()))
        }
        Command::Reference { render } => with_signals(|| reference(&render.positional())),
        Command::Compare {
            scene,
            scene_arg,
            xml,
            strategies,
            bdd,
            runs,
            iterations,
            photons,
            radius,
            side,
            threads,
            direct,
            continuation,
            weights,
            frozen_photons,
            frozen_radius,
        } => compare(
            &scene_arg.unwrap_or(scene),
            &xml,
            &strategies,
            bdd,
            runs,
            iterations,
            photons,
            radius,
            side,
            threads,
            direct,
            &continuation,
            &weights,
            frozen_photons,
            frozen_radius,
        ),
        Command::Scenes { export, xml } => scenes(export.as_deref(), &xml),
        Command::Check { scene, xml } => check(&scene, &xml),
        Command::BenchRays {
            mesh,
            rays,
            threads,
            side,
            count,
            quality,
            passes,
            kernels,
            json,
            #[cfg(feature = "embree")]
            embree_threads,
        } => {
            #[cfg(not(feature = "embree"))]
            let embree_threads = 0;
            bench_rays(
                &mesh,
                rays,
                &threads,
                side,
                count,
                quality,
                passes,
                &kernels,
                json,
                embree_threads,
            )
        }
    };
    match result {
        Ok(()) if interrupt::requested() => {
            eprintln!("bdpm: interrupted; wrote the completed iterations");
            ExitCode::from(interrupt::EXIT_INTERRUPTED)
        }
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bdpm: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Runs `f` with the SIGINT/SIGTERM handlers installed.
fn with_signals(f: impl FnOnce() -> Result<(), CliError>) -> Result<(), CliError> {
    interrupt::install()?;
    f()
}

#[allow(clippy::too_many_arguments)]
fn bench_rays(
    mesh: &str,
    rays: RayKind,
    threads: &[usize],
    side: u32,
    count: usize,
    quality: BuildQuality,
    passes: usize,
    kernels: &[Kernel],
    json: bool,
    #[cfg_attr(not(feature = "embree"), allow(unused_variables))] embree_threads: usize,
) -> Result<(), CliError> {
    let kernels: Vec<Kernel> = if kernels.is_empty() {
        Kernel::ALL.to_vec()
    } else {
        kernels.to_vec()
    };
    let choice = match mesh {
        "sphere" => MeshChoice::Sphere,
        "soup" => MeshChoice::Soup,
        "cornell" => MeshChoice::Cornell,
        path => {
            let p = PathBuf::from(path);
            if !p.is_file() {
                return Err(CliError::Mesh(path.into()));
            }
            MeshChoice::Obj(p)
        }
    };
    if count == 0 {
        return Err(CliError::NoRays);
    }
    if let Some(&t) = threads.iter().find(|&&t| t == 0 || t > 1024) {
        return Err(CliError::Threads(t));
    }
    #[cfg(feature = "embree")]
    if embree_threads > 1024 {
        return Err(CliError::EmbreeThreads(embree_threads));
    }
    #[cfg(feature = "embree")]
    let setup = Setup::with_embree_threads(&choice, rays, side, count, quality, embree_threads)?;
    #[cfg(not(feature = "embree"))]
    let setup = Setup::new(&choice, rays, side, count, quality)?;
    let mut results = Vec::new();
    let mut measured = Vec::new();
    for &t in threads {
        for &k in &kernels {
            results.push(measure(&setup, k, t, passes)?);
            measured.push((k, t));
        }
    }
    // Throughput over the best Embree kernel of the same kind (closest hit or occlusion) at
    // the same thread count.
    let vs_embree: Vec<Option<f64>> = measured
        .iter()
        .zip(&results)
        .map(|(&(k, t), r)| {
            let best = measured
                .iter()
                .zip(&results)
                .filter(|&(&(k2, t2), _)| {
                    k2.is_embree() && t2 == t && k2.is_occlusion() == k.is_occlusion()
                })
                .map(|(_, r2)| r2.mrays_per_s)
                .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))));
            best.map(|b| r.mrays_per_s / b)
        })
        .collect();
    let embree_column = cfg!(feature = "embree");
    if json {
        #[cfg_attr(not(feature = "embree"), allow(unused_mut))]
        let mut doc = serde_json::json!({
            "isa": isa(),
            "simd_bits": bdpm_host::isa::simd_bits(),
            "mesh": mesh,
            "rays": format!("{rays:?}").to_lowercase(),
            "triangles": setup.triangles.len(),
            "build_seconds": setup.bvh.build_time.as_secs_f64(),
            "cwbvh_build_seconds": setup.cwbvh_build_time.as_secs_f64(),
            "bvh_depth": setup.bvh.max_depth,
            "wide_nodes": setup.wide.nodes.len(),
            "wide_packs": setup.wide.packs.len(),
            "wide_depth": setup.wide.max_depth,
            "results": results,
        });
        #[cfg(feature = "embree")]
        {
            let e = &setup.embree;
            let info = e.scene.info();
            doc["embree"] = serde_json::json!({
                "version": info.version_string(),
                "tasking": info.tasking_name(),
                "native_ray8": info.native_ray8,
                "native_ray16": info.native_ray16,
                "device_threads": e.scene.threads(),
                "high_build_seconds": e.scene.build_time().as_secs_f64(),
                "high_build_cpu_seconds": e.scene.build_cpu_time().as_secs_f64(),
                "medium_build_seconds": e.medium_build_time.as_secs_f64(),
                "medium_build_cpu_seconds": e.medium_build_cpu_time.as_secs_f64(),
            });
            if let Some(list) = doc["results"].as_array_mut() {
                for (r, v) in list.iter_mut().zip(&vs_embree) {
                    r["vs_embree"] = serde_json::json!(v);
                }
            }
        }
        say!("{}", serde_json::to_string_pretty(&doc)?);
    } else {
        say!(
            "isa {} (f32x8 = {}-bit)",
            isa(),
            bdpm_host::isa::simd_bits()
        );
        say!(
            "mesh {mesh}: {} triangles, {} {:?} rays; BVH2 build {:.3} s (depth {}), CWBVH build {:.3} s",
            setup.triangles.len(),
            setup.rays.len(),
            rays,
            setup.bvh.build_time.as_secs_f64(),
            setup.bvh.max_depth,
            setup.cwbvh_build_time.as_secs_f64()
        );
        let lanes: usize = setup
            .wide
            .packs
            .iter()
            .map(|p| p.prim.iter().filter(|&&s| s != u32::MAX).count())
            .sum();
        say!(
            "wide8: {} nodes, {} triangle packs ({:.2} triangles per pack), depth {}, collapse {:.3} s",
            setup.wide.nodes.len(),
            setup.wide.packs.len(),
            lanes as f64 / setup.wide.packs.len().max(1) as f64,
            setup.wide.max_depth,
            setup.wide.collapse_time.as_secs_f64()
        );
        #[cfg(feature = "embree")]
        {
            let e = &setup.embree;
            let info = e.scene.info();
            let yes = |b: bool| if b { "yes" } else { "no" };
            let threads = match e.scene.threads() {
                0 => "default (all hardware threads)".to_string(),
                n => n.to_string(),
            };
            // Seconds, or milliseconds under 0.1 s (the Cornell box builds in microseconds).
            let time = |d: std::time::Duration| {
                let s = d.as_secs_f64();
                if s < 0.1 {
                    format!("{:.3} ms", s * 1e3)
                } else {
                    format!("{s:.3} s")
                }
            };
            say!(
                "embree {} ({} tasking, native 8-/16-ray packets: {}/{}), device threads={threads}: \
                 HIGH build {} (CPU {}), MEDIUM build {} (CPU {}); traced: HIGH",
                info.version_string(),
                info.tasking_name(),
                yes(info.native_ray8),
                yes(info.native_ray16),
                time(e.scene.build_time()),
                time(e.scene.build_cpu_time()),
                time(e.medium_build_time),
                time(e.medium_build_cpu_time),
            );
        }
        let head = format!(
            "{:<24} {:>7} {:>10} {:>10}",
            "kernel", "threads", "Mrays/s", "hits"
        );
        if embree_column {
            say!("{head} {:>9}", "vs Embree");
        } else {
            say!("{head}");
        }
        for (r, v) in results.iter().zip(&vs_embree) {
            let row = format!(
                "{:<24} {:>7} {:>10.2} {:>10}",
                r.kernel, r.threads, r.mrays_per_s, r.hits
            );
            if embree_column {
                let v = v.map_or("-".to_string(), |v| format!("{v:.2}x"));
                say!("{row} {v:>9}");
            } else {
                say!("{row}");
            }
        }
    }
    Ok(())
}

fn scenes(export: Option<&str>, xml: &XmlArgs) -> Result<(), CliError> {
    use bdpm_host::scene::{Scene, builtin, export_toml};
    match export {
        Some(name) => {
            let desc = match builtin::builtin(name) {
                Some(d) => d,
                None if std::path::Path::new(name).exists() => {
                    let loaded = load_scene(name, xml)?;
                    loaded.print_warnings();
                    loaded.scene.desc
                }
                None => return Err(CliError::Export(name.into())),
            };
            say_raw!("{}", export_toml(&desc)?);
        }
        None => {
            say!(
                "{:<20} {:>9} {:>7}  lights / features",
                "scene",
                "triangles",
                "size"
            );
            for name in builtin::NAMES {
                let s = Scene::builtin(name)?;
                let f = s.features;
                let mut tags = Vec::new();
                for (on, t) in [
                    (f.delta_lights, "delta light"),
                    (f.triangle_lights, "area light"),
                    (f.has_environment(), "environment"),
                    (f.specular, "specular"),
                    (f.glossy, "glossy"),
                ] {
                    if on {
                        tags.push(t);
                    }
                }
                say!(
                    "{:<20} {:>9} {:>3}x{:<3}  {}",
                    name,
                    s.triangles.len(),
                    s.desc.camera.width,
                    s.desc.camera.height,
                    tags.join(", ")
                );
            }
        }
    }
    Ok(())
}

fn check(scene: &str, xml: &XmlArgs) -> Result<(), CliError> {
    let loaded = load_scene(scene, xml)?;
    let s = &loaded.scene;
    say!(
        "{}: {} triangles, {} materials, {} emitting triangles, {} other lights",
        s.source,
        s.triangles.len(),
        s.desc.materials.len(),
        s.emitters.len(),
        s.desc.lights.len()
    );
    for line in bdpm_host::scene::features_summary(&s.features) {
        say!("  {line}");
    }
    for n in &loaded.notes {
        say!("  note: {n}");
    }
    for w in &loaded.warnings {
        say!("  warning: {w}");
    }
    Ok(())
}

fn settings_from(
    a: &RenderArgs,
    scene: &bdpm_host::scene::Scene,
) -> Result<bdpm_host::render::RenderSettings, CliError> {
    use bdpm_core::transport::AreaDirect;
    use bdpm_host::render::{Method, RenderSettings};
    let mut s = RenderSettings::from_scene(scene);
    s.method = match a.method {
        MethodArg::Bdpm => Method::Bdpm,
        MethodArg::Pt => Method::PathTracer,
    };
    if let Some(m) = a.bdd {
        s.bdd = m;
    }
    if let Some(r) = a.radius {
        s.radius = r;
    }
    s.alpha = a.alpha;
    if let Some(n) = a.photons {
        s.light_paths = n;
    }
    s.samples_per_pixel = a.spp;
    let (range, _) = iteration_plan(a, &s)?;
    if let Some(t) = a.time {
        if !(t.is_finite() && t > 0.0 && t < 1e7) {
            return Err(CliError::Time(t));
        }
        s.time = Some(std::time::Duration::from_secs_f64(t));
        s.iterations = range.map(|r| r[1]);
    } else if let Some(r) = range {
        s.iterations = Some(r[1]);
    }
    s.threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    s.seed = a.seed;
    s.area_direct = match a.direct {
        DirectArg::Nee => AreaDirect::Nee,
        DirectArg::Photons => AreaDirect::Photons,
    };
    s.quality = a.quality;
    s.strategy = bdpm_host::render::parse_strategy(&a.strategy).map_err(CliError::Settings)?;
    if let Some(n) = a.frozen_photons {
        if n == 0 {
            return Err(CliError::FrozenPhotons);
        }
        s.frozen_paths = n;
    }
    if let Some(r) = a.frozen_radius {
        if !(r.is_finite() && r > 0.0) {
            return Err(CliError::FrozenRadius(r));
        }
        s.frozen_radius = r;
    }
    s.continuation =
        bdpm_host::render::parse_continuation(&a.continuation).map_err(CliError::Settings)?;
    s.weights = bdpm_host::render::parse_weights(&a.weights).map_err(CliError::Settings)?;
    s.validate().map_err(CliError::Settings)?;
    Ok(s)
}

/// The iterations of `a` (`--iterations`, `--part`; `None`: the scene's or a time budget)
/// and how they were asked for. `s` holds the scene's iteration count.
fn iteration_plan(
    a: &RenderArgs,
    s: &bdpm_host::render::RenderSettings,
) -> Result<(Option<bdpm_host::accum::IterRange>, Plan), CliError> {
    use bdpm_host::cluster::{parse_iterations, parse_part};
    let given = match &a.iterations {
        Some(t) => Some(parse_iterations(t)?),
        None => None,
    };
    let mut plan = Plan {
        start: given.map_or(0, |r| r[0]),
        partial: a.iterations.as_deref().is_some_and(|t| t.contains("..")),
        part: None,
    };
    let Some(text) = &a.part else {
        return Ok((given, plan));
    };
    let whole = match (given, a.time) {
        (Some(r), _) => r,
        (None, Some(_)) => return Err(CliError::PartNeedsIterations),
        (None, None) => [0, s.iterations.unwrap_or(1)],
    };
    let part = parse_part(text, a.part_count, |v| std::env::var(v).ok())?;
    let range = part.range(whole)?;
    plan.start = range[0];
    plan.partial = true;
    plan.part = Some(bdpm_host::accum::PartOf {
        index: part.index,
        count: part.count,
        whole,
    });
    Ok((Some(range), plan))
}

/// Refuses a range or a part for a command that renders from iteration 0.
fn plain_only(a: &RenderArgs, command: &'static str) -> Result<(), CliError> {
    let ranged = a.iterations.as_deref().is_some_and(|t| t.contains(".."));
    if ranged || a.part.is_some() || a.resume.is_some() {
        return Err(CliError::RangeNotHere(command));
    }
    Ok(())
}

fn session_options(
    a: &RenderArgs,
    w: u32,
    h: u32,
    label: &str,
) -> Result<bdpm_host::session::SessionOptions, CliError> {
    use bdpm_host::report::{Schedule, Window};
    Ok(bdpm_host::session::SessionOptions {
        schedule: Schedule::parse(&a.checkpoints).map_err(CliError::Report)?,
        window: match &a.window {
            Some(t) => Some(Window::parse(t, w, h).map_err(CliError::Report)?),
            None => None,
        },
        quiet: a.quiet,
        label: label.into(),
    })
}

fn render(a: &RenderArgs) -> Result<(), CliError> {
    use bdpm_host::accum::{AccumHeader, Accumulation, Fingerprint};
    use bdpm_host::session::{ReferenceImage, render_session_from};
    if let Some(path) = &a.resume {
        return resume(a, path);
    }
    let loaded = load_scene(a.scene(), &a.xml)?;
    loaded.print_warnings();
    let scene = &loaded.scene;
    let s = settings_from(a, scene)?;
    let (_, plan) = iteration_plan(a, &s)?;
    let (w, h) = (scene.desc.camera.width, scene.desc.camera.height);
    let opts = session_options(a, w, h, &bdpm_host::render::strategy_name(s.strategy))?;
    let reference = match &a.reference {
        Some(p) => Some(ReferenceImage::load(p, w, h)?),
        None => None,
    };
    let suffix = match (plan.partial, s.iterations) {
        (true, Some(end)) => format!("-iters-{}-{end}", plan.start),
        _ => String::new(),
    };
    let out_path = output_path_with(
        a,
        &scene.desc.name,
        &suffix,
        &bdpm_host::session::RENDER_OUTPUTS_WITH_ACCUM,
    )?;
    let prepared = prepare(a, scene, &s)?;
    let start = (plan.start > 0).then(|| Accumulation::new(w, h, plan.start));
    let (out, rows) = render_session_from(&prepared, &s, start, reference.as_ref(), &opts)?;
    let mut header = AccumHeader::new(Fingerprint::new(scene, &s), &scene.source, &out.accum);
    header.target = s.iterations.map(|end| [plan.start, end]);
    header.part = plan.part;
    let stopped_short = s.iterations.is_some_and(|end| out.accum.next() < end);
    let keep_sums = plan.partial || a.accum || out.stats.interrupted || stopped_short;
    finish_render(
        a,
        &FinishRender {
            loaded: &loaded,
            settings: &s,
            prepared: &prepared,
            reference: reference.as_ref(),
            out_path: &out_path,
            header,
            keep_sums,
            ran: out.accum.count(),
            out: &out,
            rows: &rows,
        },
    )
}

/// A render done, to be written and reported.
struct FinishRender<'a> {
    /// The scene, with what its loader reported.
    loaded: &'a LoadedScene,
    settings: &'a bdpm_host::render::RenderSettings,
    prepared: &'a bdpm_host::render::Prepared<'a>,
    reference: Option<&'a bdpm_host::session::ReferenceImage>,
    out_path: &'a std::path::Path,
    /// The accumulation header before this session's counts are added.
    header: bdpm_host::accum::AccumHeader,
    /// Write the sums (else a stale `.accum` beside the outputs is removed).
    keep_sums: bool,
    /// Iterations rendered in this session.
    ran: u32,
    out: &'a bdpm_host::render::RenderOutput,
    rows: &'a [bdpm_host::report::Checkpoint],
}

/// Writes a render's outputs (and its sums) as one set and prints what was done.
fn finish_render(a: &RenderArgs, f: &FinishRender<'_>) -> Result<(), CliError> {
    use bdpm_host::render::Method;
    use bdpm_host::session::{AccumOutput, describe, write_outputs_with};
    let (scene, s, out, rows) = (&f.loaded.scene, f.settings, f.out, f.rows);
    let reference = f.reference;
    let st = &out.stats;
    let mut header = f.header.clone();
    header.ranges = out.accum.ranges().to_vec();
    header.clamped = out.accum.clamped();
    if s.method == Method::Bdpm {
        header.light_paths += s.light_paths * u64::from(f.ran);
    }
    header.camera_samples += st.camera_samples;
    header.wall_seconds += st.total.as_secs_f64();
    header.cpu_seconds += rows.last().map_or(0.0, |r| r.cpu_seconds);
    header.interrupted = st.interrupted;
    let mut comments = describe(f.prepared, s, reference);
    let ranges = bdpm_host::accum::ranges_text(out.accum.ranges());
    comments.push(format!("iterations {ranges} (global indices)"));
    if out.accum.clamped() > 0 {
        comments.push(format!(
            "{} pixel values were clamped into the fixed-point range of the sums",
            out.accum.clamped()
        ));
    }
    let accum_path = f
        .out_path
        .with_extension(bdpm_host::session::ACCUM_EXTENSION);
    let (written, doc) = {
        let summary = bdpm_host::session::RenderSummary::new(
            &scene.source,
            reference,
            s,
            out,
            rows.last(),
            isa(),
        );
        let mut doc = serde_json::to_value(&summary)?;
        f.loaded.annotate(&mut doc)?;
        doc["iteration_ranges"] = serde_json::to_value(out.accum.ranges())?;
        doc["accumulation"] = if f.keep_sums {
            serde_json::Value::String(accum_path.display().to_string())
        } else {
            serde_json::Value::Null
        };
        let sums = if f.keep_sums {
            AccumOutput::Write(bdpm_host::accum::encode_accum(&header, &out.accum))
        } else {
            AccumOutput::RemoveStale
        };
        let written = write_outputs_with(f.out_path, out, rows, &comments, doc.clone(), sums)?;
        (written, doc)
    };
    if a.json {
        say!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    say!(
        "{}: {}x{} {}, BDD {} strategy {}, r {} (alpha {}), {} light paths/iteration, {} spp, {} threads, seed {}",
        scene.source,
        out.width,
        out.height,
        bdpm_host::render::method_name(s.method),
        s.bdd,
        bdpm_host::render::strategy_name(s.strategy),
        s.radius,
        s.alpha,
        s.light_paths,
        s.samples_per_pixel,
        s.threads,
        s.seed
    );
    if st.frozen_photons > 0 {
        say!(
            "  frozen map: {} light paths, {} photons, r' {}, built in {:.2} s; {} samples retraced for weight scratch",
            st.frozen_paths,
            st.frozen_photons,
            st.frozen_radius,
            st.frozen_build.as_secs_f64(),
            st.retraced_samples
        );
    }
    if st.roulette_lambda > 0.0 || st.memo_slots > 0 {
        say!(
            "  continuation {}, weights {}: roulette exchange rate {:.4e}; weight memo {} of {} slots filled",
            bdpm_host::render::continuation_name(s.continuation),
            bdpm_host::render::weights_name(s.weights),
            st.roulette_lambda,
            st.memo_entries,
            st.memo_slots
        );
    }
    let secs = |d: std::time::Duration| d.as_secs_f64();
    say!(
        "  {} iterations in {:.2} s: BVH build {:.2} s, photon pass {:.2} s, grid build {:.2} s, camera pass {:.2} s",
        st.iterations,
        secs(st.total),
        secs(st.bvh_build),
        secs(st.light_pass),
        secs(st.grid_build),
        secs(st.camera_pass)
    );
    if s.method == Method::Bdpm {
        say!(
            "  photons stored: {} caustic, {} diffuse, {} direct; {} light rays; {} paths hit the bounce guard; {} chunks retraced",
            st.photons_by_kind[1],
            st.photons_by_kind[2],
            st.photons_by_kind[0],
            st.light.rays,
            st.light.truncated,
            st.retraced_chunks
        );
    }
    for l in &st.left_out {
        say!("  left out: {l}");
    }
    if let Some(r) = rows.last() {
        let err = match (r.reference, r.split_half_rmse) {
            (Some(e), _) => format!(
                "RMSE {:.4e}, relMSE {:.4e}, MAE {:.4e}, 32×32-block relative error {:.4e}, 0.1 %-trimmed RMSE {:.4e} vs {}",
                e.rmse,
                e.rel_mse,
                e.mae,
                e.block_rel_error,
                e.trimmed_rmse,
                reference
                    .as_ref()
                    .map_or(String::new(), |r| r.path.display().to_string())
            ),
            (None, Some(sh)) => format!("split-half RMSE estimate {sh:.4e} (no reference)"),
            _ => "no error estimate (one iteration, no reference)".into(),
        };
        say!(
            "  last checkpoint: iteration {}, {:.2} s wall, {:.2} s CPU, {err}",
            r.iterations,
            r.wall_seconds,
            r.cpu_seconds
        );
    }
    say!(
        "wrote {}, {}, {} and {}",
        written.exr.display(),
        written.png.display(),
        written.csv.display(),
        written.json.display()
    );
    if f.keep_sums {
        let next = match header.remaining() {
            Some(r) => format!(
                "; iterations {}..{} remain (bdpm render --resume {})",
                r[0],
                r[1],
                accum_path.display()
            ),
            None => String::new(),
        };
        say!(
            "  sums of iterations {ranges} in {}{next}",
            accum_path.display()
        );
    }
    Ok(())
}

/// `render --resume FILE`: continues the sums in FILE to their target with their settings.
fn resume(a: &RenderArgs, path: &std::path::Path) -> Result<(), CliError> {
    use bdpm_host::accum::{Fingerprint, read_accum};
    use bdpm_host::session::{ReferenceImage, render_session_from};
    let file = read_accum(path)?;
    let h = &file.header;
    let end = match (h.target, a.time) {
        (Some(t), _) => match h.remaining() {
            Some(r) => Some(r[1]),
            None => {
                // Idempotent, for re-run or requeued cluster tasks: nothing is rewritten.
                say!(
                    "{}: complete (iterations {} of its target {}): nothing to continue",
                    path.display(),
                    bdpm_host::accum::ranges_text(&h.ranges),
                    bdpm_host::accum::ranges_text(&[t])
                );
                return Ok(());
            }
        },
        (None, Some(_)) => None,
        (None, None) => {
            return Err(CliError::ResumeNeedsTime {
                path: path.to_path_buf(),
            });
        }
    };
    let source = a.scene.clone().unwrap_or_else(|| h.scene_source.clone());
    // A Mitsuba scene needs its -D again; a different one changes the scene's hash and is
    // refused below as a mismatch.
    let loaded = load_scene(&source, &a.xml)?;
    loaded.print_warnings();
    let scene = &loaded.scene;
    let mut s = h.fingerprint.settings(path, end.unwrap_or(u32::MAX))?;
    s.iterations = end;
    let differences = Fingerprint::new(scene, &s).differences(&h.fingerprint);
    if !differences.is_empty() {
        return Err(CliError::ResumeMismatch {
            path: path.to_path_buf(),
            differences: differences.join(", "),
        });
    }
    s.threads = a
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if let Some(t) = a.time {
        if !(t.is_finite() && t > 0.0 && t < 1e7) {
            return Err(CliError::Time(t));
        }
        s.time = Some(std::time::Duration::from_secs_f64(t));
    }
    s.validate().map_err(CliError::Settings)?;
    let (w, hgt) = (scene.desc.camera.width, scene.desc.camera.height);
    let opts = session_options(a, w, hgt, &bdpm_host::render::strategy_name(s.strategy))?;
    let reference = match &a.reference {
        Some(p) => Some(ReferenceImage::load(p, w, hgt)?),
        None => None,
    };
    let out_path = match &a.out {
        Some(_) => output_path_with(
            a,
            &scene.desc.name,
            "",
            &bdpm_host::session::RENDER_OUTPUTS_WITH_ACCUM,
        )?,
        None => {
            let p = path.with_extension("exr");
            for f in bdpm_host::output::siblings(&p, &bdpm_host::session::RENDER_OUTPUTS_WITH_ACCUM)
            {
                bdpm_host::output::check_writable(&f).map_err(CliError::Out)?;
            }
            p
        }
    };
    let prepared = prepare(a, scene, &s)?;
    let header = file.header.clone();
    let before = file.sums.count();
    let (out, rows) =
        render_session_from(&prepared, &s, Some(file.sums), reference.as_ref(), &opts)?;
    finish_render(
        a,
        &FinishRender {
            loaded: &loaded,
            settings: &s,
            prepared: &prepared,
            reference: reference.as_ref(),
            out_path: &out_path,
            header,
            keep_sums: true,
            ran: out.accum.count() - before,
            out: &out,
            rows: &rows,
        },
    )
}

/// `merge PARTS... --out NAME.exr`.
fn merge(
    parts: &[PathBuf],
    out: &std::path::Path,
    reference: Option<&std::path::Path>,
    allow_gaps: bool,
    json: bool,
) -> Result<(), CliError> {
    use bdpm_host::cluster::{merge_parts, read_parts, write_merge};
    let files = read_parts(parts)?;
    let merged = merge_parts(&files, allow_gaps)?;
    let fp = &merged.header.fingerprint;
    let reference = match reference {
        Some(p) => Some(bdpm_host::session::ReferenceImage::load(
            p, fp.width, fp.height,
        )?),
        None => None,
    };
    let mut inputs: Vec<(&str, &std::path::Path)> =
        parts.iter().map(|p| ("the part", p.as_path())).collect();
    if let Some(r) = &reference {
        inputs.push(("the --reference", r.path.as_path()));
    }
    let exts = bdpm_host::session::RENDER_OUTPUTS_WITH_ACCUM;
    bdpm_host::output::refuse_collision("--out", out, &exts, &inputs)?;
    for f in bdpm_host::output::siblings(out, &exts) {
        bdpm_host::output::check_writable(&f).map_err(CliError::Out)?;
    }
    let w = write_merge(
        out,
        &merged,
        parts,
        reference.as_ref().map(|r| (r.path.as_path(), &r.image)),
    )?;
    let sums = &merged.sums;
    if json {
        say!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "out": w.files.exr.display().to_string(),
                "accumulation": w.accum.display().to_string(),
                "iterations": sums.count(),
                "ranges": sums.ranges(),
                "missing": merged.missing,
                "incomplete": !merged.missing.is_empty(),
                "checkpoint": w.row,
            }))?
        );
        return Ok(());
    }
    say!(
        "merged {} parts of {} ({}x{}, {} light paths/iteration, seed {}): iterations {} of {}",
        parts.len(),
        fp.scene,
        fp.width,
        fp.height,
        fp.light_paths,
        fp.seed,
        bdpm_host::accum::ranges_text(sums.ranges()),
        bdpm_host::accum::ranges_text(&[merged.whole])
    );
    if !merged.missing.is_empty() {
        say!(
            "  INCOMPLETE: iterations {} missing (--allow-gaps)",
            bdpm_host::accum::ranges_text(&merged.missing)
        );
    }
    match (w.row.reference, w.row.split_half_rmse) {
        (Some(e), _) => say!(
            "  RMSE {:.4e}, relMSE {:.4e}, MAE {:.4e} vs the reference",
            e.rmse,
            e.rel_mse,
            e.mae
        ),
        (None, Some(e)) => say!("  split-half RMSE estimate {e:.4e} (no reference)"),
        _ => say!("  no error estimate (one iteration, no reference)"),
    }
    say!(
        "wrote {}, {}, {}, {} and {}",
        w.files.exr.display(),
        w.files.png.display(),
        w.files.csv.display(),
        w.files.json.display(),
        w.accum.display()
    );
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn compare(
    scene: &str,
    xml: &XmlArgs,
    strategies: &[String],
    bdd: u32,
    runs: u64,
    iterations: u32,
    photons: Option<u64>,
    radius: Option<f32>,
    side: Option<u32>,
    threads: Option<usize>,
    direct: DirectArg,
    continuation: &str,
    weights: &str,
    frozen_photons: Option<u64>,
    frozen_radius: Option<f32>,
) -> Result<(), CliError> {
    use bdpm_host::compare::{Entry, compare, table};
    use bdpm_host::render::{Prepared, RenderSettings};
    let loaded = load_scene(scene, xml)?;
    loaded.print_warnings();
    let mut scene = loaded.scene;
    if let Some(n) = side {
        if !(4..=4096).contains(&n) {
            return Err(CliError::Side(n));
        }
        scene.desc.camera.width = n;
        scene.desc.camera.height = n;
    }
    let entries = strategies
        .iter()
        .map(|t| Entry::parse(t, bdd).map_err(CliError::Strategies))
        .collect::<Result<Vec<_>, _>>()?;
    let mut s = RenderSettings::from_scene(&scene);
    s.iterations = Some(iterations);
    if let Some(n) = photons {
        s.light_paths = n;
    }
    if let Some(r) = radius {
        s.radius = r;
    }
    s.threads =
        threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    s.area_direct = match direct {
        DirectArg::Nee => bdpm_core::transport::AreaDirect::Nee,
        DirectArg::Photons => bdpm_core::transport::AreaDirect::Photons,
    };
    s.continuation =
        bdpm_host::render::parse_continuation(continuation).map_err(CliError::Settings)?;
    s.weights = bdpm_host::render::parse_weights(weights).map_err(CliError::Settings)?;
    if let Some(n) = frozen_photons {
        if n == 0 {
            return Err(CliError::FrozenPhotons);
        }
        s.frozen_paths = n;
    }
    if let Some(r) = frozen_radius {
        if !(r.is_finite() && r > 0.0) {
            return Err(CliError::FrozenRadius(r));
        }
        s.frozen_radius = r;
    }
    s.validate().map_err(CliError::Settings)?;
    let (limit, from) = bdpm_host::memory::default_limit();
    bdpm_host::memory::scene_estimate(&scene).check(limit, &from)?;
    let prepared = Prepared::new(&scene, s.quality)?;
    bdpm_host::memory::render_estimate(&prepared, &s)?.check(limit, &from)?;
    let ms = compare(&prepared, &s, &entries, runs, 4, |msg| {
        eprint!("\r{msg:<40}")
    })?;
    eprintln!();
    say!(
        "{}: {}x{}, {} light paths x {} iterations per render, r {}, {} renders per strategy, {} threads",
        scene.source,
        scene.desc.camera.width,
        scene.desc.camera.height,
        s.light_paths,
        iterations,
        s.radius,
        runs,
        s.threads
    );
    say_raw!("{}", table(&ms));
    Ok(())
}

fn converge(strategies: &[String], a: &RenderArgs) -> Result<(), CliError> {
    plain_only(a, "converge")?;
    use bdpm_host::compare::Entry;
    use bdpm_host::report::to_csv;
    use bdpm_host::session::{ReferenceImage, convergence_svg, describe};
    let loaded = load_scene(a.scene(), &a.xml)?;
    loaded.print_warnings();
    let scene = &loaded.scene;
    let s = settings_from(a, scene)?;
    let (w, h) = (scene.desc.camera.width, scene.desc.camera.height);
    let entries = strategies
        .iter()
        .map(|t| Entry::parse(t, s.bdd).map_err(CliError::Strategies))
        .collect::<Result<Vec<_>, _>>()?;
    let opts = session_options(a, w, h, "")?;
    let reference = match &a.reference {
        Some(p) => Some(ReferenceImage::load(p, w, h)?),
        None => None,
    };
    let out = output_path_with(a, &scene.desc.name, "-converge", &CONVERGE_OUTPUTS)?;
    let prepared = prepare(a, scene, &s)?;
    let series = bdpm_host::session::converge(&prepared, &s, &entries, reference.as_ref(), &opts)?;
    let rows: Vec<_> = series.iter().flat_map(|x| x.rows.iter().cloned()).collect();
    let comments = describe(&prepared, &s, reference.as_ref());
    let csv = out.with_extension("csv");
    let svg = out.with_extension("svg");
    let json = out.with_extension("json");
    let interrupted = interrupt::requested();
    let mut comments = comments;
    if interrupted {
        comments.push("interrupted by a signal: strategies after the one in flight were not run, its last checkpoint is the iteration it completed".into());
    }
    let plot = convergence_svg(&scene.source, &series, reference.is_some())?;
    let mut doc = serde_json::json!({
        "scene": scene.source,
        "reference": reference.as_ref().map(|r| r.path.display().to_string()),
        "interrupted": interrupted,
        "comments": comments,
        "checkpoints": rows,
    });
    loaded.annotate(&mut doc)?;
    let mut set = bdpm_host::output::OutputSet::new();
    set.stage(&csv, to_csv(&rows, &comments).as_bytes())?;
    set.stage(&svg, plot.as_bytes())?;
    set.stage(&json, serde_json::to_string_pretty(&doc)?.as_bytes())?;
    set.commit()?;
    for c in &comments {
        say!("{c}");
    }
    let what = if reference.is_some() {
        "RMSE"
    } else {
        "split-half RMSE"
    };
    say!(
        "{:<24} {:>10} {:>10} {:>10} {:>14} {:>12} {:>12}",
        "strategy",
        "iterations",
        "wall s",
        "CPU s",
        what,
        "block rel.",
        "trimmed RMSE"
    );
    for x in &series {
        if let Some(r) = x.rows.last() {
            let (block, trimmed) = r.reference.map_or(("-".into(), "-".into()), |e| {
                (
                    format!("{:.4e}", e.block_rel_error),
                    format!("{:.4e}", e.trimmed_rmse),
                )
            });
            say!(
                "{:<24} {:>10} {:>10.2} {:>10.2} {:>14} {:>12} {:>12}",
                x.entry.label(),
                r.iterations,
                r.wall_seconds,
                r.cpu_seconds,
                r.plotted_error().map_or("-".into(), |e| format!("{e:.4e}")),
                block,
                trimmed
            );
        }
    }
    say!(
        "wrote {}, {} and {}",
        csv.display(),
        svg.display(),
        json.display()
    );
    Ok(())
}

fn reference(a: &RenderArgs) -> Result<(), CliError> {
    plain_only(a, "reference")?;
    use bdpm_host::render::strategy_name;
    use bdpm_host::session::{describe, reference_settings, render_session, write_outputs};
    let loaded = load_scene(a.scene(), &a.xml)?;
    loaded.print_warnings();
    let scene = &loaded.scene;
    let base = settings_from(a, scene)?;
    let Some(time) = base.time else {
        return Err(CliError::ReferenceTime);
    };
    let s = reference_settings(&base, time);
    s.validate().map_err(CliError::Settings)?;
    let (w, h) = (scene.desc.camera.width, scene.desc.camera.height);
    let opts = session_options(a, w, h, "reference")?;
    let out_path = output_path(a, &scene.desc.name, "-reference")?;
    let prepared = prepare(a, scene, &s)?;
    let (out, rows) = render_session(&prepared, &s, None, &opts)?;
    let comments = describe(&prepared, &s, None);
    let mut doc = serde_json::json!({
        "reference_of": scene.source,
        "schema": bdpm_host::session::SUMMARY_SCHEMA, "bdpm_version": env!("CARGO_PKG_VERSION"), "isa": isa(),
        "method": bdpm_host::render::method_name(s.method), "strategy": strategy_name(s.strategy),
        "bdd": s.bdd, "radius": s.radius, "alpha": s.alpha, "seed": s.seed,
        "iterations": out.stats.iterations, "seconds": out.stats.total.as_secs_f64(),
        "light_paths_per_iteration": s.light_paths,
        "interrupted": out.stats.interrupted,
    });
    loaded.annotate(&mut doc)?;
    let written = write_outputs(&out_path, &out, &rows, &comments, doc)?;
    say!(
        "reference of {}: {} iterations in {:.1} s (radius {} shrinking with alpha {:.3}); last split-half RMSE {}",
        scene.source,
        out.stats.iterations,
        out.stats.total.as_secs_f64(),
        s.radius,
        s.alpha,
        rows.last()
            .and_then(|r| r.split_half_rmse)
            .map_or("-".into(), |e| format!("{e:.4e}"))
    );
    say!(
        "wrote {} (sidecar {})",
        written.exr.display(),
        written.json.display()
    );
    Ok(())
}

/// The files `converge` writes.
const CONVERGE_OUTPUTS: [&str; 3] = ["csv", "svg", "json"];

/// [`output_path_with`] for the four files of a render.
fn output_path(a: &RenderArgs, scene_name: &str, suffix: &str) -> Result<PathBuf, CliError> {
    output_path_with(a, scene_name, suffix, &bdpm_host::session::RENDER_OUTPUTS)
}

/// Where a run writes, decided and checked before any work: `--out` (refused if one of its
/// files would overwrite the scene file or the reference), else `<scene name><suffix>` in
/// the current directory, made unique against those inputs; its directory must exist and
/// accept a new file.
fn output_path_with(
    a: &RenderArgs,
    scene_name: &str,
    suffix: &str,
    extensions: &[&str],
) -> Result<PathBuf, CliError> {
    use bdpm_host::output::{check_writable, default_output, refuse_collision};
    let scene_file = std::path::Path::new(a.scene());
    let mut inputs: Vec<(&str, &std::path::Path)> = Vec::new();
    if scene_file.is_file() {
        inputs.push(("the scene file", scene_file));
    }
    if let Some(r) = &a.reference {
        inputs.push(("the --reference", r.as_path()));
    }
    let path = match &a.out {
        Some(p) => {
            refuse_collision("--out", p, extensions, &inputs)?;
            p.clone()
        }
        None => {
            let only: Vec<&std::path::Path> = inputs.iter().map(|(_, p)| *p).collect();
            default_output(scene_name, suffix, extensions, &only)
        }
    };
    for f in bdpm_host::output::siblings(&path, extensions) {
        check_writable(&f).map_err(CliError::Out)?;
    }
    Ok(path)
}

/// The scene prepared for rendering, after its memory estimate passed `--max-memory`: the
/// scene and accumulators before the BVH is built, the photons after (a probe measures the
/// photons per path).
fn prepare<'s>(
    a: &RenderArgs,
    scene: &'s bdpm_host::scene::Scene,
    s: &bdpm_host::render::RenderSettings,
) -> Result<bdpm_host::render::Prepared<'s>, CliError> {
    use bdpm_host::memory::{default_limit, parse_size, render_estimate, scene_estimate};
    let (limit, from) = match &a.max_memory {
        Some(t) => (
            parse_size(t).map_err(CliError::MaxMemory)?,
            "--max-memory".to_string(),
        ),
        None => default_limit(),
    };
    scene_estimate(scene).check(limit, &from)?;
    let prepared = bdpm_host::render::Prepared::new(scene, s.quality)?;
    render_estimate(&prepared, s)?.check(limit, &from)?;
    Ok(prepared)
}

impl RenderArgs {
    /// The positional scene argument, when given, replaces `--scene`.
    fn positional(mut self) -> Self {
        if let Some(s) = self.scene_arg.take() {
            self.scene = Some(s);
        }
        self
    }
}

/// A scene with what its Mitsuba loader reported.
struct LoadedScene {
    scene: bdpm_host::scene::Scene,
    warnings: Vec<bdpm_host::scene::mitsuba::Warning>,
    notes: Vec<String>,
}

impl LoadedScene {
    /// `--lenient` substitutions go to standard error (the JSON summary keeps them too).
    fn print_warnings(&self) {
        for w in &self.warnings {
            eprintln!("bdpm: warning: {w}");
        }
    }

    /// Adds `scene_warnings` and `scene_notes` to a JSON summary (when there are any).
    fn annotate(&self, doc: &mut serde_json::Value) -> Result<(), CliError> {
        if let Some(map) = doc.as_object_mut() {
            if !self.warnings.is_empty() {
                map.insert(
                    "scene_warnings".into(),
                    serde_json::to_value(&self.warnings)?,
                );
            }
            if !self.notes.is_empty() {
                map.insert("scene_notes".into(), serde_json::json!(self.notes));
            }
        }
        Ok(())
    }
}

/// A built-in scene, a TOML file or a Mitsuba XML file (with `-D` and `--lenient`).
fn load_scene(name: &str, xml: &XmlArgs) -> Result<LoadedScene, CliError> {
    use bdpm_host::scene::{Scene, builtin, mitsuba};
    let path = std::path::Path::new(name);
    let is_xml = !builtin::NAMES.contains(&name) && mitsuba::is_xml(path);
    if !is_xml && (!xml.define.is_empty() || xml.lenient) {
        return Err(CliError::XmlOnly(name.into()));
    }
    if !is_xml {
        let scene = Scene::resolve(name)?;
        return Ok(LoadedScene {
            scene,
            warnings: Vec::new(),
            notes: Vec::new(),
        });
    }
    let opts = mitsuba::LoadOptions {
        defines: xml
            .define
            .iter()
            .map(|d| mitsuba::parse_define(d))
            .collect::<Result<_, _>>()?,
        lenient: xml.lenient,
    };
    let l = mitsuba::load(path, &opts)?;
    Ok(LoadedScene {
        scene: l.scene,
        warnings: l.warnings,
        notes: l.notes,
    })
}

/// The target and the SIMD features this binary was compiled for (images are bit-identical
/// only between builds of the same ISA).
fn isa() -> String {
    bdpm_host::accum::build_target()
}
