//! Regression tests for defects this suite found and that have since been fixed. Each one is
//! a minimal reproducer that asserts the documented behaviour (and, where it matters, that
//! its input still provokes the original failure mode, so the test keeps exercising it):
//!
//! * `near_side_box_cull_*` — core: box culling was not conservative with respect to the
//!   triangle test's rounding. A triangle's computed hit could lie *before* its own box's
//!   computed entry distance, so after a farther hit that box was culled and the closest hit
//!   lost. Fixed by a per-ray `t` slack in every box test.
//! * `negative_far_distance_is_shrunk`, `negative_tmin_rays_match_brute_force` — core: the
//!   slab test scaled `far` by `1 + 2γ₃`, which *shrinks* a negative `far`, so with
//!   `tmin < 0` boxes behind the origin were culled. Fixed by widening `far` away from zero.
//! * `collinear_triangles_are_never_hit` — core: exactly collinear (zero-area) triangles were
//!   hit by a few percent of rays. Fixed: exactly degenerate triangles are rejected.
//! * `empty_pack_lane_never_hits` — core: a pack lane marked empty (no primitive id) but
//!   holding finite vertices could still be "hit": the hit was reported as a miss, yet it had
//!   shortened the ray, hiding the real triangle behind it, and ended an occlusion query as
//!   "not occluded". Fixed: empty lanes are masked out of every hit.
//! * `host_build_survives_non_finite_triangles` — std-host: `Bvh::build` panicked inside
//!   obvhs on triangles with NaN/∞ coordinates. Fixed: they are left out of the build.

use bdpm_core::bvh::{BvhNode, BvhView, StackEntry};
use bdpm_core::geometry::{Aabb, Hit, Ray, RayPacket8, Triangle};
use bdpm_host::accel::{BuildQuality, Bvh};
use bdpm_host::mesh;

use crate::support::*;

fn union(a: Aabb, b: Aabb) -> Aabb {
    a.grow(b.min).grow(b.max)
}

/// The far-distance factor `1 + 2γ₃` the core's slab test used before the fix.
const OLD_ROBUST_FAR: f32 = 1.0 + 2.0 * (3.0 * 5.960_464_5e-8 / (1.0 - 3.0 * 5.960_464_5e-8));

/// The core's slab test on `b` as it was before the fixes (no `t` slack), operation for
/// operation: zero and subnormal direction components give `1/d = +∞`, `0·∞` NaNs are
/// scrubbed. Returns `(near, far)` before `far` was scaled by [`OLD_ROBUST_FAR`]. Used only to
/// show that a reproducer still provokes the original failure mode.
fn plain_slab(ray: &Ray, b: &Aabb) -> (f32, f32) {
    let fmin = |a: f32, b: f32| if a < b { a } else { b };
    let fmax = |a: f32, b: f32| if a > b { a } else { b };
    let mut near = ray.tmin;
    let mut far = f32::INFINITY;
    for a in 0..3 {
        let rd = if ray.dir[a].abs() < f32::MIN_POSITIVE {
            f32::INFINITY
        } else {
            1.0 / ray.dir[a]
        };
        let mut t0 = (b.min[a] - ray.origin[a]) * rd;
        let mut t1 = (b.max[a] - ray.origin[a]) * rd;
        if t0.is_nan() {
            t0 = f32::NEG_INFINITY;
        }
        if t1.is_nan() {
            t1 = f32::INFINITY;
        }
        near = fmax(near, fmin(t0, t1));
        far = fmin(far, fmax(t0, t1));
    }
    (near, far)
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

/// Fixed core defect (near-side box rounding): two icosphere triangles sharing a vertex; the
/// ray aims at that vertex. Triangle B hits at 0.99999994 inside a box entered at 0.8985;
/// triangle A hits at 0.9999999 but its own box's computed entry distance is 1.0, so after
/// B's hit A's box used to be culled (1.0 > 0.99999994) and the BVH returned the farther hit.
#[test]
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
    let ta = tri_hit(&a, &ray).expect("A hits").0;
    let tb = tri_hit(&b, &ray).expect("B hits").0;
    let entry_a = plain_slab(&ray, &a.bounds()).0;
    assert!(
        ta < tb && tb < entry_a,
        "no longer the defect's input: tA {ta}, tB {tb}, A's box entry {entry_a}"
    );
    let (got, want) = two_leaf_closest(b, a, &ray);
    let want = want.expect("brute force hits");
    assert_eq!(
        got.t.to_bits(),
        want.t.to_bits(),
        "BVH {got:?} vs brute force {want:?}"
    );
}

