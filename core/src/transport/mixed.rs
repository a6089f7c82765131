//! Mixing BDD = M and BDD = M+1 with MIS weights read from a frozen photon map
//! (`docs/method.md` §2.3–§2.4, §4; `docs/method.md` (ownership table) and B).
//!
//! * The **frozen map** F is a pilot light pass in its own key domain, never added to the
//!   image (rule 15), with every photon kind stored (Option A of rule 3 counts DIRECT photons
//!   of every light in η). For each weighted F-photon k (DIFFUSE, non-specular origin) the raw,
//!   ν-free sums `s1, s2` at its origin y_k in its own direction u_k are computed **once**,
//!   leaving out its own light path ([`FrozenEntry`], [`frozen_entry`]).
//! * **One function of (z, v, y)**: [`Mixing::weight_at`] gives w1 for the camera side
//!   (y = the continuation's first hit) and the photon side (y = a current photon's origin)
//!   from the same record of y ([`SceneView::surface_at`] of its triangle and position), so
//!   `w0 + w1 = 1` per join path holds exactly (rules 4, 12). Rule S (rule 5): a specular y
//!   gives w1 = 0 on both sides. The zero-pdf rule (rule 9) is in [`crate::mis`].
//! * [`Mixing::context_at`] builds the per-(z_M, v) [`WeightContext`] from the F-photons in
//!   the ball around z_M, with `ν_t = N S_t/(N′ S′)` recomputed by the caller every
//!   iteration (rule 14): only raw sums are cached.
//!
//! `radiance_at` of the weight pseudo-code is [`radiance_sums`]: `s1 = Σ_ball c_m` over every F-photon,
//! `s2 = Σ_{ball, gathered} c_m²`, `c_m = lum(e_m ⊙ f(y, u_m; u))/ē′₀` with
//! `f(y, u_m; u) = eval(y, wo = u, wi = −u_m)` (rule 11).

use super::{AreaDirect, gathered_direct_or_caustic};
use crate::bsdf::{Bsdf, ONE_MINUS_EPSILON};
use crate::bvh::StackEntry;
use crate::error::CapacityError;
use crate::geometry::Ray;
use crate::light::SHADOW_EPSILON;
use crate::mis::{BallTerm, Strategy, WeightContext, denominator, eta_lambda, lit_excess};
use crate::photon::{FLAG_SPECULAR_ORIGIN, HashGrid, NO_PRIM, Photon, PhotonKind, QueryFilter};
use crate::rng::{Domain, KeyedRng};
use crate::sampling::lum;
use crate::sampling::{Frame, sample_cosine_hemisphere};
use crate::scene::{SceneView, SurfacePoint};
use crate::vector::{normalize_fast as normalize, sub};

use super::weight_cache::{CellKey, EntryKind, OriginSlot, WeightCache};

/// The cached raw sums of one frozen photon at its origin (16 bytes, `Pod`).
///
/// # Examples
/// ```
/// use bdpm_core::transport::FrozenEntry;
/// assert_eq!(core::mem::size_of::<FrozenEntry>(), 16);
/// assert_eq!(FrozenEntry::default().weighted, 0); // not weighted: evaluated on demand
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct FrozenEntry {
    /// `s1 = Σ c_m` around y_k in direction u_k, own path excluded.
    pub s1: f32,
    /// `s2 = Σ_gathered c_m²`.
    pub s2: f32,
    /// `λ_prior(y_k, u_k)` (used when `s1 = 0`).
    pub lambda_prior: f32,
    /// 1 when the photon is weighted (DIFFUSE with a non-specular origin), else 0.
    pub weighted: u16,
    /// How many of the [`DARK_LOBE_DIRECTIONS`] stratified cosine directions at the
    /// photon's landing point x see no possible origin of a weighted photon (a miss, or a
    /// delta or black BSDF): the deterministic part of the unlit lobe that
    /// [`Mixing::context_at`] hands to [`crate::mis::LobeNormalisation`]. 0 for frozen
    /// records of origins ([`origin_entry`]) and unweighted photons.
    pub dark: u16,
}

/// Directions per weighted frozen photon for its dark count ([`FrozenEntry::dark`]): two
/// cosine directions in the two halves of the unit square, rotated per photon. Averaged over
/// the K photons of a ball the unlit fraction is estimated from 2K directions (800 at the
/// default 400-photon balls: σ ≈ 0.5 % for a 2.5 % dark part), which resolves a dark part
/// of a few per cent that the photons' own `L̂` (relative noise `1/√K`) cannot. Each
/// direction is one ray per weighted frozen photon, once per frozen map: 8 directions made
/// svcm-point's frozen map slower to build for no measurable gain.
pub const DARK_LOBE_DIRECTIONS: u16 = 2;

