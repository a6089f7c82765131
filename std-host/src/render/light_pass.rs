//! Step 1 of an iteration: the photon pass, traced in chunks of [`LIGHT_CHUNK`] paths on
//! worker threads, each chunk retraced at the exact size on a capacity error.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};

use bdpm_core::bvh::StackEntry;
use bdpm_core::photon::Photon;
use bdpm_core::rng::Domain;
use bdpm_core::scene::SceneView;
use bdpm_core::transport::{LightPassStats, LightPathConfig, trace_light_paths};

use super::*;

/// The photon pass of iteration `t` on `threads` workers: photons in path order, the summed
/// counters and the number of retraced chunks.
///
/// # Errors
/// [`RenderError::PhotonPass`] if the core refuses a chunk (does not happen: chunks are
/// retraced at the size it reports).
pub fn light_pass(
    sv: &SceneView<'_>,
    cfg: &LightPathConfig,
    settings: &RenderSettings,
    t: u32,
    threads: usize,
) -> Result<(Vec<Photon>, LightPassStats, u64), RenderError> {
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
/// As [`light_pass`].
pub fn trace_light_pass(
    sv: &SceneView<'_>,
    cfg: &LightPathConfig,
    seed: u64,
    domain: Domain,
    t: u32,
    paths: u64,
    threads: usize,
) -> Result<(Vec<Photon>, LightPassStats, u64), RenderError> {
    let chunks = paths.div_ceil(LIGHT_CHUNK) as usize;
    type ChunkResult = Option<(Vec<Photon>, LightPassStats)>;
    let results: Mutex<Vec<ChunkResult>> = Mutex::new(vec![None; chunks]);
    let next = AtomicUsize::new(0);
    let retraced = AtomicUsize::new(0);
    let failure: Mutex<Option<bdpm_core::CapacityError>> = Mutex::new(None);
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
                                *f = Some(e);
                            }
                            break;
                        }
                    }
                }
            });
        }
    });
    // A worker that panicked has already ended the scope with its panic, so the locks are
    // never poisoned here.
    if let Some(e) = failure.into_inner().unwrap_or_else(PoisonError::into_inner) {
        return Err(RenderError::PhotonPass(e));
    }
    let results = results.into_inner().unwrap_or_else(PoisonError::into_inner);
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
