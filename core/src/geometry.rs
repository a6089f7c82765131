//! Rays, 8-ray packets, hits, boxes and the watertight ray–triangle test.
//!
//! The triangle test is Woop, Benthin & Wald, *Watertight Ray/Triangle Intersection*
//! (JCGT 2013): the ray is sheared so that it runs along +z, the triangle is projected into
//! that frame and the three 2-D edge functions decide the hit. Edges shared by two triangles
//! evaluate to the same edge function with opposite sign, so a ray through a shared edge or
//! vertex hits at least one of them — no cracks. Edge functions that are exactly zero are
//! recomputed in `f64` (the paper's fallback) so their sign is exact.
//!
//! Rules of this module:
//! * the packet test (`intersect_triangle8`) performs the *same* `f32` operations in the
//!   same order as the scalar one ([`intersect_triangle1`]) and no `mul_add`, so every lane
//!   equals the single-ray result bit for bit;
//! * invalid rays (NaN/∞ origin or direction, zero direction, NaN or inverted `[tmin, tmax]`)
//!   and degenerate triangles never hit and never panic.

use crate::simd::{bits_of, f32x8, mask_from_bits};

/// Index that marks "no primitive" (a miss).
pub const INVALID_INDEX: u32 = u32::MAX;

/// A ray `origin + t·dir`, `t` in the open interval `(tmin, tmax)`.
///
/// `dir` need not be normalised; `t` is in units of `dir`.
///
/// # Examples
/// ```
/// use bdpm_core::geometry::Ray;
/// let r = Ray::new([0.0, 0.0, -1.0], [0.0, 0.0, 1.0]);
/// assert!(r.is_valid());
/// assert!(!Ray::new([f32::NAN, 0.0, 0.0], [0.0, 0.0, 1.0]).is_valid());
/// ```
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct Ray {
    /// Origin.
    pub origin: [f32; 3],
    /// Direction (any non-zero finite length).
    pub dir: [f32; 3],
    /// Hits need `t > tmin`.
    pub tmin: f32,
    /// Hits need `t < tmax` (may be `+∞`).
    pub tmax: f32,
}

impl Ray {
    /// A ray with `tmin = 0` and `tmax = +∞`.
    #[inline]
    pub const fn new(origin: [f32; 3], dir: [f32; 3]) -> Self {
        Self {
            origin,
            dir,
            tmin: 0.0,
            tmax: f32::INFINITY,
        }
    }

    /// A ray over `(tmin, tmax)`.
    #[inline]
    pub const fn segment(origin: [f32; 3], dir: [f32; 3], tmin: f32, tmax: f32) -> Self {
        Self {
            origin,
            dir,
            tmin,
            tmax,
        }
    }

    /// True when the ray can hit anything: finite origin and direction, a non-zero direction,
    /// and `tmin <= tmax` with neither NaN. Direction components below `f32::MIN_POSITIVE`
    /// in magnitude (zeros and denormals) count as zero everywhere — in this test, the
    /// triangle test and the box tests — since `1/d` of a denormal overflows.
    #[inline]
    pub fn is_valid(&self) -> bool {
        let o = self.origin;
        let d = self.dir;
        o[0].is_finite()
            && o[1].is_finite()
            && o[2].is_finite()
            && d[0].is_finite()
            && d[1].is_finite()
            && d[2].is_finite()
            && (d[0].abs() >= f32::MIN_POSITIVE
                || d[1].abs() >= f32::MIN_POSITIVE
                || d[2].abs() >= f32::MIN_POSITIVE)
            && self.tmin <= self.tmax
    }

    /// The point at parameter `t`.
    #[inline]
    pub fn at(&self, t: f32) -> [f32; 3] {
        [
            self.origin[0] + t * self.dir[0],
            self.origin[1] + t * self.dir[1],
            self.origin[2] + t * self.dir[2],
        ]
    }
}

/// The closest hit of a ray, or [`Hit::NONE`].
///
/// The hit point is `(1 − u − v)·v0 + u·v1 + v·v2` of the triangle `prim`.
///
/// # Examples
/// ```
/// use bdpm_core::geometry::Hit;
/// assert!(!Hit::NONE.is_hit());
/// ```
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct Hit {
    /// Ray parameter of the hit (`+∞` on a miss).
    pub t: f32,
    /// Barycentric weight of `v1`.
    pub u: f32,
    /// Barycentric weight of `v2`.
    pub v: f32,
    /// The caller's primitive id (from the `prim_ids` lent to the BVH view), or
    /// [`INVALID_INDEX`] on a miss.
    pub prim: u32,
}

