//! 8-ray packet traversal (Embree's hybrid scheme, see the module note of `bvh`).
//!
//! The packet walks the tree with one entry-distance vector per node; a node is entered
//! when at least one lane's entry distance is within its current closest hit. When
//! [`SWITCH_THRESHOLD`] or fewer lanes remain, each finishes the subtree alone with the
//! single-ray loop. Leaves test 8 rays × 1 broadcast triangle. Lane results equal the
//! single-ray ones: the triangle test rounds identically, and box tests are conservative in
//! both paths (only the order in which equal-`t` ties are met can differ).

use super::single::{self, Found, TravRay, needs_scrub, safe_rcp};
use super::{BvhView, FAR_WIDEN, PacketStackEntry, SWITCH_THRESHOLD, StackEntry, t_slack};
use crate::bvh::BvhNode;
use crate::geometry::{
    HitPacket8, INVALID_INDEX, RayPacket8, WatertightPacket8, intersect_triangle8,
};
use crate::simd::{Vec3x8, bits_of, f32x8, mask_from_bits};

/// A packet prepared for traversal (shared by the binary and the wide packet loops).
pub(crate) struct TravPacket8 {
    pub origin: Vec3x8,
    pub rdir: Vec3x8,
    pub tmin: f32x8,
    /// Per-lane `t` slack of the box tests.
    pub slack: f32x8,
    pub wt: WatertightPacket8,
    pub valid: u8,
}

impl TravPacket8 {
    #[inline(always)]
    pub fn new(p: &RayPacket8, scale: f32) -> Self {
        let valid = p.valid_lanes();
        let slack: [f32; 8] = core::array::from_fn(|i| {
            let r = p.ray(i);
            t_slack(r.origin, r.dir, scale)
        });
        Self {
            slack: f32x8::new(slack),
            origin: Vec3x8::from_lanes(p.origin[0], p.origin[1], p.origin[2]),
            rdir: Vec3x8::from_lanes(
                p.dir[0].map(safe_rcp),
                p.dir[1].map(safe_rcp),
                p.dir[2].map(safe_rcp),
            ),
            tmin: f32x8::new(p.tmin),
            wt: WatertightPacket8::new(p),
            valid,
        }
    }
}

/// The packet form of `single::slab`: entry distance per lane, `+∞` for lanes that miss.
#[inline(always)]
fn slab8<const SCRUB: bool>(p: &TravPacket8, n: &BvhNode, tfar: f32x8) -> f32x8 {
    slab8_box::<SCRUB>(p, n.min, n.max, tfar)
}

/// 8 rays against one box given by its corners.
#[inline(always)]
pub(crate) fn slab8_box<const SCRUB: bool>(
    p: &TravPacket8,
    bmin: [f32; 3],
    bmax: [f32; 3],
    tfar: f32x8,
) -> f32x8 {
    let inf = f32x8::splat(f32::INFINITY);
    let ninf = f32x8::splat(f32::NEG_INFINITY);
    let axis = |bmin: f32, bmax: f32, o: f32x8, rd: f32x8| {
        let mut t0 = (f32x8::splat(bmin) - o) * rd;
        let mut t1 = (f32x8::splat(bmax) - o) * rd;
        if SCRUB {
            t0 = t0.is_nan().select(ninf, t0);
            t1 = t1.is_nan().select(inf, t1);
        }
        (t0.fast_min(t1), t0.fast_max(t1))
    };
    let (nx, fx) = axis(bmin[0], bmax[0], p.origin.x, p.rdir.x);
    let (ny, fy) = axis(bmin[1], bmax[1], p.origin.y, p.rdir.y);
    let (nz, fz) = axis(bmin[2], bmax[2], p.origin.z, p.rdir.z);
    let near = p.tmin.fast_max(nx).fast_max(ny).fast_max(nz);
    let far = inf.fast_min(fx).fast_min(fy).fast_min(fz);
    let far = far + far.abs() * f32x8::splat(FAR_WIDEN);
    let hit = near.simd_le(far.fast_min(tfar) + p.slack);
    hit.select(near, inf)
}

#[inline(always)]
pub(crate) fn hmin_masked(v: f32x8) -> f32 {
    let a = v.to_array();
    let mut m = f32::INFINITY;
    for x in a {
        if x < m {
            m = x;
        }
    }
    m
}

