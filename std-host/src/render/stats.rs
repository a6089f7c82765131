//! What a render reports: counts and timings per pass, the finished image, and the
//! per-iteration report that checkpoints and progress bars read.

use std::time::Duration;

use bdpm_core::transport::LightPassStats;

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
    /// The continuation roulette's exchange rate λ of the last iteration (0 without it).
    pub roulette_lambda: f32,
    /// Entries of the weights memo at the end (0 without it) and its slots.
    pub memo_entries: usize,
    /// Slots of the weights memo.
    pub memo_slots: usize,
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
    /// The exact sums behind `image` (for an accumulation file, [`crate::accum`]).
    pub accum: crate::accum::Accumulation,
}

/// What a render reports after each iteration (for checkpoints and progress).
#[derive(Debug)]
pub struct IterationReport<'a> {
    /// Iterations in the sums so far (with those of a continued render).
    pub iterations: u32,
    /// Wall time since the render started.
    pub elapsed: Duration,
    /// The exact per-pixel sums so far, kept apart by the parity of the global iteration
    /// index (two independent half-images for the split-half noise estimate).
    pub accum: &'a crate::accum::Accumulation,
    /// Stats so far.
    pub stats: &'a RenderStats,
    /// This is the render's last iteration.
    pub last: bool,
}