impl Hit {
    /// A miss.
    pub const NONE: Hit = Hit {
        t: f32::INFINITY,
        u: 0.0,
        v: 0.0,
        prim: INVALID_INDEX,
    };

    /// True unless this is a miss.
    #[inline]
    pub fn is_hit(&self) -> bool {
        self.prim != INVALID_INDEX
    }
}

/// Eight rays in structure-of-arrays form, with an active mask (bit `i` = lane `i`).
///
/// Inactive lanes and invalid rays (see [`Ray::is_valid`]) never hit.
///
/// # Examples
/// ```
/// use bdpm_core::geometry::{Ray, RayPacket8};
/// let rays = [Ray::new([0.0; 3], [0.0, 0.0, 1.0]); 8];
/// let p = RayPacket8::from_rays(&rays);
/// assert_eq!(p.active, 0xff);
/// assert_eq!(p.ray(3), rays[3]);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct RayPacket8 {
    /// Origins, x / y / z lanes.
    pub origin: [[f32; 8]; 3],
    /// Directions, x / y / z lanes.
    pub dir: [[f32; 8]; 3],
    /// `tmin` per lane.
    pub tmin: [f32; 8],
    /// `tmax` per lane.
    pub tmax: [f32; 8],
    /// Active lanes (bit `i` = lane `i`).
    pub active: u32,
}

impl RayPacket8 {
    /// All eight lanes active.
    #[inline]
    pub fn from_rays(rays: &[Ray; 8]) -> Self {
        let mut p = Self::zeroed();
        for (i, r) in rays.iter().enumerate() {
            p.set(i, r);
        }
        p.active = 0xff;
        p
    }

    /// An empty packet (no lane active).
    #[inline]
    pub fn zeroed() -> Self {
        bytemuck::Zeroable::zeroed()
    }

    /// Writes lane `i` (ignored for `i >= 8`) and marks it active.
    #[inline]
    pub fn set(&mut self, i: usize, r: &Ray) {
        if i >= 8 {
            return;
        }
        for a in 0..3 {
            self.origin[a][i] = r.origin[a];
            self.dir[a][i] = r.dir[a];
        }
        self.tmin[i] = r.tmin;
        self.tmax[i] = r.tmax;
        self.active |= 1 << i;
    }

    /// Lane `i` as a single ray (lane `i & 7`).
    #[inline]
    pub fn ray(&self, i: usize) -> Ray {
        let i = i & 7;
        Ray {
            origin: [self.origin[0][i], self.origin[1][i], self.origin[2][i]],
            dir: [self.dir[0][i], self.dir[1][i], self.dir[2][i]],
            tmin: self.tmin[i],
            tmax: self.tmax[i],
        }
    }

    /// Bit set of the lanes that are active *and* valid rays: lane `i` is set exactly when
    /// `self.ray(i).is_valid()` (the same tests, eight lanes at a time).
    #[inline]
    pub fn valid_lanes(&self) -> u8 {
        let inf = f32x8::splat(f32::INFINITY);
        let tiny = f32x8::splat(f32::MIN_POSITIVE);
        let finite = |v: f32x8| v.abs().simd_lt(inf);
        let o = self.origin.map(f32x8::new);
        let d = self.dir.map(f32x8::new);
        let ok = finite(o[0])
            & finite(o[1])
            & finite(o[2])
            & finite(d[0])
            & finite(d[1])
            & finite(d[2])
            & (d[0].abs().simd_ge(tiny) | d[1].abs().simd_ge(tiny) | d[2].abs().simd_ge(tiny))
            & f32x8::new(self.tmin).simd_le(f32x8::new(self.tmax));
        bits_of(ok) & (self.active & 0xff) as u8
    }
}

/// The hits of a packet, structure-of-arrays; a lane that missed (or was inactive) holds
/// the fields of [`Hit::NONE`].
///
/// # Examples
/// ```
/// use bdpm_core::geometry::{Hit, HitPacket8};
/// let h = HitPacket8::NONE;
/// assert_eq!(h.hit(5), Hit::NONE);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct HitPacket8 {
    /// `t` per lane.
    pub t: [f32; 8],
    /// Barycentric `u` per lane.
    pub u: [f32; 8],
    /// Barycentric `v` per lane.
    pub v: [f32; 8],
    /// Primitive id per lane ([`INVALID_INDEX`] on a miss).
    pub prim: [u32; 8],
}

