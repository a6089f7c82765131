//! `intersect1` / `occluded1` against brute force over every triangle, for the binary view
//! and the 8-wide collapse of every obvhs preset (Slow/VerySlow use spatial pre-splits, so
//! one triangle may fill several leaf slots and `Hit::prim` must be mapped back through
//! `prim_ids`).
//!
//! Tolerance: none. `t` must be bit-equal, `prim` equal or an exact tie (see
//! `support::check_hit`), `occluded1` equal to "any triangle hits in (tmin, tmax)", for every
//! ray of every set — including segments whose `tmax` sits exactly one ulp past a hit.

use std::collections::HashMap;

use bdpm_core::geometry::{Aabb, Ray, Triangle};
use bdpm_host::accel::BuildQuality;
use bdpm_host::mesh;

use crate::rays_gen::*;
use crate::support::*;

/// Runs every generic ray set on `scene`; `reach` is the scene's size scale.
fn generic_sets(scene: &Scene, reach: f32, n: usize, seed: u64) {
    let b = scene.bounds();
    let tris = &scene.tris;
    let inc = incoherent(b, n, seed);
    let (_, hits) = check_rays_all_bvhs(scene, &inc, "incoherent");
    assert!(
        hits * 10 > n,
        "{}: only {hits}/{n} incoherent rays hit; ray set too weak",
        scene.name
    );

    let graze = grazing(tris, n, reach, seed + 1);
    let (_, hits) = check_rays_all_bvhs(scene, &graze, "grazing");
    assert!(
        hits * 4 > n,
        "{}: only {hits}/{n} grazing rays hit",
        scene.name
    );

    check_rays_all_bvhs(scene, &edge_on(tris, n / 2, seed + 2), "edge-on");
    check_rays_all_bvhs(scene, &axis_parallel(b, n / 2, seed + 3), "axis-parallel");
    for (q, bvh) in &scene.bvhs {
        let rays = box_face(&bvh.nodes, n / 4, seed + 4);
        check_rays_all_bvhs(scene, &rays, &format!("box-face({q:?})"));
        let rays = box_face_subnormal(&bvh.nodes, n / 8, seed + 8);
        check_rays_all_bvhs(scene, &rays, &format!("box-face-subnormal({q:?})"));
    }
    check_rays_all_bvhs(scene, &from_vertices(tris, n / 2, seed + 5), "from-vertex");
    let shared = at_shared_features(tris, expand(b, 0.2), n / 2, seed + 6);
    let (_, hits) = check_rays_all_bvhs(scene, &shared, "shared-edges/vertices");
    assert!(
        hits * 2 > n / 2,
        "{}: only {hits} shared-feature rays hit",
        scene.name
    );

    let mut base = inc[..n / 4].to_vec();
    base.extend_from_slice(&graze[..n / 4]);
    check_rays_all_bvhs(scene, &segments(tris, &base, seed + 7), "segments");
}

#[test]
fn small_triangle_soup() {
    let scene = Scene::new(
        "soup(3000, 0.025)",
        mesh::random_soup(3000, 0.025, 11),
        &ALL_PRESETS,
    );
    generic_sets(&scene, 1.0, 1600, 100);
}

#[test]
fn large_triangle_soup() {
    let scene = Scene::new(
        "soup(600, 0.25)",
        mesh::random_soup(600, 0.25, 12),
        &ALL_PRESETS,
    );
    generic_sets(&scene, 1.0, 2000, 200);
}

#[test]
fn icosphere_level4() {
    let scene = Scene::new(
        "icosphere(4)",
        mesh::icosphere(4, 1.0, [0.1, -0.2, 0.3]),
        &ALL_PRESETS,
    );
    generic_sets(&scene, 1.0, 1200, 300);
    // From inside the sphere: every ray must hit.
    let inside = Aabb {
        min: [-0.4, -0.7, -0.2],
        max: [0.6, 0.3, 0.8],
    };
    let rays = at_shared_features(&scene.tris, inside, 600, 301);
    let (n, hits) = check_rays_all_bvhs(&scene, &rays, "inside->shared features");
    assert_eq!(hits, n, "rays from inside a closed sphere must all hit");
}

#[test]
fn cornell_box_generic() {
    let scene = Scene::new(
        "cornell",
        bdpm_host::scene::builtin::cornell_box_classic(),
        &ALL_PRESETS,
    );
    generic_sets(&scene, 600.0, 3000, 400);
}

