//! Binary BVH over caller-lent node and triangle arrays, with single-ray and 8-ray-packet
//! traversal.
//!
//! Shape and why:
//! * [`BvhNode`] has the byte layout of `obvhs::bvh2::Bvh2Node` (48 bytes, align 16), so the
//!   host builds with obvhs and casts its node vector without copying. Node 0 is the root; an
//!   inner node (`prim_count == 0`) has its children at `first_index` and `first_index + 1`;
//!   a leaf covers triangle slots `first_index .. first_index + prim_count` of the triangle
//!   array, which the host has reordered into leaf order. `prim_ids[slot]` is the caller's
//!   own id of the triangle in that slot, and is what a [`Hit`] reports.
//! * [`BvhView::new`] validates once (ranges, cycles, depth) and records the depth; the
//!   traversal stack is a caller slice of [`BvhView::stack_len`] entries. After validation
//!   the loops index without further checks of their own (slices still bounds-check, so
//!   even misuse cannot read out of bounds).
//! * Box tests are robust in the sense of Ize (2013): the far distance is scaled by
//!   `1 + 2γ₃`, and a ray lying exactly in a box face plane (a zero direction component)
//!   counts as inside that slab, so boxes never cull a hit the watertight triangle test
//!   would report.
//! * Packet traversal ([`BvhView::intersect8`]) follows Embree's hybrid scheme: a packet
//!   descends while many lanes agree and drops to single-ray traversal of the current subtree
//!   once [`SWITCH_THRESHOLD`] or fewer lanes remain active.

mod eight;
mod node;
mod packet;
mod single;

pub use eight::{TrianglePack8, WideBvhView, WideNode};
pub use node::{BvhNode, PacketStackEntry, StackEntry};

use crate::error::{BvhError, CapacityError};
use crate::geometry::{Hit, HitPacket8, Ray, RayPacket8, Triangle};

/// A packet with this many active lanes or fewer finishes the current subtree lane by lane.
/// Measured on the sphere mesh (primary rays, AVX build): 0 → 7.9, 1 → 7.1, 2 → 6.9,
/// 3 → 6.6, 4 → 6.0 Mrays/s; 1 keeps packets from dragging a single live lane through a
/// subtree with the packet loop while costing little on coherent rays.
pub const SWITCH_THRESHOLD: u32 = 1;

/// `2γ₃` with γₙ = nε/(1 − nε), ε = 2⁻²⁴ (pbrt-v4, §6.8.2): the far distance of a slab test
/// is widened by this fraction of its magnitude, away from zero, so that the box test is
/// conservative for its own rounding (Ize 2013).
pub(crate) const FAR_WIDEN: f32 = 2.0 * (3.0 * 5.960_464_5e-8 / (1.0 - 3.0 * 5.960_464_5e-8));

/// The triangle test's `t` can be off by a few ulps of the coordinates' magnitude (over
/// `|d|`): boxes are entered when within this many machine epsilons of those magnitudes of
/// the current interval, so no box holding a triangle whose *computed* `t` is inside the
/// interval is culled — traversal returns exactly what a brute-force scan with the same
/// triangle test returns.
const T_SLACK_EPSILONS: f32 = 32.0;

/// The per-ray `t` slack: `T_SLACK_EPSILONS · ε · (max|o| + scale) / max|d|`, `scale` being
/// the largest box coordinate magnitude of the tree.
#[inline(always)]
pub(crate) fn t_slack(origin: [f32; 3], dir: [f32; 3], scale: f32) -> f32 {
    let om = origin[0].abs().max(origin[1].abs()).max(origin[2].abs());
    let dm = dir[0].abs().max(dir[1].abs()).max(dir[2].abs());
    T_SLACK_EPSILONS * f32::EPSILON * (om + scale) / dm
}

/// Largest magnitude of any coordinate of a box (NaN-free boxes).
#[inline]
pub(crate) fn box_scale(min: [f32; 3], max: [f32; 3]) -> f32 {
    let mut s = 0.0f32;
    for v in min.iter().chain(max.iter()) {
        let a = v.abs();
        if a > s {
            s = a;
        }
    }
    s
}

