//! An 8-wide BVH for single rays: one ray against the 8 child boxes of a node in one
//! `f32x8` slab test, and leaves of [`TrianglePack8`]s tested one ray × 8 triangles.
//!
//! Why: a binary BVH spends most of an incoherent ray's time on node fetches and stack
//! traffic for two boxes at a time; testing eight boxes per fetch cuts the node visits of a
//! ray by about 3× and fills every SIMD lane without needing coherent rays. The host
//! collapses a binary BVH (from obvhs) into this layout (`bdpm_host::accel::WideBvh`); the
//! core validates it once in [`WideBvhView::new`] and traverses it.
//!
//! Packets (`intersect8`/`16`, `occluded8`/`16`): coherent ones (the rays of a pixel tile) take
//! an interval loop that tests each node once for the whole packet; the others trace lane by
//! lane with the single-ray loop, which measured faster than descending as a packet once the
//! rays part ways. The packet set-up is computed eight lanes at a time (`TravPacket8`).
//!
//! Child encoding: slots `0 .. child_count` of a node are used. A slot with
//! `pack_count == 0` is an inner child (`child` = node index); otherwise it is a leaf of
//! `pack_count` consecutive packs starting at pack `child`. Pack lanes whose `prim` is
//! [`INVALID_INDEX`] are empty. Box tests, the NaN scrub and the triangle arithmetic are the
//! same as in the binary traversal, so hits equal [`super::BvhView::intersect1`]'s.

use super::packet::TravPacket8;
use super::single::{needs_scrub, safe_rcp};
use super::{FAR_WIDEN, PacketStackEntry, StackEntry, box_scale, t_slack};
use crate::error::{BvhError, CapacityError};
use crate::geometry::{
    Hit, HitPacket8, INVALID_INDEX, Ray, RayPacket8, Triangle, edge_functions8, intersect_triangle8,
};
use crate::simd::{bits_of, f32x8, hmax, hmin, mask_from_bits};

/// A node of the 8-wide BVH: 256 bytes, aligned to 64 so that it is exactly four cache lines
/// (at align 32 half the nodes of an array would straddle five). Boxes are
/// structure-of-arrays, one lane per child.
///
/// # Examples
/// ```
/// use bdpm_core::bvh::WideNode;
/// assert_eq!(core::mem::size_of::<WideNode>(), 256);
/// let n = WideNode::EMPTY;
/// assert_eq!(n.child_count, 0);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C, align(64))]
pub struct WideNode {
    /// Child box lower corners, x / y / z, one lane per child.
    pub min: [[f32; 8]; 3],
    /// Child box upper corners.
    pub max: [[f32; 8]; 3],
    /// Inner child: node index; leaf child: first pack index.
    pub child: [u32; 8],
    /// 0 for an inner child, else the number of packs of the leaf.
    pub pack_count: [u16; 8],
    /// Used slots (0..=8), packed at the front.
    pub child_count: u32,
    /// Padding to 256 bytes.
    pub pad: [u32; 3],
}

const _: () = assert!(core::mem::size_of::<WideNode>() == 256);

impl WideNode {
    /// A node with no children.
    pub const EMPTY: WideNode = WideNode {
        min: [[f32::INFINITY; 8]; 3],
        max: [[f32::NEG_INFINITY; 8]; 3],
        child: [INVALID_INDEX; 8],
        pack_count: [0; 8],
        child_count: 0,
        pad: [0; 3],
    };
}

/// Eight triangles, structure-of-arrays, for one ray × 8 triangles. 320 bytes, aligned to 64:
/// exactly five cache lines.
///
/// # Examples
/// ```
/// use bdpm_core::bvh::TrianglePack8;
/// let p = TrianglePack8::EMPTY;
/// assert!(p.prim.iter().all(|&s| s == u32::MAX));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C, align(64))]
pub struct TrianglePack8 {
    /// First vertices, x / y / z lanes.
    pub v0: [[f32; 8]; 3],
    /// Second vertices.
    pub v1: [[f32; 8]; 3],
    /// Third vertices.
    pub v2: [[f32; 8]; 3],
    /// The primitive id a hit of this lane reports ([`Hit::prim`]); [`INVALID_INDEX`] marks
    /// an empty lane, which never hits whatever its vertices hold. Kept in the pack, not
    /// behind an index into a separate array, so a hit costs no further cache miss.
    pub prim: [u32; 8],
}

const _: () = assert!(core::mem::size_of::<TrianglePack8>() == 320);

impl TrianglePack8 {
    /// A pack with all lanes empty. Empty lanes hold NaN vertices: NaN never hits, and unlike
    /// zeros it does not send the lane down the exact-edge `f64` path.
    pub const EMPTY: TrianglePack8 = TrianglePack8 {
        v0: [[f32::NAN; 8]; 3],
        v1: [[f32::NAN; 8]; 3],
        v2: [[f32::NAN; 8]; 3],
        prim: [INVALID_INDEX; 8],
    };

    /// The triangle of lane `j` (`j < 8`).
    #[inline(always)]
    fn triangle(&self, j: usize) -> Triangle {
        Triangle {
            v0: [self.v0[0][j], self.v0[1][j], self.v0[2][j]],
            v1: [self.v1[0][j], self.v1[1][j], self.v1[2][j]],
            v2: [self.v2[0][j], self.v2[1][j], self.v2[2][j]],
        }
    }

