//! Invalid rays, degenerate triangles and short stacks: never a hit, never a panic.

use bdpm_core::bvh::{BvhNode, BvhView, PacketStackEntry, StackEntry};
use bdpm_core::geometry::{
    Aabb, Hit, HitPacket8, Ray, RayPacket8, Triangle, WatertightRay, intersect_triangle1,
};
use bdpm_host::mesh;

use crate::rays_gen::*;
use crate::support::*;

fn scenes() -> Vec<Scene> {
    vec![
        Scene::new(
            "icosphere(3)",
            mesh::icosphere(3, 1.0, [0.0; 3]),
            &PACKET_PRESETS,
        ),
        Scene::new(
            "cornell",
            bdpm_host::scene::builtin::cornell_box_classic(),
            &PACKET_PRESETS,
        ),
        Scene::new(
            "soup(500, 0.05)",
            mesh::random_soup(500, 0.05, 5),
            &PACKET_PRESETS,
        ),
    ]
}

/// Every invalid ray, also placed so it would otherwise hit (origin/direction perturbed from a
/// ray that hits), through every entry point.
#[test]
fn invalid_rays_never_hit() {
    let bad = bad_rays();
    for s in scenes() {
        // Bad variants of rays that do hit: NaN/∞/0 injected into a hitting ray.
        let mut rays = bad.clone();
        // A control ray through the centroid of a triangle: it hits.
        let t = &s.tris[s.tris.len() / 2];
        let c = scale(add(t.v0, add(t.v1, t.v2)), 1.0 / 3.0);
        let o = expand(s.bounds(), 0.5).min;
        let good = Ray::new(o, sub(c, o));
        for v in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            for a in 0..3 {
                let mut r = good;
                r.origin[a] = v;
                rays.push(r);
                let mut r = good;
                r.dir[a] = v;
                rays.push(r);
            }
            rays.push(Ray::segment(good.origin, good.dir, f32::NAN, v));
        }
        rays.push(Ray::new(good.origin, [0.0; 3]));
        rays.push(Ray::segment(good.origin, good.dir, 2.0, 1.0));
        rays.push(Ray::segment(good.origin, good.dir, 1.0, 1.0));
        for (q, view) in s.tracers() {
            let mut st = stack_for(view.as_ref());
            let mut ps = packet_stack_for(view.as_ref());
            assert!(
                view.intersect1(&good, &mut st).is_hit(),
                "{}: control ray must hit",
                s.name
            );
            for ray in &rays {
                let ctx = format!("{} / {q}: {ray:?}", s.name);
                assert_eq!(view.intersect1(ray, &mut st), Hit::NONE, "intersect1 {ctx}");
                assert!(!view.occluded1(ray, &mut st), "occluded1 {ctx}");
                let p = RayPacket8::from_rays(&[*ray; 8]);
                assert_eq!(
                    view.intersect8(&p, &mut ps, &mut st),
                    HitPacket8::NONE,
                    "intersect8 {ctx}"
                );
                assert_eq!(view.occluded8(&p, &mut ps, &mut st), 0, "occluded8 {ctx}");
            }
            // Mixed packets: invalid lanes next to the hitting control ray.
            for chunk in rays.chunks(7) {
                let mut lanes = [good; 8];
                lanes[..chunk.len()].copy_from_slice(chunk);
                let p = RayPacket8::from_rays(&lanes);
                let h = view.intersect8(&p, &mut ps, &mut st);
                let o = view.occluded8(&p, &mut ps, &mut st);
                let single = view.intersect1(&good, &mut st);
                for i in 0..8 {
                    if i < chunk.len() {
                        assert_eq!(
                            h.hit(i),
                            Hit::NONE,
                            "{} / {q}: lane {i} {:?}",
                            s.name,
                            chunk[i]
                        );
                        assert_eq!(o & (1 << i), 0, "{} / {q}: lane {i} occluded", s.name);
                    } else {
                        assert_eq!(h.hit(i), single, "{} / {q}: valid lane {i}", s.name);
                        assert_ne!(
                            o & (1 << i),
                            0,
                            "{} / {q}: valid lane {i} not occluded",
                            s.name
                        );
                    }
                }
            }
        }
    }
}