impl HitPacket8 {
    /// Eight misses.
    pub const NONE: HitPacket8 = HitPacket8 {
        t: [f32::INFINITY; 8],
        u: [0.0; 8],
        v: [0.0; 8],
        prim: [INVALID_INDEX; 8],
    };

    /// Lane `i` (lane `i & 7`) as a single hit.
    #[inline]
    pub fn hit(&self, i: usize) -> Hit {
        let i = i & 7;
        Hit {
            t: self.t[i],
            u: self.u[i],
            v: self.v[i],
            prim: self.prim[i],
        }
    }

    /// Writes lane `i` (lane `i & 7`).
    #[inline]
    pub fn set(&mut self, i: usize, h: Hit) {
        let i = i & 7;
        self.t[i] = h.t;
        self.u[i] = h.u;
        self.v[i] = h.v;
        self.prim[i] = h.prim;
    }
}

/// An axis-aligned box.
///
/// # Examples
/// ```
/// use bdpm_core::geometry::Aabb;
/// let b = Aabb::EMPTY.grow([1.0, 2.0, 3.0]).grow([-1.0, 0.0, 0.0]);
/// assert_eq!(b.min, [-1.0, 0.0, 0.0]);
/// assert_eq!(b.max, [1.0, 2.0, 3.0]);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct Aabb {
    /// Lower corner.
    pub min: [f32; 3],
    /// Upper corner.
    pub max: [f32; 3],
}

impl Aabb {
    /// The empty box (grows into any point).
    pub const EMPTY: Aabb = Aabb {
        min: [f32::INFINITY; 3],
        max: [f32::NEG_INFINITY; 3],
    };

    /// The box grown to contain `p`.
    #[inline]
    pub fn grow(self, p: [f32; 3]) -> Self {
        let mut b = self;
        for (a, &c) in p.iter().enumerate() {
            b.min[a] = b.min[a].min(c);
            b.max[a] = b.max[a].max(c);
        }
        b
    }

    /// The box's diagonal length (0 for an empty box).
    #[inline]
    pub fn diagonal(&self) -> f32 {
        let mut s = 0.0f32;
        for a in 0..3 {
            let e = self.max[a] - self.min[a];
            if e > 0.0 {
                s += e * e;
            }
        }
        crate::simd::sqrt(s)
    }
}

/// A triangle by its three vertices (36 bytes, `Pod`).
///
/// # Examples
/// ```
/// use bdpm_core::geometry::{Ray, Triangle, WatertightRay, intersect_triangle1};
/// let tri = Triangle { v0: [-1.0, -1.0, 0.0], v1: [1.0, -1.0, 0.0], v2: [0.0, 1.0, 0.0] };
/// let ray = Ray::new([0.0, 0.0, -2.0], [0.0, 0.0, 1.0]);
/// let hit = intersect_triangle1(&WatertightRay::new(&ray), &tri, ray.tmin, ray.tmax);
/// assert_eq!(hit.map(|h| h.0), Some(2.0));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct Triangle {
    /// First vertex.
    pub v0: [f32; 3],
    /// Second vertex.
    pub v1: [f32; 3],
    /// Third vertex.
    pub v2: [f32; 3],
}

impl Triangle {
    /// True when `cross(v1 − v0, v2 − v0)` evaluates to exactly zero in `f32` (coincident or
    /// exactly collinear vertices). Degenerate triangles never hit: the sheared edge
    /// functions of such a triangle can round to a common sign for rays along its line.
    #[inline]
    pub fn is_degenerate(&self) -> bool {
        let e1 = [
            self.v1[0] - self.v0[0],
            self.v1[1] - self.v0[1],
            self.v1[2] - self.v0[2],
        ];
        let e2 = [
            self.v2[0] - self.v0[0],
            self.v2[1] - self.v0[1],
            self.v2[2] - self.v0[2],
        ];
        e1[1] * e2[2] - e1[2] * e2[1] == 0.0
            && e1[2] * e2[0] - e1[0] * e2[2] == 0.0
            && e1[0] * e2[1] - e1[1] * e2[0] == 0.0
    }