    /// Bit set of the lanes that hold a triangle.
    #[inline(always)]
    fn used_lanes(&self) -> u8 {
        let mut bits = 0u8;
        for (j, &p) in self.prim.iter().enumerate() {
            bits |= u8::from(p != INVALID_INDEX) << j;
        }
        bits
    }
}

/// A validated 8-wide BVH over borrowed arrays.
///
/// # Examples
/// ```
/// use bdpm_core::bvh::{StackEntry, TrianglePack8, WideBvhView, WideNode};
/// use bdpm_core::geometry::Ray;
/// let mut pack = TrianglePack8::EMPTY;
/// let tri = [[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, 0.0]];
/// for a in 0..3 {
///     pack.v0[a][0] = tri[0][a];
///     pack.v1[a][0] = tri[1][a];
///     pack.v2[a][0] = tri[2][a];
/// }
/// pack.prim[0] = 42;
/// let mut root = WideNode::EMPTY;
/// root.child_count = 1;
/// root.child[0] = 0;
/// root.pack_count[0] = 1;
/// for a in 0..3 {
///     root.min[a][0] = -1.0;
///     root.max[a][0] = 1.0;
/// }
/// let (nodes, packs) = ([root], [pack]);
/// let mut scratch = vec![StackEntry::default(); WideBvhView::validation_scratch_len(nodes.len())];
/// let bvh = WideBvhView::new(&nodes, &packs, &mut scratch).unwrap();
/// let mut stack = vec![StackEntry::default(); bvh.stack_len()];
/// let hit = bvh.intersect1(&Ray::new([0.0, 0.0, -1.0], [0.0, 0.0, 1.0]), &mut stack);
/// assert_eq!((hit.prim, hit.t), (42, 1.0));
/// ```
#[derive(Clone, Copy, Debug)]
pub struct WideBvhView<'a> {
    nodes: &'a [WideNode],
    packs: &'a [TrianglePack8],
    max_depth: u32,
    scale: f32,
}

/// Stack entry code in `StackEntry::node`: an inner node's index, or for a leaf the flag in
/// bit 31, the pack count in bits 30..24 and the first pack in bits 23..0.
const LEAF_FLAG: u32 = 1 << 31;
const MAX_PACK_FIELD: u32 = 0x7f;
const INDEX_MASK: u32 = 0x00ff_ffff;

impl<'a> WideBvhView<'a> {
    /// Scratch entries [`WideBvhView::new`] needs for `node_count` nodes.
    #[inline]
    pub const fn validation_scratch_len(node_count: usize) -> usize {
        8 * node_count + 8
    }