/// Cornell-box rays that start exactly on a surface or box face plane.
#[test]
fn cornell_box_surface_origins() {
    let scene = Scene::new(
        "cornell",
        bdpm_host::scene::builtin::cornell_box_classic(),
        &ALL_PRESETS,
    );
    let mut r = rng(500);
    let mut rays: Vec<Ray> = Vec::new();
    let horiz = [
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
        [0.6, 0.0, 0.8],
        [-0.8, 0.0, 0.6],
    ];
    for i in 0..300 {
        // On the floor (y = 0), moving horizontally (in the floor plane) or up.
        let o = [range(&mut r, 0.0, 549.6), 0.0, range(&mut r, 0.0, 559.2)];
        rays.push(Ray::new(o, horiz[i % horiz.len()]));
        rays.push(Ray::new(o, [0.0, 1.0, 0.0]));
        let mut d = unit_dir(&mut r);
        d[1] = d[1].abs();
        rays.push(Ray::new(o, d));
        // On the green wall (x = 0), into the box and along the wall.
        let o = [0.0, range(&mut r, 0.0, 548.8), range(&mut r, 0.0, 559.2)];
        rays.push(Ray::new(o, [1.0, 0.0, 0.0]));
        rays.push(Ray::new(o, [0.0, 1.0, 0.0]));
        rays.push(Ray::new(o, [0.0, 0.0, -1.0]));
        let mut d = unit_dir(&mut r);
        d[0] = d[0].abs();
        rays.push(Ray::new(o, d));
        // On the ceiling (y = 548.8), down and along it.
        let o = [range(&mut r, 0.0, 556.0), 548.8, range(&mut r, 0.0, 559.2)];
        rays.push(Ray::new(o, [0.0, -1.0, 0.0]));
        rays.push(Ray::new(o, horiz[i % horiz.len()]));
        // On the back wall (z = 559.2), into the box and along it.
        let o = [range(&mut r, 0.0, 549.6), range(&mut r, 0.0, 548.8), 559.2];
        rays.push(Ray::new(o, [0.0, 0.0, -1.0]));
        rays.push(Ray::new(o, [1.0, 0.0, 0.0]));
        rays.push(Ray::new(o, [0.0, -1.0, 0.0]));
        // On the short block's top (y = 165), down through the block and along the top.
        let top = scene.tris[10 + (i % 2)];
        let o = point_on(&mut r, &top);
        rays.push(Ray::new([o[0], 165.0, o[2]], [0.0, -1.0, 0.0]));
        rays.push(Ray::new([o[0], 165.0, o[2]], horiz[i % horiz.len()]));
        // On an arbitrary triangle (rounded onto its plane), random direction.
        let t = &scene.tris[i % scene.tris.len()];
        rays.push(Ray::new(point_on(&mut r, t), unit_dir(&mut r)));
    }
    // Every vertex as an origin, every axis direction; plus the same as segments.
    let (vs, _) = vertices_and_edges(&scene.tris);
    for v in &vs {
        for d in AXES {
            rays.push(Ray::new(*v, d));
            rays.push(Ray::segment(*v, d, 0.0, 200.0));
        }
    }
    // From a point inside the box to every vertex and edge midpoint (shared quad diagonals).
    let inside = Aabb {
        min: [50.0, 50.0, 50.0],
        max: [500.0, 500.0, 500.0],
    };
    rays.extend(at_shared_features(&scene.tris, inside, 3000, 501));
    let (n, hits) = check_rays_all_bvhs(&scene, &rays, "surface origins");
    assert!(hits * 2 > n, "only {hits}/{n} hit");
}

/// Adjacency: triangles around each vertex and each edge (by bit pattern).
type Key = [u32; 3];

fn key(p: [f32; 3]) -> Key {
    p.map(f32::to_bits)
}

