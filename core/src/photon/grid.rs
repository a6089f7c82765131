//! A hashed uniform grid over a photon slice, built by a stable counting sort into caller
//! buffers, with exact radius queries.
//!
//! Shape and why (SmallVCM's `HashGrid`, with its double-count trap removed):
//! * The cell size is 2r, so the ball of radius r around a query touches at most 2 cells per
//!   axis: at most 8 cells. (Measured against r-sized cells, which scan (3r)² instead of
//!   (4r)² of a surface but look up up to 27 buckets: 2r cells query 2× faster at a mean
//!   occupancy of 10 photons, equally fast at 100, 1.4× slower at 1000.) Cells are hashed
//!   into a power-of-two table; photons of one bucket occupy consecutive *slots*. Slots are
//!   packed four to a 64-byte [`GridBlock`] (x, y, z and the photon index/kind word of four
//!   photons, structure-of-arrays inside the block): one cache line holds four photons, so
//!   a bucket is one sequential read, and two blocks give the `f32x8` lanes of the distance
//!   test without any shuffle. (Measured: four separate x, y, z, index arrays cost up to
//!   four cache misses where one block costs one; 16-byte array-of-structures records needed
//!   8 shuffles per 8 photons and made dense queries 25 % slower.) A bucket starts at any
//!   lane; the lanes of a block pair outside the bucket are masked.
//! * Building is a counting sort over buckets in photon order: O(N), stable, so the same
//!   photons give the same grid bit for bit. Photons with a NaN/∞ coordinate are left out and
//!   counted ([`HashGrid::rejected`]). Two sequential passes over the photons (count, with
//!   the photons' extent folded in; then scatter whole records, recomputing each bucket), one
//!   random 16-byte write per photon; a third pass only when the radius is too small for the
//!   photons' extent and the cell size must come from the extent instead.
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
use crate::simd::{bits_of, f32x8, join};

/// Buffer sizes for a grid over `photon_count` photons.
///
/// # Examples
/// ```
/// use bdpm_core::photon::HashGrid;
/// let req = HashGrid::requirements(1_000_000);
/// assert_eq!((req.table_len, req.blocks), (262_144, 250_000));
/// // 16 bytes of blocks and about 1 byte of table per photon.
/// assert_eq!(req.blocks * 64 + req.table_len * 4, 17_048_576);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GridRequirements {
    /// Recommended hash-table length: a power of two near a quarter of the photon count
    /// (at least 1, at most 2²⁶). A photon cell of a typical query radius holds tens of
    /// photons, so this keeps collisions rare while the table stays small enough for the
    /// cache; any power of two is correct.
    pub table_len: usize,
    /// [`GridBlock`]s needed in [`GridBuffers::blocks`]: one per four photons, rounded up.
    pub blocks: usize,
}

/// Four stored photons of a grid: their positions and, per photon, a word holding its photon
/// index (bits 0..30) and kind (bits 30..32). 64 bytes, 64-byte aligned (one cache line),
/// `Pod`. Slot `k` of a grid is lane `k % 4` of block `k / 4`.
///
/// # Examples
/// ```
/// use bdpm_core::photon::{GridBlock, HashGrid};
/// assert_eq!(core::mem::size_of::<GridBlock>(), 64);
/// let req = HashGrid::requirements(10);
/// assert_eq!(req.blocks, 3); // ten photons fill two blocks and half of a third
/// let blocks = vec![GridBlock::ZERO; req.blocks]; // what a caller lends (contents ignored)
/// assert_eq!(blocks[0].photon_index(0), 0);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C, align(64))]
pub struct GridBlock {
    x: [f32; 4],
    y: [f32; 4],
    z: [f32; 4],
    word: [u32; 4],
}

const _: () = assert!(core::mem::size_of::<GridBlock>() == 64);

impl GridBlock {
    /// An all-zero block (the contents of lent buffers are ignored; any value will do).
    pub const ZERO: GridBlock = GridBlock {
        x: [0.0; 4],
        y: [0.0; 4],
        z: [0.0; 4],
        word: [0; 4],
    };