/// The frozen map: its grid (over every pilot photon), the per-photon caches (parallel to
/// `grid.photons()`), and its normalisation.
///
/// # Examples
/// A pilot pass over two Lambertian planes (hidden setup: photons, `grid`, `cache` from
/// [`frozen_entry`]) lent as a frozen map:
/// ```
#[doc = include_str!("../doc/two_planes.txt")]
#[doc = include_str!("../doc/frozen_map.txt")]
/// let frozen = FrozenMap {
///     grid: &grid,
///     cache: &cache,
///     radius: pilot_radius,
///     light_paths: pilot_paths,
///     e0,
///     area_direct: AreaDirect::Nee,
/// };
/// // Every DIFFUSE photon whose origin lies on a (Lambertian) plane is weighted.
/// let weighted = frozen.cache.iter().filter(|c| c.weighted == 1).count();
/// let diffuse = photons.iter().filter(|p| p.kind() == PhotonKind::Diffuse).count();
/// assert!(weighted > 0 && weighted == diffuse);
/// assert!(frozen.cache.iter().all(|c| c.s1 >= 0.0 && c.s2 >= 0.0));
/// ```
#[derive(Clone, Copy, Debug)]
pub struct FrozenMap<'a> {
    /// Grid over the pilot photons.
    pub grid: &'a HashGrid<'a>,
    /// One entry per photon of `grid.photons()`.
    pub cache: &'a [FrozenEntry],
    /// Radius r′ of the frozen sums.
    pub radius: f32,
    /// Light paths N′ of the pilot pass.
    pub light_paths: u64,
    /// ē′₀: the luminance of a freshly emitted photon's power (`LightDistribution::total`).
    pub e0: f32,
    /// Direct-light ownership (decides which DIRECT photons count as gathered in `s2`).
    pub area_direct: AreaDirect,
}

/// The camera-side data at z_M that every weight of a camera path shares.
///
/// # Examples
/// ```
#[doc = include_str!("../doc/two_planes.txt")]
/// use bdpm_core::transport::ZVertex;
/// let (mut e, mut n) = ([0.0f32; 1], [0.0f32; 1]);
/// let mut r = [bdpm_core::light::ResolvedLight::default(); 1];
/// let scene = SceneView::new(&bvh, arrays, camera, &mut e, &mut n, &mut r).unwrap();
/// // z_M on the floor, seen from the camera at (0, 0, 0.9).
/// let sp = scene.surface_at(0, [0.1, 0.1, 0.0]).unwrap();
/// let to_camera = [-0.1f32, -0.1, 0.9];
/// let len = to_camera.iter().map(|c| c * c).sum::<f32>().sqrt();
/// let z = ZVertex { sp, bsdf: scene.bsdf(sp.material), wo: sp.frame.to_local(to_camera.map(|c| c / len)) };
/// assert!(z.wo[2] > 0.0); // v is on the front side of the floor
/// ```
#[derive(Clone, Copy, Debug)]
pub struct ZVertex {
    /// The surface at z_M.
    pub sp: SurfacePoint,
    /// Its BSDF.
    pub bsdf: Bsdf,
    /// The direction towards the camera v, local to `sp.frame`.
    pub wo: [f32; 3],
}

/// How often the camera continuation from z_M is traced: the branch of the mixture that
/// carries weight w1.
///
/// The mixture of `docs/method.md` §2.4 traces every continuation, so it costs what fixed
/// BDD = M+1 costs even where the weights give that branch little. With
/// [`Continuation::Roulette`] the continuation from a Lambertian z_M is traced with a
/// probability `p(z_M)` chosen per context for efficiency
/// ([`crate::mis::WeightContext::with_roulette`]), and everything it finds — the emission its
/// segment meets and all that is gathered at z_{M+1} — is divided by `p`: an unbiased
/// estimate of the same branch, so the image's mean is the mixture's for any `p > 0`. `p = 0`
/// is fixed BDD M at that vertex (w1 ≡ 0: no continuation, no weights). The weights are the
/// optimum for the chosen `p` (the camera pdf is `p·q`), computed by both sides from the same
/// context, so `w0 + w1 = 1` stays exact on every join path. Glossy vertices always continue
/// (their narrow lobes are too poorly sampled by a ball's photons to price).
///
/// # Examples
/// ```
/// use bdpm_core::transport::mixed::Continuation;
/// let rr = Continuation::Roulette { floor: 0.0625, lambda: 0.03 };
/// assert_eq!(rr.model().map(|m| m.lambda), Some(0.03f32.into()));
/// assert!(Continuation::Always.model().is_none());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Continuation {
    /// Every continuation is traced (p = 1).
    Always,
    /// Survival chosen per Lambertian context among `0` and `1, 1/2, 1/4, …, floor`.
    Roulette {
        /// The smallest positive survival probability, in `(0, 1]`: it bounds the factor
        /// `1/p` a surviving continuation is scaled by.
        floor: f32,
        /// The exchange rate of cost against variance, in the units of
        /// [`Mixing::fixed_noise_at`]: a continuation traced with probability `p` must
        /// lower the variance at z_M by more than `lambda·p`. A fixed number per iteration
        /// (the host derives it from the image's mean [`Mixing::fixed_noise_at`]), never
        /// a timing, so images do not depend on the machine's speed.
        lambda: f32,
    },
}

