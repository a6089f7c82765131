//! Single-ray traversal: the scalar reference and the path for incoherent rays.
//!
//! Ordered depth-first traversal: both children's boxes are tested, the nearer is entered,
//! the farther is pushed with its entry distance and skipped on pop when a closer hit has
//! been found since. The loop is monomorphised on `SCRUB` (the ray has a zero direction
//! component, so `0·∞` NaNs must be replaced in the slab test) and `ANY_HIT` (stop at the
//! first hit, for shadow rays).

use super::{BvhView, FAR_WIDEN, StackEntry, t_slack};
use crate::bvh::BvhNode;
use crate::geometry::{INVALID_INDEX, Ray, WatertightRay, intersect_triangle1};

/// Result of a traversal in slot space (before mapping through `prim_ids`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Found {
    pub slot: u32,
    pub t: f32,
    pub u: f32,
    pub v: f32,
}

impl Found {
    pub const NONE: Found = Found {
        slot: INVALID_INDEX,
        t: f32::INFINITY,
        u: 0.0,
        v: 0.0,
    };
}

/// A ray prepared for traversal: reciprocal direction (a ±0 component becomes `+∞`, see
/// [`slab`]) and the watertight-test constants.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TravRay {
    pub origin: [f32; 3],
    pub rdir: [f32; 3],
    pub tmin: f32,
    /// `t` slack of the box tests (see `t_slack`).
    pub slack: f32,
    pub needs_scrub: bool,
    pub wt: WatertightRay,
}

/// `1/d`, with zeros and denormals (which count as zero, see `Ray::is_valid`) mapped to `+∞`,
/// so that for a zero component the bmin-side distance is always the near one.
#[inline(always)]
pub(crate) fn safe_rcp(d: f32) -> f32 {
    if d.abs() < f32::MIN_POSITIVE {
        f32::INFINITY
    } else {
        1.0 / d
    }
}

/// True when a reciprocal direction component is infinite (a zero or denormal direction
/// component): only then can the slab test meet `0·∞ = NaN` on a valid BVH, and the
/// NaN-scrubbing loop is needed. Every path decides it with this one function, so scalar and
/// packet traversal scrub the same rays.
#[inline(always)]
pub(crate) fn needs_scrub(d: [f32; 3]) -> bool {
    safe_rcp(d[0]).is_infinite() || safe_rcp(d[1]).is_infinite() || safe_rcp(d[2]).is_infinite()
}

impl TravRay {
    #[inline(always)]
    pub fn new(ray: &Ray, scale: f32) -> Self {
        let d = ray.dir;
        Self {
            origin: ray.origin,
            rdir: [safe_rcp(d[0]), safe_rcp(d[1]), safe_rcp(d[2])],
            tmin: ray.tmin,
            slack: t_slack(ray.origin, d, scale),
            needs_scrub: needs_scrub(d),
            wt: WatertightRay::new(ray),
        }
    }
}

#[inline(always)]
fn fmin(a: f32, b: f32) -> f32 {
    if a < b { a } else { b }
}

#[inline(always)]
fn fmax(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

/// Robust slab test: returns the entry distance when the ray's `[tmin, tmax]`, widened by the
/// ray's `t` slack, overlaps the box, else `+∞`. With `SCRUB`, a `0·∞ = NaN` (ray in a face plane with a zero direction
/// component) becomes `−∞` on the near side and `+∞` on the far side: that axis then does
/// not constrain the interval, i.e. the closed box contains rays that lie in its faces.
#[inline(always)]
pub(crate) fn slab<const SCRUB: bool>(r: &TravRay, n: &BvhNode, tmax: f32) -> f32 {
    let mut near = r.tmin;
    let mut far = f32::INFINITY;
    for a in 0..3 {
        let mut t0 = (n.min[a] - r.origin[a]) * r.rdir[a];
        let mut t1 = (n.max[a] - r.origin[a]) * r.rdir[a];
        if SCRUB {
            if t0.is_nan() {
                t0 = f32::NEG_INFINITY;
            }
            if t1.is_nan() {
                t1 = f32::INFINITY;
            }
        }
        near = fmax(near, fmin(t0, t1));
        far = fmin(far, fmax(t0, t1));
    }
    far += far.abs() * FAR_WIDEN;
    if near <= fmin(far, tmax) + r.slack {
        near
    } else {
        f32::INFINITY
    }
}

/// Traverses the subtree under `start` with the open interval `(tmin, tmax)`. `stack` must
/// hold `view.stack_len()` entries (checked by the callers).
#[inline(always)]
pub(crate) fn traverse<const SCRUB: bool, const ANY_HIT: bool>(
    view: &BvhView<'_>,
    r: &TravRay,
    start: u32,
    tmax: f32,
    stack: &mut [StackEntry],
) -> Found {
    let nodes = view.nodes;
    let tris = view.tris;
    let mut best = Found::NONE;
    let mut tmax = tmax;
    let Some(root) = nodes.get(start as usize) else {
        return best;
    };
    if slab::<SCRUB>(r, root, tmax) == f32::INFINITY {
        return best;
    }
    let mut sp = 0usize;
    let mut cur = start as usize;
    loop {
        let node = &nodes[cur];
        if node.prim_count == 0 {
            let l = node.first_index as usize;
            let tl = slab::<SCRUB>(r, &nodes[l], tmax);
            let tr = slab::<SCRUB>(r, &nodes[l + 1], tmax);
            let hit_l = tl != f32::INFINITY;
            let hit_r = tr != f32::INFINITY;
            if hit_l && hit_r {
                let (near, far, tfar) = if tl <= tr {
                    (l, l + 1, tr)
                } else {
                    (l + 1, l, tl)
                };
                if let Some(e) = stack.get_mut(sp) {
                    *e = StackEntry {
                        node: far as u32,
                        t: tfar,
                    };
                    sp += 1;
                }
                cur = near;
                continue;
            } else if hit_l {
                cur = l;
                continue;
            } else if hit_r {
                cur = l + 1;
                continue;
            }
        } else {
            let first = node.first_index as usize;
            let end = first + node.prim_count as usize;
            for (i, tri) in tris[first..end].iter().enumerate() {
                if let Some((t, u, v)) = intersect_triangle1(&r.wt, tri, r.tmin, tmax) {
                    tmax = t;
                    best = Found {
                        slot: (first + i) as u32,
                        t,
                        u,
                        v,
                    };
                    if ANY_HIT {
                        return best;
                    }
                }
            }
        }
        // Pop the next node still nearer than the closest hit.
        loop {
            if sp == 0 {
                return best;
            }
            sp -= 1;
            let e = stack[sp];
            if e.t <= tmax + r.slack {
                cur = e.node as usize;
                break;
            }
        }
    }
}
