//! `intersect8` / `occluded8` (and the 8-wide view's `intersect16` / `occluded16` on
//! consecutive pairs of packets) against `intersect1` / `occluded1` and brute force, lane by
//! lane.
//!
//! Tolerance: none, no exceptions. For every active valid lane, `intersect8`'s hit and
//! `intersect1`'s hit on that lane's ray both pass `support::check_hit` against brute force
//! (so `t` is bit-equal to the reference and to each other), their `prim`s are equal (then the
//! whole hit is bit-equal) or an exact tie at the same `t` (each lane's `(t, u, v)` re-derived
//! bit-exactly from its prim); occlusion bit i equals `occluded1` and brute force. Inactive or
//! invalid lanes are exactly `Hit::NONE` and their occlusion bit is 0.

use std::collections::HashMap;

use bdpm_core::geometry::{Hit, HitPacket8, Ray, RayPacket8};
use bdpm_host::accel::BuildQuality;
use bdpm_host::mesh;
use bdpm_host::rays::{Pinhole, packets};
use rand_core::RngCore;

use crate::rays_gen::*;
use crate::support::*;

/// Packet forms of `rays`: as `packets()` gives them (all active, last one partial), with
/// random active masks (including bits above 7, which must be ignored), and with random
/// lanes replaced by invalid rays that stay active.
fn packet_variants(rays: &[Ray], seed: u64) -> Vec<RayPacket8> {
    let mut r = rng(seed);
    let bad = bad_rays();
    let base = packets(rays);
    let mut out = base.clone();
    for p in &base {
        let mut q = *p;
        q.active = r.next_u32();
        out.push(q);
        let mut q = *p;
        q.active = (r.next_u32() & 0xff) | 0xffff_ff00;
        for i in 0..8 {
            if chance(&mut r, 0.3) {
                q.set(i, &bad[below(&mut r, bad.len())]);
            }
        }
        out.push(q);
    }
    out
}

