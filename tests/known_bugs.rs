//! Minimal reproducers of core defects found by this suite. They are `#[ignore]`d so the
//! suite stays green until core is fixed; run them with
//! `cargo test -p bdpm-tests --release -- --ignored known_bugs`. Each one asserts the
//! documented behaviour, so it starts passing once the bug is fixed (then drop the ignore).

use bdpm_core::bvh::{BvhNode, BvhView, StackEntry};
use bdpm_core::geometry::{Aabb, Hit, Ray, RayPacket8, Triangle};

use crate::support::*;

fn union(a: Aabb, b: Aabb) -> Aabb {
    a.grow(b.min).grow(b.max)
}

/// Root + two leaves, `first` in the left child (entered first on equal entry distances).
fn two_leaf_closest(first: Triangle, second: Triangle, ray: &Ray) -> (Hit, Option<RefHit>) {
    let tris = [first, second];
    let nodes = [
        BvhNode::inner(union(first.bounds(), second.bounds()), 1),
        BvhNode::leaf(first.bounds(), 0, 1),
        BvhNode::leaf(second.bounds(), 1, 1),
    ];
    let mut scratch = [StackEntry::default(); 4];
    let view = BvhView::new(&nodes, &tris, &[0, 1], &mut scratch).expect("valid");
    let mut stack = stack_for(&view);
    (view.intersect1(ray, &mut stack), brute_closest(&tris, ray))
}

/// Two icosphere triangles sharing a vertex; the ray aims at that vertex. Triangle B hits at
/// 0.99999994 inside a box entered at 0.8985; triangle A hits at 0.9999999 but its own box's
/// computed entry distance is 1.0, so after B's hit A's box is culled (1.0 > 0.99999994) and
/// the BVH returns the farther hit.
#[test]
#[ignore = "core bug: box culling vs. closest hit is not conservative (near-side rounding)"]
fn near_side_box_cull_shared_vertex() {
    let a = Triangle {
        v0: [-0.4, 0.10901697, -0.509017],
        v1: [-0.45245352, 0.14143501, -0.46040595],
        v2: [-0.3857122, 0.18268342, -0.48589885],
    };
    let b = Triangle {
        v0: [-0.4, 0.10901697, -0.509017],
        v1: [-0.34446383, 0.074693754, -0.5526402],
        v2: [-0.41120514, 0.03344533, -0.52714723],
    };
    let ray = Ray::new(
        [-0.5006886, -0.07571125, -0.93890804],
        [0.10068861, 0.18472822, 0.42989105],
    );
    assert!(hit_outside_own_box(
        &a,
        &ray,
        tri_hit(&a, &ray).expect("A hits").0
    ));
    let (got, want) = two_leaf_closest(b, a, &ray);
    let want = want.expect("brute force hits");
    assert_eq!(
        got.t.to_bits(),
        want.t.to_bits(),
        "BVH {got:?} vs brute force {want:?}"
    );
}

/// Cornell box: a ray starting 0.0059 above the ceiling plane (y = 548.8), moving down in
/// the plane x = 556 (the ceiling's edge). The ceiling triangle hits at t = 0.01055162, but its flat box's computed
/// entry is 0.01055379; the red wall hits at 0.010552727 first, so the ceiling is culled —
/// an error of ~1200 ulps, because the triangle test's `t` carries an absolute error of
/// ~ε·|v − o|/|d| (coordinates ~556 around an origin 0.006 from the surface).
#[test]
#[ignore = "core bug: box culling vs. closest hit is not conservative (near-side rounding)"]
fn near_side_box_cull_cornell_ceiling() {
    let tris = bdpm_host::mesh::cornell_box_classic();
    let (ceiling, red_wall) = (tris[2], tris[9]);
    let ray = Ray::new([556.0, 548.8059, 480.90024], [0.0, -0.5609748, 0.6242765]);
    let (got, want) = two_leaf_closest(red_wall, ceiling, &ray);
    let want = want.expect("brute force hits");
    assert_eq!(
        got.t.to_bits(),
        want.t.to_bits(),
        "BVH {got:?} vs brute force {want:?}"
    );
}

/// A single leaf over one triangle; checks all four traversal entry points against brute
/// force and returns a description of every disagreement.
pub fn one_leaf_disagreements(tri: Triangle, ray: &Ray) -> Vec<String> {
    let tris = [tri];
    let nodes = [BvhNode::leaf(tri.bounds(), 0, 1)];
    let mut scratch = [StackEntry::default(); 1];
    let view = BvhView::new(&nodes, &tris, &[0], &mut scratch).expect("valid");
    let mut stack = stack_for(&view);
    let mut pstack = packet_stack_for(&view);
    let want = brute_closest(&tris, ray).map(|h| h.t);
    let want_any = brute_any(&tris, ray);
    let mut bad = Vec::new();
    let h1 = view.intersect1(ray, &mut stack);
    if h1.is_hit().then_some(h1.t) != want {
        bad.push(format!("intersect1 {h1:?}, brute force t {want:?}"));
    }
    if view.occluded1(ray, &mut stack) != want_any {
        bad.push(format!("occluded1 != {want_any}"));
    }
    let p = RayPacket8::from_rays(&[*ray; 8]);
    let h8 = view.intersect8(&p, &mut pstack, &mut stack).hit(3);
    if h8.is_hit().then_some(h8.t) != want {
        bad.push(format!("intersect8 {h8:?}, brute force t {want:?}"));
    }
    if (view.occluded8(&p, &mut pstack, &mut stack) == 0xff) != want_any {
        bad.push(format!("occluded8 != {want_any}"));
    }
    bad
}

