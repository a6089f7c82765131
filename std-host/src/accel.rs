//! BVH construction with `obvhs`, handed to the core without copying the nodes.
//!
//! obvhs's `Bvh2Node` and [`bdpm_core::bvh::BvhNode`] share one 48-byte layout; the size and
//! alignment are asserted at compile time below, so turning on obvhs's `small_bvh2_node`
//! feature stops the build instead of corrupting memory. The node vector is reinterpreted in
//! place (`bytemuck::allocation::cast_vec`). Triangles are copied into leaf order, so leaves
//! index them directly, and `prim_ids` maps each slot back to the caller's triangle index
//! (with spatial splits a triangle can occupy several slots).

use std::time::{Duration, Instant};

use bdpm_core::BvhError;
use bdpm_core::bvh::{BvhNode, BvhView, StackEntry, TrianglePack8, WideBvhView, WideNode};
use bdpm_core::geometry::Triangle;
use obvhs::BvhBuildParams;
use obvhs::bvh2::node::Bvh2Node;

const _: () = assert!(std::mem::size_of::<Bvh2Node>() == std::mem::size_of::<BvhNode>());
const _: () = assert!(std::mem::align_of::<Bvh2Node>() == std::mem::align_of::<BvhNode>());

/// obvhs's build-quality presets, fastest build to fastest traversal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
pub enum BuildQuality {
    /// `BvhBuildParams::fastest_build`: one primitive per leaf, no reinsertion.
    Fastest,
    /// `very_fast_build`.
    VeryFast,
    /// `fast_build`.
    Fast,
    /// `medium_build`: about Embree's build time, faster traversal (the default).
    #[default]
    Medium,
    /// `slow_build`: spatial pre-splits, wider PLOC search.
    Slow,
    /// `very_slow_build`.
    VerySlow,
}

impl BuildQuality {
    /// The obvhs parameters of this preset.
    pub fn params(self) -> BvhBuildParams {
        match self {
            BuildQuality::Fastest => BvhBuildParams::fastest_build(),
            BuildQuality::VeryFast => BvhBuildParams::very_fast_build(),
            BuildQuality::Fast => BvhBuildParams::fast_build(),
            BuildQuality::Medium => BvhBuildParams::medium_build(),
            BuildQuality::Slow => BvhBuildParams::slow_build(),
            BuildQuality::VerySlow => BvhBuildParams::very_slow_build(),
        }
    }
}

/// Converts core triangles to obvhs's.
pub fn to_obvhs_triangles(tris: &[Triangle]) -> Vec<obvhs::triangle::Triangle> {
    tris.iter()
        .map(|t| obvhs::triangle::Triangle {
            v0: t.v0.into(),
            v1: t.v1.into(),
            v2: t.v2.into(),
        })
        .collect()
}

/// An owned BVH: nodes, triangles in leaf order and their original ids.
#[derive(Clone, Debug)]
pub struct Bvh {
    /// Nodes (obvhs's layout; node 0 is the root).
    pub nodes: Vec<BvhNode>,
    /// Triangles in leaf order.
    pub triangles: Vec<Triangle>,
    /// Original triangle index of each leaf-order slot.
    pub prim_ids: Vec<u32>,
    /// Depth validated by the core.
    pub max_depth: u32,
    /// Wall time of the obvhs build (including AABB set-up and the reorder).
    pub build_time: Duration,
}