    /// A block no query can hit: NaN coordinates (pads a pair at the end of the buffer).
    const NAN: GridBlock = GridBlock {
        x: [f32::NAN; 4],
        y: [f32::NAN; 4],
        z: [f32::NAN; 4],
        word: [0; 4],
    };

    /// The position of the photon in `lane` (0..4; lanes wrap modulo 4).
    #[inline]
    pub fn position(&self, lane: usize) -> [f32; 3] {
        let l = lane & 3;
        [self.x[l], self.y[l], self.z[l]]
    }

    /// The index, in the slice the grid was built over, of the photon in `lane` (mod 4).
    #[inline]
    pub fn photon_index(&self, lane: usize) -> u32 {
        self.word[lane & 3] & INDEX_BITS
    }

    /// The kind of the photon in `lane` (mod 4), as [`PhotonKind`]'s byte.
    #[inline]
    pub fn kind(&self, lane: usize) -> u8 {
        (self.word[lane & 3] >> KIND_SHIFT) as u8
    }
}

/// The caller-lent buffers of a grid. `cell_end` must have a power-of-two length; `blocks`
/// needs [`GridRequirements::blocks`] blocks. Their previous contents are ignored.
///
/// # Examples
/// The buffers may be reused for the next grid (here a frame's second photon map):
/// ```
/// use bdpm_core::photon::{GridBlock, GridBuffers, HashGrid, Photon, PhotonKind, QueryFilter};
/// let at = |x: f32| Photon::new([x, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0; 3], [0.0; 3], PhotonKind::Diffuse);
/// let (first, second) = ([at(0.0), at(1.0)], [at(5.0)]);
/// let req = HashGrid::requirements(2);
/// let (mut cells, mut blocks) = (vec![0u32; req.table_len], vec![GridBlock::ZERO; req.blocks]);
/// let grid = HashGrid::build(&first, 0.1, GridBuffers { cell_end: &mut cells, blocks: &mut blocks }).unwrap();
/// assert_eq!(grid.stored(), 2);
/// let grid = HashGrid::build(&second, 0.1, GridBuffers { cell_end: &mut cells, blocks: &mut blocks }).unwrap();
/// let mut found = vec![];
/// grid.query([5.0, 0.0, 0.05], 0.1, &QueryFilter::ALL, |i, _| found.push(i));
/// assert_eq!(found, [0]);
/// ```
#[derive(Debug)]
pub struct GridBuffers<'a> {
    /// Per bucket, one past its last slot.
    pub cell_end: &'a mut [u32],
    /// The photons' slots in bucket order, four per block.
    pub blocks: &'a mut [GridBlock],
}

