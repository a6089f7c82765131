//! A deterministic, lock-free memo of the weights' expensive inputs (the cheap-weights mode of
//! [`super::Mixing`]).
//!
//! A weight w1(z, v, y) needs two frozen-map ball sums: the per-(z_M, v) context (Ĝ, one term
//! per weighted frozen photon around z_M) and the raw sums (s1, s2, λ_prior) at the third
//! vertex y in the direction towards z_M. Both are smooth functions of position on the scale
//! of the frozen radius r′ (they are ball averages over it), and the frozen map never changes
//! during a render. So instead of a ball query per call, the weight reads them at a
//! **canonical point**: the centre of z's (or y's) cache cell projected onto its triangle's
//! plane, with the outgoing direction replaced by the centre of its direction bin where the
//! BSDF depends on it (Lambertian surfaces do not, and get one bin). The weight stays one
//! function of (z, v, y) that the camera side and the photon side call alike, so
//! `w0 + w1 = 1` stays exact on every join path; it is only a coarser approximation of the
//! optimum, which moves the variance, never the mean (`docs/method.md` §4).
//!
//! The memo is a fixed-size open-addressing table of atomics lent by the caller: a slot is
//! claimed by a compare-and-swap, filled, then published with a release store of its state
//! word (the key's first word). Slots are 32 bytes and keys of neighbouring cells share a
//! block of 64 slots in Morton order, placed by a hash of the rest of the key: the table is
//! larger than a CPU's last-level cache on full-size images, and the camera pass meets the
//! cells of neighbouring pixels one after another, so locality decides what a lookup costs.
//!
//! Because a value is a pure function of its key (and of the frozen map and ν), it does not
//! matter which thread computes it first, or whether a thread that finds a slot busy or the
//! table full computes it again without storing: every reader gets the same bits, so images
//! stay bit-identical for any thread count. Nothing allocates; the table never grows.
//!
//! Keys are exact (the triangle, the integer cell coordinates and the bin are stored and
//! compared), so two inputs share a value only when they share a cell and a bin.

use core::sync::atomic::{AtomicU64, Ordering};

use crate::scene::{SceneView, SurfacePoint};
use crate::vector::{cross, dot, normalize, sub};

/// Direction bins per axis of the projected hemisphere (32 × 32: about 3.6° at the pole).
pub const DIRECTION_BINS: u32 = 32;

/// Linear probes before a lookup gives up (and computes without storing).
pub const MAX_PROBES: usize = 16;

/// Largest cell coordinate magnitude a key can hold (21 bits signed per axis).
const CELL_LIMIT: i64 = 1 << 20;

/// The state word of a slot: empty, being filled, or the key's first word with
/// [`PRESENT`] set (a key's first word never uses bit 63).
const EMPTY: u64 = 0;
const BUSY: u64 = 1;
const PRESENT: u64 = 1 << 63;

/// One slot of the memo (32 bytes, aligned so that a slot never straddles a cache line):
/// the state word (empty, being filled, or the key's first word with bit 63 set), the key's
/// second word and the value in two words.
#[derive(Debug, Default)]
#[repr(C, align(32))]
pub struct CacheSlot {
    state: AtomicU64,
    key_b: AtomicU64,
    value_a: AtomicU64,
    value_b: AtomicU64,
}

impl CacheSlot {
    /// An empty slot.
    pub const fn new() -> Self {
        Self {
            state: AtomicU64::new(EMPTY),
            key_b: AtomicU64::new(0),
            value_a: AtomicU64::new(0),
            value_b: AtomicU64::new(0),
        }
    }
}

/// What a key is a key of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EntryKind {
    /// A per-(z_M, v) weight context (value: Ĝ and w̄1 as `f64` bits).
    Context = 0,
    /// Raw frozen sums at a third vertex (value: s1 and s2 as `f32` bits, λ_prior).
    Radiance = 1,
}

/// The exact key of a canonical point: kind, triangle, direction bin and cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CacheKey {
    a: u64,
    b: u64,
}

/// The low two bits of each of the three 21-bit cell fields of a key's second word.
const CELL_LOW_BITS: u64 = 3 | (3 << 21) | (3 << 42);