    /// Validates once: every used slot's child index (inner) or pack range (leaf) lies in its
    /// array, `child_count <= 8`, no used pack lane holds an exactly degenerate triangle
    /// ([`Triangle::is_degenerate`]: never hit, so the triangle test does not check), and
    /// the walk visits at most `nodes.len()` inner nodes (no cycles). Node and pack indices
    /// must fit in 24 bits and pack counts in 7 bits (the stack encoding).
    ///
    /// Validation checks structure, not geometry: boxes that do not bound their subtree's
    /// triangles are accepted. Traversal of such a hierarchy never fails or panics and
    /// reports only real hits of real triangles, but it can miss triangles that stick out of
    /// their boxes, and which of them it misses depends on the traversal order — so the
    /// single-ray and packet kernels may then disagree. Builders that produce bounding boxes
    /// (obvhs, the host's `WideBvh` collapse) never hit this; the fuzz target `bvh_view`
    /// compares kernels with brute force only on bounding hierarchies.
    ///
    /// # Errors
    /// [`BvhError::Empty`], [`BvhError::Scratch`], [`BvhError::ChildOutOfRange`],
    /// [`BvhError::LeafOutOfRange`], [`BvhError::Cycle`] or [`BvhError::NanBounds`], as for
    /// [`super::BvhView::new`]; [`BvhError::DegeneratePackLane`].
    pub fn new(
        nodes: &'a [WideNode],
        packs: &'a [TrianglePack8],
        scratch: &mut [StackEntry],
    ) -> Result<Self, BvhError> {
        if nodes.is_empty() {
            return Err(BvhError::Empty);
        }
        let needed = Self::validation_scratch_len(nodes.len());
        if scratch.len() < needed {
            return Err(BvhError::Scratch(CapacityError {
                needed,
                available: scratch.len(),
            }));
        }
        for (i, p) in packs.iter().enumerate() {
            for j in 0..8 {
                if p.prim[j] != INVALID_INDEX && p.triangle(j).is_degenerate() {
                    return Err(BvhError::DegeneratePackLane {
                        pack: i as u32,
                        lane: j as u32,
                    });
                }
            }
        }
        let n = nodes.len() as u64;
        let mut visits = 0u64;
        let mut max_depth = 0u32;
        let mut scale = 0.0f32;
        scratch[0] = StackEntry {
            node: 0,
            t: f32::from_bits(0),
        };
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let StackEntry { node: idx, t } = scratch[sp];
            let depth = t.to_bits();
            visits += 1;
            if visits > n {
                return Err(BvhError::Cycle);
            }
            max_depth = max_depth.max(depth);
            let node = &nodes[idx as usize];
            if node.child_count > 8 {
                return Err(BvhError::ChildOutOfRange {
                    node: idx,
                    first_child: node.child_count,
                });
            }
            for k in 0..node.child_count as usize {
                if (0..3).any(|a| node.min[a][k].is_nan() || node.max[a][k].is_nan()) {
                    return Err(BvhError::NanBounds { node: idx });
                }
                let lo = [node.min[0][k], node.min[1][k], node.min[2][k]];
                let hi = [node.max[0][k], node.max[1][k], node.max[2][k]];
                scale = scale.max(box_scale(lo, hi));
                let c = node.child[k];
                let pc = node.pack_count[k] as u32;
                if pc == 0 {
                    if c as u64 >= n || c > INDEX_MASK {
                        return Err(BvhError::ChildOutOfRange {
                            node: idx,
                            first_child: c,
                        });
                    }
                    let Some(slot) = scratch.get_mut(sp) else {
                        return Err(BvhError::Cycle);
                    };
                    *slot = StackEntry {
                        node: c,
                        t: f32::from_bits(depth + 1),
                    };
                    sp += 1;
                } else if c as u64 + pc as u64 > packs.len() as u64
                    || c > INDEX_MASK
                    || pc > MAX_PACK_FIELD
                {
                    return Err(BvhError::LeafOutOfRange {
                        node: idx,
                        first: c,
                        count: pc,
                    });
                }
            }
        }
        Ok(Self {
            nodes,
            packs,
            max_depth,
            scale,
        })
    }

    /// The largest box coordinate magnitude (sets the traversal's `t` slack).
    #[inline]
    pub fn coordinate_scale(&self) -> f32 {
        self.scale
    }

    /// Depth of the deepest inner node (the root is 0).
    #[inline]
    pub fn max_depth(&self) -> u32 {
        self.max_depth
    }

    /// Stack entries a traversal needs: up to 7 pending siblings per level plus one node's
    /// 8 children.
    #[inline]
    pub fn stack_len(&self) -> usize {
        7 * self.max_depth as usize + 8
    }

    /// Closest hit of one ray, or [`Hit::NONE`]; invalid rays and a short stack miss.
    #[inline]
    pub fn intersect1(&self, ray: &Ray, stack: &mut [StackEntry]) -> Hit {
        if stack.len() < self.stack_len() || !ray.is_valid() {
            return Hit::NONE;
        }
        let r = WideRay::new(ray, self.scale);
        let (prim, t, u, v) = if r.scrub {
            self.traverse::<true, false>(&r, ray.tmax, stack)
        } else {
            self.traverse::<false, false>(&r, ray.tmax, stack)
        };
        let hit = if prim == INVALID_INDEX {
            Hit::NONE
        } else {
            Hit { t, u, v, prim }
        };
        invariant!(
            !hit.is_hit() || (hit.t >= ray.tmin && hit.t <= ray.tmax),
            "wide BVH hit outside the ray's interval"
        );
        hit
    }

    /// True when anything lies on the ray within `(tmin, tmax)`; invalid rays and a short
    /// stack give `false`.
    #[inline]
    pub fn occluded1(&self, ray: &Ray, stack: &mut [StackEntry]) -> bool {
        if stack.len() < self.stack_len() || !ray.is_valid() {
            return false;
        }
        let r = WideRay::new(ray, self.scale);
        let (prim, ..) = if r.scrub {
            self.traverse::<true, true>(&r, ray.tmax, stack)
        } else {
            self.traverse::<false, true>(&r, ray.tmax, stack)
        };
        prim != INVALID_INDEX
    }

    /// Closest hits of the active lanes of a packet (inactive or invalid lanes get
    /// [`Hit::NONE`]); each lane equals [`Self::intersect1`] on its ray. `stack` and
    /// `single_stack` need [`Self::stack_len`] entries each; shorter stacks give all misses.
    ///
    /// Coherent packets (see `is_coherent`) take the interval loop, one node test per packet;
    /// the others trace lane by lane with the single-ray loop, which measured faster than a
    /// packet loop for rays that part ways (`benches/README.md`). `stack` is not used at
    /// present; it stays in the signature so a packet loop can come back without an API change.
    #[inline]
    pub fn intersect8(
        &self,
        rays: &RayPacket8,
        stack: &mut [PacketStackEntry],
        single_stack: &mut [StackEntry],
    ) -> HitPacket8 {
        if stack.len() < self.stack_len() || single_stack.len() < self.stack_len() {
            return HitPacket8::NONE;
        }
        let p = TravPacket8::new(rays, self.scale);
        self.packet8::<false>(rays, &p, single_stack).0
    }

    /// Occlusion bits of the active lanes of a packet (bit `i` set when lane `i` is
    /// occluded); each equals [`Self::occluded1`]. Stacks and paths as for [`Self::intersect8`].
    #[inline]
    pub fn occluded8(
        &self,
        rays: &RayPacket8,
        stack: &mut [PacketStackEntry],
        single_stack: &mut [StackEntry],
    ) -> u8 {
        if stack.len() < self.stack_len() || single_stack.len() < self.stack_len() {
            return 0;
        }
        let p = TravPacket8::new(rays, self.scale);
        self.packet8::<true>(rays, &p, single_stack).1
    }

    /// An 8-ray packet whose set-up `p` is done: the interval loop when no lane needs the NaN
    /// scrub and the live lanes are coherent with the first live one, else lane by lane with
    /// the single-ray loop. Returns the hits (closest hit) or the occlusion bits (`ANY_HIT`).
    #[inline(always)]
    fn packet8<const ANY_HIT: bool>(
        &self,
        rays: &RayPacket8,
        p: &TravPacket8,
        single_stack: &mut [StackEntry],
    ) -> (HitPacket8, u8) {
        let first = rays.ray(p.valid.trailing_zeros() as usize);
        if !p.scrub && is_coherent(rays, p, &first, self.scale) {
            let ([hits], [bits]) = self.traverse_interval::<ANY_HIT, 1>(
                core::array::from_ref(rays),
                core::array::from_ref(p),
                single_stack,
            );
            return (hits, bits);
        }
        let mut out = HitPacket8::NONE;
        let mut bits = 0u8;
        for i in 0..8 {
            if p.valid & (1 << i) == 0 {
                continue;
            }
            if ANY_HIT {
                bits |= u8::from(self.occluded1(&rays.ray(i), single_stack)) << i;
            } else {
                out.set(i, self.intersect1(&rays.ray(i), single_stack));
            }
        }
        (out, bits)
    }

    /// Closest hits of a 16-ray packet given as two 8-lane halves (for primary rays: a 4×4
    /// pixel tile as its upper and lower 4×2 tiles); each lane equals [`Self::intersect1`]
    /// on its ray. When the 16 rays are coherent together, the interval loop tests each inner
    /// node once for all 16 — half the node work per ray of [`Self::intersect8`] — and each
    /// leaf triangle against both halves; otherwise each half goes through
    /// [`Self::intersect8`]. Stacks as for [`Self::intersect8`].
    #[inline]
    pub fn intersect16(
        &self,
        rays: &[RayPacket8; 2],
        stack: &mut [PacketStackEntry],
        single_stack: &mut [StackEntry],
    ) -> [HitPacket8; 2] {
        if stack.len() < self.stack_len() || single_stack.len() < self.stack_len() {
            return [HitPacket8::NONE; 2];
        }
        let p = [
            TravPacket8::new(&rays[0], self.scale),
            TravPacket8::new(&rays[1], self.scale),
        ];
        if coherent_halves(rays, &p, self.scale) {
            return self.traverse_interval::<false, 2>(rays, &p, single_stack).0;
        }
        [
            self.packet8::<false>(&rays[0], &p[0], single_stack).0,
            self.packet8::<false>(&rays[1], &p[1], single_stack).0,
        ]
    }

    /// Occlusion bits of a 16-ray packet (bit `i` for lane `i` of the first half, bit `8 + i`
    /// for the second); each equals [`Self::occluded1`]. Paths as for [`Self::intersect16`].
    #[inline]
    pub fn occluded16(
        &self,
        rays: &[RayPacket8; 2],
        stack: &mut [PacketStackEntry],
        single_stack: &mut [StackEntry],
    ) -> u16 {
        if stack.len() < self.stack_len() || single_stack.len() < self.stack_len() {
            return 0;
        }
        let p = [
            TravPacket8::new(&rays[0], self.scale),
            TravPacket8::new(&rays[1], self.scale),
        ];
        let [a, b] = if coherent_halves(rays, &p, self.scale) {
            self.traverse_interval::<true, 2>(rays, &p, single_stack).1
        } else {
            [
                self.packet8::<true>(&rays[0], &p[0], single_stack).1,
                self.packet8::<true>(&rays[1], &p[1], single_stack).1,
            ]
        };
        u16::from(a) | (u16::from(b) << 8)
    }

    /// The interval packet loop over `H` coherent 8-lane packets (see `is_coherent`) whose
    /// rays have no zero direction component:
    /// inner nodes are tested **once for all `8·H` rays** with interval arithmetic over the
    /// lanes' origins and reciprocal directions (one `f32x8` slab test for all 8 children, as
    /// for a single ray); leaves test each half's 8 rays × each triangle. The interval bounds
    /// contain every lane's own rounded slab values (rounding is monotone), so culling is
    /// conservative and the hits are exactly the per-lane ones. Coherent packets (primary
    /// rays of a pixel tile) spread little, so the intervals are tight.
    #[inline(always)]
    fn traverse_interval<const ANY_HIT: bool, const H: usize>(
        &self,
        rays: &[RayPacket8; H],
        p: &[TravPacket8; H],
        stack: &mut [StackEntry],
    ) -> ([HitPacket8; H], [u8; H]) {
        let mut out = [HitPacket8::NONE; H];
        let inf = f32x8::splat(f32::INFINITY);
        let ninf = f32x8::splat(f32::NEG_INFINITY);
        let mut live: [u8; H] = core::array::from_fn(|h| p[h].valid);
        if live.iter().all(|&l| l == 0) {
            return (out, [0; H]);
        }
        // The hull of the live lanes' origins and reciprocal directions, and their smallest
        // tmin and largest slack: masked lanes read as the neutral element of each reduction.
        let mut olo = [f32::INFINITY; 3];
        let mut ohi = [f32::NEG_INFINITY; 3];
        let mut rlo = [f32::INFINITY; 3];
        let mut rhi = [f32::NEG_INFINITY; 3];
        let mut tmin_lo = f32::INFINITY;
        let mut slack = 0.0f32;
        for q in p {
            let valid = mask_from_bits(q.valid);
            let lo = |v: f32x8| hmin(valid.select(v, inf));
            let hi = |v: f32x8| hmax(valid.select(v, ninf));
            let o = [q.origin.x, q.origin.y, q.origin.z];
            let r = [q.rdir.x, q.rdir.y, q.rdir.z];
            for a in 0..3 {
                olo[a] = olo[a].min(lo(o[a]));
                ohi[a] = ohi[a].max(hi(o[a]));
                rlo[a] = rlo[a].min(lo(r[a]));
                rhi[a] = rhi[a].max(hi(r[a]));
            }
            tmin_lo = tmin_lo.min(lo(q.tmin));
            slack = slack.max(hi(q.slack));
        }
        let mut acc: [Leaf8; H] = core::array::from_fn(|h| Leaf8 {
            tfar: mask_from_bits(p[h].valid).select(f32x8::new(rays[h].tmax), ninf),
            bu: f32x8::splat(0.0),
            bv: f32x8::splat(0.0),
            slots: [INVALID_INDEX; 8],
            done: 0,
        });
        let tfar_max_of = |acc: &[Leaf8; H]| {
            acc.iter()
                .fold(f32::NEG_INFINITY, |m, a| m.max(hmax(a.tfar)))
        };
        let mut tfar_max = tfar_max_of(&acc);
        let iv = Interval {
            olo,
            ohi,
            rlo,
            rhi,
            tmin: f32x8::splat(tmin_lo),
            slack,
        };
        let Some(first) = stack.first_mut() else {
            return (out, [0; H]);
        };
        *first = StackEntry {
            node: 0,
            t: tmin_lo,
        };
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let e = stack[sp];
            if e.t > tfar_max + slack {
                continue;
            }
            if e.node & LEAF_FLAG != 0 {
                for h in 0..H {
                    if live[h] != 0 {
                        live[h] = self.leaf8::<ANY_HIT>(
                            e.node,
                            &p[h],
                            live[h],
                            &mut acc[h],
                            &iv,
                            tfar_max,
                        );
                    }
                }
                if live.iter().all(|&l| l == 0) {
                    break;
                }
                tfar_max = tfar_max_of(&acc);
                continue;
            }
            let node = &self.nodes[e.node as usize];
            let (near, far) = iv.slab(node.min.map(f32x8::new), node.max.map(f32x8::new));
            let hits = child_hits(node, near, far, tfar_max, slack);
            if hits == 0 {
                continue;
            }
            push_children::<ANY_HIT>(node, near.to_array(), hits, stack, &mut sp);
        }
        if !ANY_HIT {
            for (o, a) in out.iter_mut().zip(&acc) {
                let (ta, ua, va) = (a.tfar.to_array(), a.bu.to_array(), a.bv.to_array());
                for i in 0..8 {
                    if a.slots[i] != INVALID_INDEX {
                        o.t[i] = ta[i];
                        o.u[i] = ua[i];
                        o.v[i] = va[i];
                        o.prim[i] = a.slots[i];
                    }
                }
            }
        }
        (out, core::array::from_fn(|h| acc[h].done))
    }

    /// 8 rays × every triangle of the leaf `code`'s packs, for the lanes in `lanes`: records
    /// hits into `acc` and returns the lanes still live (with `ANY_HIT`, occluded lanes
    /// leave).
    #[inline(always)]
    fn leaf8<const ANY_HIT: bool>(
        &self,
        code: u32,
        p: &TravPacket8,
        mut lanes: u8,
        acc: &mut Leaf8,
        iv: &Interval,
        tfar_max: f32,
    ) -> u8 {
        let first = (code & INDEX_MASK) as usize;
        let count = ((code >> 24) & MAX_PACK_FIELD) as usize;
        let ninf = f32x8::splat(f32::NEG_INFINITY);
        for pack in &self.packs[first..first + count] {
            // The packet's interval against the eight triangles' own bounding boxes, one slab
            // test for the pack: a box holding a triangle is culled only when no lane's
            // computed hit can lie in its interval (the same conservative test as a child
            // box), so the triangle tests skipped here are ones that cannot hit. Empty lanes
            // (NaN vertices) and NaN boxes compare false and are skipped too.
            // The box test costs about as much as one or two triangle tests, so it runs only
            // where it can skip several: packs of more than four triangles. Measured on primary
            // rays (`bdpm bench-rays`, against Embree in the same call): the soup +3–5 %, the
            // sphere unchanged; run on every pack it cost the Cornell box, whose packs of four
            // large walls the packet's interval nearly always overlaps, 6–16 %.
            let used = pack.used_lanes();
            let tris = if used.count_ones() > 4 {
                let v = |a: usize| {
                    (
                        f32x8::new(pack.v0[a]),
                        f32x8::new(pack.v1[a]),
                        f32x8::new(pack.v2[a]),
                    )
                };
                let (vx, vy, vz) = (v(0), v(1), v(2));
                let lo = [vx, vy, vz].map(|(a, b, c)| a.fast_min(b).fast_min(c));
                let hi = [vx, vy, vz].map(|(a, b, c)| a.fast_max(b).fast_max(c));
                let (near, far) = iv.slab(lo, hi);
                slab_hits(near, far, tfar_max, iv.slack) & used
            } else {
                used
            } as u32;
            for j in 0..8 {
                if tris & (1 << j) == 0 {
                    continue;
                }
                let slot = pack.prim[j];
                // Validated non-degenerate (`WideBvhView::new`): no check per test.
                let (hits, t, u, v) =
                    intersect_triangle8::<false>(&p.wt, &pack.triangle(j), p.tmin, acc.tfar, lanes);
                if hits == 0 {
                    continue;
                }
                let m = mask_from_bits(hits);
                for (i, s) in acc.slots.iter_mut().enumerate() {
                    if hits & (1 << i) != 0 {
                        *s = slot;
                    }
                }
                if ANY_HIT {
                    acc.done |= hits;
                    acc.tfar = m.select(ninf, acc.tfar);
                    lanes &= !hits;
                    if lanes == 0 {
                        return 0;
                    }
                } else {
                    acc.tfar = m.select(t, acc.tfar);
                    acc.bu = m.select(u, acc.bu);
                    acc.bv = m.select(v, acc.bv);
                }
            }
        }
        lanes
    }

    /// Traverses from the root.
    #[inline(always)]
    fn traverse<const SCRUB: bool, const ANY_HIT: bool>(
        &self,
        r: &WideRay,
        tmax: f32,
        stack: &mut [StackEntry],
    ) -> (u32, f32, f32, f32) {
        self.traverse_from::<SCRUB, ANY_HIT>(r, StackEntry { node: 0, t: r.tmin }, tmax, stack)
    }

    /// Traverses the subtree of a stack code (inner node or leaf) with `(tmin, tmax)`;
    /// returns `(prim, t, u, v)`, prim [`INVALID_INDEX`] on a miss.
    #[inline(always)]
    fn traverse_from<const SCRUB: bool, const ANY_HIT: bool>(
        &self,
        r: &WideRay,
        start: StackEntry,
        tmax: f32,
        stack: &mut [StackEntry],
    ) -> (u32, f32, f32, f32) {
        let mut best = (INVALID_INDEX, f32::INFINITY, 0.0f32, 0.0f32);
        let mut tmax = tmax;
        let inf = f32x8::splat(f32::INFINITY);
        let ninf = f32x8::splat(f32::NEG_INFINITY);
        let slack = r.slack;
        let Some(first) = stack.first_mut() else {
            return best;
        };
        *first = start;
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let e = stack[sp];
            if e.t > tmax + slack {
                continue;
            }
            if e.node & LEAF_FLAG != 0 {
                let first = (e.node & INDEX_MASK) as usize;
                let count = ((e.node >> 24) & MAX_PACK_FIELD) as usize;
                for pack in &self.packs[first..first + count] {
                    if let Some((lane, t, u, v)) = intersect_pack::<ANY_HIT>(r, pack, tmax) {
                        tmax = t;
                        best = (pack.prim[lane], t, u, v);
                        if ANY_HIT {
                            return best;
                        }
                    }
                }
                continue;
            }
            let node = &self.nodes[e.node as usize];
            // One ray against the 8 child boxes.
            let axis = |a: usize| {
                let mut t0 = (f32x8::new(node.min[a]) - r.origin[a]) * r.rdir[a];
                let mut t1 = (f32x8::new(node.max[a]) - r.origin[a]) * r.rdir[a];
                if SCRUB {
                    t0 = t0.is_nan().select(ninf, t0);
                    t1 = t1.is_nan().select(inf, t1);
                }
                (t0.fast_min(t1), t0.fast_max(t1))
            };
            let (nx, fx) = axis(0);
            let (ny, fy) = axis(1);
            let (nz, fz) = axis(2);
            let near = r.tmin8.fast_max(nx).fast_max(ny).fast_max(nz);
            let far = inf.fast_min(fx).fast_min(fy).fast_min(fz);
            let hits = child_hits(node, near, far, tmax, slack);
            if hits == 0 {
                continue;
            }
            push_children::<ANY_HIT>(node, near.to_array(), hits, stack, &mut sp);
        }
        best
    }
}