/// Bit set of photon kinds (bit `kind as u8`).
///
/// # Examples
/// ```
/// use bdpm_core::photon::{KindMask, PhotonKind};
/// let caustic = KindMask::only(PhotonKind::Caustic);
/// assert!(caustic.contains(PhotonKind::Caustic as u8));
/// assert!(!caustic.contains(PhotonKind::Diffuse as u8));
/// assert!(KindMask::ALL.contains(PhotonKind::Direct as u8));
/// ```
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
///
/// # Examples
/// Only DIFFUSE photons on surfaces facing the query normal (within 90°):
/// ```
/// use bdpm_core::photon::{KindMask, Photon, PhotonKind, QueryFilter};
/// let filter = QueryFilter { kinds: KindMask::only(PhotonKind::Diffuse), normal: Some(([0.0, 0.0, 1.0], 0.0)) };
/// let up = Photon::new([0.0; 3], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0; 3], [0.0; 3], PhotonKind::Diffuse);
/// let down = Photon { normal: [0.0, 0.0, -1.0], ..up };
/// let caustic = Photon::new([0.0; 3], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0; 3], [0.0; 3], PhotonKind::Caustic);
/// assert!(filter.accepts(&up));
/// assert!(!filter.accepts(&down) && !filter.accepts(&caustic));
/// ```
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
///
/// # Examples
/// ```
/// use bdpm_core::photon::{GridBuffers, GridError, HashGrid};
/// let (mut cells, mut blocks) = ([0u32; 3], []);
/// let bufs = GridBuffers { cell_end: &mut cells, blocks: &mut blocks };
/// assert_eq!(HashGrid::build(&[], 0.1, bufs).unwrap_err(), GridError::TableLength(3));
/// let (mut cells, mut blocks) = ([0u32; 4], []);
/// let bufs = GridBuffers { cell_end: &mut cells, blocks: &mut blocks };
/// assert_eq!(HashGrid::build(&[], f32::NAN, bufs).unwrap_err(), GridError::Radius);
/// ```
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
/// use bdpm_core::photon::{GridBlock, GridBuffers, HashGrid, Photon, PhotonKind, QueryFilter};
/// let photons = [Photon::new([0.0; 3], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0; 3], [0.0, 0.0, 1.0], PhotonKind::Diffuse)];
/// let req = HashGrid::requirements(photons.len());
/// let (mut cells, mut blocks) = (vec![0; req.table_len], vec![GridBlock::ZERO; req.blocks]);
/// let grid = HashGrid::build(&photons, 0.1, GridBuffers { cell_end: &mut cells, blocks: &mut blocks }).unwrap();
/// let mut found = 0;
/// grid.query([0.05, 0.0, 0.0], 0.1, &QueryFilter::ALL, |_, _| found += 1);
/// assert_eq!(found, 1);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct HashGrid<'a> {
    photons: &'a [Photon],
    cell_end: &'a [u32],
    blocks: &'a [GridBlock],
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
const fn spread10_bits(v: u32) -> u32 {
    let mut x = v & 0x3ff;
    x = (x | (x << 16)) & 0x0300_00ff;
    x = (x | (x << 8)) & 0x0300_f00f;
    x = (x | (x << 4)) & 0x030c_30c3;
    (x | (x << 2)) & 0x0924_9249
}

/// [`spread10_bits`] of every 10-bit value, built at compile time: 4 KiB, L1-resident while
/// a grid is built or queried. Three loads replace 27 shift/and/or operations per photon,
/// which made building compute-bound where the photons fit in the cache (10⁵ photons).
static SPREAD10: [u32; 1024] = {
    let mut t = [0u32; 1024];
    let mut i = 0;
    while i < 1024 {
        t[i] = spread10_bits(i as u32);
        i += 1;
    }
    t
};

