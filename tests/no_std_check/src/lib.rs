//! Link check: `bdpm-core` used from a `#![no_std]` crate with its own panic handler, no
//! `std`, no `alloc`. `cargo build -p bdpm-no-std-check` builds it as an rlib; the
//! integration test `no_std_link::staticlib_builds_and_links` also builds it as a staticlib
//! (`cargo rustc --crate-type staticlib -- -C panic=abort`) and links it into a C program.
#![no_std]

use bdpm_core::bvh::{BvhNode, BvhView, PacketStackEntry, StackEntry};
use bdpm_core::geometry::{Aabb, Ray, RayPacket8, Triangle};

#[panic_handler]
fn panic(_info: &core::panic::PanicInfo<'_>) -> ! {
    loop {}
}

/// Builds a two-leaf BVH over stack arrays, traces one ray with `intersect1` and a packet
/// with `intersect8`, and returns `prim(ray) + 16 · popcount(lanes that hit)`; `u32::MAX` if
/// the view is rejected. Expected: 7 + 16·8 = 135.
#[unsafe(no_mangle)]
pub extern "C" fn bdpm_no_std_check() -> u32 {
    let tris = [
        Triangle {
            v0: [-1.0, -1.0, 0.0],
            v1: [1.0, -1.0, 0.0],
            v2: [0.0, 1.0, 0.0],
        },
        Triangle {
            v0: [-1.0, -1.0, 2.0],
            v1: [1.0, -1.0, 2.0],
            v2: [0.0, 1.0, 2.0],
        },
    ];
    let b0 = tris[0].bounds();
    let b1 = tris[1].bounds();
    let root = Aabb {
        min: b0.min,
        max: b1.max,
    };
    let nodes = [
        BvhNode::inner(root, 1),
        BvhNode::leaf(b0, 0, 1),
        BvhNode::leaf(b1, 1, 1),
    ];
    let ids = [7u32, 9];
    let mut scratch = [StackEntry::default(); BvhView::validation_scratch_len(3)];
    let Ok(view) = BvhView::new(&nodes, &tris, &ids, &mut scratch) else {
        return u32::MAX;
    };
    let mut stack = [StackEntry::default(); 8];
    let mut pstack = [PacketStackEntry::default(); 8];
    let hit = view.intersect1(&Ray::new([0.0, 0.0, -1.0], [0.0, 0.0, 1.0]), &mut stack);
    let mut rays = [Ray::new([0.0, 0.0, -1.0], [0.0, 0.0, 1.0]); 8];
    for (i, r) in rays.iter_mut().enumerate() {
        r.origin[0] = (i as f32 - 3.5) * 0.05;
    }
    let hits = view.intersect8(&RayPacket8::from_rays(&rays), &mut pstack, &mut stack);
    let lanes = hits.prim.iter().filter(|&&p| p == 7).count() as u32;
    hit.prim.wrapping_add(16 * lanes)
}