/// True when the packet's live lanes are coherent enough for interval traversal: every
/// direction within about 8° of the reference ray `r0`'s (cosine ≥ 0.99) and all origins
/// within 10⁻³ of the scene's coordinate scale of its origin. Incoherent packets would make
/// the intervals so wide that the packet visits most of the tree; they trace lane by lane.
/// Eight lanes at a time: vector square roots and one vector division, not a scalar loop.
#[inline(always)]
fn is_coherent(rays: &RayPacket8, p: &TravPacket8, r0: &Ray, scale: f32) -> bool {
    let live = p.valid;
    if live == 0 {
        return false;
    }
    let d = rays.dir.map(f32x8::new);
    let d0 = r0.dir.map(f32x8::splat);
    let len2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let len0 =
        f32x8::splat(r0.dir[0] * r0.dir[0] + r0.dir[1] * r0.dir[1] + r0.dir[2] * r0.dir[2]).sqrt();
    let cos = (d[0] * d0[0] + d[1] * d0[1] + d[2] * d0[2]) / (len2.sqrt() * len0);
    let tol = f32x8::splat(
        1e-3 * (scale
            + r0.origin[0]
                .abs()
                .max(r0.origin[1].abs())
                .max(r0.origin[2].abs())),
    );
    let o = [&p.origin.x, &p.origin.y, &p.origin.z];
    let near = |a: usize| (*o[a] - f32x8::splat(r0.origin[a])).abs().simd_le(tol);
    let ok = cos.simd_ge(f32x8::splat(0.99)) & near(0) & near(1) & near(2);
    bits_of(ok) & live == live
}

