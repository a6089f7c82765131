//! A hashed uniform grid over a photon slice, built by a stable counting sort into caller
//! buffers, with exact radius queries.
//!
//! Shape and why (SmallVCM's `HashGrid`, with its double-count trap removed):
//! * The cell size is 2r, so the ball of radius r around a query touches at most 2 cells per
//!   axis: at most 8 cells. (Measured against r-sized cells, which scan (3r)² instead of
//!   (4r)² of a surface but look up up to 27 buckets: 2r cells query 2× faster at a mean
//!   occupancy of 10 photons, equally fast at 100, 1.4× slower at 1000.) Cells are hashed
//!   into a power-of-two table; photons of one bucket are stored contiguously (positions in
//!   structure-of-arrays form for `f32x8` distance tests, plus their photon index and kind).
//! * Building is a counting sort over buckets in photon order: O(N), stable, so the same
//!   photons give the same grid bit for bit. Photons with a NaN/∞ coordinate are left out and
//!   counted ([`HashGrid::rejected`]).
//! * A query lists the cells its ball's bounding box touches, hashes them, **sorts and
//!   de-duplicates the bucket numbers** (two cells may share a bucket), and visits each
//!   bucket once, testing every photon in it with `|x − q|² ≤ r²`. Every photon is in exactly
//!   one bucket, so each photon within r is reported exactly once. If rounding or a radius
//!   larger than the build radius makes the box span more than 3 cells along an axis, the
//!   query scans all stored photons instead: slower, never wrong.
//! * The distance predicate is `dx·dx + dy·dy + dz·dz <= r·r` evaluated in `f32` in that order,
//!   without `mul_add`, in the packet loop and in the scalar reference alike. (For r beyond
//!   ~1.8·10¹⁹, r² overflows to ∞ and the predicate accepts every photon: such queries scan
//!   everything.)

use crate::error::CapacityError;
use crate::photon::{Photon, PhotonKind};
use crate::simd::{bits_of, f32x8};

/// Buffer sizes for a grid over `photon_count` photons.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GridRequirements {
    /// Recommended hash-table length: a power of two near a quarter of the photon count
    /// (at least 1, at most 2²⁶). A photon cell of a typical query radius holds tens of
    /// photons, so this keeps collisions rare while the table stays small enough for the
    /// cache; any power of two is correct.
    pub table_len: usize,
    /// Slots needed in each of `x`, `y`, `z` and `index`.
    pub slots: usize,
}

/// The caller-lent buffers of a grid. `cell_end` must have a power-of-two length; the other
/// four need [`GridRequirements::slots`] elements each. Their previous contents are ignored.
#[derive(Debug)]
pub struct GridBuffers<'a> {
    /// Per bucket, one past its last slot.
    pub cell_end: &'a mut [u32],
    /// Sorted photon x coordinates.
    pub x: &'a mut [f32],
    /// Sorted photon y coordinates.
    pub y: &'a mut [f32],
    /// Sorted photon z coordinates.
    pub z: &'a mut [f32],
    /// Photon index of each slot, with the photon's kind in bits 30..31.
    pub index: &'a mut [u32],
}

/// Bit set of photon kinds (bit `kind as u8`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct KindMask(pub u8);

impl KindMask {
    /// Every kind.
    pub const ALL: KindMask = KindMask(0b111);

    /// Only `kind`.
    #[inline]
    pub const fn only(kind: PhotonKind) -> KindMask {
        KindMask(1 << kind as u8)
    }

    /// True when `kind` is in the set.
    #[inline]
    pub fn contains(self, kind: u8) -> bool {
        kind < 8 && self.0 & (1 << kind) != 0
    }
}

/// Which photons a query reports besides the distance test.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QueryFilter {
    /// Kinds to report.
    pub kinds: KindMask,
    /// When set, only photons with `dot(photon.normal, normal) > min_cos`.
    pub normal: Option<([f32; 3], f32)>,
}

impl QueryFilter {
    /// Every photon within the radius.
    pub const ALL: QueryFilter = QueryFilter {
        kinds: KindMask::ALL,
        normal: None,
    };