/// The triangle function itself on invalid rays (the module rule: invalid rays never hit).
#[test]
fn invalid_rays_never_hit_the_triangle_function() {
    let tris = [
        Triangle {
            v0: [-10.0, -10.0, 0.0],
            v1: [10.0, -10.0, 0.0],
            v2: [0.0, 10.0, 0.0],
        },
        Triangle {
            v0: [0.0, 0.0, 0.0],
            v1: [1.0, 0.0, 0.0],
            v2: [0.0, 1.0, 0.0],
        },
    ];
    for ray in bad_rays() {
        let wt = WatertightRay::new(&ray);
        for tri in &tris {
            let h = intersect_triangle1(&wt, tri, ray.tmin, ray.tmax);
            assert_eq!(h, None, "{ray:?} hit {tri:?}");
        }
    }
}

/// Huge but finite inputs are valid rays: no panic, and traversal still equals brute force.
#[test]
fn extreme_finite_rays_match_brute_force() {
    let s = Scene::new(
        "cornell",
        bdpm_host::scene::builtin::cornell_box_classic(),
        &PACKET_PRESETS,
    );
    let mut rays = Vec::new();
    for o in [
        [f32::MAX, 0.0, 0.0],
        [-3e38, 3e38, 1.0],
        [278.0, 273.0, -1e38],
        [1e-38, -1e-38, 1e-45],
    ] {
        for d in [
            [1.0, 0.0, 0.0],
            [-1.0, 1e-30, 1e-30],
            [f32::MAX, f32::MAX, f32::MAX],
            [1e-30, 1e-30, 1.0],
        ] {
            rays.push(Ray::new(o, d));
            rays.push(Ray::new([278.0, 273.0, 279.0], d));
            rays.push(Ray::segment(o, d, -f32::MAX, f32::MAX));
        }
    }
    check_rays_all_bvhs(&s, &rays, "extreme");
    for (_, view) in s.tracers() {
        let mut st = stack_for(view.as_ref());
        let mut ps = packet_stack_for(view.as_ref());
        for p in bdpm_host::rays::packets(&rays) {
            let _ = view.intersect8(&p, &mut ps, &mut st);
            let _ = view.occluded8(&p, &mut ps, &mut st);
        }
    }
}

/// Degenerate triangles: a point, a repeated vertex, NaN and ±∞ components; with
/// `collinear`, also exactly collinear distinct vertices (several arrangements; the core
/// used to hit those, see `regressions::collinear_triangles_are_never_hit`).
pub fn degenerate_triangles(collinear: bool) -> Vec<Triangle> {
    let t = |v0: [f32; 3], v1: [f32; 3], v2: [f32; 3]| Triangle { v0, v1, v2 };
    let n = f32::NAN;
    let i = f32::INFINITY;
    let mut out = vec![
        t([0.5, 0.5, 0.5], [0.5, 0.5, 0.5], [0.5, 0.5, 0.5]),
        t([0.0; 3], [0.0; 3], [0.0; 3]),
        t([0.2, 0.3, 0.4], [0.2, 0.3, 0.4], [0.8, 0.1, 0.6]),
        t([0.2, 0.3, 0.4], [0.8, 0.1, 0.6], [0.8, 0.1, 0.6]),
        t([0.2, 0.3, 0.4], [0.8, 0.1, 0.6], [0.2, 0.3, 0.4]),
        t([n, 0.5, 0.5], [1.0, 0.0, 0.5], [0.0, 1.0, 0.5]),
        t([0.0, 0.0, 0.5], [1.0, n, 0.5], [0.0, 1.0, 0.5]),
        t([0.0, 0.0, 0.5], [1.0, 0.0, 0.5], [0.0, 1.0, n]),
        t([n; 3], [n; 3], [n; 3]),
        t([i, 0.0, 0.5], [1.0, 0.0, 0.5], [0.0, 1.0, 0.5]),
        t([0.0, 0.0, 0.5], [1.0, -i, 0.5], [0.0, 1.0, 0.5]),
        t([0.0, 0.0, 0.5], [1.0, 0.0, 0.5], [0.0, 1.0, i]),
        t([i, i, i], [-i, -i, -i], [0.0, 1.0, 0.5]),
        t([i; 3], [i; 3], [i; 3]),
        t([-i, 0.5, 0.5], [i, 0.5, 0.5], [0.5, i, 0.5]),
    ];
    if !collinear {
        return out;
    }
    out.extend([
        t([0.0, 0.0, 0.0], [0.25, 0.25, 0.25], [0.75, 0.75, 0.75]),
        t([0.75, 0.75, 0.75], [0.0, 0.0, 0.0], [0.25, 0.25, 0.25]),
        t([0.125, 0.25, 0.5], [0.25, 0.5, 1.0], [0.5, 1.0, 2.0]),
        t([0.0, 0.5, 0.5], [1.0, 0.5, 0.5], [0.25, 0.5, 0.5]),
        t([0.5, 0.0, 0.5], [0.5, 1.0, 0.5], [0.5, 0.5, 0.5]),
        t([0.5, 0.5, 0.0], [0.5, 0.5, 0.5], [0.5, 0.5, 1.0]),
        t([0.0, 0.0, 0.5], [1.0, 0.5, 0.5], [0.5, 0.25, 0.5]),
    ]);
    out
}