/// Why a BVH could not be built.
#[derive(Debug, thiserror::Error)]
pub enum AccelError {
    /// No triangles.
    #[error("cannot build a BVH: no triangle with finite coordinates")]
    NoTriangles,
    /// The core rejected obvhs's output (a bug in the hand-over, never expected).
    #[error("BVH rejected by the core: {0}")]
    Invalid(#[source] BvhError),
}

impl Bvh {
    /// Builds with obvhs's `build_bvh2_from_tris` and the given preset. Triangles with a
    /// non-finite coordinate are left out (they cannot be hit); hits report original indices.
    ///
    /// # Errors
    /// [`AccelError::NoTriangles`] when no triangle has finite coordinates;
    /// [`AccelError::Invalid`] if the core's validation rejects the result.
    pub fn build(tris: &[Triangle], quality: BuildQuality) -> Result<Self, AccelError> {
        let start = Instant::now();
        // Triangles with a NaN/∞ coordinate can never be hit, and obvhs's builder indexes out
        // of bounds on them: leave them out, keeping the original indices in `prim_ids`.
        let finite: Vec<u32> = (0..tris.len() as u32)
            .filter(|&i| {
                let t = &tris[i as usize];
                t.v0.iter().chain(&t.v1).chain(&t.v2).all(|c| c.is_finite())
            })
            .collect();
        if finite.is_empty() {
            return Err(AccelError::NoTriangles);
        }
        let kept: Vec<Triangle> = finite.iter().map(|&i| tris[i as usize]).collect();
        let otris = to_obvhs_triangles(&kept);
        let mut core_time = Duration::default();
        let bvh2 =
            obvhs::bvh2::builder::build_bvh2_from_tris(&otris, quality.params(), &mut core_time);
        let nodes: Vec<BvhNode> = bytemuck::allocation::cast_vec(bvh2.nodes);
        let triangles: Vec<Triangle> = bvh2
            .primitive_indices
            .iter()
            .map(|&i| kept[i as usize])
            .collect();
        let prim_ids: Vec<u32> = bvh2
            .primitive_indices
            .iter()
            .map(|&i| finite[i as usize])
            .collect();
        let build_time = start.elapsed();
        let mut bvh = Bvh {
            nodes,
            triangles,
            prim_ids,
            max_depth: 0,
            build_time,
        };
        bvh.max_depth = bvh.view().map_err(AccelError::Invalid)?.max_depth();
        Ok(bvh)
    }

    /// Validates and returns the core view.
    ///
    /// # Errors
    /// Whatever [`BvhView::new`] rejects.
    pub fn view(&self) -> Result<BvhView<'_>, BvhError> {
        let mut scratch =
            vec![StackEntry::default(); BvhView::validation_scratch_len(self.nodes.len())];
        BvhView::new(&self.nodes, &self.triangles, &self.prim_ids, &mut scratch)
    }
}

/// The 8-wide BVH collapsed from a binary one (see `bdpm_core::bvh::WideBvhView`).
#[derive(Clone, Debug)]
pub struct WideBvh {
    /// Wide nodes; node 0 is the root.
    pub nodes: Vec<WideNode>,
    /// Triangle packs; each lane holds the caller's original triangle index.
    pub packs: Vec<TrianglePack8>,
    /// Validated depth.
    pub max_depth: u32,
    /// Wall time of the collapse (the binary build not included).
    pub collapse_time: Duration,
}

/// Subtrees with at most this many triangles become one leaf (one pack).
const WIDE_LEAF_MAX: u32 = 8;

struct Collapser<'a> {
    bvh: &'a Bvh,
    counts: Vec<u32>,
    nodes: Vec<WideNode>,
    packs: Vec<TrianglePack8>,
}

fn half_area(n: &BvhNode) -> f32 {
    let e = [0, 1, 2].map(|a| (n.max[a] - n.min[a]).max(0.0));
    e[0] * e[1] + e[1] * e[2] + e[2] * e[0]
}