/// Checks every view of `scene` on `pkts`; returns (valid active lanes, lanes whose scalar
/// ray hit), summed over the views.
fn check_packets(scene: &Scene, pkts: &[RayPacket8], set: &str) -> (usize, usize) {
    // The brute-force reference (closest, any) of every valid active lane, computed once for
    // all views and once per distinct ray (the variants repeat rays); `None` for inactive or
    // invalid lanes.
    type LaneRef = Option<(Option<RefHit>, bool)>;
    let mut memo: HashMap<[u32; 8], (Option<RefHit>, bool)> = HashMap::new();
    let refs: Vec<[LaneRef; 8]> = pkts
        .iter()
        .map(|p| {
            std::array::from_fn(|i| {
                let ray = p.ray(i);
                (p.active & (1 << i) != 0 && ray.is_valid()).then(|| {
                    let key = [
                        ray.origin[0],
                        ray.origin[1],
                        ray.origin[2],
                        ray.dir[0],
                        ray.dir[1],
                        ray.dir[2],
                        ray.tmin,
                        ray.tmax,
                    ]
                    .map(f32::to_bits);
                    // "Any hit in (tmin, tmax)" is exactly "a closest hit exists" (the
                    // reference functions agree; `check_rays_all_bvhs` asserts it).
                    *memo.entry(key).or_insert_with(|| {
                        let want = brute_closest(&scene.tris, &ray);
                        (want, want.is_some())
                    })
                })
            })
        })
        .collect();
    let mut lanes = 0usize;
    let mut lanes_hit = 0usize;
    for (q, view) in scene.tracers() {
        let mut stack = stack_for(view.as_ref());
        let mut pstack = packet_stack_for(view.as_ref());
        // The 16-ray result of the pair (2k, 2k + 1) holding this packet.
        let mut pair16: Option<([HitPacket8; 2], u16)> = None;
        for (pi, (p, refs)) in pkts.iter().zip(&refs).enumerate() {
            let hits: HitPacket8 = view.intersect8(p, &mut pstack, &mut stack);
            let occ = view.occluded8(p, &mut pstack, &mut stack);
            if pi % 2 == 0 {
                let pair = [
                    *p,
                    pkts.get(pi + 1).copied().unwrap_or_else(RayPacket8::zeroed),
                ];
                pair16 = view
                    .intersect16(&pair, &mut pstack, &mut stack)
                    .zip(view.occluded16(&pair, &mut pstack, &mut stack));
            }
            let half16 = pair16.map(|(h, o)| (h[pi % 2], (o >> (8 * (pi % 2))) as u8));
            let valid = p.valid_lanes();
            for (i, reference) in refs.iter().enumerate() {
                let ray = p.ray(i);
                let lane = hits.hit(i);
                let lane_occ = occ & (1 << i) != 0;
                let ctx = || {
                    format!(
                        "{} / {set} / {q} packet #{pi} lane {i} (active {:#x})",
                        scene.name, p.active
                    )
                };
                let Some((want, want_any)) = *reference else {
                    assert_eq!(valid & (1 << i), 0, "{}: valid_lanes", ctx());
                    assert!(
                        lane == Hit::NONE,
                        "{}: inactive/invalid lane hit {lane:?}",
                        ctx()
                    );
                    assert!(!lane_occ, "{}: inactive/invalid lane occluded", ctx());
                    if let Some((h16, o16)) = half16 {
                        assert!(h16.hit(i) == Hit::NONE, "{}: intersect16 lane", ctx());
                        assert_eq!(o16 & (1 << i), 0, "{}: occluded16 lane", ctx());
                    }
                    continue;
                };
                assert_ne!(valid & (1 << i), 0, "{}: valid_lanes", ctx());
                lanes += 1;
                let single = view.intersect1(&ray, &mut stack);
                let single_occ = view.occluded1(&ray, &mut stack);
                lanes_hit += usize::from(single.is_hit());
                check_hit(&scene.tris, want, single, &ray, &|| {
                    format!("{} intersect1 (packet lane {lane:?})", ctx())
                });
                check_hit(&scene.tris, want, lane, &ray, &|| {
                    format!("{} intersect8 (scalar {single:?})", ctx())
                });
                // Both are bit-exact against the reference, hence against each other; with the
                // same prim they are the same hit.
                assert_eq!(lane.t.to_bits(), single.t.to_bits(), "{}", ctx());
                if lane.prim == single.prim {
                    assert!(
                        [lane.t, lane.u, lane.v].map(f32::to_bits)
                            == [single.t, single.u, single.v].map(f32::to_bits),
                        "{}: intersect8 {lane:?} vs intersect1 {single:?}\n  ray = {ray:?}",
                        ctx()
                    );
                }
                check_occluded(want_any, single_occ, &ray, &|| {
                    format!("{} occluded1", ctx())
                });
                check_occluded(want_any, lane_occ, &ray, &|| format!("{} occluded8", ctx()));
                if let Some((h16, o16)) = half16 {
                    let l16 = h16.hit(i);
                    check_hit(&scene.tris, want, l16, &ray, &|| {
                        format!("{} intersect16 (scalar {single:?})", ctx())
                    });
                    assert_eq!(l16.t.to_bits(), single.t.to_bits(), "{} intersect16", ctx());
                    if l16.prim == single.prim {
                        assert!(
                            [l16.t, l16.u, l16.v].map(f32::to_bits)
                                == [single.t, single.u, single.v].map(f32::to_bits),
                            "{}: intersect16 {l16:?} vs intersect1 {single:?}",
                            ctx()
                        );
                    }
                    check_occluded(want_any, o16 & (1 << i) != 0, &ray, &|| {
                        format!("{} occluded16", ctx())
                    });
                }
            }
        }
    }
    assert!(lanes > 0, "{} / {set}: no active lanes", scene.name);
    (lanes, lanes_hit)
}

fn generic_packet_sets(scene: &Scene, reach: f32, n: usize, seed: u64) {
    let b = scene.bounds();
    let tris = &scene.tris;
    let sets: Vec<(&str, Vec<Ray>)> = vec![
        ("incoherent", incoherent(b, n, seed)),
        ("grazing", grazing(tris, n / 2, reach, seed + 1)),
        ("edge-on", edge_on(tris, n / 4, seed + 2)),
        ("axis-parallel", axis_parallel(b, n / 2, seed + 3)),
        (
            "box-face",
            box_face(&scene.bvhs[0].1.nodes, n / 2, seed + 4),
        ),
        (
            "box-face-subnormal",
            box_face_subnormal(&scene.bvhs[1].1.nodes, n / 4, seed + 8),
        ),
        ("from-vertex", from_vertices(tris, n / 4, seed + 5)),
        (
            "shared",
            at_shared_features(tris, expand(b, 0.2), n / 2, seed + 6),
        ),
    ];
    for (name, rays) in &sets {
        check_packets(scene, &packet_variants(rays, seed + 10), name);
    }
    let segs = segments(tris, &sets[0].1[..n / 4], seed + 7);
    check_packets(scene, &packet_variants(&segs, seed + 11), "segments");
    // Packets whose lanes mix general directions with zero components (the scrub variant of
    // the packet slab runs for the whole packet).
    let mut r = rng(seed + 12);
    let mut mixed = Vec::new();
    for chunk in sets[0].1.chunks(8) {
        let mut lanes: Vec<Ray> = chunk.to_vec();
        for l in lanes.iter_mut() {
            if chance(&mut r, 0.3) {
                l.dir = AXES[below(&mut r, 6)];
            } else if chance(&mut r, 0.3) {
                l.dir[below(&mut r, 3)] = 0.0;
            }
        }
        mixed.extend(lanes);
    }
    check_packets(
        scene,
        &packet_variants(&mixed, seed + 13),
        "mixed zero components",
    );
}

