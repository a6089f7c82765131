//! An engine that owns its triangles and its BVH nodes: it builds a binary BVH itself (a
//! median split, in the engine's own code), hands the flat node array to
//! [`BvhView::new`] — which validates it once — and traces its own rays and 8-ray packets:
//! closest hits, shadow rays, packets, and the rejection of a malformed node array.
//!
//! Run: `cargo run --release -p bdpm-core --example own_bvh`; `cargo test -p bdpm-core
//! --examples` runs the checks.

use bdpm_core::BvhError;
use bdpm_core::bvh::{BvhNode, BvhView, PacketStackEntry, StackEntry};
use bdpm_core::geometry::{Aabb, Ray, RayPacket8, Triangle};

/// A grid of `n × n` unit quads (2 triangles each) in the plane z = 0.
fn engine_mesh(n: u32) -> Vec<Triangle> {
    let mut t = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let (x, y) = (i as f32, j as f32);
            t.push(Triangle {
                v0: [x, y, 0.0],
                v1: [x + 1.0, y, 0.0],
                v2: [x + 1.0, y + 1.0, 0.0],
            });
            t.push(Triangle {
                v0: [x, y, 0.0],
                v1: [x + 1.0, y + 1.0, 0.0],
                v2: [x, y + 1.0, 0.0],
            });
        }
    }
    t
}

/// The engine's own builder: recursive median split on the longest axis, leaves of ≤ 4
/// triangles, children stored next to each other (`first_child`, `first_child + 1`), the
/// triangles reordered into leaf order with their original ids in `prim_ids`.
fn build(tris: &[Triangle]) -> (Vec<BvhNode>, Vec<Triangle>, Vec<u32>) {
    fn bounds(tris: &[Triangle], ids: &[u32]) -> Aabb {
        ids.iter().fold(Aabb::EMPTY, |b, &i| {
            let t = &tris[i as usize];
            b.grow(t.v0).grow(t.v1).grow(t.v2)
        })
    }
    fn node(tris: &[Triangle], ids: &mut [u32], first: u32, nodes: &mut Vec<BvhNode>, me: usize) {
        let b = bounds(tris, ids);
        if ids.len() <= 4 {
            nodes[me] = BvhNode::leaf(b, first, ids.len() as u32);
            return;
        }
        let ext = [
            b.max[0] - b.min[0],
            b.max[1] - b.min[1],
            b.max[2] - b.min[2],
        ];
        let axis = (0..3)
            .max_by(|&a, &c| ext[a].total_cmp(&ext[c]))
            .unwrap_or(0);
        let key = |i: &u32| {
            let t = &tris[*i as usize];
            t.v0[axis] + t.v1[axis] + t.v2[axis]
        };
        ids.sort_by(|a, c| key(a).total_cmp(&key(c)));
        let mid = ids.len() / 2;
        let left = nodes.len();
        nodes.push(BvhNode::leaf(Aabb::EMPTY, 0, 0));
        nodes.push(BvhNode::leaf(Aabb::EMPTY, 0, 0));
        nodes[me] = BvhNode::inner(b, left as u32);
        let (l, r) = ids.split_at_mut(mid);
        node(tris, l, first, nodes, left);
        node(tris, r, first + mid as u32, nodes, left + 1);
    }
    let mut ids: Vec<u32> = (0..tris.len() as u32).collect();
    let mut nodes = vec![BvhNode::leaf(Aabb::EMPTY, 0, 0)];
    node(tris, &mut ids, 0, &mut nodes, 0);
    let ordered = ids.iter().map(|&i| tris[i as usize]).collect();
    (nodes, ordered, ids)
}

fn run() {
    let tris = engine_mesh(16);
    let (nodes, ordered, prim_ids) = build(&tris);
    let mut scratch = vec![StackEntry::default(); BvhView::validation_scratch_len(nodes.len())];
    let bvh =
        BvhView::new(&nodes, &ordered, &prim_ids, &mut scratch).expect("the engine's BVH is valid");
    let mut stack = vec![StackEntry::default(); bvh.stack_len()];

    // A closest hit reports the engine's own triangle id.
    let ray = Ray::new([3.25, 7.75, 5.0], [0.0, 0.0, -1.0]);
    let hit = bvh.intersect1(&ray, &mut stack);
    let expected = (7 * 16 + 3) * 2 + 1; // quad (3, 7), upper-left triangle
    assert_eq!((hit.prim, hit.t), (expected, 5.0));
    // A shadow ray that stops short of the plane is not occluded; one that crosses it is.
    assert!(!bvh.occluded1(
        &Ray::segment([3.5, 3.5, 5.0], [0.0, 0.0, -1.0], 0.0, 4.9),
        &mut stack
    ));
    assert!(bvh.occluded1(
        &Ray::segment([3.5, 3.5, 5.0], [0.0, 0.0, -1.0], 0.0, 5.1),
        &mut stack
    ));
    // A packet of 8 rays: every lane equals the single-ray result.
    let rays: [Ray; 8] =
        core::array::from_fn(|i| Ray::new([0.5 + 1.9 * i as f32, 2.5, 1.0], [0.0, 0.1, -1.0]));
    let packet = RayPacket8::from_rays(&rays);
    let mut pstack = vec![PacketStackEntry::default(); bvh.stack_len()];
    let hits = bvh.intersect8(&packet, &mut pstack, &mut stack);
    for (i, r) in rays.iter().enumerate() {
        assert_eq!(hits.hit(i), bvh.intersect1(r, &mut stack));
    }
    // A malformed array (a child index past the end) is rejected once, with the reason.
    let mut broken = nodes.clone();
    broken[0] = BvhNode::inner(broken[0].bounds(), nodes.len() as u32 + 5);
    match BvhView::new(&broken, &ordered, &prim_ids, &mut scratch) {
        Err(BvhError::ChildOutOfRange { .. }) => {}
        other => panic!("expected ChildOutOfRange, got {other:?}"),
    }
    println!(
        "own BVH: {} triangles, {} nodes, depth {}; hit triangle {} at t = {}; packet lanes equal single rays",
        tris.len(),
        nodes.len(),
        bvh.max_depth(),
        hit.prim,
        hit.t
    );
}

fn main() {
    run();
}

#[cfg(test)]
mod tests {
    #[test]
    fn engine_bvh_traces() {
        super::run();
    }
}