/// Slots of one block: the 4 × 4 × 4 cells that share everything but their coordinates'
/// low two bits.
const BLOCK_SLOTS: usize = 64;

impl CacheKey {
    /// The direction bin of the key (0 for one bin).
    pub fn bin(&self) -> u32 {
        ((self.a >> 1) & 0x7ff) as u32
    }

    /// The key's home slot. Keys that differ only in the low two bits of their cell
    /// coordinates share a block of [`BLOCK_SLOTS`] consecutive slots (2 KiB: one page, 32
    /// cache lines) and sit in it in Morton order, so the camera pass, whose neighbouring
    /// pixels meet neighbouring cells, reuses pages and lines instead of missing on each
    /// lookup. The block's place is a hash of the rest of the key.
    fn home(&self) -> usize {
        // splitmix64 finaliser over both words without the cells' low bits.
        let b = self.b & !CELL_LOW_BITS;
        let mut x = self.a ^ b.rotate_left(29) ^ 0x9E37_79B9_7F4A_7C15;
        x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        x ^= x >> 31;
        let low = |shift: u32| ((self.b >> shift) & 3) as usize;
        let (cx, cy, cz) = (low(0), low(21), low(42));
        // Morton order of the 4 × 4 × 4 cells of the block.
        let morton = (cx & 1)
            | ((cy & 1) << 1)
            | ((cz & 1) << 2)
            | ((cx >> 1) << 3)
            | ((cy >> 1) << 4)
            | ((cz >> 1) << 5);
        ((x as usize) & !(BLOCK_SLOTS - 1)) | morton
    }
}

/// A key with its cell and the canonical outgoing direction (see [`WeightCache::key`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellKey {
    /// The exact key.
    pub key: CacheKey,
    /// Integer cell coordinates.
    pub cell: [i64; 3],
    /// The bin-centre direction (local), `(0, 0, 1)` for one bin.
    pub wo: [f32; 3],
}

/// The memo: caller-lent slots and the cell edge of the canonical points.
///
/// # Examples
/// ```
/// use bdpm_core::transport::weight_cache::{CacheSlot, WeightCache};
/// let slots: Vec<CacheSlot> = (0..1024).map(|_| CacheSlot::new()).collect();
/// let cache = WeightCache::new(&slots, 0.02).unwrap();
/// assert_eq!(cache.cell(), 0.02);
/// assert!(WeightCache::new(&slots[..1000], 0.02).is_none()); // not a power of two
/// ```
#[derive(Clone, Copy, Debug)]
pub struct WeightCache<'a> {
    slots: &'a [CacheSlot],
    cell: f32,
    inv_cell: f32,
}

impl<'a> WeightCache<'a> {
    /// A memo over `slots` (a power-of-two count, at least [`MAX_PROBES`]) with canonical
    /// points on a grid of edge `cell` (finite, > 0). `None` otherwise.
    pub fn new(slots: &'a [CacheSlot], cell: f32) -> Option<Self> {
        let inv_cell = 1.0 / cell;
        (slots.len().is_power_of_two()
            && slots.len() >= MAX_PROBES
            && cell.is_finite()
            && cell > 0.0
            && inv_cell.is_finite())
        .then_some(Self {
            slots,
            cell,
            inv_cell,
        })
    }

    /// The cell edge.
    pub fn cell(&self) -> f32 {
        self.cell
    }

    /// Empties every slot (single-threaded use only: between iterations, e.g. when ν
    /// changes with a shrinking radius).
    pub fn clear(&self) {
        for s in self.slots {
            s.state.store(EMPTY, Ordering::Relaxed);
        }
    }

    /// How many slots hold a value.
    pub fn occupied(&self) -> usize {
        self.slots
            .iter()
            .filter(|s| s.state.load(Ordering::Relaxed) > BUSY)
            .count()
    }