impl Continuation {
    /// The cost model of the roulette (`None` without one).
    pub fn model(&self) -> Option<crate::mis::RouletteModel> {
        match *self {
            Self::Always => None,
            Self::Roulette { floor, lambda } => Some(crate::mis::RouletteModel {
                floor: f64::from(floor),
                lambda: f64::from(lambda),
            }),
        }
    }
}

/// A mixed strategy for one iteration: the strategy, the frozen map and `ν_t`.
///
/// # Examples
/// The weights of one join path z_M → y from both sides sum to one exactly: the photon
/// side (a current photon at z_M whose origin is y) and the camera side (a continuation from
/// z_M whose first hit is y) evaluate the same function of (z, v, y).
/// ```
#[doc = include_str!("../doc/two_planes.txt")]
#[doc = include_str!("../doc/frozen_map.txt")]
/// use bdpm_core::mis::{BallTerm, Strategy};
/// use bdpm_core::transport::{Mixing, ZVertex};
/// use bdpm_core::transport::mixed::{Continuation, density_ratio};
/// let frozen = FrozenMap { grid: &grid, cache: &cache, radius: pilot_radius, light_paths: pilot_paths, e0, area_direct: AreaDirect::Nee };
/// // This iteration: N = 1000 light paths at r = 0.05, so ν = N S / (N′ S′).
/// let mixing = Mixing { strategy: Strategy::OptimalBox, frozen, nu: density_ratio(1000, 0.05, pilot_paths, pilot_radius), origin_memo: None, continuation: Continuation::Always, cache: None };
/// let sp = scene.surface_at(0, [0.1, 0.1, 0.0]).unwrap();
/// let v = [-0.1f32 / 0.911, -0.1 / 0.911, 0.9 / 0.911];
/// let z = ZVertex { sp, bsdf: scene.bsdf(sp.material), wo: sp.frame.to_local(v) };
/// // The per-z context: one term per weighted frozen photon near z, in caller scratch.
/// let mut terms = vec![BallTerm::default(); 1024];
/// let ctx = mixing.context_at(&scene, &z, &mut terms).unwrap();
/// // y on the ceiling; a photon that arrived at z from y.
/// let y = scene.surface_at(2, [0.3, -0.2, 1.0]).unwrap();
/// let mut photon = Photon::new(sp.position, [0.0, 0.0, 1.0], [-0.2 / 1.063, 0.3 / 1.063, -1.0 / 1.063], [1.0; 3], y.position, PhotonKind::Diffuse);
/// photon.origin_prim = y.prim;
/// let w0 = mixing.photon_w0(&scene, &ctx, &z, &photon);
/// let w1 = mixing.continuation_w1(&scene, &ctx, &z, &y);
/// assert!(w1 > 0.0 && w1 < 1.0);
/// assert_eq!(w0 + w1, 1.0);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct Mixing<'a> {
    /// The strategy (not [`Strategy::Fixed`]).
    pub strategy: Strategy,
    /// The frozen map.
    pub frozen: FrozenMap<'a>,
    /// `ν_t = N_t S_t/(N′ S′)` of this iteration.
    pub nu: f64,
    /// Optional per-photon memo of the origin entries ([`Self::origin_entry`]), parallel to
    /// the photons of `PhotonMaps::diffuse` and empty at the start of the pass, filled at each
    /// photon's first weighted gather ([`OriginSlot`]). Without it every gather evaluates
    /// the photon's weight from scratch (the same value).
    pub origin_memo: Option<&'a [OriginSlot]>,
    /// Whether the continuation is always traced or by roulette.
    pub continuation: Continuation,
    /// The cheap-weights memo ([`super::weight_cache`]): with it, contexts and third-vertex
    /// sums are read at canonical points (cell centres, direction-bin centres) and computed
    /// once per key; without it, exactly at each point. Origin entries must then come from
    /// [`Self::origin_entry`] of this mixing, which reads the memo too.
    pub cache: Option<WeightCache<'a>>,
}

/// True when the BSDF's value for a given incident direction depends on the outgoing one
/// (everything but Lambert): the memo then bins the outgoing direction.
#[inline]
fn depends_on_outgoing(b: &Bsdf) -> bool {
    !matches!(b, Bsdf::Lambert { .. })
}

/// True when the photon is weighted by w0 at z_M: DIFFUSE, with a non-specular origin on a
/// known triangle (`docs/method.md` (weight pseudo-code), `weighted(m)`).
#[inline]
pub fn is_weighted(p: &Photon) -> bool {
    p.kind() == PhotonKind::Diffuse
        && p.flags & FLAG_SPECULAR_ORIGIN == 0
        && p.origin_prim != NO_PRIM
}