/// True when two halves can take the interval loop together: neither needs the NaN scrub,
/// at least one lane is live, and every live lane of both is coherent with the first live
/// lane of the first non-empty half.
#[inline(always)]
fn coherent_halves(rays: &[RayPacket8; 2], p: &[TravPacket8; 2], scale: f32) -> bool {
    if p[0].scrub || p[1].scrub {
        return false;
    }
    let Some(h) = (0..2).find(|&h| p[h].valid != 0) else {
        return false;
    };
    let r0 = rays[h].ray(p[h].valid.trailing_zeros() as usize);
    (0..2).all(|k| p[k].valid == 0 || is_coherent(&rays[k], &p[k], &r0, scale))
}

/// The running results of a packet: closest `t` (or −∞ for finished any-hit lanes),
/// barycentrics, slots and the occlusion bits.
struct Leaf8 {
    tfar: f32x8,
    bu: f32x8,
    bv: f32x8,
    slots: [u32; 8],
    done: u8,
}

/// The used child slots whose box test passes: `near ≤ min(far widened, tmax) + slack`, with
/// `near = +∞` a miss (as in the binary and packet paths).
#[inline(always)]
fn child_hits(node: &WideNode, near: f32x8, far: f32x8, tmax: f32, slack: f32) -> u32 {
    let used = (1u32 << node.child_count.min(8)) - 1;
    slab_hits(near, far, tmax, slack) as u32 & used
}

