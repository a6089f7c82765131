//! `intersect8` / `occluded8` against `intersect1` / `occluded1` lane by lane.
//!
//! Tolerance: none. For every active valid lane, `t` is bit-equal to `intersect1` on that
//! lane's ray, `prim` equal (then `u, v` bit-equal) or an exact tie at the same `t` (the
//! lane's `(t, u, v)` are re-derived bit-exactly from its prim); inactive or invalid lanes are
//! exactly `Hit::NONE` and their occlusion bit is 0; occlusion bit i equals `occluded1`.
//! The single exception is the box-rounding allowance of `support` (the two traversals visit
//! boxes in different orders, so the defect can strike one and not the other): then *both*
//! results must pass the brute-force check with that allowance.

use bdpm_core::geometry::{HitPacket8, Ray, RayPacket8};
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
fn check_packets(scene: &Scene, pkts: &[RayPacket8], set: &str, max_pct: usize) -> (usize, usize) {
    let mut lanes_hit = 0usize;
    let mut checks = 0usize;
    let used_before = allowance_used();
    for (q, view) in scene.tracers() {
        let mut stack = stack_for(view.as_ref());
        let mut pstack = packet_stack_for(view.as_ref());
        for (pi, p) in pkts.iter().enumerate() {
            let hits: HitPacket8 = view.intersect8(p, &mut pstack, &mut stack);
            let occ = view.occluded8(p, &mut pstack, &mut stack);
            let valid = p.valid_lanes();
            for i in 0..8 {
                let ray = p.ray(i);
                let lane = hits.hit(i);
                let ctx = || {
                    format!(
                        "{} / {set} / {q} packet #{pi} lane {i} (active {:#x})",
                        scene.name, p.active
                    )
                };
                if p.active & (1 << i) == 0 || !ray.is_valid() {
                    assert_eq!(valid & (1 << i), 0, "{}: valid_lanes", ctx());
                    assert!(
                        lane == bdpm_core::geometry::Hit::NONE,
                        "{}: inactive/invalid lane hit {lane:?}",
                        ctx()
                    );
                    assert_eq!(
                        occ & (1 << i),
                        0,
                        "{}: inactive/invalid lane occluded",
                        ctx()
                    );
                    continue;
                }
                checks += 2;
                let single = view.intersect1(&ray, &mut stack);
                let single_occ = view.occluded1(&ray, &mut stack);
                lanes_hit += usize::from(single.is_hit());
                let lane_occ = occ & (1 << i) != 0;
                if lane.t.to_bits() == single.t.to_bits() && lane.is_hit() == single.is_hit() {
                    if lane.is_hit() {
                        let again = tri_hit(&scene.tris[lane.prim as usize], &ray);
                        assert_eq!(
                            again.map(|h| (h.0.to_bits(), h.1.to_bits(), h.2.to_bits())),
                            Some((lane.t.to_bits(), lane.u.to_bits(), lane.v.to_bits())),
                            "{}: lane {lane:?} is not its prim's hit (scalar {single:?})\n  ray = {ray:?}",
                            ctx()
                        );
                        if lane.prim == single.prim {
                            assert_eq!(
                                lane,
                                single,
                                "{}: same prim, different u,v\n  ray = {ray:?}",
                                ctx()
                            );
                        }
                    }
                } else {
                    // Only the documented allowance can separate them; both must be explained.
                    let want = brute_closest(&scene.tris, &ray);
                    check_hit(&scene.tris, want, lane, &ray, &|| {
                        format!("{} (packet; scalar {single:?})", ctx())
                    });
                    check_hit(&scene.tris, want, single, &ray, &|| {
                        format!("{} (scalar; packet {lane:?})", ctx())
                    });
                }
                if lane_occ != single_occ {
                    let want = brute_any(&scene.tris, &ray);
                    check_occluded(&scene.tris, want, lane_occ, &ray, &|| {
                        format!("{} occluded8", ctx())
                    });
                    check_occluded(&scene.tris, want, single_occ, &ray, &|| {
                        format!("{} occluded1", ctx())
                    });
                }
            }
        }
    }
    let used = allowance_used() - used_before;
    assert!(
        used * 100 <= checks.max(1) * max_pct,
        "{} / {set}: allowance used {used} of {checks} lane checks",
        scene.name
    );
    assert!(checks > 0, "{} / {set}: no active lanes", scene.name);
    (checks / 2, lanes_hit)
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
        check_packets(scene, &packet_variants(rays, seed + 10), name, 1);
    }
    let segs = segments(tris, &sets[0].1[..n / 4], seed + 7);
    check_packets(scene, &packet_variants(&segs, seed + 11), "segments", 5);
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
        1,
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
    let (lanes, hit) = check_packets(&s, &packets(&primary), "primary", 1);
    assert!(
        hit * 5 > lanes,
        "sphere fills too little of the image: {hit}/{lanes}"
    );
    check_packets(&s, &packet_variants(&primary, 1), "primary variants", 1);
    // From the centre at shared vertices and edges: every valid lane hits.
    let inside = bdpm_core::geometry::Aabb {
        min: [0.1, -0.2, 0.3],
        max: [0.1, -0.2, 0.3],
    };
    let rays = at_shared_features(&s.tris, inside, 2000, 2);
    check_packets(&s, &packets(&rays), "centre->shared", 1);
    generic_packet_sets(&s, 1.0, 1600, 10);
}

#[test]
fn cornell_packets() {
    let s = scene("cornell", mesh::cornell_box_classic());
    let cam = Pinhole::look_at(
        [278.0, 273.0, -800.0],
        [278.0, 273.0, 0.0],
        [0.0, 1.0, 0.0],
        39.3,
    );
    let primary = cam.primary_rays(64, 64);
    let (lanes, hit) = check_packets(&s, &packets(&primary), "primary", 1);
    assert!(
        hit * 10 > lanes * 9,
        "the Cornell box fills the image: {hit}/{lanes}"
    );
    check_packets(&s, &packet_variants(&primary, 3), "primary variants", 1);
    // An axis-aligned camera inside the box: centre-row/column rays have zero components.
    let mut axis = Vec::new();
    for (i, d) in AXES.iter().enumerate() {
        for k in 0..16 {
            let o = [100.0 + 20.0 * k as f32, 0.0 + 30.0 * (i as f32), 279.6];
            axis.push(Ray::new(o, *d));
        }
    }
    check_packets(&s, &packets(&axis), "axis packets", 1);
    generic_packet_sets(&s, 600.0, 2400, 20);
}

#[test]
fn soup_packets() {
    let s = scene("soup(2000, 0.03)", mesh::random_soup(2000, 0.03, 21));
    let cam = Pinhole::look_at([0.5, 0.5, -1.5], [0.5, 0.5, 0.5], [0.0, 1.0, 0.0], 50.0);
    let primary = cam.primary_rays(48, 32);
    check_packets(&s, &packet_variants(&primary, 4), "primary variants", 1);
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
    check_packets(&s, &pkts, "1-2 active lanes", 1);
}