/// The photon-density ratio `ν = N S/(N′ S′)` of the render's `n` paths at radius `r` to the
/// frozen map's; 0 when undefined. It converts the frozen map's raw sums to the render's
/// density, every iteration (`docs/method.md` rule 14).
#[inline]
pub fn density_ratio(n: u64, r: f32, frozen_paths: u64, frozen_radius: f32) -> f64 {
    let v = (n as f64 * f64::from(r) * f64::from(r))
        / (frozen_paths as f64 * f64::from(frozen_radius) * f64::from(frozen_radius));
    if v.is_finite() && v > 0.0 { v } else { 0.0 }
}

/// The raw sums `(s1, s2)` at the surface `y` for the outgoing direction `wo_y` (local to
/// `y.frame`), over the photons of `grid` within `radius` that pass the orientation test,
/// leaving out light path `exclude` if given.
#[allow(clippy::too_many_arguments)]
pub fn radiance_sums(
    grid: &HashGrid<'_>,
    radius: f32,
    e0: f32,
    area_direct: AreaDirect,
    y: &SurfacePoint,
    bsdf_y: &Bsdf,
    wo_y: [f32; 3],
    exclude: Option<u32>,
) -> (f64, f64) {
    let photons = grid.photons();
    let filter = QueryFilter {
        kinds: crate::photon::KindMask::ALL,
        normal: Some((y.geometric_normal, 0.0)),
    };
    let inv_e0 = 1.0 / f64::from(e0);
    if !(inv_e0.is_finite() && inv_e0 > 0.0) || wo_y[2] <= 0.0 && !bsdf_y.is_delta() {
        // A back-facing y (one-sided BSDFs) reflects nothing towards z.
        return (0.0, 0.0);
    }
    let (mut s1, mut s2) = (0.0f64, 0.0f64);
    grid.query(y.position, radius, &filter, |i, _| {
        let Some(p) = photons.get(i as usize) else {
            return;
        };
        if exclude == Some(p.path) {
            return;
        }
        let wi = y
            .frame
            .to_local([-p.direction[0], -p.direction[1], -p.direction[2]]);
        let f = bsdf_y.f(wo_y, wi);
        let c = f64::from(lum([
            p.power[0] * f[0],
            p.power[1] * f[1],
            p.power[2] * f[2],
        ])) * inv_e0;
        if !(c.is_finite() && c > 0.0) {
            return;
        }
        s1 += c;
        if p.kind() != PhotonKind::Direct || gathered_direct_or_caustic(p, area_direct) {
            s2 += c * c;
        }
    });
    (s1, s2)
}

/// The exact per-light-vertex shortcut of `docs/method.md` rule 4: for a current photon whose
/// origin y is Lambertian, the frozen sums at y do not depend on the outgoing direction (on
/// the front side), so they are computed once per photon instead of once per camera vertex
/// that gathers it. `weighted = 0` for any other photon (Phong origins are evaluated at û on
/// demand). The sums are those [`Mixing::weight_at`] computes, bit for bit.
pub fn origin_entry(scene: &SceneView<'_>, frozen: &FrozenMap<'_>, p: &Photon) -> FrozenEntry {
    if !is_weighted(p) {
        return FrozenEntry::default();
    }
    let Some(y) = scene.surface_at(p.origin_prim, p.origin) else {
        return FrozenEntry::default();
    };
    let bsdf = scene.bsdf(y.material);
    if !matches!(bsdf, Bsdf::Lambert { .. }) {
        return FrozenEntry::default();
    }
    let front = [0.0, 0.0, 1.0];
    let (s1, s2) = radiance_sums(
        frozen.grid,
        frozen.radius,
        frozen.e0,
        frozen.area_direct,
        &y,
        &bsdf,
        front,
        None,
    );
    FrozenEntry {
        s1: s1 as f32,
        s2: s2 as f32,
        lambda_prior: bsdf.lambda_prior(front),
        weighted: 1,
        dark: 0,
    }
}

/// The raw sums `(s1, s2, λ_prior)` at a third vertex `sp` in direction `wo`, rounded to
/// `f32` as every cache holds them, so that the cached and the on-demand evaluation of one
/// point give the same bits. λ_prior only matters without photons (it costs a quadrature
/// for Phong), so it is 0 where `s1` is positive.
fn third_vertex_sums(
    fm: &FrozenMap<'_>,
    sp: &SurfacePoint,
    bsdf_y: &Bsdf,
    wo: [f32; 3],
) -> (f32, f32, f32) {
    let (s1, s2) = radiance_sums(
        fm.grid,
        fm.radius,
        fm.e0,
        fm.area_direct,
        sp,
        bsdf_y,
        wo,
        None,
    );
    let prior = if s1 as f32 > 0.0 {
        0.0
    } else {
        bsdf_y.lambda_prior(wo)
    };
    (s1 as f32, s2 as f32, prior)
}