    /// The key of `sp` with local outgoing direction `wo` (`None` for `wo` when the BSDF does
    /// not depend on it: one bin), and what [`Self::canonical_point`] needs to place its
    /// canonical point. `None` when the cell coordinates do not fit a key (then the caller
    /// evaluates at the exact point). Cheap: the canonical point is only built on a miss.
    pub fn key(&self, kind: EntryKind, sp: &SurfacePoint, wo: Option<[f32; 3]>) -> Option<CellKey> {
        let mut cell = [0i64; 3];
        for (slot, &x) in cell.iter_mut().zip(&sp.position) {
            let c = libm::floorf(x * self.inv_cell);
            if !(c.is_finite() && (c as i64).abs() < CELL_LIMIT) {
                return None;
            }
            *slot = c as i64;
        }
        let (bin, wo_canon) = match wo {
            None => (0u32, [0.0, 0.0, 1.0]),
            Some(w) => direction_bin(w)?,
        };
        let pack = |c: i64| (c + CELL_LIMIT) as u64 & ((1 << 21) - 1);
        Some(CellKey {
            key: CacheKey {
                a: (kind as u64) | (u64::from(bin) << 1) | (u64::from(sp.prim) << 12),
                b: pack(cell[0]) | (pack(cell[1]) << 21) | (pack(cell[2]) << 42),
            },
            cell,
            wo: wo_canon,
        })
    }

    /// The canonical point of a key from [`Self::key`] for the surface `sp` it was made
    /// from: its cell's centre projected onto `sp`'s triangle plane, with the bin-centre
    /// direction.
    pub fn canonical_point(
        &self,
        scene: &SceneView<'_>,
        sp: &SurfacePoint,
        key: &CellKey,
    ) -> Option<(SurfacePoint, [f32; 3])> {
        let centre = [0, 1, 2].map(|a| (key.cell[a] as f32 + 0.5) * self.cell);
        // The plane from the triangle's own vertices, never from the hit point: every caller
        // of a key must get the same bits.
        let tri = scene.arrays.triangles.get(sp.prim as usize)?;
        let n = normalize(cross(sub(tri.v1, tri.v0), sub(tri.v2, tri.v0)))?;
        let off = dot(sub(centre, tri.v0), n);
        let point = [0, 1, 2].map(|a| centre[a] - off * n[a]);
        Some((scene.surface_at(sp.prim, point)?, key.wo))
    }

    /// The value of `key`, computing it with `compute` when absent (and storing it when a
    /// slot is free). `compute` must be a pure function of the key.
    pub fn get_or_compute<E>(
        &self,
        key: CacheKey,
        compute: impl FnOnce() -> Result<(u64, u64), E>,
    ) -> Result<(u64, u64), E> {
        let stored = key.a | PRESENT;
        let home = key.home();
        let mask = self.slots.len() - 1;
        let mut claimed: Option<&CacheSlot> = None;
        for probe in 0..MAX_PROBES {
            let Some(slot) = self.slots.get(home.wrapping_add(probe) & mask) else {
                break;
            };
            // Acquire: a slot's key and value are read after the release store that
            // published them.
            let state = slot.state.load(Ordering::Acquire);
            if state == stored && slot.key_b.load(Ordering::Relaxed) == key.b {
                return Ok((
                    slot.value_a.load(Ordering::Relaxed),
                    slot.value_b.load(Ordering::Relaxed),
                ));
            }
            if state == EMPTY
                && slot
                    .state
                    .compare_exchange(EMPTY, BUSY, Ordering::Acquire, Ordering::Relaxed)
                    .is_ok()
            {
                claimed = Some(slot);
                break;
            }
            // Busy (being filled by another thread) or another key: probe on.
        }
        let value = compute();
        if let Some(slot) = claimed {
            match &value {
                Ok((va, vb)) => {
                    slot.key_b.store(key.b, Ordering::Relaxed);
                    slot.value_a.store(*va, Ordering::Relaxed);
                    slot.value_b.store(*vb, Ordering::Relaxed);
                    slot.state.store(stored, Ordering::Release);
                }
                Err(_) => slot.state.store(EMPTY, Ordering::Release),
            }
        }
        value
    }
}