/// The lanes whose box test passes (see [`child_hits`]).
#[inline(always)]
fn slab_hits(near: f32x8, far: f32x8, tmax: f32, slack: f32) -> u8 {
    let inf = f32x8::splat(f32::INFINITY);
    let far = far + far.abs() * f32x8::splat(FAR_WIDEN);
    let lim = far.fast_min(f32x8::splat(tmax)) + f32x8::splat(slack);
    bits_of(near.simd_le(lim) & near.simd_lt(inf))
}

/// A coherent packet as intervals: per axis the hull of its lanes' origins and reciprocal
/// directions, its smallest `tmin` and largest `t` slack.
struct Interval {
    olo: [f32; 3],
    ohi: [f32; 3],
    rlo: [f32; 3],
    rhi: [f32; 3],
    tmin: f32x8,
    slack: f32,
}

impl Interval {
    /// Interval slab test of eight boxes (one per lane): per axis, the hull of (b − o)·(1/d)
    /// over the packet's lanes, whose bounds contain every lane's own rounded slab values
    /// (rounding is monotone); returns (near, far) before the far widening of [`slab_hits`].
    #[inline(always)]
    fn slab(&self, bmin: [f32x8; 3], bmax: [f32x8; 3]) -> (f32x8, f32x8) {
        let axis = |a: usize| {
            let (b0, b1) = (bmin[a], bmax[a]);
            let (ol, oh) = (f32x8::splat(self.olo[a]), f32x8::splat(self.ohi[a]));
            let (rl, rh) = (f32x8::splat(self.rlo[a]), f32x8::splat(self.rhi[a]));
            let (d0l, d0h, d1l, d1h) = (b0 - oh, b0 - ol, b1 - oh, b1 - ol);
            let c = [
                d0l * rl,
                d0l * rh,
                d0h * rl,
                d0h * rh,
                d1l * rl,
                d1l * rh,
                d1h * rl,
                d1h * rh,
            ];
            let mut lo = c[0];
            let mut hi = c[0];
            for x in &c[1..] {
                lo = lo.fast_min(*x);
                hi = hi.fast_max(*x);
            }
            (lo, hi)
        };
        let inf = f32x8::splat(f32::INFINITY);
        let (nx, fx) = axis(0);
        let (ny, fy) = axis(1);
        let (nz, fz) = axis(2);
        let near = self.tmin.fast_max(nx).fast_max(ny).fast_max(nz);
        let far = inf.fast_min(fx).fast_min(fy).fast_min(fz);
        (near, far)
    }
}

