//! The only module that names `wide` types. `Vec3x8` is a structure-of-arrays vector of
//! 8 lanes; masks are all-ones / all-zeros lanes and lane code never branches, it `select`s.
//! No `mul_add` anywhere: packet code must round exactly like the scalar reference.

pub(crate) use wide::f32x8;
use wide::i32x8;

/// Eight 3-vectors, one per lane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Vec3x8 {
    pub x: f32x8,
    pub y: f32x8,
    pub z: f32x8,
}

/// Lane mask from a `u8` bit set (bit i = lane i): splat, AND with the lane bits, compare —
/// three vector operations instead of a loop through memory.
#[inline(always)]
pub(crate) fn mask_from_bits(bits: u8) -> f32x8 {
    let lane_bits = i32x8::new([1, 2, 4, 8, 16, 32, 64, 128]);
    let set = (i32x8::splat(bits as i32) & lane_bits).simd_eq(lane_bits);
    bytemuck::cast(set)
}

/// `u8` bit set of a lane mask.
#[inline(always)]
pub(crate) fn bits_of(mask: f32x8) -> u8 {
    (mask.to_bitmask() & 0xff) as u8
}

/// Two four-lane halves as one 8-lane vector (no shuffle in SSE builds, where an `f32x8` is
/// two registers; one insert in AVX builds).
#[inline(always)]
pub(crate) fn join(lo: [f32; 4], hi: [f32; 4]) -> f32x8 {
    bytemuck::cast([lo, hi])
}

/// Square root through `wide` (one `sqrtps`, VEX-encoded when AVX is on). Correctly rounded,
/// so the same value as `libm::sqrtf` — but `libm`'s x86 `sqrtf` is inline asm with the
/// legacy SSE encoding, and mixing it into AVX code costs an SSE/AVX transition stall on
/// every call (measured: 6× slower coherent-packet traversal on the Cornell box in `target-cpu=native`
/// builds). Every square root in the core goes through here.
#[inline(always)]
pub(crate) fn sqrt(x: f32) -> f32 {
    wide::f32x4::splat(x).sqrt().to_array()[0]
}

/// `f64` square root, for the same reason as [`sqrt`].
#[inline(always)]
pub(crate) fn sqrt64(x: f64) -> f64 {
    wide::f64x2::splat(x).sqrt().to_array()[0]
}

/// Largest lane value (NaN-free lanes): one vector maximum of the halves, then four scalars.
#[inline(always)]
pub(crate) fn hmax(v: f32x8) -> f32 {
    let [a, b]: [wide::f32x4; 2] = bytemuck::cast(v);
    let m = a.fast_max(b).to_array();
    m[0].max(m[1]).max(m[2].max(m[3]))
}

/// Smallest lane value (NaN-free lanes), as [`hmax`].
#[inline(always)]
pub(crate) fn hmin(v: f32x8) -> f32 {
    let [a, b]: [wide::f32x4; 2] = bytemuck::cast(v);
    let m = a.fast_min(b).to_array();
    m[0].min(m[1]).min(m[2].min(m[3]))
}