/// Spreads the low 10 bits of `v` to every third bit (table lookup).
#[inline(always)]
fn spread10(v: u32) -> u32 {
    SPREAD10[(v & 0x3ff) as usize]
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

/// The cell edge for a wanted edge `wanted` (2r, widened) and the photons' largest extent:
/// at least 2⁻²⁰ of the extent and a normal `f32`, else the extent's share, else 1; finite.
#[inline]
fn cell_size_for(wanted: f32, extent: f32) -> f32 {
    let floor_size = extent * (1.0 / 1_048_576.0);
    let mut cell_size = wanted;
    if !(cell_size >= floor_size && cell_size >= f32::MIN_POSITIVE) {
        cell_size = if floor_size >= f32::MIN_POSITIVE {
            floor_size
        } else {
            1.0
        };
    }
    if cell_size.is_finite() {
        cell_size
    } else {
        f32::MAX
    }
}

/// The bucket of a position.
#[inline(always)]
fn bucket_of(p: &[f32; 3], inv_cell: f32, mask: u32) -> usize {
    hash(
        [
            cell_coord(p[0], inv_cell),
            cell_coord(p[1], inv_cell),
            cell_coord(p[2], inv_cell),
        ],
        mask,
    ) as usize
}

/// A slot word no stored photon has (kinds are 0..=2): marks a left-out photon in a copy.
const REJECTED: u32 = u32::MAX;

/// Writes a record to the next slot of bucket `b` and advances the bucket's end.
#[inline(always)]
fn place(blocks: &mut [GridBlock], cell_end: &mut [u32], b: usize, pos: [f32; 3], word: u32) {
    if let Some(end) = cell_end.get_mut(b) {
        let slot = *end as usize;
        if let Some(block) = blocks.get_mut(slot / 4) {
            let lane = slot % 4;
            block.x[lane] = pos[0];
            block.y[lane] = pos[1];
            block.z[lane] = pos[2];
            block.word[lane] = word;
        }
        *end += 1;
    }
}

/// Recounts from the copies (when the extent changed the cell size).
fn count_copies(copy: &[GridBlock], n: usize, inv_cell: f32, mask: u32, cell_end: &mut [u32]) {
    cell_end.fill(0);
    for i in 0..n {
        let Some(c) = copy.get(i / 4) else { break };
        if c.word[i % 4] != REJECTED
            && let Some(count) = cell_end.get_mut(bucket_of(&c.position(i), inv_cell, mask))
        {
            *count += 1;
        }
    }
}

/// Pass 1 of the build: zeroes `cell_end`, counts the finite photons of each bucket into it,
/// and returns how many photons are finite and their largest axis extent. With `copy`
/// ([`HashGrid::build_with_scratch`]), also copies photon `i` (position and slot word, or
/// [`REJECTED`]) to lane `i % 4` of `copy[i / 4]`.
fn count_buckets(
    photons: &[Photon],
    inv_cell: f32,
    mask: u32,
    cell_end: &mut [u32],
    mut copy: Option<&mut [GridBlock]>,
) -> (usize, f32) {
    cell_end.fill(0);
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    let mut stored = 0usize;
    for (i, p) in photons.iter().enumerate() {
        let finite = p.has_finite_position();
        if let Some(c) = copy.as_deref_mut().and_then(|c| c.get_mut(i / 4)) {
            let lane = i % 4;
            c.x[lane] = p.position[0];
            c.y[lane] = p.position[1];
            c.z[lane] = p.position[2];
            c.word[lane] = if finite {
                ((PhotonKind::from_u8(p.kind) as u32) << KIND_SHIFT) | i as u32
            } else {
                REJECTED
            };
        }
        if !finite {
            continue;
        }
        for a in 0..3 {
            lo[a] = lo[a].min(p.position[a]);
            hi[a] = hi[a].max(p.position[a]);
        }
        if let Some(c) = cell_end.get_mut(bucket_of(&p.position, inv_cell, mask)) {
            *c += 1;
        }
        stored += 1;
    }
    let extent = (0..3)
        .map(|a| hi[a] - lo[a])
        .fold(0.0f32, |m, e| if e > m { e } else { m });
    (stored, extent)
}

impl<'a> HashGrid<'a> {
    /// Buffer sizes for `photon_count` photons.
    #[inline]
    pub fn requirements(photon_count: usize) -> GridRequirements {
        GridRequirements {
            table_len: (photon_count / 4).clamp(1, 1 << 26).next_power_of_two(),
            blocks: photon_count.div_ceil(4),
        }
    }

    /// Builds the grid for queries of radius `radius` (queries may use any radius; see the
    /// module note). Photons with a non-finite coordinate are left out and counted.
    ///
    /// # Errors
    /// [`GridError::Radius`] for a NaN or negative radius; [`GridError::TableLength`] when
    /// `cell_end.len()` is not a power of two; [`GridError::Capacity`] when `blocks` holds fewer
    /// than `photons.len()` slots (the error counts blocks), or there are more than
    /// [`MAX_PHOTONS`] photons.
    pub fn build(
        photons: &'a [Photon],
        radius: f32,
        bufs: GridBuffers<'a>,
    ) -> Result<Self, GridError> {
        Self::build_impl(photons, radius, bufs, None)
    }

    /// [`Self::build`] reading the photon records once instead of twice: the first pass
    /// copies each photon's position, index and kind into `scratch` (in photon order) while
    /// counting, and the scatter reads that 16-byte copy instead of the 72-byte records again.
    /// The same grid, bit for bit; faster where the photons do not fit in the cache (the
    /// README's grid table), at 16 bytes per photon of scratch that may be reused for the
    /// next build. `scratch` needs [`GridRequirements::blocks`] blocks; its contents are
    /// ignored.
    ///
    /// # Errors
    /// As [`Self::build`], and [`GridError::Capacity`] (counting blocks) when `scratch` is
    /// shorter than `blocks`.
    ///
    /// # Examples
    /// ```
    /// use bdpm_core::photon::{GridBlock, GridBuffers, HashGrid, Photon, PhotonKind};
    /// let ph: Vec<Photon> = (0..9)
    ///     .map(|i| Photon::new([i as f32 * 0.1, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0; 3], [0.0; 3], PhotonKind::Diffuse))
    ///     .collect();
    /// let req = HashGrid::requirements(ph.len());
    /// let (mut c1, mut b1) = (vec![0; req.table_len], vec![GridBlock::ZERO; req.blocks]);
    /// let (mut c2, mut b2, mut scratch) = (c1.clone(), b1.clone(), vec![GridBlock::ZERO; req.blocks]);
    /// let plain = HashGrid::build(&ph, 0.15, GridBuffers { cell_end: &mut c1, blocks: &mut b1 }).unwrap();
    /// let fast = HashGrid::build_with_scratch(&ph, 0.15, GridBuffers { cell_end: &mut c2, blocks: &mut b2 }, &mut scratch).unwrap();
    /// assert_eq!(plain.blocks(), fast.blocks());
    /// ```
    pub fn build_with_scratch(
        photons: &'a [Photon],
        radius: f32,
        bufs: GridBuffers<'a>,
        scratch: &mut [GridBlock],
    ) -> Result<Self, GridError> {
        let needed = photons.len().div_ceil(4);
        if scratch.len() < needed && photons.len() <= MAX_PHOTONS {
            return Err(GridError::Capacity(CapacityError {
                needed,
                available: scratch.len(),
            }));
        }
        Self::build_impl(photons, radius, bufs, Some(scratch))
    }

    fn build_impl(
        photons: &'a [Photon],
        radius: f32,
        bufs: GridBuffers<'a>,
        mut scratch: Option<&mut [GridBlock]>,
    ) -> Result<Self, GridError> {
        if radius.is_nan() || radius < 0.0 {
            return Err(GridError::Radius);
        }
        let table = bufs.cell_end.len();
        if table == 0 || !table.is_power_of_two() || table > u32::MAX as usize {
            return Err(GridError::TableLength(table));
        }
        let n = photons.len();
        if n > MAX_PHOTONS {
            return Err(GridError::Capacity(CapacityError {
                needed: n,
                available: MAX_PHOTONS,
            }));
        }
        if bufs.blocks.len() < n.div_ceil(4) {
            return Err(GridError::Capacity(CapacityError {
                needed: n.div_ceil(4),
                available: bufs.blocks.len(),
            }));
        }
        let mask = (table - 1) as u32;
        let cell_end = bufs.cell_end;
        let blocks = bufs.blocks;
        // The cell size is 2r (widened), unless that is below 2⁻²⁰ of the photons' extent
        // (r = 0 or tiny: cells that small would make every query scan everything). Pass 1
        // counts with the radius's cell size and measures the extent on the way; only if the
        // extent then overrules the radius is the count repeated.
        let from_radius = cell_size_for(2.0 * radius * CELL_MARGIN, 0.0);
        let (stored, extent) = count_buckets(
            photons,
            1.0 / from_radius,
            mask,
            cell_end,
            scratch.as_deref_mut(),
        );
        let cell_size = cell_size_for(2.0 * radius * CELL_MARGIN, extent);
        let inv_cell = 1.0 / cell_size;
        if cell_size.to_bits() != from_radius.to_bits() {
            match scratch.as_deref() {
                Some(copy) => count_copies(copy, n, inv_cell, mask, cell_end),
                None => {
                    count_buckets(photons, inv_cell, mask, cell_end, None);
                }
            }
        }
        // Counts → exclusive prefix sums (starts); the stable scatter turns them into ends.
        let mut sum = 0u32;
        for c in cell_end.iter_mut() {
            let count = *c;
            *c = sum;
            sum += count;
        }
        // Pass 2 reads the photons (or their copies) in order again (sequential), recomputes
        // each bucket and writes the whole record to its slot: one random 16-byte write per
        // photon.
        match scratch.as_deref() {
            Some(copy) => {
                for i in 0..n {
                    let Some(c) = copy.get(i / 4) else { break };
                    let word = c.word[i % 4];
                    if word != REJECTED {
                        let pos = c.position(i);
                        place(blocks, cell_end, bucket_of(&pos, inv_cell, mask), pos, word);
                    }
                }
            }
            None => {
                for (i, p) in photons.iter().enumerate() {
                    if p.has_finite_position() {
                        let word = ((PhotonKind::from_u8(p.kind) as u32) << KIND_SHIFT) | i as u32;
                        let b = bucket_of(&p.position, inv_cell, mask);
                        place(blocks, cell_end, b, p.position, word);
                    }
                }
            }
        }
        invariant!(
            cell_end.windows(2).all(|w| w[0] <= w[1])
                && cell_end.last().is_some_and(|&e| e as usize == stored),
            "grid bucket ends are not monotone or do not end at the stored count"
        );
        invariant!(
            (0..cell_end.len()).all(|b| {
                let start = if b == 0 { 0 } else { cell_end[b - 1] as usize };
                (start..cell_end[b] as usize).all(|k| {
                    blocks.get(k / 4).is_some_and(|blk| {
                        bucket_of(&blk.position(k), inv_cell, mask) == b
                            && photons.get(blk.photon_index(k) as usize).is_some_and(|p| {
                                p.position == blk.position(k)
                                    && blk.kind(k) == PhotonKind::from_u8(p.kind) as u8
                            })
                    })
                })
            }),
            "a grid slot is in the wrong bucket or does not match its photon"
        );
        Ok(Self {
            photons,
            cell_end,
            blocks,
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
    /// use bdpm_core::photon::{GridBlock, GridBuffers, HashGrid, Photon, PhotonKind};
    /// let ph: Vec<Photon> = (0..5)
    ///     .map(|i| Photon::new([i as f32 * 3.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0; 3], [0.0; 3], PhotonKind::Diffuse))
    ///     .collect();
    /// let req = HashGrid::requirements(ph.len());
    /// let (mut c, mut b) = (vec![0; req.table_len], vec![GridBlock::ZERO; req.blocks]);
    /// let g = HashGrid::build(&ph, 1.0, GridBuffers { cell_end: &mut c, blocks: &mut b }).unwrap();
    /// let mut order: Vec<u32> = g.slot_photons().collect();
    /// order.sort();
    /// assert_eq!(order, vec![0, 1, 2, 3, 4]);
    /// ```
    pub fn slot_photons(&self) -> impl Iterator<Item = u32> + '_ {
        (0..self.stored).map(|k| self.blocks.get(k / 4).map_or(0, |b| b.photon_index(k)))
    }

    /// The filled blocks: slots `0..stored()` in bucket order (the lanes of the last block
    /// past `stored()` hold whatever the buffer held).
    #[inline]
    pub fn blocks(&self) -> &'a [GridBlock] {
        &self.blocks[..self.stored.div_ceil(4)]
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
        invariant!(
            out[..m].windows(2).all(|w| w[0] < w[1]) && out[..m].iter().all(|&b| b <= self.mask),
            "a query's bucket list has a repeat or a bucket outside the table"
        );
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

    /// Distance tests over slots `s..e`, a pair of blocks (8 lanes) at a time; lanes outside
    /// `s..e` are masked.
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
        if e <= s {
            return;
        }
        let (qx, qy, qz) = (f32x8::splat(q[0]), f32x8::splat(q[1]), f32x8::splat(q[2]));
        let r2v = f32x8::splat(r2);
        let last = (e - 1) / 4;
        let mut b = s / 4;
        while b <= last {
            let lo = self.blocks.get(b).unwrap_or(&GridBlock::NAN);
            let hi = if b < last {
                self.blocks.get(b + 1).unwrap_or(&GridBlock::NAN)
            } else {
                &GridBlock::NAN
            };
            let dx = join(lo.x, hi.x) - qx;
            let dy = join(lo.y, hi.y) - qy;
            let dz = join(lo.z, hi.z) - qz;
            let d2 = dx * dx + dy * dy + dz * dz;
            // Lanes of slots base..base+8 inside s..e.
            let base = b * 4;
            let from = s.saturating_sub(base).min(8);
            let to = (e - base).min(8);
            let lanes = ((1u32 << to) - 1) & !((1u32 << from) - 1);
            let mut hits = bits_of(d2.simd_le(r2v)) as u32 & lanes;
            if hits != 0 {
                let d2a = d2.to_array();
                while hits != 0 {
                    let lane = hits.trailing_zeros() as usize;
                    hits &= hits - 1;
                    let block = if lane < 4 { lo } else { hi };
                    if let Some(idx) = self.accept(block.word[lane & 3], filter) {
                        visit(idx, d2a[lane]);
                    }
                }
            }
            b += 2;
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
                let Some(block) = self.blocks.get(k / 4) else {
                    return;
                };
                let p = block.position(k);
                let dx = p[0] - q[0];
                let dy = p[1] - q[1];
                let dz = p[2] - q[2];
                let d2 = dx * dx + dy * dy + dz * dz;
                if d2 <= r2
                    && let Some(idx) = self.accept(block.word[k & 3], filter)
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

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests: unwrap is the assertion
mod tests {
    //! Small grids against brute force, inside the core so that Miri runs them too
    //! (`cargo +nightly miri test -p bdpm-core --lib photon`); the large randomized
    //! comparisons are in `tests/hashgrid_vs_bruteforce.rs`.
    use super::*;
    use crate::rng::{Domain, KeyedRng};

    fn photon(p: [f32; 3], kind: PhotonKind) -> Photon {
        Photon::new(p, [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0; 3], p, kind)
    }

    #[test]
    fn small_grids_equal_brute_force() {
        let mut rng = KeyedRng::new(3, Domain::Reference, 0, 0);
        let mut photons: Vec<Photon> = (0..150)
            .map(|i| {
                let p = [rng.next_f32(), rng.next_f32(), rng.next_f32() * 0.1];
                photon(p, PhotonKind::from_u8((i % 3) as u8))
            })
            .collect();
        photons[7].position[1] = f32::NAN;
        photons[9].position[2] = f32::INFINITY;
        photons[11] = photons[12]; // a duplicate
        for table in [1usize, 4, 64] {
            for r in [0.0f32, 0.05, 0.3] {
                let mut cells = vec![0u32; table];
                let mut blocks = vec![GridBlock::NAN; photons.len().div_ceil(4)];
                let grid = HashGrid::build(
                    &photons,
                    r,
                    GridBuffers {
                        cell_end: &mut cells,
                        blocks: &mut blocks,
                    },
                )
                .unwrap();
                assert_eq!((grid.stored(), grid.rejected()), (148, 2));
                for _ in 0..20 {
                    let q = [rng.next_f32(), rng.next_f32(), rng.next_f32() * 0.1];
                    let mut want: Vec<u32> = (0..photons.len() as u32)
                        .filter(|&i| {
                            let p = photons[i as usize].position;
                            let (dx, dy, dz) = (p[0] - q[0], p[1] - q[1], p[2] - q[2]);
                            dx * dx + dy * dy + dz * dz <= r * r
                        })
                        .collect();
                    let (mut simd, mut scalar) = (Vec::new(), Vec::new());
                    grid.query(q, r, &QueryFilter::ALL, |i, _| simd.push(i));
                    grid.query_scalar(q, r, &QueryFilter::ALL, |i, _| scalar.push(i));
                    assert_eq!(simd, scalar, "packet and scalar scans differ");
                    simd.sort_unstable();
                    want.sort_unstable();
                    assert_eq!(
                        simd, want,
                        "grid vs brute force at {q:?}, r {r}, table {table}"
                    );
                }
            }
        }
    }
}