/// Pushes the hit children of `node`: for closest hit farthest first (insertion sort by entry
/// distance), so the nearest is popped next; for any-hit (`ANY_HIT`) in slot order, since any
/// occluder ends the query and the order only changes which one is found first.
#[inline(always)]
fn push_children<const ANY_HIT: bool>(
    node: &WideNode,
    near: [f32; 8],
    mut hits: u32,
    stack: &mut [StackEntry],
    sp: &mut usize,
) {
    let mut push = |k: usize| {
        if let Some(slot) = stack.get_mut(*sp) {
            *slot = StackEntry {
                node: child_code(node, k),
                t: near[k],
            };
            *sp += 1;
        }
    };
    if ANY_HIT {
        while hits != 0 {
            push(hits.trailing_zeros() as usize);
            hits &= hits - 1;
        }
        return;
    }
    let mut order = [0u8; 8];
    let mut n_hit = 0usize;
    while hits != 0 {
        let k = hits.trailing_zeros() as usize;
        hits &= hits - 1;
        let mut j = n_hit;
        while j > 0 && near[order[j - 1] as usize] < near[k] {
            order[j] = order[j - 1];
            j -= 1;
        }
        order[j] = k as u8;
        n_hit += 1;
    }
    for &k in &order[..n_hit] {
        push(k as usize);
    }
}