fn watertight_check(
    levels: u32,
    radius: f32,
    center: [f32; 3],
    presets: &[BuildQuality],
    interior: bool,
) {
    let tris = mesh::icosphere(levels, radius, center);
    let scene = Scene::new("icosphere watertight", tris, presets);
    let tris = &scene.tris;
    let mut around_v: HashMap<Key, Vec<usize>> = HashMap::new();
    let mut around_e: HashMap<(Key, Key), Vec<usize>> = HashMap::new();
    for (i, t) in tris.iter().enumerate() {
        let v = [t.v0, t.v1, t.v2];
        for k in 0..3 {
            around_v.entry(key(v[k])).or_default().push(i);
            let (a, b) = (key(v[k]), key(v[(k + 1) % 3]));
            around_e
                .entry(if a < b { (a, b) } else { (b, a) })
                .or_default()
                .push(i);
        }
    }
    assert!(
        around_e.values().all(|e| e.len() == 2),
        "icosphere is not a closed manifold"
    );

    let mut r = rng(600 + levels as u64);
    let mut targets: Vec<([f32; 3], Vec<usize>)> = Vec::new();
    for (k, adj) in &around_v {
        targets.push((k.map(f32::from_bits), adj.clone()));
    }
    for ((ka, kb), adj) in &around_e {
        let (a, b) = (ka.map(f32::from_bits), kb.map(f32::from_bits));
        targets.push((scale(add(a, b), 0.5), adj.clone()));
        // A rounded point along the edge may fall just off it, near an end vertex: the local
        // set is then the two vertex fans.
        let mut fans = around_v[ka].clone();
        fans.extend_from_slice(&around_v[kb]);
        targets.push((add(a, scale(sub(b, a), uf(&mut r))), fans));
    }
    let views = scene.tracers();
    let mut stack =
        vec![Default::default(); views.iter().map(|(_, v)| v.stack_len()).max().unwrap_or(1)];
    for (i, (target, adj)) in targets.iter().enumerate() {
        let origin = if interior {
            // A random point well inside the sphere.
            add(center, scale(unit_dir(&mut r), radius * 0.5 * uf(&mut r)))
        } else {
            center
        };
        let ray = Ray::new(origin, sub(*target, origin));
        // No crack: one of the triangles around the vertex / edge reports the hit.
        let local = adj.iter().any(|&t| tri_hit(&tris[t], &ray).is_some());
        assert!(
            local,
            "crack: none of the {} triangles around {target:?} hit\n  ray = {ray:?}",
            adj.len()
        );
        for (q, view) in &views {
            let h = view.intersect1(&ray, &mut stack);
            assert!(
                h.is_hit(),
                "{q}: ray from inside missed the closed sphere\n  ray = {ray:?}"
            );
            let again = tri_hit(&tris[h.prim as usize], &ray).map(|x| x.0.to_bits());
            assert_eq!(
                again,
                Some(h.t.to_bits()),
                "{q}: hit prim does not hit\n  ray = {ray:?}"
            );
            assert!(
                view.occluded1(&ray, &mut stack),
                "{q}: occluded1 false from inside\n  ray = {ray:?}"
            );
            if i % 97 == 0 {
                let want = brute_closest(tris, &ray);
                check_hit(tris, want, h, &ray, &|| format!("watertight {q} #{i}"));
            }
        }
    }
}

#[test]
fn watertight_icosphere_from_centre() {
    watertight_check(
        5,
        1.0,
        [0.0, 0.0, 0.0],
        &[
            BuildQuality::Fastest,
            BuildQuality::Medium,
            BuildQuality::Slow,
        ],
        false,
    );
    watertight_check(4, 2.5, [0.3, -0.2, 0.1], &ALL_PRESETS, false);
}

#[test]
fn watertight_icosphere_from_interior_points() {
    watertight_check(
        4,
        1.0,
        [0.0, 0.0, 0.0],
        &[BuildQuality::Medium, BuildQuality::Slow],
        true,
    );
}

/// Triangles given in caller order are findable via prim ids after the Slow build's spatial
/// splits: the Slow build must actually duplicate something for this test to mean anything.
#[test]
fn slow_build_duplicates_slots_and_maps_prims() {
    let mut tris: Vec<Triangle> = mesh::random_soup(1500, 0.02, 13);
    tris.extend(mesh::random_soup(40, 0.4, 14));
    let scene = Scene::new(
        "soup(1500, 0.02) + soup(40, 0.4)",
        tris,
        &[BuildQuality::Slow, BuildQuality::VerySlow],
    );
    for (_, bvh) in &scene.bvhs {
        assert!(
            bvh.prim_ids.len() > scene.tris.len(),
            "Slow build did not split (slots {} vs tris {})",
            bvh.prim_ids.len(),
            scene.tris.len()
        );
        for (slot, &p) in bvh.prim_ids.iter().enumerate() {
            assert_eq!(bvh.triangles[slot], scene.tris[p as usize]);
        }
    }
    let rays = incoherent(scene.bounds(), 1500, 700);
    check_rays_all_bvhs(&scene, &rays, "incoherent");
}
