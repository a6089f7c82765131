//! 8-ray packet traversal (Embree's hybrid scheme, see the module note of `bvh`).
//!
//! The packet walks the tree with one entry-distance vector per node; a node is entered
//! when at least one lane's entry distance is within its current closest hit. When
//! [`SWITCH_THRESHOLD`] or fewer lanes remain, each finishes the subtree alone with the
//! single-ray loop. Leaves test 8 rays × 1 broadcast triangle. Lane results equal the
//! single-ray ones: the triangle test rounds identically, and box tests are conservative in
//! both paths (only the order in which equal-`t` ties are met can differ).

use super::single::{self, Found, TravRay};
use super::{BvhView, FAR_WIDEN, PacketStackEntry, SWITCH_THRESHOLD, StackEntry, T_SLACK_EPSILONS};
use crate::bvh::BvhNode;
use crate::geometry::{
    HitPacket8, INVALID_INDEX, RayPacket8, WatertightPacket8, intersect_triangle8,
};
use crate::simd::{Vec3x8, bits_of, f32x8, mask_from_bits};

/// A packet prepared for traversal (shared by the binary and the wide packet loops). Built
/// eight lanes at a time: lane `i` holds the values `TravRay::new` computes for that lane's
/// ray (same operations, same bits), without leaving the vector registers.
pub(crate) struct TravPacket8 {
    pub origin: Vec3x8,
    pub rdir: Vec3x8,
    pub tmin: f32x8,
    /// Per-lane `t` slack of the box tests.
    pub slack: f32x8,
    pub wt: WatertightPacket8,
    pub valid: u8,
    /// Some valid lane has a zero (or denormal) direction component: the box tests must
    /// scrub NaNs (`single::needs_scrub` per lane).
    pub scrub: bool,
}