    /// True when `p` passes.
    #[inline]
    pub fn accepts(&self, p: &Photon) -> bool {
        self.kinds.contains(PhotonKind::from_u8(p.kind) as u8) && self.accepts_normal(p)
    }

    /// The normal part of the test alone.
    #[inline]
    pub fn accepts_normal(&self, p: &Photon) -> bool {
        match self.normal {
            None => true,
            Some((n, min_cos)) => {
                p.normal[0] * n[0] + p.normal[1] * n[1] + p.normal[2] * n[2] > min_cos
            }
        }
    }
}

/// Why a grid could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum GridError {
    /// A buffer is too short.
    Capacity(CapacityError),
    /// `cell_end.len()` is zero or not a power of two.
    TableLength(usize),
    /// The radius is NaN or negative.
    Radius,
}

impl core::fmt::Display for GridError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            GridError::Capacity(e) => write!(f, "photon grid: {e}"),
            GridError::TableLength(n) => {
                write!(f, "photon grid: table length {n} is not a power of two")
            }
            GridError::Radius => write!(f, "photon grid: radius is NaN or negative"),
        }
    }
}

impl core::error::Error for GridError {}

/// A built grid: borrows the photons and the filled buffers.
///
/// # Examples
/// ```
/// use bdpm_core::photon::{GridBuffers, HashGrid, Photon, PhotonKind, QueryFilter};
/// let photons = [Photon::new([0.0; 3], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0; 3], [0.0, 0.0, 1.0], PhotonKind::Diffuse)];
/// let req = HashGrid::requirements(photons.len());
/// let (mut cells, mut x, mut y, mut z, mut idx) =
///     (vec![0; req.table_len], vec![0.0; req.slots], vec![0.0; req.slots], vec![0.0; req.slots], vec![0; req.slots]);
/// let grid = HashGrid::build(&photons, 0.1, GridBuffers { cell_end: &mut cells, x: &mut x, y: &mut y, z: &mut z, index: &mut idx }).unwrap();
/// let mut found = 0;
/// grid.query([0.05, 0.0, 0.0], 0.1, &QueryFilter::ALL, |_, _| found += 1);
/// assert_eq!(found, 1);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct HashGrid<'a> {
    photons: &'a [Photon],
    cell_end: &'a [u32],
    x: &'a [f32],
    y: &'a [f32],
    z: &'a [f32],
    index: &'a [u32],
    radius: f32,
    inv_cell: f32,
    cell_size: f32,
    mask: u32,
    stored: usize,
    rejected: usize,
}

/// At most 2³⁰ photons per grid: a slot's index word keeps the kind in its top two bits.
pub const MAX_PHOTONS: usize = 1 << 30;
const KIND_SHIFT: u32 = 30;
const INDEX_BITS: u32 = (1 << KIND_SHIFT) - 1;

/// Query boxes are widened by this factor (2⁻¹⁸ ≫ the few-ulp error of the distance test).
const BOX_MARGIN: f32 = 1.0 + 1.0 / 262_144.0;
/// Cells are this much wider than 2r, so a widened box still spans at most 2 cells per axis.
const CELL_MARGIN: f32 = 1.0 + 1.0 / 131_072.0;

/// `floor(v · inv_cell)` as an `i32`, saturating: huge coordinates share the outermost cell,
/// which stays correct (the distance test decides) and monotone. Written with the saturating
/// `as` conversion instead of `libm::floorf` (a software routine in `no_std`): 3× faster
/// builds.
#[inline(always)]
fn cell_coord(v: f32, inv_cell: f32) -> i32 {
    let x = v * inv_cell;
    let i = x as i32;
    if (i as f32) > x {
        i.saturating_sub(1)
    } else {
        i
    }
}

/// Spreads the low 10 bits of `v` to every third bit.
#[inline(always)]
fn spread10(v: u32) -> u32 {
    let mut x = v & 0x3ff;
    x = (x | (x << 16)) & 0x0300_00ff;
    x = (x | (x << 8)) & 0x0300_f00f;
    x = (x | (x << 4)) & 0x030c_30c3;
    (x | (x << 2)) & 0x0924_9249
}

