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
use bdpm_core::bvh::{BvhNode, BvhView, StackEntry};
use bdpm_core::geometry::Triangle;
use obvhs::BvhBuildParams;
use obvhs::bvh2::node::Bvh2Node;

const _: () = assert!(std::mem::size_of::<Bvh2Node>() == std::mem::size_of::<BvhNode>());
const _: () = assert!(std::mem::align_of::<Bvh2Node>() == std::mem::align_of::<BvhNode>());

/// obvhs's build-quality presets, fastest build to fastest traversal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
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
#[derive(Debug)]
pub enum AccelError {
    /// No triangles.
    NoTriangles,
    /// The core rejected obvhs's output (a bug in the hand-over, never expected).
    Invalid(BvhError),
}

impl std::fmt::Display for AccelError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AccelError::NoTriangles => write!(f, "cannot build a BVH over zero triangles"),
            AccelError::Invalid(e) => write!(f, "BVH rejected by the core: {e}"),
        }
    }
}

impl std::error::Error for AccelError {}

impl Bvh {
    /// Builds with obvhs's `build_bvh2_from_tris` and the given preset.
    ///
    /// # Errors
    /// [`AccelError::NoTriangles`] for an empty mesh; [`AccelError::Invalid`] if the core's
    /// validation rejects the result.
    pub fn build(tris: &[Triangle], quality: BuildQuality) -> Result<Self, AccelError> {
        if tris.is_empty() {
            return Err(AccelError::NoTriangles);
        }
        let start = Instant::now();
        let otris = to_obvhs_triangles(tris);
        let mut core_time = Duration::default();
        let bvh2 = obvhs::bvh2::builder::build_bvh2_from_tris(&otris, quality.params(), &mut core_time);
        let nodes: Vec<BvhNode> = bytemuck::allocation::cast_vec(bvh2.nodes);
        let prim_ids = bvh2.primitive_indices;
        let triangles: Vec<Triangle> = prim_ids.iter().map(|&i| tris[i as usize]).collect();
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
        let mut scratch = vec![StackEntry::default(); BvhView::validation_scratch_len(self.nodes.len())];
        BvhView::new(&self.nodes, &self.triangles, &self.prim_ids, &mut scratch)
    }
}
