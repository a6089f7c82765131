//! The frozen map (`docs/method.md` §4, rule 15): its default size from a probe of the
//! photon density, the pilot pass, its grid and the per-photon caches, built once per render.

use bdpm_core::bvh::StackEntry;
use bdpm_core::photon::{GridError, HashGrid, Photon};
use bdpm_core::rng::Domain;
use bdpm_core::scene::SceneView;
use bdpm_core::transport::mixed::frozen_entry;
use bdpm_core::transport::{FrozenEntry, LightPathConfig};

use super::*;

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
pub(crate) fn default_frozen_size(
    sv: &SceneView<'_>,
    s: &RenderSettings,
) -> Result<(u64, f32), RenderError> {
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
    let count_at = |rho: f32| -> Result<f64, GridError> {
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
    Ok(frozen_size_from_counts(
        n,
        s.radius,
        count_at(FROZEN_RADIUS_FACTOR * s.radius)?,
        || count_at(s.radius),
    )?)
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
    /// A [`RenderError`] if a pass or the grid fails.
    pub fn build(sv: &SceneView<'_>, settings: &RenderSettings) -> Result<Self, RenderError> {
        if settings.strategy == bdpm_core::mis::Strategy::Camis {
            // CAMIS needs no frozen map: no pilot pass, no caches.
            return Ok(Self {
                photons: Vec::new(),
                cache: Vec::new(),
                radius: settings.frozen_radius_used(),
                paths: 0,
                // The smallest valid grid (one bucket) over no photons.
                storage: GridStorage::new(1),
            });
        }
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
    /// The grid's error.
    pub fn map(&mut self) -> Result<(HashGrid<'_>, &[FrozenEntry]), GridError> {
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