/// The bucket of a cell: the Morton code of the cell coordinates' low 10 bits each, masked
/// to the table. Neighbouring cells get nearby buckets, so a query's 8 buckets — and the
/// photons stored in them, which the counting sort lays out in bucket order — sit close
/// together in memory (measured against SmallVCM's xor-of-primes hash, which scatters them:
/// 1.8× faster queries at 10⁶ photons and a mean occupancy of 100). Cells 1024 apart along
/// an axis, or closer where the table is smaller than 2³⁰, share buckets; the distance test
/// keeps that correct.
#[inline(always)]
fn hash(c: [i32; 3], mask: u32) -> u32 {
    (spread10(c[0] as u32) | (spread10(c[1] as u32) << 1) | (spread10(c[2] as u32) << 2)) & mask
}

impl<'a> HashGrid<'a> {
    /// Buffer sizes for `photon_count` photons.
    #[inline]
    pub fn requirements(photon_count: usize) -> GridRequirements {
        GridRequirements {
            table_len: (photon_count / 4).clamp(1, 1 << 26).next_power_of_two(),
            slots: photon_count,
        }
    }

    /// Builds the grid for queries of radius `radius` (queries may use any radius; see the
    /// module note). Photons with a non-finite coordinate are left out and counted.
    ///
    /// # Errors
    /// [`GridError::Radius`] for a NaN or negative radius; [`GridError::TableLength`] when
    /// `cell_end.len()` is not a power of two; [`GridError::Capacity`] when `x`, `y`, `z` or
    /// `index` is shorter than `photons.len()`, or there are more than [`MAX_PHOTONS`].
    pub fn build(
        photons: &'a [Photon],
        radius: f32,
        bufs: GridBuffers<'a>,
    ) -> Result<Self, GridError> {
        if radius.is_nan() || radius < 0.0 {
            return Err(GridError::Radius);
        }
        let table = bufs.cell_end.len();
        if table == 0 || !table.is_power_of_two() || table > u32::MAX as usize {
            return Err(GridError::TableLength(table));
        }
        let n = photons.len();
        let shortest = bufs
            .x
            .len()
            .min(bufs.y.len())
            .min(bufs.z.len())
            .min(bufs.index.len());
        if n > MAX_PHOTONS {
            return Err(GridError::Capacity(CapacityError {
                needed: n,
                available: MAX_PHOTONS,
            }));
        }
        if shortest < n {
            return Err(GridError::Capacity(CapacityError {
                needed: n,
                available: shortest,
            }));
        }
        // Extent of the finite photons, for a usable cell size when r is 0 or tiny.
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in photons.iter().filter(|p| p.has_finite_position()) {
            for a in 0..3 {
                lo[a] = lo[a].min(p.position[a]);
                hi[a] = hi[a].max(p.position[a]);
            }
        }
        let extent = (0..3)
            .map(|a| hi[a] - lo[a])
            .fold(0.0f32, |m, e| if e > m { e } else { m });
        let mut cell_size = 2.0 * radius * CELL_MARGIN;
        let floor_size = extent * (1.0 / 1_048_576.0);
        if !(cell_size >= floor_size && cell_size >= f32::MIN_POSITIVE) {
            cell_size = if floor_size >= f32::MIN_POSITIVE {
                floor_size
            } else {
                1.0
            };
        }
        if !cell_size.is_finite() {
            cell_size = f32::MAX;
        }
        let inv_cell = 1.0 / cell_size;
        let mask = (table - 1) as u32;
        let cell_end = bufs.cell_end;
        cell_end.fill(0);
        let bucket = |p: &Photon| {
            hash(
                [
                    cell_coord(p.position[0], inv_cell),
                    cell_coord(p.position[1], inv_cell),
                    cell_coord(p.position[2], inv_cell),
                ],
                mask,
            ) as usize
        };
        // Counting sort: counts, exclusive prefix sums (starts), then a stable scatter that
        // turns the starts into ends.
        // Pass 1 keeps each photon's bucket in `x` (as bits, indexed by photon; a NaN-free
        // marker `u32::MAX` for left-out photons) so pass 3 need not read the photons again.
        let mut stored = 0usize;
        for (i, p) in photons.iter().enumerate() {
            if p.has_finite_position() {
                let b = bucket(p);
                cell_end[b] += 1;
                bufs.x[i] = f32::from_bits(b as u32);
                stored += 1;
            } else {
                bufs.x[i] = f32::from_bits(u32::MAX);
            }
        }
        let mut sum = 0u32;
        for c in cell_end.iter_mut() {
            let count = *c;
            *c = sum;
            sum += count;
        }
        for i in 0..n {
            let b = bufs.x[i].to_bits();
            if b == u32::MAX {
                continue;
            }
            let b = b as usize;
            let slot = cell_end[b] as usize;
            cell_end[b] += 1;
            bufs.index[slot] = i as u32;
        }
        // Pass 3 scatters only the index (one random write per photon); pass 4 fills positions and
        // kinds in slot order: random reads overlap far better than four random writes
        // (measured: 1.6× faster builds at 10⁶ photons).
        for slot in 0..stored {
            let i = bufs.index[slot];
            if let Some(p) = photons.get(i as usize) {
                bufs.x[slot] = p.position[0];
                bufs.y[slot] = p.position[1];
                bufs.z[slot] = p.position[2];
                bufs.index[slot] = ((PhotonKind::from_u8(p.kind) as u32) << KIND_SHIFT) | i;
            }
        }
        Ok(Self {
            photons,
            cell_end,
            x: bufs.x,
            y: bufs.y,
            z: bufs.z,
            index: bufs.index,
            radius,
            inv_cell,
            cell_size,
            mask,
            stored,
            rejected: n - stored,
        })
    }