/// A validated BVH over borrowed arrays.
///
/// # Examples
/// ```
/// use bdpm_core::bvh::{BvhNode, BvhView, StackEntry};
/// use bdpm_core::geometry::{Ray, Triangle};
/// // One leaf holding one triangle.
/// let tris = [Triangle { v0: [-1.0, -1.0, 0.0], v1: [1.0, -1.0, 0.0], v2: [0.0, 1.0, 0.0] }];
/// let nodes = [BvhNode::leaf(tris[0].bounds(), 0, 1)];
/// let mut scratch = [StackEntry::default(); 1];
/// let bvh = BvhView::new(&nodes, &tris, &[7], &mut scratch).unwrap();
/// let mut stack = vec![StackEntry::default(); bvh.stack_len()];
/// let hit = bvh.intersect1(&Ray::new([0.0, 0.0, -1.0], [0.0, 0.0, 1.0]), &mut stack);
/// assert_eq!((hit.prim, hit.t), (7, 1.0));
/// ```
#[derive(Clone, Copy, Debug)]
pub struct BvhView<'a> {
    nodes: &'a [BvhNode],
    tris: &'a [Triangle],
    prim_ids: &'a [u32],
    max_depth: u32,
    scale: f32,
}

impl<'a> BvhView<'a> {
    /// Scratch entries [`BvhView::new`] needs for a tree of `node_count` nodes: a binary tree
    /// of n nodes is at most (n − 1)/2 deep, and the walk keeps one entry per level.
    #[inline]
    pub const fn validation_scratch_len(node_count: usize) -> usize {
        node_count / 2 + 1
    }

    /// Validates the arrays once and returns the view.
    ///
    /// Walks the tree from the root with `scratch` as the stack: every inner node's children
    /// must lie in `nodes`, every leaf's slot range in `tris`, and the walk may not visit more
    /// nodes than exist (which catches cycles). Records the depth for [`Self::stack_len`].
    /// Nodes not reachable from the root are ignored (obvhs may leave freed nodes).
    ///
    /// Validation checks structure, not geometry: boxes that do not bound their subtree's
    /// triangles are accepted. Traversal of such a hierarchy never fails or panics and
    /// reports only real hits of real triangles, but it can miss triangles that stick out of
    /// their boxes, and which of them it misses depends on the traversal order — so the
    /// single-ray and packet kernels may then disagree. Builders that produce bounding boxes
    /// (obvhs, the host's `Bvh::build`) never hit this; the fuzz target `bvh_view`
    /// compares kernels with brute force only on bounding hierarchies.
    ///
    /// # Errors
    /// * [`BvhError::Empty`] — `nodes` is empty;
    /// * [`BvhError::PrimIdLength`] — `prim_ids.len() != tris.len()`;
    /// * [`BvhError::Scratch`] — `scratch` is shorter than
    ///   [`Self::validation_scratch_len`]`(nodes.len())`;
    /// * [`BvhError::ChildOutOfRange`], [`BvhError::LeafOutOfRange`] — an index points
    ///   outside its array;
    /// * [`BvhError::Cycle`] — the nodes do not form a tree;
    /// * [`BvhError::NanBounds`] — a reachable box has a NaN bound.
    pub fn new(
        nodes: &'a [BvhNode],
        tris: &'a [Triangle],
        prim_ids: &'a [u32],
        scratch: &mut [StackEntry],
    ) -> Result<Self, BvhError> {
        if nodes.is_empty() {
            return Err(BvhError::Empty);
        }
        if prim_ids.len() != tris.len() {
            return Err(BvhError::PrimIdLength {
                triangles: tris.len(),
                prim_ids: prim_ids.len(),
            });
        }
        let needed = Self::validation_scratch_len(nodes.len());
        if scratch.len() < needed {
            return Err(BvhError::Scratch(CapacityError {
                needed,
                available: scratch.len(),
            }));
        }
        let n = nodes.len() as u64;
        let mut visits = 0u64;
        let mut sp = 0usize;
        let mut cur = 0u32;
        let mut depth = 0u32;
        let mut max_depth = 0u32;
        let mut scale = 0.0f32;
        loop {
            visits += 1;
            if visits > n {
                return Err(BvhError::Cycle);
            }
            max_depth = max_depth.max(depth);
            let node = &nodes[cur as usize];
            if node.min.iter().chain(node.max.iter()).any(|b| b.is_nan()) {
                return Err(BvhError::NanBounds { node: cur });
            }
            scale = scale.max(box_scale(node.min, node.max));
            if node.prim_count != 0 {
                if node.first_index as u64 + node.prim_count as u64 > tris.len() as u64 {
                    return Err(BvhError::LeafOutOfRange {
                        node: cur,
                        first: node.first_index,
                        count: node.prim_count,
                    });
                }
                if sp == 0 {
                    break;
                }
                sp -= 1;
                cur = scratch[sp].node;
                depth = scratch[sp].t.to_bits();
                continue;
            }
            if node.first_index as u64 + 1 >= n {
                return Err(BvhError::ChildOutOfRange {
                    node: cur,
                    first_child: node.first_index,
                });
            }
            let Some(slot) = scratch.get_mut(sp) else {
                // The scratch holds (n+1)/2 levels; a tree cannot be deeper.
                return Err(BvhError::Cycle);
            };
            *slot = StackEntry {
                node: node.first_index + 1,
                t: f32::from_bits(depth + 1),
            };
            sp += 1;
            cur = node.first_index;
            depth += 1;
        }
        Ok(Self {
            nodes,
            tris,
            prim_ids,
            max_depth,
            scale,
        })
    }