/// Shared loop. With `ANY_HIT`, lanes leave the packet at their first hit and the returned
/// hits are only used for their occlusion bits.
#[inline(always)]
fn traverse8<const SCRUB: bool, const ANY_HIT: bool>(
    view: &BvhView<'_>,
    rays: &RayPacket8,
    stack: &mut [PacketStackEntry],
    single_stack: &mut [StackEntry],
) -> (HitPacket8, u8) {
    let p = TravPacket8::new(rays, view.scale);
    let singles: [TravRay; 8] = core::array::from_fn(|i| TravRay::new(&rays.ray(i), view.scale));
    let mut out = HitPacket8::NONE;
    let mut done = 0u8;
    let nodes = view.nodes;
    let tris = view.tris;
    let ninf = f32x8::splat(f32::NEG_INFINITY);
    let inf = f32x8::splat(f32::INFINITY);
    let mut tfar = mask_from_bits(p.valid).select(f32x8::new(rays.tmax), ninf);
    let mut bu = f32x8::splat(0.0);
    let mut bv = f32x8::splat(0.0);
    let mut slots = [INVALID_INDEX; 8];
    let Some(root) = nodes.first() else {
        return (out, done);
    };
    let mut cur = 0usize;
    let mut cur_near = slab8::<SCRUB>(&p, root, tfar);
    let mut sp = 0usize;
    'outer: loop {
        let active = bits_of(cur_near.simd_le(tfar + p.slack) & cur_near.simd_lt(inf));
        if active != 0 {
            if active.count_ones() <= SWITCH_THRESHOLD {
                let tf = tfar.to_array();
                let mut t_new = tf;
                for i in 0..8 {
                    if active & (1 << i) == 0 {
                        continue;
                    }
                    let r = &singles[i];
                    let f: Found = if r.needs_scrub {
                        single::traverse::<true, ANY_HIT>(view, r, cur as u32, tf[i], single_stack)
                    } else {
                        single::traverse::<false, ANY_HIT>(view, r, cur as u32, tf[i], single_stack)
                    };
                    if f.slot != INVALID_INDEX {
                        slots[i] = f.slot;
                        if ANY_HIT {
                            done |= 1 << i;
                            t_new[i] = f32::NEG_INFINITY;
                        } else {
                            t_new[i] = f.t;
                            let mut ua = bu.to_array();
                            let mut va = bv.to_array();
                            ua[i] = f.u;
                            va[i] = f.v;
                            bu = f32x8::new(ua);
                            bv = f32x8::new(va);
                        }
                    }
                }
                tfar = f32x8::new(t_new);
            } else {
                let node = &nodes[cur];
                if node.prim_count == 0 {
                    let l = node.first_index as usize;
                    // Only lanes that entered this node may enter its children.
                    let live = mask_from_bits(active).select(tfar, ninf);
                    let nl = slab8::<SCRUB>(&p, &nodes[l], live);
                    let nr = slab8::<SCRUB>(&p, &nodes[l + 1], live);
                    let bl = bits_of(nl.simd_lt(inf));
                    let br = bits_of(nr.simd_lt(inf));
                    let (ml, mr) = (bl != 0, br != 0);
                    if ml && mr {
                        // Majority vote of the lanes that hit both: the child nearer for more
                        // of them goes first (cheaper than a horizontal minimum).
                        let both = bl & br;
                        let left_nearer = (bits_of(nl.simd_le(nr)) & both).count_ones();
                        let left_first = if both == 0 {
                            bl.count_ones() >= br.count_ones()
                        } else {
                            2 * left_nearer >= both.count_ones()
                        };
                        let (first, fnear, second, snear) = if left_first {
                            (l, nl, l + 1, nr)
                        } else {
                            (l + 1, nr, l, nl)
                        };
                        if let Some(e) = stack.get_mut(sp) {
                            *e = PacketStackEntry {
                                t: snear.to_array(),
                                node: second as u32,
                            };
                            sp += 1;
                        }
                        cur = first;
                        cur_near = fnear;
                        continue 'outer;
                    } else if ml {
                        cur = l;
                        cur_near = nl;
                        continue 'outer;
                    } else if mr {
                        cur = l + 1;
                        cur_near = nr;
                        continue 'outer;
                    }
                } else {
                    let first = node.first_index as usize;
                    let end = first + node.prim_count as usize;
                    let mut lanes = active;
                    for (k, tri) in tris[first..end].iter().enumerate() {
                        let (hits, t, u, v) = intersect_triangle8(&p.wt, tri, p.tmin, tfar, lanes);
                        if hits == 0 {
                            continue;
                        }
                        let m = mask_from_bits(hits);
                        for (i, s) in slots.iter_mut().enumerate() {
                            if hits & (1 << i) != 0 {
                                *s = (first + k) as u32;
                            }
                        }
                        if ANY_HIT {
                            done |= hits;
                            tfar = m.select(ninf, tfar);
                            lanes &= !hits;
                            if lanes == 0 {
                                break;
                            }
                        } else {
                            tfar = m.select(t, tfar);
                            bu = m.select(u, bu);
                            bv = m.select(v, bv);
                        }
                    }
                }
            }
        }
        // Pop the next node some lane still needs.
        loop {
            if sp == 0 {
                break 'outer;
            }
            sp -= 1;
            let e = stack[sp];
            let near = f32x8::new(e.t);
            if bits_of(near.simd_le(tfar + p.slack) & near.simd_lt(inf)) != 0 {
                cur = e.node as usize;
                cur_near = near;
                break;
            }
        }
    }
    if !ANY_HIT {
        let ta = tfar.to_array();
        let ua = bu.to_array();
        let va = bv.to_array();
        for i in 0..8 {
            if let Some(&prim) = view.prim_ids.get(slots[i] as usize) {
                out.t[i] = ta[i];
                out.u[i] = ua[i];
                out.v[i] = va[i];
                out.prim[i] = prim;
            }
        }
    }
    (out, done)
}

pub(crate) fn intersect8(
    view: &BvhView<'_>,
    rays: &RayPacket8,
    stack: &mut [PacketStackEntry],
    single_stack: &mut [StackEntry],
) -> HitPacket8 {
    let scrub = TravPacket8::needs_scrub(rays);
    if scrub {
        traverse8::<true, false>(view, rays, stack, single_stack).0
    } else {
        traverse8::<false, false>(view, rays, stack, single_stack).0
    }
}

pub(crate) fn occluded8(
    view: &BvhView<'_>,
    rays: &RayPacket8,
    stack: &mut [PacketStackEntry],
    single_stack: &mut [StackEntry],
) -> u8 {
    let scrub = TravPacket8::needs_scrub(rays);
    if scrub {
        traverse8::<true, true>(view, rays, stack, single_stack).1
    } else {
        traverse8::<false, true>(view, rays, stack, single_stack).1
    }
}

impl TravPacket8 {
    #[inline(always)]
    pub fn needs_scrub(rays: &RayPacket8) -> bool {
        (0..8).any(|i| {
            rays.active & (1 << i) != 0
                && needs_scrub([rays.dir[0][i], rays.dir[1][i], rays.dir[2][i]])
        })
    }
}