fn scene(name: &'static str, tris: Vec<bdpm_core::geometry::Triangle>) -> Scene {
    Scene::new(name, tris, &PACKET_PRESETS)
}

#[test]
fn sphere_packets() {
    let s = scene("icosphere(4)", mesh::icosphere(4, 1.0, [0.1, -0.2, 0.3]));
    let cam = Pinhole::look_at([0.3, 0.4, 3.2], [0.1, -0.2, 0.3], [0.0, 1.0, 0.0], 45.0);
    let primary = cam.primary_rays(64, 48);
    let (lanes, hit) = check_packets(&s, &packets(&primary), "primary");
    assert!(
        hit * 5 > lanes,
        "sphere fills too little of the image: {hit}/{lanes}"
    );
    check_packets(&s, &packet_variants(&primary, 1), "primary variants");
    // From the centre at shared vertices and edges: every valid lane hits.
    let inside = bdpm_core::geometry::Aabb {
        min: [0.1, -0.2, 0.3],
        max: [0.1, -0.2, 0.3],
    };
    let rays = at_shared_features(&s.tris, inside, 2000, 2);
    check_packets(&s, &packets(&rays), "centre->shared");
    generic_packet_sets(&s, 1.0, 1600, 10);
}

#[test]
fn cornell_packets() {
    let s = scene("cornell", bdpm_host::scene::builtin::cornell_box_classic());
    let cam = Pinhole::look_at(
        [278.0, 273.0, -800.0],
        [278.0, 273.0, 0.0],
        [0.0, 1.0, 0.0],
        39.3,
    );
    let primary = cam.primary_rays(64, 64);
    let (lanes, hit) = check_packets(&s, &packets(&primary), "primary");
    assert!(
        hit * 10 > lanes * 9,
        "the Cornell box fills the image: {hit}/{lanes}"
    );
    check_packets(&s, &packet_variants(&primary, 3), "primary variants");
    // An axis-aligned camera inside the box: centre-row/column rays have zero components.
    let mut axis = Vec::new();
    for (i, d) in AXES.iter().enumerate() {
        for k in 0..16 {
            let o = [100.0 + 20.0 * k as f32, 0.0 + 30.0 * (i as f32), 279.6];
            axis.push(Ray::new(o, *d));
        }
    }
    check_packets(&s, &packets(&axis), "axis packets");
    generic_packet_sets(&s, 600.0, 2400, 20);
}

#[test]
fn soup_packets() {
    let s = scene("soup(2000, 0.03)", mesh::random_soup(2000, 0.03, 21));
    let cam = Pinhole::look_at([0.5, 0.5, -1.5], [0.5, 0.5, 0.5], [0.0, 1.0, 0.0], 50.0);
    let primary = cam.primary_rays(48, 32);
    check_packets(&s, &packet_variants(&primary, 4), "primary variants");
    generic_packet_sets(&s, 1.0, 1600, 30);
}

/// Packets where only one or two lanes are active (they drop to single-ray traversal at
/// once) and where lanes leave at different depths.
#[test]
fn sparse_packets_switch_to_single() {
    let s = Scene::new(
        "icosphere(3)",
        mesh::icosphere(3, 1.0, [0.0; 3]),
        &[BuildQuality::Fastest, BuildQuality::Medium],
    );
    let rays = incoherent(s.bounds(), 800, 40);
    let mut r = rng(41);
    let mut pkts = packets(&rays);
    for p in pkts.iter_mut() {
        let a = below(&mut r, 8);
        let b = below(&mut r, 8);
        p.active = (1 << a) | if chance(&mut r, 0.5) { 1 << b } else { 0 };
    }
    check_packets(&s, &pkts, "1-2 active lanes");
}
