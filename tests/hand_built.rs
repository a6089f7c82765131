//! Node arrays built by hand with `BvhNode::inner` / `BvhNode::leaf`: traversal equals brute
//! force (tolerance: none, see `support::check_hit`), `max_depth` and
//! `stack_len` are exact, and the advertised validation scratch suffices for the deepest tree.

use bdpm_core::bvh::{BvhNode, BvhView, StackEntry};
use bdpm_core::geometry::{Aabb, Ray, Triangle};
use bdpm_core::{BvhError, CapacityError};
use bdpm_host::mesh;

use crate::rays_gen::*;
use crate::support::*;

fn union(a: Aabb, b: Aabb) -> Aabb {
    a.grow(b.min).grow(b.max)
}

fn bounds_of(tris: &[Triangle]) -> Aabb {
    tris.iter().fold(Aabb::EMPTY, |b, t| union(b, t.bounds()))
}

/// A balanced tree over `tris[lo..hi]` (leaves of up to `leaf` triangles), tight boxes.
/// Children are allocated as pairs; the subtree root is written to `nodes[at]`.
fn balanced(
    tris: &[Triangle],
    lo: usize,
    hi: usize,
    leaf: usize,
    nodes: &mut Vec<BvhNode>,
    at: usize,
) {
    let b = bounds_of(&tris[lo..hi]);
    if hi - lo <= leaf {
        nodes[at] = BvhNode::leaf(b, lo as u32, (hi - lo) as u32);
        return;
    }
    let first = nodes.len();
    nodes.push(BvhNode::default());
    nodes.push(BvhNode::default());
    nodes[at] = BvhNode::inner(b, first as u32);
    let mid = (lo + hi) / 2;
    balanced(tris, lo, mid, leaf, nodes, first);
    balanced(tris, mid, hi, leaf, nodes, first + 1);
}

fn build_balanced(tris: &[Triangle], leaf: usize) -> Vec<BvhNode> {
    let mut nodes = vec![BvhNode::default()];
    balanced(tris, 0, tris.len(), leaf, &mut nodes, 0);
    nodes
}

/// Checks a view over `tris` (slot order) whose `prim_ids` map slot → index into `orig`.
fn check_view(view: &BvhView<'_>, orig: &[Triangle], rays: &[Ray], what: &str) -> usize {
    let mut st = stack_for(view);
    let mut ps = packet_stack_for(view);
    let mut hits = 0;
    for (i, ray) in rays.iter().enumerate() {
        let want = brute_closest(orig, ray);
        hits += usize::from(want.is_some());
        let ctx = || format!("{what} ray #{i}");
        check_hit(orig, want, view.intersect1(ray, &mut st), ray, &ctx);
        check_occluded(want.is_some(), view.occluded1(ray, &mut st), ray, &ctx);
    }
    for (pi, p) in bdpm_host::rays::packets(rays).iter().enumerate() {
        let h = view.intersect8(p, &mut ps, &mut st);
        let o = view.occluded8(p, &mut ps, &mut st);
        for i in 0..8 {
            if p.active & (1 << i) == 0 {
                continue;
            }
            let ray = p.ray(i);
            let want = brute_closest(orig, &ray);
            let ctx = || format!("{what} packet #{pi} lane {i}");
            check_hit(orig, want, h.hit(i), &ray, &ctx);
            check_occluded(want.is_some(), o & (1 << i) != 0, &ray, &ctx);
        }
    }
    hits
}

#[test]
fn balanced_cornell_by_hand() {
    let tris = bdpm_host::scene::builtin::cornell_box_classic();
    // Slot order reversed, prim_ids map back (so a slot/prim mix-up cannot pass).
    let slots: Vec<Triangle> = tris.iter().rev().copied().collect();
    let ids: Vec<u32> = (0..tris.len() as u32).rev().collect();
    for leaf in [1, 3] {
        let nodes = build_balanced(&slots, leaf);
        let mut scratch = vec![StackEntry::default(); BvhView::validation_scratch_len(nodes.len())];
        let view = BvhView::new(&nodes, &slots, &ids, &mut scratch).expect("valid");
        assert_eq!(view.max_depth(), if leaf == 1 { 5 } else { 4 });
        assert_eq!(view.stack_len(), view.max_depth() as usize + 1);
        assert_eq!(view.nodes().len(), nodes.len());
        assert_eq!(view.triangles(), &slots[..]);
        assert_eq!(view.prim_ids(), &ids[..]);
        let mut rays = incoherent(bounds_of(&tris), 1500, 800 + leaf as u64);
        rays.extend(axis_parallel(bounds_of(&tris), 300, 801));
        rays.extend(at_shared_features(
            &tris,
            expand(bounds_of(&tris), -0.2),
            600,
            802,
        ));
        let hits = check_view(
            &view,
            &tris,
            &rays,
            &format!("cornell balanced leaf={leaf}"),
        );
        assert!(hits * 2 > rays.len());
    }
}