/// Rays aimed at every vertex and at points along each edge of `tri` (where finite), from
/// random origins, plus axis rays through the vertices and random rays through the unit cube.
pub fn rays_at(tri: &Triangle, r: &mut Rng, n: usize) -> Vec<Ray> {
    let unit = Aabb {
        min: [-1.0; 3],
        max: [2.0; 3],
    };
    let v = [tri.v0, tri.v1, tri.v2];
    let finite: Vec<[f32; 3]> = v
        .iter()
        .copied()
        .filter(|p| p.iter().all(|c| c.is_finite()))
        .collect();
    let mut out = Vec::new();
    for k in 0..n {
        let o = point_in(r, &unit);
        let target = if finite.is_empty() {
            point_in(r, &unit)
        } else {
            let a = finite[below(r, finite.len())];
            let b = finite[below(r, finite.len())];
            match k % 3 {
                0 => a,
                1 => scale(add(a, b), 0.5),
                _ => add(a, scale(sub(b, a), uf(r))),
            }
        };
        out.push(Ray::new(o, sub(target, o)));
        out.push(Ray::new(target, unit_dir(r)));
        out.push(Ray::new(sub(target, AXES[k % 6]), AXES[k % 6]));
        if finite.len() >= 2 {
            // Along the line of the degenerate triangle.
            let d = sub(finite[1], finite[0]);
            if d != [0.0; 3] {
                out.push(Ray::new(sub(finite[0], d), d));
            }
        }
    }
    out
}