/// The raw sums at the canonical third vertex of `key` (made from the surface `y`),
/// memoised: computed as the exact path computes them at the canonical point, rounded to
/// `f32`. The canonical point is only built on a miss. `None` when the key has no canonical
/// point (a degenerate triangle): a pure function of the key, so every caller then evaluates
/// at its own point and nothing is stored.
fn memo_sums(
    scene: &SceneView<'_>,
    cache: &WeightCache<'_>,
    key: &CellKey,
    fm: &FrozenMap<'_>,
    y: &SurfacePoint,
    bsdf_y: &Bsdf,
) -> Option<(f32, f32, f32)> {
    let (a, b) = cache
        .get_or_compute(key.key, || {
            let (sp, wo) = cache.canonical_point(scene, y, key).ok_or(())?;
            let (s1, s2, prior) = third_vertex_sums(fm, &sp, bsdf_y, wo);
            let packed = u64::from(s1.to_bits()) | (u64::from(s2.to_bits()) << 32);
            Ok::<_, ()>((packed, u64::from(prior.to_bits())))
        })
        .ok()?;
    Some((
        f32::from_bits(a as u32),
        f32::from_bits((a >> 32) as u32),
        f32::from_bits(b as u32),
    ))
}

/// The cache entry of frozen photon `p` (computed once per frozen map): its leave-one-out
/// sums at its origin and its dark count at its landing point ([`dark_lobe_count`]).
/// `stack` is traversal scratch of at least `scene.bvh.stack_len()` entries.
#[allow(clippy::too_many_arguments)]
pub fn frozen_entry(
    scene: &SceneView<'_>,
    grid: &HashGrid<'_>,
    radius: f32,
    e0: f32,
    area_direct: AreaDirect,
    p: &Photon,
    stack: &mut [StackEntry],
) -> FrozenEntry {
    if !is_weighted(p) {
        return FrozenEntry::default();
    }
    let Some(y) = scene.surface_at(p.origin_prim, p.origin) else {
        return FrozenEntry::default();
    };
    let bsdf = scene.bsdf(y.material);
    if bsdf.is_delta() {
        return FrozenEntry::default();
    }
    let wo_y = y.frame.to_local(p.direction);
    let (s1, s2) = radiance_sums(grid, radius, e0, area_direct, &y, &bsdf, wo_y, Some(p.path));
    FrozenEntry {
        s1: s1 as f32,
        s2: s2 as f32,
        lambda_prior: if wo_y[2] > 0.0 {
            bsdf.lambda_prior(wo_y)
        } else {
            0.0
        },
        weighted: 1,
        dark: dark_lobe_count(scene, p, stack),
    }
}

/// Of [`DARK_LOBE_DIRECTIONS`] stratified cosine directions around the landing point of `p`
/// (on the side it arrived from), how many see no possible origin of a weighted photon: a
/// miss, a delta BSDF, or a BSDF whose albedo towards the point is 0 (an emitter's black
/// face, the back of a one-sided surface). This is the part of a cosine lobe at z_M that no
/// frozen photon can ever come from; the photons' own estimate of the lit lobe cannot see it
/// below its noise (`crate::mis::LobeNormalisation`). The pattern is rotated by a stream
/// keyed on the photon (deterministic). The lobe is the cosine one whatever z_M's BSDF is:
/// a glossy z_M gets an approximation, which only moves its weights, not the image's mean.
pub fn dark_lobe_count(scene: &SceneView<'_>, p: &Photon, stack: &mut [StackEntry]) -> u16 {
    if stack.len() < scene.bvh.stack_len() {
        return 0;
    }
    let n = p.normal;
    // The side the photon came from.
    let towards = -(n[0] * p.direction[0] + n[1] * p.direction[1] + n[2] * p.direction[2]);
    let n = if towards >= 0.0 { n } else { n.map(|c| -c) };
    let frame = Frame::from_normal(n);
    let key = u64::from(p.position[0].to_bits())
        ^ u64::from(p.position[1].to_bits()).rotate_left(21)
        ^ u64::from(p.position[2].to_bits()).rotate_left(42);
    let mut rng = KeyedRng::new(key, Domain::FrozenLobe, 0, u64::from(p.path));
    let [jx, jy] = rng.next_2d();
    let s = p.position[0]
        .abs()
        .max(p.position[1].abs())
        .max(p.position[2].abs())
        .max(1.0e-30);
    let origin = [0, 1, 2].map(|a| p.position[a] + SHADOW_EPSILON * s * n[a]);
    let mut dark = 0u16;
    for k in 0..DARK_LOBE_DIRECTIONS {
        let u = [
            ((f32::from(k % 2) + jx) * 0.5).min(ONE_MINUS_EPSILON),
            ((f32::from(k / 2) + jy) / f32::from(DARK_LOBE_DIRECTIONS.div_ceil(2)))
                .min(ONE_MINUS_EPSILON),
        ];
        let dir = frame.to_world(sample_cosine_hemisphere(u));
        let ray = Ray::segment(origin, dir, 0.0, f32::INFINITY);
        let hit = scene.bvh.intersect1(&ray, stack);
        let lit = scene.surface(&ray, &hit).is_some_and(|y| {
            let bsdf = scene.bsdf(y.material);
            let wo = y.frame.to_local(dir.map(|c| -c));
            !bsdf.is_delta() && lum(bsdf.albedo(wo)) > 0.0
        });
        if !lit {
            dark += 1;
        }
    }
    dark
}