/// A valid ray with a negative `tmin` and a triangle behind the origin in an axis-aligned
/// plane z = −5. Its flat box gives near = far = −5; the slab test scales `far` by
/// `1 + 2γ₃`, which for a negative `far` *shrinks* the interval (−5.000002 < −5), so the box
/// is culled and the hit at t = −5 (inside (tmin, tmax) = (−10, 10)) is lost.
#[test]
#[ignore = "core bug: ROBUST_FAR scaling shrinks negative far distances (tmin < 0)"]
fn negative_far_distance_is_shrunk() {
    let tri = Triangle {
        v0: [-1.0, -1.0, -5.0],
        v1: [1.0, -1.0, -5.0],
        v2: [0.0, 1.0, -5.0],
    };
    let ray = Ray::segment([0.0, 0.0, 0.0], [0.1, 0.2, 1.0], -10.0, 10.0);
    assert!(ray.is_valid());
    assert_eq!(tri_hit(&tri, &ray).map(|h| h.0), Some(-5.0));
    let bad = one_leaf_disagreements(tri, &ray);
    assert!(bad.is_empty(), "{bad:#?}");
}

/// The same defect on whole scenes: segment rays with `tmin < 0` (hits behind the origin
/// are inside the interval) against brute force.
#[test]
#[ignore = "core bug: ROBUST_FAR scaling shrinks negative far distances (tmin < 0)"]
fn negative_tmin_rays_match_brute_force() {
    use bdpm_host::mesh;
    for scene in [
        Scene::new("cornell", mesh::cornell_box_classic(), &PACKET_PRESETS),
        Scene::new(
            "icosphere(3)",
            mesh::icosphere(3, 1.0, [0.0; 3]),
            &PACKET_PRESETS,
        ),
    ] {
        let b = scene.bounds();
        let mut rays = crate::rays_gen::incoherent(b, 800, 920);
        rays.extend(crate::rays_gen::axis_parallel(b, 200, 921));
        let reach = b.diagonal();
        for r in rays.iter_mut() {
            r.tmin = -reach;
            r.tmax = reach;
        }
        check_rays_all_bvhs(&scene, &rays, "negative tmin");
    }
}

/// Exactly collinear, distinct vertices (zero area) are documented to never hit, but the
/// watertight test rounds the three sheared 2-D vertices independently, so they are no longer
/// exactly collinear, the edge functions can share a sign and `det ≠ 0`: about 5–13% of rays
/// aimed at such a triangle's vertices or segment report a hit. Minimal case: triangle
/// (0,0,0), (¼,¼,¼), (¾,¾,¾) and the ray from (1.6029911, 1.4183385, 1.79601) towards the
/// origin hits at t = 0.99999994.
#[test]
#[ignore = "core bug: exactly collinear (zero-area) triangles are hit"]
fn collinear_triangles_are_hit() {
    let tri = Triangle {
        v0: [0.0, 0.0, 0.0],
        v1: [0.25, 0.25, 0.25],
        v2: [0.75, 0.75, 0.75],
    };
    let o = [1.6029911, 1.4183385, 1.79601];
    let ray = Ray::new(o, [-o[0], -o[1], -o[2]]);
    assert_eq!(tri_hit(&tri, &ray), None);
    let all = crate::bad_input::degenerate_triangles(true);
    let mut r = rng(910);
    for tri in &all {
        for ray in crate::bad_input::rays_at(tri, &mut r, 500) {
            assert_eq!(tri_hit(tri, &ray), None, "{tri:?} hit by {ray:?}");
        }
    }
}

/// The host's `Bvh::build` (std-host, obvhs) panics inside obvhs (`ploc/mod.rs`: index out of
/// bounds, index usize::MAX) when the mesh has a triangle with NaN/∞ coordinates, instead of
/// returning an error or skipping it.
#[test]
#[ignore = "host bug: Bvh::build panics on non-finite triangles"]
fn host_build_survives_non_finite_triangles() {
    let mut tris = crate::bad_input::degenerate_triangles(false);
    tris.extend(bdpm_host::mesh::random_soup(20, 0.2, 904));
    let res = std::panic::catch_unwind(|| {
        bdpm_host::accel::Bvh::build(&tris, bdpm_host::accel::BuildQuality::Medium).is_ok()
    });
    assert!(res.is_ok(), "Bvh::build panicked");
}