/// The stack code of slot `k` of `node`.
#[inline(always)]
fn child_code(node: &WideNode, k: usize) -> u32 {
    let pc = node.pack_count[k] as u32;
    if pc == 0 {
        node.child[k]
    } else {
        LEAF_FLAG | (pc << 24) | node.child[k]
    }
}

/// One ray, prepared for 1 × 8 tests: origin, reciprocal direction, the watertight
/// permutation and shear, all splatted.
struct WideRay {
    origin: [f32x8; 3],
    rdir: [f32x8; 3],
    tmin: f32,
    tmin8: f32x8,
    slack: f32,
    scrub: bool,
    k: [usize; 3],
    o_k: [f32x8; 3],
    shear: [f32x8; 3],
}

impl WideRay {
    #[inline(always)]
    fn new(ray: &Ray, scale: f32) -> Self {
        let w = crate::geometry::WatertightRay::new(ray);
        let d = ray.dir;
        Self {
            origin: ray.origin.map(f32x8::splat),
            rdir: d.map(|x| f32x8::splat(safe_rcp(x))),
            tmin: ray.tmin,
            tmin8: f32x8::splat(ray.tmin),
            slack: t_slack(ray.origin, d, scale),
            scrub: needs_scrub(d),
            k: w.k,
            o_k: w.k.map(|a| f32x8::splat(ray.origin[a])),
            shear: w.shear.map(f32x8::splat),
        }
    }
}

/// One ray × 8 triangles with the watertight test, lane for lane the operations of
/// [`crate::geometry::intersect_triangle1`]. Returns the nearest hit lane (with `ANY_HIT`, some hit lane, `t`, `u`, `v` not computed).
#[inline(always)]
fn intersect_pack<const ANY_HIT: bool>(
    r: &WideRay,
    p: &TrianglePack8,
    tmax: f32,
) -> Option<(usize, f32, f32, f32)> {
    let [kx, ky, kz] = r.k;
    let rel = |v: &[[f32; 8]; 3]| {
        [
            f32x8::new(v[kx]) - r.o_k[0],
            f32x8::new(v[ky]) - r.o_k[1],
            f32x8::new(v[kz]) - r.o_k[2],
        ]
    };
    let a = rel(&p.v0);
    let b = rel(&p.v1);
    let c = rel(&p.v2);
    let [sx, sy, sz] = r.shear;
    let ax = a[0] - sx * a[2];
    let ay = a[1] - sy * a[2];
    let bx = b[0] - sx * b[2];
    let by = b[1] - sy * b[2];
    let cx = c[0] - sx * c[2];
    let cy = c[1] - sy * c[2];
    let [u, v, w] = edge_functions8([ax, ay, bx, by, cx, cy], 0xff);
    let zero = f32x8::splat(0.0);
    let neg = u.simd_lt(zero) | v.simd_lt(zero) | w.simd_lt(zero);
    let pos = u.simd_gt(zero) | v.simd_gt(zero) | w.simd_gt(zero);
    let det = u + v + w;
    // Used lanes are validated non-degenerate (`WideBvhView::new`), so the scalar reference's
    // `Triangle::is_degenerate` rejection never applies here.
    let ok = !(neg & pos) & det.simd_ne(zero);
    if bits_of(ok) == 0 {
        return None;
    }
    let t_scaled = u * (sz * a[2]) + v * (sz * b[2]) + w * (sz * c[2]);
    let rcp = f32x8::splat(1.0) / det;
    let t = t_scaled * rcp;
    let mut hits = bits_of(ok & t.simd_gt(f32x8::splat(r.tmin)) & t.simd_lt(f32x8::splat(tmax)))
        & p.used_lanes();
    if hits == 0 {
        return None;
    }
    if ANY_HIT {
        // Occlusion needs only that some lane hits, not which one is nearest.
        return Some((hits.trailing_zeros() as usize, 0.0, 0.0, 0.0));
    }
    let ta = t.to_array();
    let mut lane = hits.trailing_zeros() as usize;
    hits &= hits - 1;
    while hits != 0 {
        let k = hits.trailing_zeros() as usize;
        hits &= hits - 1;
        if ta[k] < ta[lane] {
            lane = k;
        }
    }
    let (ua, va) = ((v * rcp).to_array(), (w * rcp).to_array());
    Some((lane, ta[lane], ua[lane], va[lane]))
}