/// Fixed core defect (near-side box rounding, large coordinates): Cornell box, a ray starting
/// 0.0059 above the ceiling plane (y = 548.8), moving down in the plane x = 556 (the
/// ceiling's edge). The ceiling triangle hits at t = 0.01055162, but its flat box's computed
/// entry is 0.01055379; the red wall hits at 0.010552727 first, so the ceiling used to be
/// culled — an error of ~1200 ulps, because the triangle test's `t` carries an absolute error
/// of ~ε·|v − o|/|d| (coordinates ~556 around an origin 0.006 from the surface).
#[test]
fn near_side_box_cull_cornell_ceiling() {
    let tris = bdpm_host::scene::builtin::cornell_box_classic();
    let (ceiling, red_wall) = (tris[2], tris[9]);
    let ray = Ray::new([556.0, 548.8059, 480.90024], [0.0, -0.5609748, 0.6242765]);
    let tc = tri_hit(&ceiling, &ray).expect("ceiling hits").0;
    let tw = tri_hit(&red_wall, &ray).expect("red wall hits").0;
    let entry_c = plain_slab(&ray, &ceiling.bounds()).0;
    assert!(
        tc < tw && tw < entry_c,
        "no longer the defect's input: t(ceiling) {tc}, t(wall) {tw}, ceiling box entry {entry_c}"
    );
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

/// Fixed core defect (negative far distance): a valid ray with a negative `tmin` and a
/// triangle behind the origin in an axis-aligned plane z = −5. Its flat box gives
/// near = far = −5; the slab test used to scale `far` by `1 + 2γ₃`, which for a negative
/// `far` *shrinks* the interval (−5.000002 < −5), so the box was culled and the hit at t = −5
/// (inside (tmin, tmax) = (−10, 10)) lost. `far` is now widened away from zero.
#[test]
fn negative_far_distance_is_shrunk() {
    let tri = Triangle {
        v0: [-1.0, -1.0, -5.0],
        v1: [1.0, -1.0, -5.0],
        v2: [0.0, 1.0, -5.0],
    };
    let ray = Ray::segment([0.0, 0.0, 0.0], [0.1, 0.2, 1.0], -10.0, 10.0);
    assert!(ray.is_valid());
    assert_eq!(tri_hit(&tri, &ray).map(|h| h.0), Some(-5.0));
    let (near, far) = plain_slab(&ray, &tri.bounds());
    assert!(
        near == -5.0 && far == -5.0 && far * OLD_ROBUST_FAR < near,
        "no longer the defect's input: slab ({near}, {far})"
    );
    let bad = one_leaf_disagreements(tri, &ray);
    assert!(bad.is_empty(), "{bad:#?}");
}

/// The negative-far defect on whole scenes: segment rays with `tmin < 0` (hits behind the
/// origin are inside the interval) against brute force, on every view.
#[test]
fn negative_tmin_rays_match_brute_force() {
    for scene in [
        Scene::new(
            "cornell",
            bdpm_host::scene::builtin::cornell_box_classic(),
            &PACKET_PRESETS,
        ),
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

/// Fixed core defect (zero-area triangles): exactly collinear, distinct vertices are
/// documented to never hit, but the watertight test rounds the three sheared 2-D vertices
/// independently, so they were no longer exactly collinear, the edge functions could share a
/// sign and `det ≠ 0`: about 5–13% of rays aimed at such a triangle's vertices or segment
/// reported a hit. Exactly degenerate triangles are now rejected. Minimal case: triangle
/// (0,0,0), (¼,¼,¼), (¾,¾,¾) and the ray from (1.6029911, 1.4183385, 1.79601) towards the
/// origin used to hit at t = 0.99999994.
#[test]
fn collinear_triangles_are_never_hit() {
    let tri = Triangle {
        v0: [0.0, 0.0, 0.0],
        v1: [0.25, 0.25, 0.25],
        v2: [0.75, 0.75, 0.75],
    };
    let o = [1.6029911, 1.4183385, 1.79601];
    let ray = Ray::new(o, [-o[0], -o[1], -o[2]]);
    assert_eq!(tri_hit(&tri, &ray), None);
    let bad = one_leaf_disagreements(tri, &ray);
    assert!(bad.is_empty(), "{bad:#?}");
    let all = crate::bad_input::degenerate_triangles(true);
    let mut r = rng(910);
    for tri in &all {
        for ray in crate::bad_input::rays_at(tri, &mut r, 500) {
            assert_eq!(tri_hit(tri, &ray), None, "{tri:?} hit by {ray:?}");
        }
    }
}

/// Fixed host defect: `Bvh::build` (std-host, obvhs) panicked inside obvhs (`ploc/mod.rs`:
/// index out of bounds, index usize::MAX) when the mesh had a triangle with NaN/∞
/// coordinates. Now such triangles are left out of the build (they can never be hit) and
/// `prim_ids` still maps every slot to the caller's original triangle index. Checked on every
/// preset, binary and 8-wide: the build succeeds, every slot holds a finite triangle under its
/// original index, and rays trace exactly like brute force over the finite triangles.
#[test]
fn host_build_survives_non_finite_triangles() {
    let is_finite = |t: &Triangle| [t.v0, t.v1, t.v2].iter().flatten().all(|c| c.is_finite());
    // Non-finite (and finite degenerate) triangles interleaved with good ones, so a slot
    // reporting a compacted index instead of the original one shows up as a wrong prim.
    let degen = crate::bad_input::degenerate_triangles(true);
    let good = mesh::random_soup(60, 0.2, 904);
    let mut tris = Vec::new();
    for (k, g) in good.iter().enumerate() {
        if let Some(d) = degen.get(k) {
            tris.push(*d);
        }
        tris.push(*g);
    }
    let finite: Vec<(u32, &Triangle)> = (0u32..).zip(&tris).filter(|(_, t)| is_finite(t)).collect();
    assert!(finite.len() < tris.len() && !finite.is_empty());

    let only_bad: Vec<Triangle> = degen.iter().copied().filter(|t| !is_finite(t)).collect();
    assert!(!only_bad.is_empty());
    let res = std::panic::catch_unwind(|| Bvh::build(&only_bad, BuildQuality::Medium).is_err());
    assert!(
        matches!(res, Ok(true)),
        "Bvh::build on only non-finite triangles must return an error, not panic or succeed"
    );

    // Every preset, binary and 8-wide (`Scene::new` panics with the preset on a build error).
    let scene = Scene::new("non-finite + good", tris.clone(), &ALL_PRESETS);
    for (q, bvh) in &scene.bvhs {
        assert_eq!(bvh.triangles.len(), bvh.prim_ids.len());
        let mut seen = vec![false; tris.len()];
        for (slot, (&id, t)) in bvh.prim_ids.iter().zip(&bvh.triangles).enumerate() {
            let orig = tris
                .get(id as usize)
                .unwrap_or_else(|| panic!("{q:?}: slot {slot} maps to unknown triangle {id}"));
            assert!(
                is_finite(orig),
                "{q:?}: slot {slot} holds non-finite triangle {id}"
            );
            let bits = |t: &Triangle| [t.v0, t.v1, t.v2].map(|v| v.map(f32::to_bits));
            assert_eq!(
                bits(t),
                bits(orig),
                "{q:?}: slot {slot} is not triangle {id}"
            );
            seen[id as usize] = true;
        }
        for &(id, _) in &finite {
            assert!(seen[id as usize], "{q:?}: finite triangle {id} left out");
        }
    }

    let finite_tris: Vec<Triangle> = finite.iter().map(|&(_, t)| *t).collect();
    let bounds = mesh::bounds(&finite_tris);
    let mut r = rng(905);
    let mut rays = crate::rays_gen::incoherent(bounds, 1500, 906);
    for t in &scene.tris {
        rays.extend(crate::bad_input::rays_at(t, &mut r, 20));
    }
    let refs: Vec<(Option<RefHit>, bool)> = rays
        .iter()
        .map(|ray| {
            let want = brute_closest_in(finite.iter().copied(), ray);
            let want_any = brute_any_in(finite.iter().map(|&(_, t)| t), ray);
            assert_eq!(want.is_some(), want_any);
            // Non-finite triangles never hit, so brute force over all triangles agrees.
            assert_eq!(brute_closest(&scene.tris, ray), want);
            (want, want_any)
        })
        .collect();
    let hits = refs.iter().filter(|r| r.0.is_some()).count();
    assert!(
        hits * 10 > rays.len(),
        "too few hits: {hits}/{}",
        rays.len()
    );
    let pkts = bdpm_host::rays::packets(&rays);
    for (name, view) in scene.tracers() {
        let mut st = stack_for(view.as_ref());
        let mut ps = packet_stack_for(view.as_ref());
        for (i, (ray, &(want, want_any))) in rays.iter().zip(&refs).enumerate() {
            let ctx = || format!("non-finite + good / {name} ray #{i}");
            check_hit(&scene.tris, want, view.intersect1(ray, &mut st), ray, &ctx);
            check_occluded(want_any, view.occluded1(ray, &mut st), ray, &ctx);
        }
        for (pi, p) in pkts.iter().enumerate() {
            let h = view.intersect8(p, &mut ps, &mut st);
            let occ = view.occluded8(p, &mut ps, &mut st);
            for lane in 0..8 {
                let Some(&(want, want_any)) = refs.get(8 * pi + lane) else {
                    continue;
                };
                let ray = p.ray(lane);
                let ctx = || format!("non-finite + good / {name} packet #{pi} lane {lane}");
                check_hit(&scene.tris, want, h.hit(lane), &ray, &ctx);
                check_occluded(want_any, occ & (1 << lane) != 0, &ray, &ctx);
            }
        }
    }
}

/// Fuzz finding (bvh_view, `fuzz/corpus/bvh_view/regression-wide-brute-68e380d7`): a ray with
/// denormal x/y direction components (flushed to 0 by the watertight test) passes 10⁻⁸⁰
/// outside a triangle in the sheared frame, next to a vertex at 10⁻⁴⁰. The f64 edge fallback
/// underflowed that edge function to 0 ("on the edge") and reported a hit the box tests
/// correctly culled; now the sign survives, and the scalar test, the 8-wide view and the
/// binary view all miss. A control ray through the triangle's interior hits in all three.
#[test]
fn underflowing_edge_function_keeps_its_sign() {
    use bdpm_core::bvh::{TrianglePack8, WideBvhView, WideNode};
    use bdpm_core::geometry::{WatertightRay, intersect_triangle1};
    let tri = Triangle {
        v0: [1e30, 1e30, 1e30],
        v1: [1e-40, 1e-40, 0.5],
        v2: [0.0, 1e-40, 1e-40],
    };
    let mut grazing = Ray::new([0.0, 0.0, 1e-40], [1e-40, 1e-40, 3.9375]);
    grazing.tmax = 1.25;
    // 8-wide: one node, one pack, a tight box.
    let mut pack = TrianglePack8::EMPTY;
    for a in 0..3 {
        (pack.v0[a][0], pack.v1[a][0], pack.v2[a][0]) = (tri.v0[a], tri.v1[a], tri.v2[a]);
    }
    pack.prim[0] = 0;
    let mut root = WideNode::EMPTY;
    (root.child_count, root.child[0], root.pack_count[0]) = (1, 0, 1);
    for a in 0..3 {
        root.min[a][0] = tri.v0[a].min(tri.v1[a]).min(tri.v2[a]);
        root.max[a][0] = tri.v0[a].max(tri.v1[a]).max(tri.v2[a]);
    }
    let (nodes, packs) = ([root], [pack]);
    let mut scratch = vec![StackEntry::default(); WideBvhView::validation_scratch_len(1)];
    let wide = WideBvhView::new(&nodes, &packs, &mut scratch).unwrap();
    let mut wstack = vec![StackEntry::default(); wide.stack_len()];
    let leaf = BvhNode {
        min: root.min.map(|m| m[0]),
        max: root.max.map(|m| m[0]),
        first_index: 0,
        prim_count: 1,
        ..BvhNode::default()
    };
    let (bnodes, tris, bids) = ([leaf], [tri], [0u32]);
    let mut scratch = vec![StackEntry::default(); BvhView::validation_scratch_len(1)];
    let bin = BvhView::new(&bnodes, &tris, &bids, &mut scratch).unwrap();
    let mut bstack = vec![StackEntry::default(); bin.stack_len()];

    let scalar = |r: &Ray| intersect_triangle1(&WatertightRay::new(r), &tri, r.tmin, r.tmax);
    assert_eq!(scalar(&grazing), None);
    assert!(!wide.intersect1(&grazing, &mut wstack).is_hit());
    assert!(!bin.intersect1(&grazing, &mut bstack).is_hit());
    // Control: a ray into the interior, towards the centroid (5·10²⁹ along each axis).
    let control = Ray::new([0.0, 0.0, 0.0], [1.0, 1.0, 1.0 + 1e-3]);
    let (t, _, _) = scalar(&control).expect("the interior ray hits");
    let hw = wide.intersect1(&control, &mut wstack);
    let hb = bin.intersect1(&control, &mut bstack);
    assert_eq!((hw.prim, hw.t.to_bits()), (0, t.to_bits()));
    assert_eq!((hb.prim, hb.t.to_bits()), (0, t.to_bits()));
}

#[test]
fn empty_pack_lane_never_hits() {
    use bdpm_core::bvh::{PacketStackEntry, TrianglePack8, WideBvhView, WideNode};
    let quad = |z: f32| Triangle {
        v0: [-1.0, -1.0, z],
        v1: [1.0, -1.0, z],
        v2: [0.0, 1.0, z],
    };
    let mut pack = TrianglePack8::EMPTY;
    for (lane, (tri, prim)) in [(quad(1.0), u32::MAX), (quad(2.0), 7)]
        .into_iter()
        .enumerate()
    {
        for a in 0..3 {
            (pack.v0[a][lane], pack.v1[a][lane], pack.v2[a][lane]) =
                (tri.v0[a], tri.v1[a], tri.v2[a]);
        }
        pack.prim[lane] = prim;
    }
    let mut root = WideNode::EMPTY;
    (root.child_count, root.child[0], root.pack_count[0]) = (1, 0, 1);
    for a in 0..3 {
        root.min[a][0] = [-1.0, -1.0, 1.0][a];
        root.max[a][0] = [1.0, 1.0, 2.0][a];
    }
    let (nodes, packs) = ([root], [pack]);
    let mut scratch = vec![StackEntry::default(); WideBvhView::validation_scratch_len(1)];
    let wide = WideBvhView::new(&nodes, &packs, &mut scratch).unwrap();
    let mut stack = vec![StackEntry::default(); wide.stack_len()];
    let mut pstack = vec![PacketStackEntry::default(); wide.stack_len()];
    let ray = Ray::new([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
    let hit = wide.intersect1(&ray, &mut stack);
    assert_eq!(
        (hit.prim, hit.t),
        (7, 2.0),
        "the empty lane at t = 1 must not hide prim 7"
    );
    assert!(wide.occluded1(&ray, &mut stack));
    let short = Ray::segment(ray.origin, ray.dir, 0.0, 1.5);
    assert!(
        !wide.occluded1(&short, &mut stack),
        "only the empty lane lies before t = 1.5"
    );
    // The same through both packet paths: a coherent packet and one of scattered rays.
    for spread in [1e-4f32, 0.5] {
        let rays: [Ray; 8] = core::array::from_fn(|i| {
            Ray::new([0.0, 0.0, 0.0], [spread * (i as f32 - 3.5) / 8.0, 0.0, 1.0])
        });
        let p = RayPacket8::from_rays(&rays);
        let h8 = wide.intersect8(&p, &mut pstack, &mut stack);
        let o8 = wide.occluded8(&p, &mut pstack, &mut stack);
        for (i, r) in rays.iter().enumerate() {
            assert_eq!(
                h8.hit(i),
                wide.intersect1(r, &mut stack),
                "spread {spread} lane {i}"
            );
            assert_eq!(h8.hit(i).prim, 7, "spread {spread} lane {i}");
            assert_eq!(o8 & (1 << i) != 0, wide.occluded1(r, &mut stack));
        }
    }
}
