//! Small vector and colour arithmetic on `[f32; 3]`, the bottom layer of the core beside
//! `simd` (the SIMD wrappers): it knows nothing of rays, surfaces or scenes, and every other module (and
//! the host) takes its `dot`, `cross`, `normalize`, … from here instead of keeping a copy.
//!
//! Why plain arrays and free functions rather than a vector type: the core's public data
//! (triangles, photons, lights) are `[f32; 3]` so that embedders can lend their own arrays
//! (`bytemuck`-compatible, no conversion), and these helpers keep the exact operation order
//! the renderer's bit-for-bit determinism relies on. (`glam` conversions exist behind the
//! `glam` feature for callers who prefer a vector type.)
//!
//! Unit vectors, named for their arithmetic (each is bit-exact with what its callers used
//! before the helpers were gathered here, so images did not change):
//! * [`normalize`] — robust: scales by the largest component first, so huge, tiny and
//!   denormal finite vectors normalise too; `None` for zero or non-finite input (lights);
//! * [`normalize_div`] — the same with divisions (the camera basis);
//! * [`normalize_fast`] — one reciprocal square root and three products (shading frames,
//!   surface points); `None` when `|v|²` is zero or not finite;
//! * [`normalize_or`] — `v/|v|` with a fallback (the host's mesh normals).

/// The largest `f32` below 1: random numbers `u` are clamped to `[0, ONE_MINUS_EPSILON]`.
pub const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON / 2.0;

/// `a + b`.
#[inline]
pub fn add(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `a − b`.
#[inline]
pub fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `s·a`.
#[inline]
pub fn scale(a: [f32; 3], s: f32) -> [f32; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// The component-wise product `a ⊙ b` (colours, throughputs).
#[inline]
pub fn mul(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] * b[0], a[1] * b[1], a[2] * b[2]]
}

/// `acc += t ⊙ v`, component by component, skipping a product that is not finite.
#[inline]
pub fn add_scaled(acc: &mut [f32; 3], t: [f32; 3], v: [f32; 3]) {
    for c in 0..3 {
        let x = t[c] * v[c];
        if x.is_finite() {
            acc[c] += x;
        }
    }
}

/// `a·b`.
#[inline]
pub fn dot(a: [f32; 3], b: [f32; 3]) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `a × b`.
#[inline]
pub fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `|a|`.
#[inline]
pub fn length(a: [f32; 3]) -> f32 {
    crate::simd::sqrt(dot(a, a))
}

/// All three components finite.
#[inline]
pub fn finite3(v: [f32; 3]) -> bool {
    v[0].is_finite() && v[1].is_finite() && v[2].is_finite()
}

/// The largest component magnitude, 0 when it is not finite.
#[inline]
pub fn max_abs(v: [f32; 3]) -> f32 {
    let m = v[0].abs().max(v[1].abs()).max(v[2].abs());
    if m.is_finite() { m } else { 0.0 }
}

/// `a/|a|`, or `None` for a zero, tiny or non-finite `a`: scaled by the reciprocal of its
/// largest component first, so very small and very large finite vectors normalise too.
///
/// # Examples
/// ```
/// use bdpm_core::vector::normalize;
/// assert_eq!(normalize([0.0, 3e30, 4e30]), Some([0.0, 0.6, 0.8]));
/// assert_eq!(normalize([0.0; 3]), None);
/// assert_eq!(normalize([f32::NAN, 0.0, 1.0]), None);
/// ```
#[inline]
pub fn normalize(a: [f32; 3]) -> Option<[f32; 3]> {
    let m = max_abs(a);
    if !(m > 0.0 && finite3(a)) {
        return None;
    }
    let b = scale(a, 1.0 / m);
    let len = length(b);
    let n = scale(b, 1.0 / len);
    (len > 0.0 && finite3(n)).then_some(n)
}

/// [`normalize`] with divisions instead of reciprocal products (`a/m`, then `/|a/m|`): the
/// camera's basis uses this arithmetic. The two differ in the last bit for some inputs;
/// both are kept so that images stay bit-identical to earlier releases.
#[inline]
pub fn normalize_div(a: [f32; 3]) -> Option<[f32; 3]> {
    if !finite3(a) {
        return None;
    }
    let m = a[0].abs().max(a[1].abs()).max(a[2].abs());
    if m.partial_cmp(&0.0) != Some(core::cmp::Ordering::Greater) {
        return None;
    }
    let b = [a[0] / m, a[1] / m, a[2] / m];
    let len = length(b);
    let n = [b[0] / len, b[1] / len, b[2] / len];
    (len > 0.0 && finite3(n)).then_some(n)
}

/// `v·(1/√(v·v))`, or `None` when `v·v` is zero or not finite (no rescaling: for vectors
/// of ordinary size, such as normals and directions).
///
/// # Examples
/// ```
/// use bdpm_core::vector::normalize_fast;
/// assert_eq!(normalize_fast([0.0, 0.0, 2.0]), Some([0.0, 0.0, 1.0]));
/// assert_eq!(normalize_fast([0.0, 0.0, 3e30]), None); // |v|² overflows
/// ```
#[inline]
pub fn normalize_fast(v: [f32; 3]) -> Option<[f32; 3]> {
    let l2 = dot(v, v);
    if !(l2 > 0.0 && l2.is_finite()) {
        return None;
    }
    let inv = 1.0 / crate::simd::sqrt(l2);
    Some([v[0] * inv, v[1] * inv, v[2] * inv])
}

/// `v/|v|` (one square root, three divisions), or `fallback` when `|v|` is zero or not
/// finite: the host's mesh normals and tessellation use this arithmetic.
#[inline]
pub fn normalize_or(v: [f32; 3], fallback: [f32; 3]) -> [f32; 3] {
    let l = crate::simd::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if l > 0.0 && l.is_finite() {
        [v[0] / l, v[1] / l, v[2] / l]
    } else {
        fallback
    }
}

/// Rec. 709 luminance weights of linear RGB (the `Y` row of the sRGB → XYZ matrix):
/// `0.212671, 0.715160, 0.072169`.
pub const LUM_WEIGHTS: [f32; 3] = [0.212671, 0.715160, 0.072169];

/// Rec. 709 luminance of a linear RGB triple: `0.212671 r + 0.715160 g + 0.072169 b`.
///
/// # Examples
/// ```
/// use bdpm_core::vector::lum;
/// assert!((lum([1.0, 1.0, 1.0]) - 1.0).abs() < 1e-6);
/// assert_eq!(lum([0.0, 0.0, 0.0]), 0.0);
/// ```
#[inline]
pub fn lum(rgb: [f32; 3]) -> f32 {
    LUM_WEIGHTS[0] * rgb[0] + LUM_WEIGHTS[1] * rgb[1] + LUM_WEIGHTS[2] * rgb[2]
}