impl TravPacket8 {
    #[inline(always)]
    pub fn new(p: &RayPacket8, scale: f32) -> Self {
        let valid = p.valid_lanes();
        let inf = f32x8::splat(f32::INFINITY);
        let tiny = f32x8::splat(f32::MIN_POSITIVE);
        let o = p.origin.map(f32x8::new);
        let d = p.dir.map(f32x8::new);
        // `safe_rcp` per component.
        let rdir = d.map(|x| x.abs().simd_lt(tiny).select(inf, f32x8::splat(1.0) / x));
        let zero_component = rdir[0].simd_eq(inf) | rdir[1].simd_eq(inf) | rdir[2].simd_eq(inf);
        // `t_slack` per lane: the same maxima, the same products and quotient.
        let om = o[0].abs().fast_max(o[1].abs()).fast_max(o[2].abs());
        let dm = d[0].abs().fast_max(d[1].abs()).fast_max(d[2].abs());
        let slack = f32x8::splat(T_SLACK_EPSILONS * f32::EPSILON) * (om + f32x8::splat(scale)) / dm;
        Self {
            slack,
            origin: Vec3x8 {
                x: o[0],
                y: o[1],
                z: o[2],
            },
            rdir: Vec3x8 {
                x: rdir[0],
                y: rdir[1],
                z: rdir[2],
            },
            tmin: f32x8::new(p.tmin),
            wt: WatertightPacket8::from_lanes(o, d, valid),
            valid,
            scrub: bits_of(zero_component) & valid != 0,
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
fn slab8_box<const SCRUB: bool>(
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

/// Shared loop. With `ANY_HIT`, lanes leave the packet at their first hit and the returned
/// hits are only used for their occlusion bits.
#[inline(always)]
fn traverse8<const SCRUB: bool, const ANY_HIT: bool>(
    view: &BvhView<'_>,
    rays: &RayPacket8,
    p: &TravPacket8,
    stack: &mut [PacketStackEntry],
    single_stack: &mut [StackEntry],
) -> (HitPacket8, u8) {
    // A lane's single-ray form, made the first time that lane leaves the packet.
    let mut singles: [Option<TravRay>; 8] = [None; 8];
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
    let mut cur_near = slab8::<SCRUB>(p, root, tfar);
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
                    let r =
                        singles[i].get_or_insert_with(|| TravRay::new(&rays.ray(i), view.scale));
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
                    let nl = slab8::<SCRUB>(p, &nodes[l], live);
                    let nr = slab8::<SCRUB>(p, &nodes[l + 1], live);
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
                        let (hits, t, u, v) =
                            intersect_triangle8::<true>(&p.wt, tri, p.tmin, tfar, lanes);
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
    let p = TravPacket8::new(rays, view.scale);
    if p.scrub {
        traverse8::<true, false>(view, rays, &p, stack, single_stack).0
    } else {
        traverse8::<false, false>(view, rays, &p, stack, single_stack).0
    }
}

pub(crate) fn occluded8(
    view: &BvhView<'_>,
    rays: &RayPacket8,
    stack: &mut [PacketStackEntry],
    single_stack: &mut [StackEntry],
) -> u8 {
    let p = TravPacket8::new(rays, view.scale);
    if p.scrub {
        traverse8::<true, true>(view, rays, &p, stack, single_stack).1
    } else {
        traverse8::<false, true>(view, rays, &p, stack, single_stack).1
    }
}

#[cfg(test)]
mod tests {
    //! The vectorised packet set-up against the scalar per-ray values it replaces, on lanes
    //! chosen to hit every branch: zero, denormal, negative and tied direction components,
    //! non-finite origins, `tmin > tmax`, inactive lanes.
    use super::*;
    use crate::bvh::t_slack;
    use crate::geometry::{Ray, WatertightRay};
    use crate::rng::{Domain, KeyedRng};

    fn component(r: &mut KeyedRng) -> f32 {
        let pick = r.next_f32();
        let x = 4.0 * r.next_f32() - 2.0;
        match (pick * 12.0) as u32 {
            0 => 0.0,
            1 => -0.0,
            2 => 1e-40,
            3 => -1e-40,
            4 => 1.0,
            5 => -1.0,
            6 if r.next_f32() < 0.2 => f32::NAN,
            7 if r.next_f32() < 0.2 => f32::INFINITY,
            _ => x,
        }
    }

    #[test]
    fn vector_setup_equals_the_scalar_setup_lane_by_lane() {
        let mut rng = KeyedRng::new(11, Domain::LightPath, 0, 0);
        let scale = 3.5;
        for case in 0..20_000 {
            let mut p = RayPacket8::zeroed();
            for i in 0..8 {
                let mut r = Ray::segment(
                    [0, 1, 2].map(|_| component(&mut rng)),
                    [0, 1, 2].map(|_| component(&mut rng)),
                    rng.next_f32() - 0.25,
                    if rng.next_f32() < 0.1 {
                        -1.0
                    } else {
                        f32::INFINITY
                    },
                );
                if case % 3 == 0 {
                    // Nearly coherent packets with one shared permutation.
                    r.dir = [0.3 + 0.01 * rng.next_f32(), -0.2, 1.0];
                }
                p.set(i, &r);
            }
            p.active = (u32::from(rng.next_f32() < 0.9) * 0xff) & !(1 << (case % 8));
            let t = TravPacket8::new(&p, scale);
            let mut valid = 0u8;
            let mut first_k = None;
            let mut mixed = false;
            for i in 0..8 {
                let r = p.ray(i);
                let lane_valid = p.active & (1 << i) != 0 && r.is_valid();
                assert_eq!(
                    t.valid & (1 << i) != 0,
                    lane_valid,
                    "case {case} lane {i}: {r:?}"
                );
                if !lane_valid {
                    continue;
                }
                valid |= 1 << i;
                let s = TravRay::new(&r, scale);
                let same = |a: f32, b: f32| a.to_bits() == b.to_bits();
                for a in 0..3 {
                    let rd = [t.rdir.x, t.rdir.y, t.rdir.z][a].to_array()[i];
                    assert!(same(rd, s.rdir[a]), "case {case} lane {i} rdir {a}");
                }
                assert!(same(t.slack.to_array()[i], t_slack(r.origin, r.dir, scale)));
                let w = WatertightRay::new(&r);
                for j in 0..3 {
                    let is_x = t.wt.k_is_x[j].to_array()[i].to_bits() != 0;
                    let is_y = t.wt.k_is_y[j].to_array()[i].to_bits() != 0;
                    let k = if is_x {
                        0
                    } else if is_y {
                        1
                    } else {
                        2
                    };
                    assert_eq!(k, w.k[j], "case {case} lane {i} axis {j}: {r:?}");
                    assert!(same(t.wt.o_k[j].to_array()[i], r.origin[w.k[j]]));
                    assert!(
                        same(t.wt.shear[j].to_array()[i], w.shear[j]),
                        "case {case} shear"
                    );
                }
                match first_k {
                    None => first_k = Some(w.k),
                    Some(k) if k != w.k => mixed = true,
                    _ => {}
                }
                assert!(!s.needs_scrub || t.scrub, "case {case} lane {i} scrub");
            }
            assert_eq!(t.valid, valid);
            assert_eq!(
                t.wt.uniform,
                if mixed { None } else { first_k },
                "case {case}"
            );
            let any_scrub =
                (0..8).any(|i| valid & (1 << i) != 0 && TravRay::new(&p.ray(i), scale).needs_scrub);
            assert_eq!(t.scrub, any_scrub, "case {case}");
        }
    }
}