    /// The build radius.
    #[inline]
    pub fn radius(&self) -> f32 {
        self.radius
    }

    /// The cell edge length (2r·(1 + 2⁻¹⁷), or a size derived from the photons' extent when r
    /// is 0 or tiny).
    #[inline]
    pub fn cell_size(&self) -> f32 {
        self.cell_size
    }

    /// Photons stored (finite positions).
    #[inline]
    pub fn stored(&self) -> usize {
        self.stored
    }

    /// Photons left out for a non-finite coordinate.
    #[inline]
    pub fn rejected(&self) -> usize {
        self.rejected
    }

    /// The photons the grid indexes.
    #[inline]
    pub fn photons(&self) -> &'a [Photon] {
        self.photons
    }

    /// The photon index stored in each slot, in slot (bucket) order — the stored photons
    /// only. Copying the photons in this order and building a grid over the copy puts every
    /// bucket's photon records next to each other in memory, so a query reads them
    /// sequentially instead of one cache miss per photon (the records are 72 bytes; a query
    /// must read them for the normal test and the estimate).
    ///
    /// # Examples
    /// ```
    /// use bdpm_core::photon::{GridBuffers, HashGrid, Photon, PhotonKind};
    /// let ph: Vec<Photon> = (0..5)
    ///     .map(|i| Photon::new([i as f32 * 3.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0; 3], [0.0; 3], PhotonKind::Diffuse))
    ///     .collect();
    /// let req = HashGrid::requirements(ph.len());
    /// let (mut c, mut x, mut y, mut z, mut i) = (vec![0; req.table_len], vec![0.0; 5], vec![0.0; 5], vec![0.0; 5], vec![0; 5]);
    /// let g = HashGrid::build(&ph, 1.0, GridBuffers { cell_end: &mut c, x: &mut x, y: &mut y, z: &mut z, index: &mut i }).unwrap();
    /// let mut order: Vec<u32> = g.slot_photons().collect();
    /// order.sort();
    /// assert_eq!(order, vec![0, 1, 2, 3, 4]);
    /// ```
    pub fn slot_photons(&self) -> impl Iterator<Item = u32> + '_ {
        self.index[..self.stored].iter().map(|w| w & INDEX_BITS)
    }

    #[inline(always)]
    fn bucket_range(&self, b: usize) -> (usize, usize) {
        let start = if b == 0 {
            0
        } else {
            self.cell_end[b - 1] as usize
        };
        (start, self.cell_end[b] as usize)
    }

    /// Decodes a slot word and applies `filter`; the photon index if it passes.
    #[inline(always)]
    fn accept(&self, word: u32, filter: &QueryFilter) -> Option<u32> {
        let idx = word & INDEX_BITS;
        if !filter.kinds.contains((word >> KIND_SHIFT) as u8) {
            return None;
        }
        if filter.normal.is_some() {
            let p = self.photons.get(idx as usize)?;
            if !filter.accepts_normal(p) {
                return None;
            }
        }
        Some(idx)
    }

    /// The buckets a query must visit, sorted and de-duplicated, or `None` when the ball's
    /// cell box spans more than 3 cells along an axis (then the caller scans everything).
    /// Cells whose box lies farther than r from `q` are skipped.
    #[inline(always)]
    fn buckets(&self, q: [f32; 3], r: f32, out: &mut [u32; 27]) -> Option<usize> {
        let mut lo = [0i32; 3];
        let mut span = [0i64; 3];
        // Widen the box a little: a photon passing the rounded test `d² <= r²` can lie a
        // few ulps beyond r along an axis.
        let rb = r * BOX_MARGIN;
        for a in 0..3 {
            lo[a] = cell_coord(q[a] - rb, self.inv_cell);
            let hi = cell_coord(q[a] + rb, self.inv_cell);
            span[a] = hi as i64 - lo[a] as i64 + 1;
        }
        // An r² that overflows makes the f32 predicate accept every finite photon.
        if span.iter().any(|&s| !(1..=3).contains(&s)) || (r * r).is_infinite() {
            return None;
        }
        // Squared distance from q to the slab of cell coordinate c along axis a (0 inside).
        let gap = |a: usize, c: i32| {
            if c == i32::MIN || c == i32::MAX {
                // A saturated coordinate stands for every cell beyond it: no box to prune by.
                return 0.0;
            }
            // The cell's slab, grown by more than the rounding of `c·size` and of the
            // `floor(p/size)` that put photons into it, so pruning stays conservative.
            let c0 = c as f32 * self.cell_size;
            let c1 = c0 + self.cell_size;
            let slack =
                (c0.abs() + c1.abs()) * (1.0 / 1_048_576.0) + self.cell_size * (1.0 / 65_536.0);
            let (c0, c1) = (c0 - slack, c1 + slack);
            let d = if q[a] < c0 {
                c0 - q[a]
            } else if q[a] > c1 {
                q[a] - c1
            } else {
                0.0
            };
            d * d
        };
        let rb2 = rb * rb;
        let mut n = 0usize;
        for dz in 0..span[2] as i32 {
            let gz = gap(2, lo[2] + dz);
            for dy in 0..span[1] as i32 {
                let gy = gap(1, lo[1] + dy);
                for dx in 0..span[0] as i32 {
                    // Prune cells beyond the (widened) ball; the margin keeps this conservative.
                    if gz + gy + gap(0, lo[0] + dx) > rb2 {
                        continue;
                    }
                    out[n] = hash([lo[0] + dx, lo[1] + dy, lo[2] + dz], self.mask);
                    n += 1;
                }
            }
        }
        // Sort (insertion: at most 27) and drop repeats, so no bucket is visited twice.
        for i in 1..n {
            let v = out[i];
            let mut j = i;
            while j > 0 && out[j - 1] > v {
                out[j] = out[j - 1];
                j -= 1;
            }
            out[j] = v;
        }
        let mut m = 0usize;
        for i in 0..n {
            if m == 0 || out[m - 1] != out[i] {
                out[m] = out[i];
                m += 1;
            }
        }
        Some(m)
    }

    /// Calls `visit(photon_index, squared_distance)` once for every stored photon with
    /// `|x − q|² ≤ r²` that passes `filter`, in bucket order. NaN `q` or `r` visits nothing.
    /// The kind filter reads the grid's own slot data; only a normal filter reads the photon
    /// records themselves.
    #[inline]
    pub fn query(
        &self,
        q: [f32; 3],
        r: f32,
        filter: &QueryFilter,
        mut visit: impl FnMut(u32, f32),
    ) {
        if r.is_nan() || r < 0.0 || q.iter().any(|c| c.is_nan()) {
            return;
        }
        let r2 = r * r;
        let mut buckets = [0u32; 27];
        match self.buckets(q, r, &mut buckets) {
            Some(m) => {
                for &b in &buckets[..m] {
                    let (s, e) = self.bucket_range(b as usize);
                    self.scan8(s, e, q, r2, filter, &mut visit);
                }
            }
            None => self.scan8(0, self.stored, q, r2, filter, &mut visit),
        }
    }

    /// Distance tests over slots `s..e`, 8 at a time.
    #[inline(always)]
    fn scan8(
        &self,
        s: usize,
        e: usize,
        q: [f32; 3],
        r2: f32,
        filter: &QueryFilter,
        visit: &mut impl FnMut(u32, f32),
    ) {
        let (qx, qy, qz) = (f32x8::splat(q[0]), f32x8::splat(q[1]), f32x8::splat(q[2]));
        let r2v = f32x8::splat(r2);
        let mut k = s;
        while k < e {
            let len = (e - k).min(8);
            let load =
                |src: &[f32]| match src.get(k..k + 8).and_then(|c| <[f32; 8]>::try_from(c).ok()) {
                    // Full chunk (also past `e`: lanes beyond `len` are masked below).
                    Some(a) => f32x8::new(a),
                    None => {
                        let mut a = [f32::NAN; 8];
                        a[..len].copy_from_slice(&src[k..k + len]);
                        f32x8::new(a)
                    }
                };
            let dx = load(self.x) - qx;
            let dy = load(self.y) - qy;
            let dz = load(self.z) - qz;
            let d2 = dx * dx + dy * dy + dz * dz;
            let tail = if len == 8 { 0xff } else { (1u8 << len) - 1 };
            let mut hits = bits_of(d2.simd_le(r2v)) & tail;
            if hits != 0 {
                let d2a = d2.to_array();
                while hits != 0 {
                    let lane = hits.trailing_zeros() as usize;
                    hits &= hits - 1;
                    if let Some(idx) = self.accept(self.index[k + lane], filter) {
                        visit(idx, d2a[lane]);
                    }
                }
            }
            k += 8;
        }
    }

    /// The scalar reference of [`Self::query`]: the same buckets and predicate, one photon at
    /// a time. Tests compare the two.
    pub fn query_scalar(
        &self,
        q: [f32; 3],
        r: f32,
        filter: &QueryFilter,
        mut visit: impl FnMut(u32, f32),
    ) {
        if r.is_nan() || r < 0.0 || q.iter().any(|c| c.is_nan()) {
            return;
        }
        let r2 = r * r;
        let mut scan = |s: usize, e: usize| {
            for k in s..e {
                let dx = self.x[k] - q[0];
                let dy = self.y[k] - q[1];
                let dz = self.z[k] - q[2];
                let d2 = dx * dx + dy * dy + dz * dz;
                if d2 <= r2
                    && let Some(idx) = self.accept(self.index[k], filter)
                {
                    visit(idx, d2);
                }
            }
        };
        let mut buckets = [0u32; 27];
        match self.buckets(q, r, &mut buckets) {
            Some(m) => {
                for &b in &buckets[..m] {
                    let (s, e) = self.bucket_range(b as usize);
                    scan(s, e);
                }
            }
            None => scan(0, self.stored),
        }
    }

    /// Writes the indices of the photons [`Self::query`] would visit into `out` and returns
    /// how many there are.
    ///
    /// # Errors
    /// `CapacityError { needed, available }` when `out` is too short; `out` then holds the
    /// first `available` indices, and `needed` is the full count (never a silent truncation).
    pub fn query_collect(
        &self,
        q: [f32; 3],
        r: f32,
        filter: &QueryFilter,
        out: &mut [u32],
    ) -> Result<usize, CapacityError> {
        let mut n = 0usize;
        self.query(q, r, filter, |i, _| {
            if let Some(slot) = out.get_mut(n) {
                *slot = i;
            }
            n += 1;
        });
        if n > out.len() {
            Err(CapacityError {
                needed: n,
                available: out.len(),
            })
        } else {
            Ok(n)
        }
    }
}