    /// The largest box coordinate magnitude (sets the traversal's `t` slack).
    #[inline]
    pub fn coordinate_scale(&self) -> f32 {
        self.scale
    }

    /// Depth of the deepest leaf (the root is depth 0).
    #[inline]
    pub fn max_depth(&self) -> u32 {
        self.max_depth
    }

    /// Stack entries each traversal call needs (`max_depth + 1`). A stack shorter than this
    /// makes the traversal calls return misses without tracing.
    #[inline]
    pub fn stack_len(&self) -> usize {
        self.max_depth as usize + 1
    }

    /// The node array.
    #[inline]
    pub fn nodes(&self) -> &'a [BvhNode] {
        self.nodes
    }

    /// The triangles in leaf order.
    #[inline]
    pub fn triangles(&self) -> &'a [Triangle] {
        self.tris
    }

    /// The caller's primitive id of each triangle slot.
    #[inline]
    pub fn prim_ids(&self) -> &'a [u32] {
        self.prim_ids
    }

    /// Closest hit of one ray, or [`Hit::NONE`]. Invalid rays (see [`Ray::is_valid`]) miss.
    #[inline]
    pub fn intersect1(&self, ray: &Ray, stack: &mut [StackEntry]) -> Hit {
        if stack.len() < self.stack_len() || !ray.is_valid() {
            return Hit::NONE;
        }
        let r = single::TravRay::new(ray, self.scale);
        let found = if r.needs_scrub {
            single::traverse::<true, false>(self, &r, 0, ray.tmax, stack)
        } else {
            single::traverse::<false, false>(self, &r, 0, ray.tmax, stack)
        };
        let hit = self.finish(found);
        invariant!(
            !hit.is_hit() || (hit.t >= ray.tmin && hit.t <= ray.tmax),
            "BVH hit outside the ray's interval"
        );
        hit
    }

    /// True when anything lies on the ray within `(tmin, tmax)`; for shadow rays. Invalid
    /// rays are never occluded.
    #[inline]
    pub fn occluded1(&self, ray: &Ray, stack: &mut [StackEntry]) -> bool {
        if stack.len() < self.stack_len() || !ray.is_valid() {
            return false;
        }
        let r = single::TravRay::new(ray, self.scale);
        let found = if r.needs_scrub {
            single::traverse::<true, true>(self, &r, 0, ray.tmax, stack)
        } else {
            single::traverse::<false, true>(self, &r, 0, ray.tmax, stack)
        };
        found.slot != crate::geometry::INVALID_INDEX
    }

    /// Closest hits of the active lanes of a packet; inactive or invalid lanes get
    /// [`Hit::NONE`]. Each lane equals [`Self::intersect1`] on that ray.
    ///
    /// `stack` needs [`Self::stack_len`] packet entries and `single_stack` as many single-ray
    /// entries (used once few lanes remain); shorter stacks give all misses.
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
        packet::intersect8(self, rays, stack, single_stack)
    }

    /// Occlusion of the active lanes of a packet: bit `i` is set when lane `i` is occluded.
    /// Each lane equals [`Self::occluded1`]. Stacks as for [`Self::intersect8`]; shorter stacks
    /// give 0.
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
        packet::occluded8(self, rays, stack, single_stack)
    }

    #[inline(always)]
    fn finish(&self, f: single::Found) -> Hit {
        match self.prim_ids.get(f.slot as usize) {
            Some(&prim) => Hit {
                t: f.t,
                u: f.u,
                v: f.v,
                prim,
            },
            None => Hit::NONE,
        }
    }
}