/// One current photon's slot of the per-photon origin memo (16 bytes): its origin entry
/// ([`super::mixed::Mixing::origin_entry`]) once a gather has computed it.
///
/// The photon side of the weights reads the sums at a photon's origin y every time a camera
/// vertex gathers the photon. Computing them for every photon before the camera pass pays
/// only where photons are gathered often (it was 10 % faster on svcm-point and 15 % slower on
/// svcm-sun, whose camera vertices mostly skip the weights); this memo computes each entry at
/// the first gather that needs it and then reads it from an array indexed like the photons,
/// which a gather walks almost in order. An entry is a pure function of its photon, so two
/// threads that compute it at once store the same bits, and which one wins does not matter.
#[derive(Debug, Default)]
#[repr(C, align(16))]
pub struct OriginSlot {
    sums: AtomicU64,
    rest: AtomicU64,
}

/// [`OriginSlot`] states (bits 32..34 of its second word; a binned entry keeps its direction
/// bin in bits 34..).
const ORIGIN_EMPTY: u64 = 0;
const ORIGIN_ENTRY: u64 = 1;
const ORIGIN_NONE: u64 = 2;
const ORIGIN_BUSY: u64 = 3;
const ORIGIN_BINNED: u64 = 4;
const ORIGIN_STATE_BITS: u32 = 3;

impl OriginSlot {
    /// An empty slot.
    pub const fn new() -> Self {
        Self {
            sums: AtomicU64::new(0),
            rest: AtomicU64::new(ORIGIN_EMPTY),
        }
    }

    /// Empties the slot (between iterations: the photons change).
    pub fn clear(&self) {
        self.rest.store(ORIGIN_EMPTY, Ordering::Relaxed);
    }

    fn state(rest: u64) -> u64 {
        (rest >> 32) & ((1 << ORIGIN_STATE_BITS) - 1)
    }

    /// The photon's origin entry, computed by `compute` (a pure function of the slot's
    /// photon) the first time. An entry that is not `weighted` is kept as such (the caller
    /// then evaluates on demand, see [`Self::binned`]), with its sums and dark count dropped.
    #[inline]
    pub fn get_or_compute(
        &self,
        compute: impl FnOnce() -> super::mixed::FrozenEntry,
    ) -> super::mixed::FrozenEntry {
        // Acquire: the sums are read after the release store that published them.
        let rest = self.rest.load(Ordering::Acquire);
        match Self::state(rest) {
            ORIGIN_ENTRY => {
                let sums = self.sums.load(Ordering::Relaxed);
                return super::mixed::FrozenEntry {
                    s1: f32::from_bits(sums as u32),
                    s2: f32::from_bits((sums >> 32) as u32),
                    lambda_prior: f32::from_bits(rest as u32),
                    weighted: 1,
                    dark: 0,
                };
            }
            ORIGIN_EMPTY => {}
            _ => return super::mixed::FrozenEntry::default(),
        }
        let e = compute();
        if e.weighted != 0 {
            // Every thread that gets here stores the same bits (`compute` is pure), and a
            // photon with an entry never takes the other states.
            self.sums.store(
                u64::from(e.s1.to_bits()) | (u64::from(e.s2.to_bits()) << 32),
                Ordering::Relaxed,
            );
            self.rest.store(
                u64::from(e.lambda_prior.to_bits()) | (ORIGIN_ENTRY << 32),
                Ordering::Release,
            );
            super::mixed::FrozenEntry { dark: 0, ..e }
        } else {
            let _ = self.rest.compare_exchange(
                ORIGIN_EMPTY,
                ORIGIN_NONE << 32,
                Ordering::Relaxed,
                Ordering::Relaxed,
            );
            super::mixed::FrozenEntry::default()
        }
    }

