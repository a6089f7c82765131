//! Error types of the core. Every fallible constructor returns one of these; per-ray results
//! never do (a miss is a value, see [`crate::geometry::Hit::NONE`]).

use core::fmt;

/// A caller-lent buffer is shorter than the call needs.
///
/// # Examples
/// ```
/// use bdpm_core::CapacityError;
/// use bdpm_core::photon::{HashGrid, Photon, PhotonKind};
/// let photons = [Photon::new([0.0; 3], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0; 3], [0.0; 3], PhotonKind::Diffuse); 3];
/// let req = HashGrid::requirements(photons.len());
/// let (mut cells, mut blocks) = (vec![0; req.table_len], vec![]);
/// let grid = bdpm_core::photon::GridBuffers { cell_end: &mut cells, blocks: &mut blocks };
/// let err = HashGrid::build(&photons, 0.1, grid).unwrap_err();
/// let short = CapacityError { needed: 1, available: 0 }; // one 4-photon block
/// assert_eq!(err, bdpm_core::photon::GridError::Capacity(short));
/// assert_eq!(short.to_string(), "buffer too small: 1 elements needed, 0 available");
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CapacityError {
    /// Elements the call needs.
    pub needed: usize,
    /// Elements the caller lent.
    pub available: usize,
}

impl fmt::Display for CapacityError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "buffer too small: {} elements needed, {} available",
            self.needed, self.available
        )
    }
}

impl core::error::Error for CapacityError {}

/// Why [`crate::bvh::BvhView::new`] rejected a node array.
///
/// # Examples
/// ```
/// use bdpm_core::BvhError;
/// use bdpm_core::bvh::{BvhView, StackEntry};
/// let mut scratch = [StackEntry::default(); 4];
/// assert_eq!(BvhView::new(&[], &[], &[], &mut scratch).unwrap_err(), BvhError::Empty);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum BvhError {
    /// The node array is empty.
    Empty,
    /// An inner node's children `first_index`, `first_index + 1` lie outside the node array.
    ChildOutOfRange {
        /// The inner node.
        node: u32,
        /// Its `first_index`.
        first_child: u32,
    },
    /// A leaf's primitive range lies outside the triangle array.
    LeafOutOfRange {
        /// The leaf node.
        node: u32,
        /// Its `first_index`.
        first: u32,
        /// Its `prim_count`.
        count: u32,
    },
    /// The triangle array and the primitive-id array differ in length.
    PrimIdLength {
        /// Triangles.
        triangles: usize,
        /// Primitive ids.
        prim_ids: usize,
    },
    /// The walk from the root visited more nodes than the array holds: a cycle (or shared
    /// subtrees), which a tree cannot have.
    Cycle,
    /// A reachable node's box has a NaN bound (NaN would make the slab test's outcome depend
    /// on operand order, so scalar and packet traversal could disagree).
    NanBounds {
        /// The node.
        node: u32,
    },
    /// The validation scratch is too short for the tree's depth.
    Scratch(CapacityError),
    /// A used lane of an 8-wide triangle pack holds an exactly degenerate (zero-area)
    /// triangle. Such a triangle is never hit; the 8-wide view takes packs without them so its
    /// triangle test need not check every time (the host's collapse leaves them out).
    DegeneratePackLane {
        /// The pack.
        pack: u32,
        /// The lane.
        lane: u32,
    },
}

impl fmt::Display for BvhError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            BvhError::Empty => write!(f, "the BVH node array is empty"),
            BvhError::ChildOutOfRange { node, first_child } => write!(
                f,
                "inner node {node} points to children {first_child} and {} outside the node array",
                first_child as u64 + 1
            ),
            BvhError::LeafOutOfRange { node, first, count } => write!(
                f,
                "leaf node {node} covers primitives {first}..{} outside the triangle array",
                first as u64 + count as u64
            ),
            BvhError::PrimIdLength {
                triangles,
                prim_ids,
            } => write!(
                f,
                "{triangles} triangles but {prim_ids} primitive ids (they must be equal)"
            ),
            BvhError::Cycle => write!(f, "the BVH nodes form a cycle or share a subtree"),
            BvhError::NanBounds { node } => write!(f, "node {node} has a NaN box bound"),
            BvhError::Scratch(e) => write!(f, "BVH validation scratch: {e}"),
            BvhError::DegeneratePackLane { pack, lane } => write!(
                f,
                "triangle pack {pack} lane {lane} holds a degenerate (zero-area) triangle"
            ),
        }
    }
}

impl core::error::Error for BvhError {}