/// A chain (every inner node has one leaf child and one inner child), `k` inner nodes deep,
/// over `k + 1` parallel triangles at z = 0..k: `max_depth == k`, and the exact advertised
/// validation scratch (`validation_scratch_len(2k + 1) = k + 1`) suffices, one less fails with
/// the exact numbers.
#[test]
fn chain_tree_depth_and_traversal() {
    for k in 0..24usize {
        let tris: Vec<Triangle> = (0..=k)
            .map(|z| Triangle {
                v0: [-1.0, -1.0, z as f32],
                v1: [1.0, -1.0, z as f32],
                v2: [0.0, 1.0, z as f32],
            })
            .collect();
        for leaf_left in [true, false] {
            let nodes = chain(&tris, leaf_left);
            assert_eq!(nodes.len(), 2 * k + 1);
            let need = BvhView::validation_scratch_len(nodes.len());
            assert_eq!(need, k + 1);
            let ids: Vec<u32> = (0..=k as u32).collect();
            let mut scratch = vec![StackEntry::default(); need];
            let view = BvhView::new(&nodes, &tris, &ids, &mut scratch).expect("chain is valid");
            assert_eq!(view.max_depth(), k as u32, "k = {k}");
            assert_eq!(view.stack_len(), k + 1);
            if need > 0 {
                let mut short = vec![StackEntry::default(); need - 1];
                let err = BvhView::new(&nodes, &tris, &ids, &mut short).expect_err("short scratch");
                assert_eq!(
                    err,
                    BvhError::Scratch(CapacityError {
                        needed: need,
                        available: need - 1
                    })
                );
            }
            // Rays along +z and −z through the stack (nearest is the first / the deepest leaf),
            // rays ending between layers, and oblique rays.
            let mut rays = vec![
                Ray::new([0.0, 0.0, -1.0], [0.0, 0.0, 1.0]),
                Ray::new([0.0, 0.0, k as f32 + 1.0], [0.0, 0.0, -1.0]),
                Ray::new([0.1, -0.2, 0.5], [0.0, 0.0, 1.0]),
                Ray::segment([0.0, 0.0, -1.0], [0.0, 0.0, 1.0], 0.0, 0.5),
                Ray::new([3.0, 0.0, -1.0], [0.0, 0.0, 1.0]),
            ];
            rays.extend(incoherent(bounds_of(&tris), 60, 810 + k as u64));
            check_view(
                &view,
                &tris,
                &rays,
                &format!("chain k={k} leaf_left={leaf_left}"),
            );
            // A stack one entry short gives misses (documented), never a panic.
            let mut st = vec![StackEntry::default(); view.stack_len() - 1];
            assert!(!view.intersect1(&rays[0], &mut st).is_hit());
        }
    }
}

/// Chain over `tris`: inner node 2j has children 2j+1, 2j+2 — one is the leaf of triangle j,
/// the other the rest of the chain (the leaf first when `leaf_left`).
fn chain(tris: &[Triangle], leaf_left: bool) -> Vec<BvhNode> {
    let k = tris.len() - 1;
    let mut nodes = vec![BvhNode::default(); 2 * k + 1];
    let mut at = 0usize;
    for j in 0..k {
        nodes[at] = BvhNode::inner(bounds_of(&tris[j..]), (2 * j + 1) as u32);
        let (leaf_at, rest_at) = if leaf_left {
            (2 * j + 1, 2 * j + 2)
        } else {
            (2 * j + 2, 2 * j + 1)
        };
        nodes[leaf_at] = BvhNode::leaf(tris[j].bounds(), j as u32, 1);
        at = rest_at;
    }
    nodes[at] = BvhNode::leaf(tris[k].bounds(), k as u32, 1);
    nodes
}

/// Unreachable garbage nodes after the tree are ignored (obvhs may leave freed nodes).
#[test]
fn unreachable_garbage_is_ignored() {
    let tris = mesh::icosphere(2, 1.0, [0.0; 3]);
    let mut nodes = build_balanced(&tris, 4);
    let depth_before = {
        let mut s = vec![StackEntry::default(); BvhView::validation_scratch_len(nodes.len())];
        let ids: Vec<u32> = (0..tris.len() as u32).collect();
        BvhView::new(&nodes, &tris, &ids, &mut s)
            .expect("valid")
            .max_depth()
    };
    for k in 0..10u32 {
        let mut g = BvhNode::inner(Aabb::EMPTY, u32::MAX - k);
        g.min = [f32::NAN; 3];
        nodes.push(g);
        nodes.push(BvhNode::leaf(Aabb::EMPTY, u32::MAX, 7));
    }
    let ids: Vec<u32> = (0..tris.len() as u32).collect();
    let mut s = vec![StackEntry::default(); BvhView::validation_scratch_len(nodes.len())];
    let view = BvhView::new(&nodes, &tris, &ids, &mut s).expect("garbage is unreachable");
    assert_eq!(view.max_depth(), depth_before);
    let rays = incoherent(bounds_of(&tris), 500, 820);
    check_view(&view, &tris, &rays, "with garbage");
}