impl Mixing<'_> {
    /// The origin entry of current photon `p` for this mixing (`docs/method.md` rule 4): the
    /// direction-independent sums at its Lambertian origin, exactly as [`Self::photon_w0`]
    /// would compute them — from the memo when it is on ([`origin_entry`] otherwise).
    /// `weighted = 0` (evaluate on demand) for any other photon.
    pub fn origin_entry(&self, scene: &SceneView<'_>, p: &Photon) -> FrozenEntry {
        let Some(cache) = &self.cache else {
            return origin_entry(scene, &self.frozen, p);
        };
        if !is_weighted(p) {
            return FrozenEntry::default();
        }
        let Some(y) = scene.surface_at(p.origin_prim, p.origin) else {
            return FrozenEntry::default();
        };
        let bsdf = scene.bsdf(y.material);
        if !matches!(bsdf, Bsdf::Lambert { .. }) {
            return FrozenEntry::default();
        }
        let Some((s1, s2, lambda_prior)) = cache
            .key(EntryKind::Radiance, &y, None)
            .and_then(|key| memo_sums(scene, cache, &key, &self.frozen, &y, &bsdf))
        else {
            return FrozenEntry::default();
        };
        FrozenEntry {
            s1,
            s2,
            lambda_prior,
            weighted: 1,
            dark: 0,
        }
    }

    /// The [`WeightContext`] at z_M (`docs/method.md` (weight pseudo-code), `weight_context`): for the
    /// optimal strategies, one term per weighted F-photon in the ball of radius r′ around
    /// z_M, written to `scratch`.
    ///
    /// # Errors
    /// `CapacityError { needed, available }` when `scratch` cannot hold every term (the
    /// caller retries with a larger one).
    pub fn context_at(
        &self,
        scene: &SceneView<'_>,
        z: &ZVertex,
        scratch: &mut [BallTerm],
    ) -> Result<WeightContext, CapacityError> {
        let kappa = 1.0;
        match self.strategy {
            Strategy::Fixed => return Ok(WeightContext::constant(0.0)),
            Strategy::Constant(c) => return Ok(WeightContext::constant(c)),
            Strategy::Balance => return Ok(WeightContext::balance(kappa)),
            // The camera pass builds CAMIS's context from its prefix (`WeightContext::camis`).
            Strategy::Camis => return Ok(WeightContext::camis(1.0, true, 0.0, 1)),
            Strategy::Optimal | Strategy::OptimalBox => {}
        }
        let Some(cache) = &self.cache else {
            return self.context_exact(z, scratch);
        };
        let wo = depends_on_outgoing(&z.bsdf).then_some(z.wo);
        let Some(key) = cache.key(EntryKind::Context, &z.sp, wo) else {
            return self.context_exact(z, scratch);
        };
        let (g, lobe) = cache.get_or_compute(key.key, || {
            // A point the key cannot place has no canonical context: the exact one stands
            // in (the same for every caller of this key, since it depends on the key only
            // through the surface — never reached for surfaces inside the scene).
            let ctx = match cache.canonical_point(scene, &z.sp, &key) {
                Some((sp, wo)) => self.context_exact(
                    &ZVertex {
                        sp,
                        bsdf: z.bsdf,
                        wo,
                    },
                    scratch,
                ),
                None => self.context_exact(z, scratch),
            };
            ctx.map(|c| (c.g.to_bits(), c.survival.to_bits()))
        })?;
        Ok(WeightContext {
            strategy: self.strategy,
            g: f64::from_bits(g),
            kappa,
            b: 0.0,
            survival: f64::from_bits(lobe),
            prefix_acceptance: 1.0,
            acceptance_area: 0.0,
            correlation_floor: 0.0,
        })
    }

    /// [`Self::context_at`] evaluated exactly at `z` (no memo).
    ///
    /// # Errors
    /// As [`Self::context_at`].
    pub fn context_exact(
        &self,
        z: &ZVertex,
        scratch: &mut [BallTerm],
    ) -> Result<WeightContext, CapacityError> {
        let kappa = 1.0;
        let (n, known_unlit) = self.ball_terms(z, scratch)?;
        let terms = &mut scratch[..n];
        // The roulette's variance estimate needs the ball to sample the whole lobe at z_M:
        // a glossy lobe (a fraction ~2/(n+2) of the hemisphere for Phong exponent n) holds
        // a handful of a ball's photons, too few to tell what the continuation is worth, so
        // glossy vertices always continue.
        if let (Some(model), false) = (self.continuation.model(), depends_on_outgoing(&z.bsdf)) {
            return Ok(WeightContext::with_roulette(
                self.strategy,
                terms,
                self.nu,
                kappa,
                known_unlit,
                model,
            ));
        }
        Ok(match self.strategy {
            // Self-normalised ball sums with 1 − 𝔅 in positive form (`mis::LobeNormalisation`):
            // well-conditioned where the whole lobe is lit and 1 − 𝔅 is O(1/N_S).
            Strategy::Optimal => {
                WeightContext::optimal_normalised(terms, self.nu, kappa, known_unlit)
            }
            _ => WeightContext::optimal_box_normalised_in_place(terms, self.nu, kappa, known_unlit),
        })
    }

    /// The photon noise fixed BDD M leaves at z_M, `J_0 = ν Σ_k e′_k κ f_k²` over the ball
    /// (in the units of [`WeightContext::with_roulette`]'s `J`): what the host averages over
    /// the image to set the roulette's exchange rate.
    ///
    /// # Errors
    /// As [`Self::context_at`].
    pub fn fixed_noise_at(
        &self,
        z: &ZVertex,
        scratch: &mut [BallTerm],
    ) -> Result<f64, CapacityError> {
        let (n, known_unlit) = self.ball_terms(z, scratch)?;
        let terms = &scratch[..n];
        Ok(crate::mis::fixed_noise(terms, self.nu, 1.0, known_unlit))
    }

    /// One term per weighted frozen photon in the ball around z_M, written to the front of
    /// `scratch`; returns their count and the known-unlit part of the lobe.
    fn ball_terms(
        &self,
        z: &ZVertex,
        scratch: &mut [BallTerm],
    ) -> Result<(usize, f64), CapacityError> {
        let kappa = 1.0;
        let fm = &self.frozen;
        let photons = fm.grid.photons();
        let filter = QueryFilter {
            kinds: crate::photon::KindMask::only(PhotonKind::Diffuse),
            normal: Some((z.sp.geometric_normal, 0.0)),
        };
        let inv_e0 = 1.0 / f64::from(fm.e0);
        let mut n = 0usize;
        let mut dark = 0u64;
        fm.grid.query(z.sp.position, fm.radius, &filter, |i, _| {
            let (Some(p), Some(c)) = (photons.get(i as usize), fm.cache.get(i as usize)) else {
                return;
            };
            if c.weighted == 0 {
                return;
            }
            let wi =
                z.sp.frame
                    .to_local([-p.direction[0], -p.direction[1], -p.direction[2]]);
            let (f, q) = z.bsdf.f_pdf(z.wo, wi);
            let (f, q) = (f64::from(lum(f)), f64::from(q));
            let (eta, lam) = eta_lambda(
                self.nu,
                f64::from(c.s1),
                f64::from(c.s2),
                f64::from(c.lambda_prior),
            );
            let cos = f64::from(wi[2]);
            let d = denominator(kappa, f, cos, q, lam, eta);
            if d.is_infinite() {
                return;
            }
            let e = f64::from(lum(p.power)) * inv_e0;
            dark += u64::from(c.dark);
            if let Some(slot) = scratch.get_mut(n) {
                *slot = BallTerm {
                    f,
                    d,
                    e,
                    p: lit_excess(kappa, f, d, cos, q, lam, eta, e),
                };
            }
            n += 1;
        });
        if n > scratch.len() {
            return Err(CapacityError {
                needed: n,
                available: scratch.len(),
            });
        }
        // The part of the lobe no photon can come from, from the ball photons' dark counts.
        let known_unlit = if n > 0 {
            dark as f64 / (n as f64 * f64::from(DARK_LOBE_DIRECTIONS))
        } else {
            0.0
        };
        Ok((n, known_unlit))
    }

    /// w0 of a current photon gathered at z_M: `1 − w1(z_M, v, y_j)` for a weighted photon
    /// (DIFFUSE, non-specular origin), 1 otherwise (Rule S; DIRECT and CAUSTIC photons are
    /// not mixed). The photon side of the join path.
    pub fn photon_w0(
        &self,
        scene: &SceneView<'_>,
        ctx: &WeightContext,
        z: &ZVertex,
        p: &Photon,
    ) -> f64 {
        self.photon_w0_cached(scene, ctx, z, p, None)
    }

    /// [`Self::photon_w0`] with the photon's [`origin_entry`] if one was computed (the same
    /// value, without the frozen query).
    pub fn photon_w0_cached(
        &self,
        scene: &SceneView<'_>,
        ctx: &WeightContext,
        z: &ZVertex,
        p: &Photon,
        cached: Option<&FrozenEntry>,
    ) -> f64 {
        if is_weighted(p) {
            1.0 - self.weight_impl(scene, ctx, z, p.origin_prim, p.origin, cached, None)
        } else {
            1.0
        }
    }

    /// [`Self::photon_w0`] through the photon's slot of the per-photon origin memo
    /// ([`OriginSlot`]): its origin entry, or for an origin whose BSDF depends on the
    /// outgoing direction the memoised sums of the bin towards z, are computed once and read
    /// back by later gathers of the photon. The same value as [`Self::photon_w0`].
    pub fn photon_w0_memo(
        &self,
        scene: &SceneView<'_>,
        ctx: &WeightContext,
        z: &ZVertex,
        p: &Photon,
        slot: &OriginSlot,
    ) -> f64 {
        if !is_weighted(p) {
            return 1.0;
        }
        let e = slot.get_or_compute(|| self.origin_entry(scene, p));
        1.0 - self.weight_impl(scene, ctx, z, p.origin_prim, p.origin, Some(&e), Some(slot))
    }

    /// w1 of the camera continuation from z_M whose first hit is `y` — the camera side of the
    /// join path (0 for a specular y: Rule S).
    pub fn continuation_w1(
        &self,
        scene: &SceneView<'_>,
        ctx: &WeightContext,
        z: &ZVertex,
        y: &SurfacePoint,
    ) -> f64 {
        self.weight_at(scene, ctx, z, y.prim, y.position)
    }

    /// w1(z_M, v, y) for the vertex y on triangle `y_prim` at `y_position` — the one weight
    /// function both sides call (`docs/method.md` (weight pseudo-code), `weight`). 0 for a specular or
    /// unknown y (Rule S) and for directions the camera cannot sample.
    pub fn weight_at(
        &self,
        scene: &SceneView<'_>,
        ctx: &WeightContext,
        z: &ZVertex,
        y_prim: u32,
        y_position: [f32; 3],
    ) -> f64 {
        self.weight_impl(scene, ctx, z, y_prim, y_position, None, None)
    }

    // The join path's three vertices, the context and the photon's two optional caches: one
    // private function, so that both sides provably evaluate the same one.
    #[allow(clippy::too_many_arguments)]
    fn weight_impl(
        &self,
        scene: &SceneView<'_>,
        ctx: &WeightContext,
        z: &ZVertex,
        y_prim: u32,
        y_position: [f32; 3],
        cached: Option<&FrozenEntry>,
        slot: Option<&OriginSlot>,
    ) -> f64 {
        if self.strategy == Strategy::Fixed {
            return 0.0;
        }
        let Some(y) = scene.surface_at(y_prim, y_position) else {
            return 0.0;
        };
        let bsdf_y = scene.bsdf(y.material);
        if bsdf_y.is_delta() {
            return 0.0;
        }
        // u: the light-flow direction from y to z; the camera samples −u at z.
        let Some(u) = normalize(sub(z.sp.position, y.position)) else {
            return 0.0;
        };
        let wi = z.sp.frame.to_local([-u[0], -u[1], -u[2]]);
        let (f, q) = z.bsdf.f_pdf(z.wo, wi);
        let (f, q) = (f64::from(lum(f)), f64::from(q));
        if !(f > 0.0 && q > 0.0) {
            return 0.0;
        }
        if let Strategy::Constant(_) = self.strategy {
            return ctx.weight(f, f64::from(wi[2]), q, 0.0, 0.0);
        }
        let fm = &self.frozen;
        let wo_y = y.frame.to_local(u);
        // y turned away from z: the camera's continuation would meet y's back face and gather
        // nothing, so strategy M alone can produce this path (the zero-pdf rule, rule 9):
        // w1 = 0 on both sides. (With η = λ = 0 the formula would give w1 ≥ 1 and lose the
        // photon's contribution altogether.)
        if wo_y[2] <= 0.0 {
            return 0.0;
        }
        if self.strategy == Strategy::Camis {
            let d = sub(z.sp.position, y.position);
            let dist2 = f64::from(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
            return ctx.camis_weight(f64::from(wi[2]), q, f64::from(wo_y[2]), dist2);
        }
        // Sums pass through f32 on both paths (the caches are f32), so the cached and the
        // on-demand evaluation of one y give the same bits. An origin entry holds exactly
        // what this function would compute for its photon's origin (`Mixing::origin_entry`:
        // memoised when the memo is on, exact otherwise), so the memo's key and canonical
        // point are only built without one.
        let memo = || {
            let c = self.cache.as_ref()?;
            let wo = depends_on_outgoing(&bsdf_y).then_some(wo_y);
            let key = c.key(EntryKind::Radiance, &y, wo)?;
            let sums = || memo_sums(scene, c, &key, fm, &y, &bsdf_y);
            match (slot, wo) {
                // A photon's origin with a binned BSDF: the bin's sums are kept in its slot.
                (Some(s), Some(_)) => s.binned(key.key.bin(), sums),
                _ => sums(),
            }
        };
        let (s1, s2, prior) = match cached.filter(|c| c.weighted != 0) {
            Some(c) => (c.s1, c.s2, c.lambda_prior),
            None => match memo() {
                Some(sums) => sums,
                None => third_vertex_sums(fm, &y, &bsdf_y, wo_y),
            },
        };
        let (s1, s2, prior) = (f64::from(s1), f64::from(s2), f64::from(prior));
        let (eta, lam) = eta_lambda(self.nu, s1, s2, prior);
        ctx.weight(f, f64::from(wi[2]), q, lam, eta)
    }
}