    /// The raw sums at the photon's origin for direction bin `bin` (an origin whose BSDF
    /// depends on the outgoing direction, which [`Self::get_or_compute`] left to the
    /// caller): `compute` (a pure function of the photon and the bin) the first time, and
    /// afterwards for the same bin from the slot. A photon is gathered from points within the
    /// gather radius of its landing point, so from nearly one direction at its origin: the
    /// first bin is kept (claimed once, never overwritten, so a reader never sees the sums of
    /// another bin), and other bins are computed without storing.
    #[inline]
    pub fn binned(
        &self,
        bin: u32,
        compute: impl FnOnce() -> Option<(f32, f32, f32)>,
    ) -> Option<(f32, f32, f32)> {
        let rest = self.rest.load(Ordering::Acquire);
        let state = Self::state(rest);
        let tag = u64::from(bin) << (32 + ORIGIN_STATE_BITS);
        if state == ORIGIN_BINNED && rest >> (32 + ORIGIN_STATE_BITS) == u64::from(bin) {
            let sums = self.sums.load(Ordering::Relaxed);
            return Some((
                f32::from_bits(sums as u32),
                f32::from_bits((sums >> 32) as u32),
                f32::from_bits(rest as u32),
            ));
        }
        let claimed = state == ORIGIN_NONE
            && self
                .rest
                .compare_exchange(
                    rest,
                    ORIGIN_BUSY << 32,
                    Ordering::Acquire,
                    Ordering::Relaxed,
                )
                .is_ok();
        let value = compute();
        if claimed {
            match value {
                Some((s1, s2, prior)) => {
                    self.sums.store(
                        u64::from(s1.to_bits()) | (u64::from(s2.to_bits()) << 32),
                        Ordering::Relaxed,
                    );
                    self.rest.store(
                        u64::from(prior.to_bits()) | (ORIGIN_BINNED << 32) | tag,
                        Ordering::Release,
                    );
                }
                None => self.rest.store(ORIGIN_NONE << 32, Ordering::Release),
            }
        }
        value
    }
}