#[test]
fn degenerate_triangles_never_hit() {
    let mut r = rng(900);
    let mut bad = Vec::new();
    for (k, tri) in degenerate_triangles(true).iter().enumerate() {
        let rays = rays_at(tri, &mut r, 3000);
        let n = rays.len();
        let hits: Vec<_> = rays
            .into_iter()
            .filter_map(|ray| {
                intersect_triangle1(&WatertightRay::new(&ray), tri, ray.tmin, ray.tmax)
                    .map(|h| (ray, h))
            })
            .collect();
        if !hits.is_empty() {
            bad.push(format!(
                "#{k} {tri:?}: {} of {n} rays hit, e.g. {:?}",
                hits.len(),
                hits[0]
            ));
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

/// A BVH over mostly degenerate triangles and a few good ones. obvhs is given only finite
/// triangles (NaN/∞ bounds are not its input domain); the NaN/∞ ones go into a hand-built
/// BVH. Hits only ever come from good triangles and equal brute force.
#[test]
fn bvh_over_degenerate_triangles() {
    let degen = degenerate_triangles(true);
    let good = mesh::random_soup(6, 0.3, 901);
    let mut finite: Vec<Triangle> = degen
        .iter()
        .copied()
        .filter(|t| [t.v0, t.v1, t.v2].iter().flatten().all(|c| c.is_finite()))
        .collect();
    let n_degen = finite.len();
    finite.extend_from_slice(&good);
    let scene = Scene::new("degenerate + good", finite, &PACKET_PRESETS);
    let mut r = rng(902);
    let mut rays = Vec::new();
    for t in &scene.tris {
        rays.extend(rays_at(t, &mut r, 100));
    }
    rays.extend(incoherent(scene.bounds(), 500, 903));
    let (_, hits) = check_rays_all_bvhs(&scene, &rays, "degenerate");
    assert!(hits > 0);
    for (_, view) in scene.tracers() {
        let mut st = stack_for(view.as_ref());
        for ray in &rays {
            let h = view.intersect1(ray, &mut st);
            assert!(
                !h.is_hit() || h.prim as usize >= n_degen,
                "degenerate prim {} hit by {ray:?}",
                h.prim
            );
        }
    }

    // Hand-built: one leaf per triangle (all degenerate ones, NaN/∞ included, then the good
    // ones) under a chain of inner nodes whose boxes are the finite bounds of the good ones,
    // grown to the unit cube.
    let mut all = degen.clone();
    all.extend_from_slice(&good);
    let nodes = chain_of_leaves(
        &all,
        Aabb {
            min: [-1.0; 3],
            max: [2.0; 3],
        },
    );
    let ids: Vec<u32> = (0..all.len() as u32).collect();
    let mut scratch = vec![StackEntry::default(); BvhView::validation_scratch_len(nodes.len())];
    let view = BvhView::new(&nodes, &all, &ids, &mut scratch).expect("valid hand-built tree");
    let mut st = stack_for(&view);
    let mut ps = packet_stack_for(&view);
    for ray in &rays {
        let want = brute_closest(&all, ray);
        assert!(want.is_none_or(|w| w.prim as usize >= degen.len()));
        check_hit(&all, want, view.intersect1(ray, &mut st), ray, &|| {
            "hand-built degenerate".into()
        });
        check_occluded(want.is_some(), view.occluded1(ray, &mut st), ray, &|| {
            "hand-built".into()
        });
    }
    for p in bdpm_host::rays::packets(&rays) {
        let h = view.intersect8(&p, &mut ps, &mut st);
        for i in 0..8 {
            if p.active & (1 << i) != 0 {
                assert_eq!(
                    h.hit(i),
                    view.intersect1(&p.ray(i), &mut st),
                    "packet lane {i}"
                );
            }
        }
    }
}

/// A chain: inner node 2k has children 2k+1 (leaf of triangle k) and 2k+2 (the next inner
/// node, or the last leaf). Every box is `bounds`, so no box culls anything.
pub fn chain_of_leaves(tris: &[Triangle], bounds: Aabb) -> Vec<BvhNode> {
    let n = tris.len();
    let mut nodes = Vec::new();
    for k in 0..n {
        if k + 1 == n {
            nodes.push(BvhNode::leaf(bounds, k as u32, 1));
        } else {
            let me = nodes.len() as u32;
            nodes.push(BvhNode::inner(bounds, me + 1));
            nodes.push(BvhNode::leaf(bounds, k as u32, 1));
        }
    }
    nodes
}

/// Stacks shorter than `stack_len()` give misses (documented) and do not panic, for every
/// entry point and for each of the two packet stacks being short.
#[test]
fn short_stacks_give_misses() {
    for s in scenes() {
        let rays = incoherent(s.bounds(), 400, 950);
        for (q, view) in s.tracers() {
            let n = view.stack_len();
            assert!(n >= 2, "{} / {q}: tree too shallow for this test", s.name);
            let mut full = stack_for(view.as_ref());
            let mut pfull = packet_stack_for(view.as_ref());
            let mut hits = 0;
            for short in [0, 1, n - 1] {
                let mut st = vec![StackEntry::default(); short];
                let mut ps = vec![PacketStackEntry::default(); short];
                for ray in &rays {
                    hits += usize::from(view.intersect1(ray, &mut full).is_hit());
                    assert_eq!(view.intersect1(ray, &mut st), Hit::NONE);
                    assert!(!view.occluded1(ray, &mut st));
                }
                for p in bdpm_host::rays::packets(&rays) {
                    assert_eq!(view.intersect8(&p, &mut ps, &mut st), HitPacket8::NONE);
                    assert_eq!(view.intersect8(&p, &mut ps, &mut full), HitPacket8::NONE);
                    assert_eq!(view.intersect8(&p, &mut pfull, &mut st), HitPacket8::NONE);
                    assert_eq!(view.occluded8(&p, &mut ps, &mut st), 0);
                    assert_eq!(view.occluded8(&p, &mut ps, &mut full), 0);
                    assert_eq!(view.occluded8(&p, &mut pfull, &mut st), 0);
                }
            }
            assert!(hits > 0, "{} / {q}: control rays never hit", s.name);
        }
    }
}

/// Regression (found by this suite, fixed in core by `needs_scrub` on `1/d = ±∞`): a valid
/// ray with a *subnormal* direction component (1e-39, so `1/d` overflows to `+∞`) and its
/// origin exactly on a box face plane (y = 0) computed `0 · ∞ = NaN` unscrubbed and culled the
/// box. The triangle (plane x = 5) is hit at t = 5.
#[test]
fn subnormal_direction_component_is_scrubbed() {
    let tri = Triangle {
        v0: [5.0, 0.0, -1.0],
        v1: [5.0, 1.0, 1.0],
        v2: [5.0, 0.0, 1.0],
    };
    let ray = Ray::new([0.0, 0.0, 0.0], [1.0, 1e-39, 1e-39]);
    assert!(ray.is_valid());
    assert_eq!(tri_hit(&tri, &ray).map(|h| h.0), Some(5.0));
    let bad = crate::regressions::one_leaf_disagreements(tri, &ray);
    assert!(bad.is_empty(), "{bad:#?}");
}
