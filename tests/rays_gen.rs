//! Ray-set generators shared by the traversal and packet tests. All are seeded.

use bdpm_core::bvh::BvhNode;
use bdpm_core::geometry::{Aabb, Ray, Triangle};

use crate::support::*;

/// Origins uniform in `bounds` grown by 10%, directions uniform on the sphere.
pub fn incoherent(bounds: Aabb, n: usize, seed: u64) -> Vec<Ray> {
    bdpm_host::rays::incoherent_rays(expand(bounds, 0.1), n, seed)
}

/// Rays that pass through a random point of a random triangle almost parallel to its plane:
/// direction = in-plane direction + `eps`·normal with `eps` from 1e-2 down to exactly 0 (the
/// 0 case is edge-on: the ray lies in the triangle's plane, up to rounding).
pub fn grazing(tris: &[Triangle], n: usize, reach: f32, seed: u64) -> Vec<Ray> {
    const EPS: [f32; 7] = [1e-2, 1e-3, 1e-5, 1e-7, 0.0, -1e-6, -1e-3];
    let mut r = rng(seed);
    (0..n)
        .map(|i| {
            let tri = &tris[below(&mut r, tris.len())];
            let nrm = normalize(cross(sub(tri.v1, tri.v0), sub(tri.v2, tri.v0)));
            let q = unit_dir(&mut r);
            let inplane = normalize(sub(q, scale(nrm, dot(q, nrm))));
            let d = add(inplane, scale(nrm, EPS[i % EPS.len()]));
            let target = point_on(&mut r, tri);
            let o = sub(target, scale(d, range(&mut r, 0.05, 1.0) * reach));
            Ray::new(o, d)
        })
        .collect()
}

/// Edge-on rays: along the line of a triangle edge (origin before `v0`, direction `v1 − v0`),
/// and in the plane of the triangle through a vertex towards the opposite edge.
pub fn edge_on(tris: &[Triangle], n: usize, seed: u64) -> Vec<Ray> {
    let mut r = rng(seed);
    (0..n)
        .map(|i| {
            let t = &tris[below(&mut r, tris.len())];
            let v = [t.v0, t.v1, t.v2];
            let k = below(&mut r, 3);
            let (a, b, c) = (v[k], v[(k + 1) % 3], v[(k + 2) % 3]);
            if i % 2 == 0 {
                let d = sub(b, a);
                Ray::new(sub(a, scale(d, range(&mut r, 0.1, 2.0))), d)
            } else {
                // From beyond vertex a, through a, towards a point of edge bc.
                let f = uf(&mut r);
                let target = add(b, scale(sub(c, b), f));
                let d = sub(target, a);
                Ray::new(sub(a, scale(d, 0.5)), d)
            }
        })
        .collect()
}

/// Axis-parallel directions (components exactly ±1 and 0) from random origins.
pub fn axis_parallel(bounds: Aabb, n: usize, seed: u64) -> Vec<Ray> {
    let mut r = rng(seed);
    let b = expand(bounds, 0.05);
    (0..n)
        .map(|i| Ray::new(point_in(&mut r, &b), AXES[i % 6]))
        .collect()
}

/// Origins exactly on a face plane of a BVH node box, moving parallel to that plane (the
/// direction's component along the face normal is exactly 0), so the slab test sees
/// `0 · ∞`. Half the directions are axis-parallel, half random in the plane.
pub fn box_face(nodes: &[BvhNode], n: usize, seed: u64) -> Vec<Ray> {
    box_face_with(nodes, n, seed, |_| 0.0)
}

/// Subnormal magnitudes whose reciprocal overflows to ±∞ (so `0 · (1/d)` is NaN too).
pub const SUBNORMALS: [f32; 6] = [
    1e-39,
    -1e-39,
    1e-45,
    -1e-45,
    f32::MIN_POSITIVE / 2.0,
    -2.5e-39,
];

/// As [`box_face`], but the normal component is a tiny subnormal instead of 0: the ray
/// leaves the face plane, and `1/d` is still ±∞.
pub fn box_face_subnormal(nodes: &[BvhNode], n: usize, seed: u64) -> Vec<Ray> {
    box_face_with(nodes, n, seed, |i| SUBNORMALS[i % SUBNORMALS.len()])
}

fn box_face_with(
    nodes: &[BvhNode],
    n: usize,
    seed: u64,
    normal: impl Fn(usize) -> f32,
) -> Vec<Ray> {
    let mut r = rng(seed);
    (0..n)
        .map(|i| {
            let node = &nodes[below(&mut r, nodes.len())];
            let b = expand(node.bounds(), 0.1);
            let mut o = point_in(&mut r, &b);
            let a = below(&mut r, 3);
            o[a] = if chance(&mut r, 0.5) {
                node.min[a]
            } else {
                node.max[a]
            };
            let mut d = if i % 2 == 0 {
                let mut axes: Vec<[f32; 3]> =
                    AXES.iter().copied().filter(|d| d[a] == 0.0).collect();
                axes.swap_remove(below(&mut r, axes.len()))
            } else {
                unit_dir(&mut r)
            };
            d[a] = normal(i);
            Ray::new(o, d)
        })
        .collect()
}

/// Rays starting exactly on a triangle vertex, random and axis-parallel directions.
pub fn from_vertices(tris: &[Triangle], n: usize, seed: u64) -> Vec<Ray> {
    let mut r = rng(seed);
    (0..n)
        .map(|i| {
            let t = &tris[below(&mut r, tris.len())];
            let o = [t.v0, t.v1, t.v2][below(&mut r, 3)];
            let d = if i % 2 == 0 {
                AXES[below(&mut r, 6)]
            } else {
                unit_dir(&mut r)
            };
            Ray::new(o, d)
        })
        .collect()
}

/// Rays from random origins in `from` aimed exactly at mesh vertices, edge midpoints and other
/// points of shared edges.
pub fn at_shared_features(tris: &[Triangle], from: Aabb, n: usize, seed: u64) -> Vec<Ray> {
    let (vs, es) = vertices_and_edges(tris);
    let mut r = rng(seed);
    (0..n)
        .map(|i| {
            let o = point_in(&mut r, &from);
            let target = match i % 3 {
                0 => vs[below(&mut r, vs.len())],
                1 => {
                    let (a, b) = es[below(&mut r, es.len())];
                    scale(add(a, b), 0.5)
                }
                _ => {
                    let (a, b) = es[below(&mut r, es.len())];
                    add(a, scale(sub(b, a), uf(&mut r)))
                }
            };
            Ray::new(o, sub(target, o))
        })
        .collect()
}

/// Segment variants of `rays`: finite `tmax` (random, exactly the reference hit's `t` — which
/// the open interval excludes — and the next float above it), positive `tmin` (exactly the
/// hit `t`, half of it).
pub fn segments(tris: &[Triangle], rays: &[Ray], seed: u64) -> Vec<Ray> {
    let mut r = rng(seed);
    let mut out = Vec::new();
    for ray in rays {
        let seg = |tmin: f32, tmax: f32| Ray::segment(ray.origin, ray.dir, tmin, tmax);
        match brute_closest(tris, ray) {
            Some(h) => {
                out.push(seg(0.0, h.t));
                out.push(seg(0.0, h.t.next_up()));
                out.push(seg(h.t, f32::INFINITY));
                out.push(seg(h.t.next_down(), h.t.next_up()));
                out.push(seg(h.t * 0.5, h.t * 1.5));
            }
            None => {
                let tmax = range(&mut r, 0.0, 2.0);
                out.push(seg(range(&mut r, 0.0, tmax), tmax));
            }
        }
    }
    out
}