/// The bin of a local direction on the front hemisphere (orthographic projection onto the
/// tangent plane, a [`DIRECTION_BINS`]² grid over [−1, 1]²) and the bin centre's direction.
/// `None` for back-facing or non-finite directions.
pub fn direction_bin(w: [f32; 3]) -> Option<(u32, [f32; 3])> {
    if !(w[2] > 0.0 && w.iter().all(|c| c.is_finite())) {
        return None;
    }
    let nb = DIRECTION_BINS as f32;
    let ix = (((w[0] + 1.0) * 0.5 * nb) as u32).min(DIRECTION_BINS - 1);
    let iy = (((w[1] + 1.0) * 0.5 * nb) as u32).min(DIRECTION_BINS - 1);
    let mut x = (ix as f32 + 0.5) / nb * 2.0 - 1.0;
    let mut y = (iy as f32 + 0.5) / nb * 2.0 - 1.0;
    let r2 = x * x + y * y;
    // Corner bins' centres lie outside the disc: pull them onto it, just above the horizon.
    const RIM: f32 = 0.999;
    if r2 > RIM * RIM {
        let s = RIM / libm::sqrtf(r2);
        x *= s;
        y *= s;
    }
    let z = libm::sqrtf((1.0 - x * x - y * y).max(0.0));
    Some((iy * DIRECTION_BINS + ix, [x, y, z]))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn bins_cover_the_hemisphere_and_centres_are_unit_front_directions() {
        for i in 0..2000 {
            let a = i as f32 * 0.7123;
            let z = (i as f32 / 2000.0).max(1e-4);
            let s = (1.0 - z * z).sqrt();
            let w = [s * a.cos(), s * a.sin(), z];
            let (bin, c) = direction_bin(w).unwrap();
            assert!(bin < DIRECTION_BINS * DIRECTION_BINS);
            let len = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
            assert!((len - 1.0).abs() < 1e-5 && c[2] > 0.0, "{c:?}");
            // The centre falls in its own bin (or on the rim for corner bins).
            let (again, _) = direction_bin(c).unwrap();
            let (bx, by) = (bin % DIRECTION_BINS, bin / DIRECTION_BINS);
            let (ax, ay) = (again % DIRECTION_BINS, again / DIRECTION_BINS);
            assert!(bx.abs_diff(ax) <= 1 && by.abs_diff(ay) <= 1);
        }
        assert!(direction_bin([0.0, 0.0, -1.0]).is_none());
        assert!(direction_bin([f32::NAN, 0.0, 1.0]).is_none());
    }

    #[test]
    fn a_value_is_computed_once_and_read_back_and_a_full_table_still_answers() {
        let slots: Vec<CacheSlot> = (0..16).map(|_| CacheSlot::new()).collect();
        let cache = WeightCache::new(&slots, 1.0).unwrap();
        let mut calls = 0;
        for k in 0..40u64 {
            let key = CacheKey { a: k, b: 7 };
            let v = cache
                .get_or_compute::<()>(key, || {
                    calls += 1;
                    Ok((k * 3, k + 1))
                })
                .unwrap();
            assert_eq!(v, (k * 3, k + 1));
        }
        assert_eq!(calls, 40);
        assert_eq!(cache.occupied(), 16);
        // Stored keys are read back without calling compute; the others recompute.
        let mut hits = 0;
        for k in 0..40u64 {
            let key = CacheKey { a: k, b: 7 };
            let mut called = false;
            let v = cache
                .get_or_compute::<()>(key, || {
                    called = true;
                    Ok((k * 3, k + 1))
                })
                .unwrap();
            assert_eq!(v, (k * 3, k + 1));
            hits += usize::from(!called);
        }
        assert_eq!(hits, 16);
        cache.clear();
        assert_eq!(cache.occupied(), 0);
    }

    #[test]
    fn an_origin_slot_computes_once_and_keeps_what_it_computed() {
        use super::super::mixed::FrozenEntry;
        let slot = OriginSlot::new();
        let e = FrozenEntry {
            s1: 1.5,
            s2: -0.0,
            lambda_prior: f32::MIN_POSITIVE,
            weighted: 1,
            dark: 7,
        };
        let mut calls = 0;
        for _ in 0..3 {
            let got = slot.get_or_compute(|| {
                calls += 1;
                e
            });
            assert_eq!(got, FrozenEntry { dark: 0, ..e });
            assert_eq!(got.s2.to_bits(), (-0.0f32).to_bits());
        }
        assert_eq!(calls, 1);
        // Not weighted: remembered as such, sums dropped.
        slot.clear();
        for _ in 0..2 {
            let got = slot.get_or_compute(|| FrozenEntry { weighted: 0, ..e });
            assert_eq!(got, FrozenEntry::default());
        }
        assert_eq!(slot.get_or_compute(|| e), FrozenEntry::default());
        slot.clear();
        assert_eq!(slot.get_or_compute(|| e).weighted, 1);
        // A binned origin: the first bin is kept, other bins are computed every time.
        let slot = OriginSlot::new();
        assert_eq!(
            slot.get_or_compute(FrozenEntry::default),
            FrozenEntry::default()
        );
        let mut calls = 0;
        let mut get = |bin: u32| {
            slot.binned(bin, || {
                calls += 1;
                Some((bin as f32, 2.0, f32::from_bits(bin)))
            })
        };
        for _ in 0..3 {
            assert_eq!(get(1023), Some((1023.0, 2.0, f32::from_bits(1023))));
            assert_eq!(get(5), Some((5.0, 2.0, f32::from_bits(5))));
        }
        assert_eq!(calls, 1 + 3);
        // An entry a compute could not give is not stored.
        let slot = OriginSlot::new();
        slot.get_or_compute(FrozenEntry::default);
        assert_eq!(slot.binned(3, || None), None);
        assert_eq!(
            slot.binned(3, || Some((1.0, 1.0, 1.0))),
            Some((1.0, 1.0, 1.0))
        );
        assert_eq!(slot.binned(3, || None), Some((1.0, 1.0, 1.0)));
    }

    #[test]
    fn an_error_frees_the_claimed_slot() {
        let slots: Vec<CacheSlot> = (0..16).map(|_| CacheSlot::new()).collect();
        let cache = WeightCache::new(&slots, 1.0).unwrap();
        let key = CacheKey { a: 1, b: 2 };
        assert_eq!(
            cache.get_or_compute(key, || Err::<(u64, u64), _>(5)),
            Err(5)
        );
        assert_eq!(cache.occupied(), 0);
        assert_eq!(cache.get_or_compute::<()>(key, || Ok((1, 1))), Ok((1, 1)));
        assert_eq!(cache.occupied(), 1);
    }
}