    /// Its bounding box.
    #[inline]
    pub fn bounds(&self) -> Aabb {
        Aabb::EMPTY.grow(self.v0).grow(self.v1).grow(self.v2)
    }
}

/// Zero for a zero or denormal component (see [`Ray::is_valid`]), else the value.
#[inline(always)]
pub fn flush_denormal(x: f32) -> f32 {
    if x.abs() < f32::MIN_POSITIVE { 0.0 } else { x }
}

/// A ray prepared for the watertight test: the axis permutation `(kx, ky, kz)` with `kz` the
/// dominant direction axis, and the shear constants (Woop et al. 2013, §3).
///
/// # Examples
/// ```
/// use bdpm_core::geometry::{Ray, WatertightRay};
/// let w = WatertightRay::new(&Ray::new([0.0; 3], [0.1, -0.2, 2.0]));
/// assert_eq!(w.k[2], 2); // z dominates
/// assert_eq!(w.shear[2], 0.5); // 1/dz
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WatertightRay {
    /// Ray origin.
    pub origin: [f32; 3],
    /// Permuted axes.
    pub k: [usize; 3],
    /// Shear `(dx/dz, dy/dz, 1/dz)` in the permuted frame.
    pub shear: [f32; 3],
}

impl WatertightRay {
    /// Prepares `ray` (for an invalid ray the constants are meaningless but finite or NaN;
    /// callers mask invalid rays first).
    #[inline]
    pub fn new(ray: &Ray) -> Self {
        let d = ray.dir.map(flush_denormal);
        let ad = [d[0].abs(), d[1].abs(), d[2].abs()];
        let kz = if ad[0] >= ad[1] && ad[0] >= ad[2] {
            0
        } else if ad[1] >= ad[2] {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if d[kz] < 0.0 {
            core::mem::swap(&mut kx, &mut ky);
        }
        let dz = d[kz];
        Self {
            origin: ray.origin,
            k: [kx, ky, kz],
            shear: [d[kx] / dz, d[ky] / dz, 1.0 / dz],
        }
    }
}

/// The `f64` recomputation of the three edge functions (Woop et al. 2013, §3.3), used when
/// any `f32` edge function is exactly zero, so a ray through an edge or vertex gets the exact
/// sign. (The products of two `f32` are exact in `f64`, so each difference has its exact
/// sign.) A non-zero value too small for `f32` becomes the smallest subnormal of its sign
/// rather than 0, which would read as "on the edge": a fuzz finding, where a ray passing
/// 10⁻⁸⁰ outside a triangle (in the sheared frame) was reported as a hit that the box test,
/// correctly, culled.
#[inline(never)]
#[cold]
pub(crate) fn edges_f64(ax: f32, ay: f32, bx: f32, by: f32, cx: f32, cy: f32) -> [f32; 3] {
    let (ax, ay, bx, by, cx, cy) = (
        ax as f64, ay as f64, bx as f64, by as f64, cx as f64, cy as f64,
    );
    let keep_sign = |e: f64| {
        let f = e as f32;
        if f == 0.0 && e != 0.0 {
            f32::from_bits(1).copysign(e as f32)
        } else {
            f
        }
    };
    [
        keep_sign(cx * by - cy * bx),
        keep_sign(ax * cy - ay * cx),
        keep_sign(bx * ay - by * ax),
    ]
}

/// One ray against one triangle (the scalar reference). Returns `(t, u, v)` when the ray
/// hits inside the open interval `(tmin, tmax)`, with `u`, `v` the barycentric weights of
/// `v1`, `v2`. Degenerate triangles and NaN inputs give `None`.
#[inline(always)]
pub fn intersect_triangle1(
    ray: &WatertightRay,
    tri: &Triangle,
    tmin: f32,
    tmax: f32,
) -> Option<(f32, f32, f32)> {
    let [kx, ky, kz] = ray.k;
    let [sx, sy, sz] = ray.shear;
    let o = ray.origin;
    // Vertices relative to the origin, in the permuted frame.
    let a = [tri.v0[kx] - o[kx], tri.v0[ky] - o[ky], tri.v0[kz] - o[kz]];
    let b = [tri.v1[kx] - o[kx], tri.v1[ky] - o[ky], tri.v1[kz] - o[kz]];
    let c = [tri.v2[kx] - o[kx], tri.v2[ky] - o[ky], tri.v2[kz] - o[kz]];
    // Shear so that the ray runs along +z.
    let ax = a[0] - sx * a[2];
    let ay = a[1] - sy * a[2];
    let bx = b[0] - sx * b[2];
    let by = b[1] - sy * b[2];
    let cx = c[0] - sx * c[2];
    let cy = c[1] - sy * c[2];
    let mut u = cx * by - cy * bx;
    let mut v = ax * cy - ay * cx;
    let mut w = bx * ay - by * ax;
    if u == 0.0 || v == 0.0 || w == 0.0 {
        [u, v, w] = edges_f64(ax, ay, bx, by, cx, cy);
    }
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 || tri.is_degenerate() {
        return None;
    }
    let az = sz * a[2];
    let bz = sz * b[2];
    let cz = sz * c[2];
    let t_scaled = u * az + v * bz + w * cz;
    let rcp = 1.0 / det;
    let t = t_scaled * rcp;
    if t > tmin && t < tmax {
        Some((t, v * rcp, w * rcp))
    } else {
        None
    }
}

/// Eight rays prepared for the watertight test, per-lane permutations as masks.
#[derive(Clone, Copy, Debug)]
pub(crate) struct WatertightPacket8 {
    /// For each of kx, ky, kz: lanes where that axis is x, and lanes where it is y.
    pub k_is_x: [f32x8; 3],
    pub k_is_y: [f32x8; 3],
    /// Origin in the permuted frame.
    pub o_k: [f32x8; 3],
    pub shear: [f32x8; 3],
    /// The permutation when every active, valid lane has the same one (coherent packets):
    /// vertices are then splatted per component instead of picked per lane. Same values,
    /// so the same bits.
    pub uniform: Option<[usize; 3]>,
}

#[inline(always)]
fn pick(is_x: f32x8, is_y: f32x8, x: f32x8, y: f32x8, z: f32x8) -> f32x8 {
    is_x.select(x, is_y.select(y, z))
}

impl WatertightPacket8 {
    /// Per-lane permutation and shear of the rays with origins `o` and directions `d`, lane
    /// `i` the values of [`WatertightRay::new`] on that lane's ray (the same comparisons,
    /// the same divisions, so the same bits); `valid` is the bit set of the lanes that count
    /// for [`Self::uniform`].
    #[inline(always)]
    pub fn from_lanes(o: [f32x8; 3], d: [f32x8; 3], valid: u8) -> Self {
        let zero = f32x8::splat(0.0);
        let tiny = f32x8::splat(f32::MIN_POSITIVE);
        // `flush_denormal` per component.
        let d = d.map(|x| x.abs().simd_lt(tiny).select(zero, x));
        let ad = d.map(|x| x.abs());
        // kz: x when it dominates (ties to x), else y when it beats z (ties to y), else z.
        let is0 = ad[0].simd_ge(ad[1]) & ad[0].simd_ge(ad[2]);
        let is1 = !is0 & ad[1].simd_ge(ad[2]);
        let is2 = !(is0 | is1);
        let dz = pick(is0, is1, d[0], d[1], d[2]);
        // kx = kz + 1, ky = kz + 2 (mod 3), swapped when d[kz] < 0.
        let neg = dz.simd_lt(zero);
        let k_is_x = [neg.select(is1, is2), neg.select(is2, is1), is0];
        let k_is_y = [neg.select(is2, is0), neg.select(is0, is2), is1];
        let o_k = core::array::from_fn(|j| pick(k_is_x[j], k_is_y[j], o[0], o[1], o[2]));
        let shear = [
            pick(k_is_x[0], k_is_y[0], d[0], d[1], d[2]) / dz,
            pick(k_is_x[1], k_is_y[1], d[0], d[1], d[2]) / dz,
            f32x8::splat(1.0) / dz,
        ];
        let lane_uniform = |m: f32x8| {
            let b = bits_of(m) & valid;
            b == 0 || b == valid
        };
        let uniform = if valid != 0 && k_is_x.iter().chain(&k_is_y).all(|&m| lane_uniform(m)) {
            let first = valid.trailing_zeros();
            let axis = |j: usize| {
                if (bits_of(k_is_x[j]) >> first) & 1 != 0 {
                    0
                } else if (bits_of(k_is_y[j]) >> first) & 1 != 0 {
                    1
                } else {
                    2
                }
            };
            Some([axis(0), axis(1), axis(2)])
        } else {
            None
        };
        Self {
            k_is_x,
            k_is_y,
            o_k,
            shear,
            uniform,
        }
    }
}

/// The three sheared edge functions of 8 lanes (Woop et al. 2013, §3.2), lane for lane the
/// operations of [`intersect_triangle1`], with the exact `f64` recomputation for the lanes in
/// `mask` where any of them is exactly zero. `p = [ax, ay, bx, by, cx, cy]`.
#[inline(always)]
pub(crate) fn edge_functions8(p: [f32x8; 6], mask: u8) -> [f32x8; 3] {
    let [ax, ay, bx, by, cx, cy] = p;
    let u = cx * by - cy * bx;
    let v = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    let zero = f32x8::splat(0.0);
    let zero_bits = bits_of(u.simd_eq(zero) | v.simd_eq(zero) | w.simd_eq(zero)) & mask;
    if zero_bits == 0 {
        return [u, v, w];
    }
    let (mut ua, mut va, mut wa) = (u.to_array(), v.to_array(), w.to_array());
    let pa = p.map(|x| x.to_array());
    for i in 0..8 {
        if zero_bits & (1 << i) != 0 {
            [ua[i], va[i], wa[i]] =
                edges_f64(pa[0][i], pa[1][i], pa[2][i], pa[3][i], pa[4][i], pa[5][i]);
        }
    }
    [f32x8::new(ua), f32x8::new(va), f32x8::new(wa)]
}

/// Eight rays against one triangle (broadcast). `mask` selects the lanes to test (bit `i` =
/// lane `i`); returns the bit set of lanes that hit inside `(tmin, tmax)` and writes their
/// `(t, u, v)`. Every lane equals [`intersect_triangle1`] bit for bit. `CHECK_DEGENERATE =
/// false` skips [`Triangle::is_degenerate`] for callers whose triangles are validated
/// non-degenerate.
#[inline(always)]
pub(crate) fn intersect_triangle8<const CHECK_DEGENERATE: bool>(
    ray: &WatertightPacket8,
    tri: &Triangle,
    tmin: f32x8,
    tmax: f32x8,
    mask: u8,
) -> (u8, f32x8, f32x8, f32x8) {
    let vert = |v: [f32; 3]| -> [f32x8; 3] {
        if let Some([kx, ky, kz]) = ray.uniform {
            return [
                f32x8::splat(v[kx]) - ray.o_k[0],
                f32x8::splat(v[ky]) - ray.o_k[1],
                f32x8::splat(v[kz]) - ray.o_k[2],
            ];
        }
        let (x, y, z) = (f32x8::splat(v[0]), f32x8::splat(v[1]), f32x8::splat(v[2]));
        [
            pick(ray.k_is_x[0], ray.k_is_y[0], x, y, z) - ray.o_k[0],
            pick(ray.k_is_x[1], ray.k_is_y[1], x, y, z) - ray.o_k[1],
            pick(ray.k_is_x[2], ray.k_is_y[2], x, y, z) - ray.o_k[2],
        ]
    };
    let a = vert(tri.v0);
    let b = vert(tri.v1);
    let c = vert(tri.v2);
    let [sx, sy, sz] = ray.shear;
    let ax = a[0] - sx * a[2];
    let ay = a[1] - sy * a[2];
    let bx = b[0] - sx * b[2];
    let by = b[1] - sy * b[2];
    let cx = c[0] - sx * c[2];
    let cy = c[1] - sy * c[2];
    let [u, v, w] = edge_functions8([ax, ay, bx, by, cx, cy], mask);
    let zero = f32x8::splat(0.0);
    let neg = u.simd_lt(zero) | v.simd_lt(zero) | w.simd_lt(zero);
    let pos = u.simd_gt(zero) | v.simd_gt(zero) | w.simd_gt(zero);
    let det = u + v + w;
    let ok = !(neg & pos) & det.simd_ne(zero) & mask_from_bits(mask);
    if bits_of(ok) == 0 || (CHECK_DEGENERATE && tri.is_degenerate()) {
        return (0, zero, zero, zero);
    }
    let az = sz * a[2];
    let bz = sz * b[2];
    let cz = sz * c[2];
    let t_scaled = u * az + v * bz + w * cz;
    let rcp = f32x8::splat(1.0) / det;
    let t = t_scaled * rcp;
    let hit = ok & t.simd_gt(tmin) & t.simd_lt(tmax);
    (bits_of(hit), t, v * rcp, w * rcp)
}