impl Collapser<'_> {
    fn count(&mut self, i: usize) -> u32 {
        let n = self.bvh.nodes[i];
        let c = if n.prim_count != 0 {
            n.prim_count
        } else {
            let l = n.first_index as usize;
            self.count(l) + self.count(l + 1)
        };
        self.counts[i] = c;
        c
    }

    fn slots(&self, i: usize, out: &mut Vec<u32>) {
        let n = self.bvh.nodes[i];
        if n.prim_count != 0 {
            out.extend(n.first_index..n.first_index + n.prim_count);
        } else {
            self.slots(n.first_index as usize, out);
            self.slots(n.first_index as usize + 1, out);
        }
    }

    fn leaf(&mut self, i: usize) -> (u32, u16) {
        let mut slots = Vec::new();
        self.slots(i, &mut slots);
        // Exactly degenerate triangles are never hit, and the core's 8-wide view refuses them
        // (so its triangle test need not check): leave them out. A leaf of only degenerate
        // triangles keeps one empty pack (a pack count of 0 would mean an inner child).
        slots.retain(|&s| !self.bvh.triangles[s as usize].is_degenerate());
        if slots.is_empty() {
            self.packs.push(TrianglePack8::EMPTY);
            return (self.packs.len() as u32 - 1, 1);
        }
        let first = self.packs.len() as u32;
        for chunk in slots.chunks(8) {
            let mut p = TrianglePack8::EMPTY;
            for (lane, &s) in chunk.iter().enumerate() {
                let t = self.bvh.triangles[s as usize];
                for a in 0..3 {
                    p.v0[a][lane] = t.v0[a];
                    p.v1[a][lane] = t.v1[a];
                    p.v2[a][lane] = t.v2[a];
                }
                p.prim[lane] = self.bvh.prim_ids[s as usize];
            }
            self.packs.push(p);
        }
        (first, (self.packs.len() as u32 - first) as u16)
    }

    /// Builds the wide node for binary node `i` (an inner node, or the root).
    fn build(&mut self, i: usize) -> u32 {
        let me = self.nodes.len();
        self.nodes.push(WideNode::EMPTY);
        let n = self.bvh.nodes[i];
        let mut kids: Vec<usize> = if n.prim_count != 0 || self.counts[i] <= WIDE_LEAF_MAX {
            vec![i]
        } else {
            vec![n.first_index as usize, n.first_index as usize + 1]
        };
        // Open the largest child that must stay inner until 8 slots are used.
        while kids.len() < 8 {
            let open = kids
                .iter()
                .enumerate()
                .filter(|&(_, &k)| {
                    self.bvh.nodes[k].prim_count == 0 && self.counts[k] > WIDE_LEAF_MAX
                })
                .max_by(|a, b| {
                    half_area(&self.bvh.nodes[*a.1]).total_cmp(&half_area(&self.bvh.nodes[*b.1]))
                })
                .map(|(j, _)| j);
            let Some(j) = open else { break };
            let k = kids.swap_remove(j);
            let f = self.bvh.nodes[k].first_index as usize;
            kids.push(f);
            kids.push(f + 1);
        }
        let mut node = WideNode::EMPTY;
        node.child_count = kids.len() as u32;
        for (slot, &k) in kids.iter().enumerate() {
            let b = self.bvh.nodes[k];
            for a in 0..3 {
                node.min[a][slot] = b.min[a];
                node.max[a][slot] = b.max[a];
            }
            if b.prim_count != 0 || self.counts[k] <= WIDE_LEAF_MAX {
                let (first, count) = self.leaf(k);
                node.child[slot] = first;
                node.pack_count[slot] = count;
            } else {
                node.child[slot] = self.build(k);
            }
        }
        self.nodes[me] = node;
        me as u32
    }
}

impl WideBvh {
    /// Collapses `bvh` into 8-wide nodes: each wide node takes a binary node's children and
    /// repeatedly opens the child with the largest surface area until it has 8; subtrees of
    /// at most 8 triangles become one leaf pack.
    ///
    /// # Errors
    /// [`AccelError::Invalid`] if the core rejects the result (never expected).
    pub fn from_bvh2(bvh: &Bvh) -> Result<Self, AccelError> {
        let start = Instant::now();
        let mut c = Collapser {
            bvh,
            counts: vec![0; bvh.nodes.len()],
            nodes: Vec::new(),
            packs: Vec::new(),
        };
        c.count(0);
        c.build(0);
        let mut w = WideBvh {
            nodes: c.nodes,
            packs: c.packs,
            max_depth: 0,
            collapse_time: start.elapsed(),
        };
        w.max_depth = w.view().map_err(AccelError::Invalid)?.max_depth();
        Ok(w)
    }

    /// Validates and returns the core view.
    ///
    /// # Errors
    /// Whatever [`WideBvhView::new`] rejects.
    pub fn view(&self) -> Result<WideBvhView<'_>, BvhError> {
        let mut scratch =
            vec![StackEntry::default(); WideBvhView::validation_scratch_len(self.nodes.len())];
        WideBvhView::new(&self.nodes, &self.packs, &mut scratch)
    }
}
