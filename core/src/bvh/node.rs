//! Pod layouts shared with the host: the BVH node (byte-compatible with obvhs's `Bvh2Node`)
//! and the two traversal stack entries.

use crate::geometry::Aabb;

/// One BVH node, 48 bytes, align 16. Byte layout (little endian):
///
/// | bytes | field |
/// |---|---|
/// | 0..12 | `min` (x, y, z) |
/// | 12..16 | padding (obvhs's `Vec3A` w lane) |
/// | 16..28 | `max` |
/// | 28..32 | padding |
/// | 32..36 | `prim_count` — 0 for an inner node |
/// | 36..40 | `first_index` — first child (inner) or first triangle slot (leaf) |
/// | 40..48 | two spare `u32`s (obvhs's `meta1`, `meta2`) |
///
/// # Examples
/// ```
/// use bdpm_core::bvh::BvhNode;
/// use bdpm_core::geometry::Aabb;
/// let n = BvhNode::inner(Aabb { min: [0.0; 3], max: [1.0; 3] }, 1);
/// assert!(!n.is_leaf());
/// assert_eq!(core::mem::size_of::<BvhNode>(), 48);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C, align(16))]
pub struct BvhNode {
    /// Box lower corner.
    pub min: [f32; 3],
    /// Padding (keeps the obvhs layout).
    pub pad0: u32,
    /// Box upper corner.
    pub max: [f32; 3],
    /// Padding.
    pub pad1: u32,
    /// Triangles in this leaf; 0 marks an inner node.
    pub prim_count: u32,
    /// First child (inner node) or first triangle slot (leaf).
    pub first_index: u32,
    /// Spare.
    pub meta1: u32,
    /// Spare.
    pub meta2: u32,
}

const _: () = assert!(core::mem::size_of::<BvhNode>() == 48);
const _: () = assert!(core::mem::align_of::<BvhNode>() == 16);

impl BvhNode {
    /// An inner node whose children are `first_child` and `first_child + 1`.
    #[inline]
    pub fn inner(bounds: Aabb, first_child: u32) -> Self {
        Self {
            min: bounds.min,
            max: bounds.max,
            first_index: first_child,
            ..Self::default()
        }
    }

    /// A leaf over triangle slots `first .. first + count` (`count > 0`).
    #[inline]
    pub fn leaf(bounds: Aabb, first: u32, count: u32) -> Self {
        Self {
            min: bounds.min,
            max: bounds.max,
            prim_count: count,
            first_index: first,
            ..Self::default()
        }
    }

    /// True for a leaf.
    #[inline]
    pub fn is_leaf(&self) -> bool {
        self.prim_count != 0
    }

    /// Its box.
    #[inline]
    pub fn bounds(&self) -> Aabb {
        Aabb {
            min: self.min,
            max: self.max,
        }
    }
}

/// A single-ray traversal stack entry: a node and the ray's entry distance into it.
///
/// # Examples
/// ```
/// let stack = vec![bdpm_core::bvh::StackEntry::default(); 64];
/// assert_eq!(stack.len(), 64);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct StackEntry {
    /// Node index.
    pub node: u32,
    /// Entry distance.
    pub t: f32,
}

/// A packet traversal stack entry: a node and the eight lanes' entry distances (`+∞` for
/// lanes that missed its box).
///
/// # Examples
/// ```
/// let stack = vec![bdpm_core::bvh::PacketStackEntry::default(); 64];
/// assert_eq!(stack.len(), 64);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct PacketStackEntry {
    /// Entry distance per lane.
    pub t: [f32; 8],
    /// Node index.
    pub node: u32,
}
