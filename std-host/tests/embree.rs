//! Embree's six kernels against bdpm's `WideBvhView::intersect1`, ray by ray, on the Cornell
//! box and a small icosphere with primary and incoherent rays; and the harness's hit counts
//! (every kernel of `Kernel::ALL`, ranges split as `measure` splits them). Only with the
//! `embree` feature: `cargo test --release -p bdpm-host --features embree --test embree`.
//!
//! Agreement: the same hit or miss for every ray, except rays within 1e-5 (in barycentric
//! coordinates, i.e. relative to the triangle's heights) of an edge of the triangle that the
//! hitting side reports — there bdpm's watertight test and Embree's may differ; where both
//! hit, the same `primID` (Embree's input index = bdpm's `Hit::prim`, the caller's index) or
//! the same `t` within 1e-4 relative. The counts are printed (`--nocapture`).
#![cfg(feature = "embree")]

use bdpm_core::bvh::{StackEntry, WideBvhView};
use bdpm_core::geometry::{Ray, Triangle};
use bdpm_host::accel::{BuildQuality, Bvh, WideBvh};
use bdpm_host::bench_rays::{Kernel, MeshChoice, RayKind, Setup, measure, trace_range};
use bdpm_host::embree::{Coherence, EmbreeError, Quality, RaySet, Scene};
use bdpm_host::rays::{Pinhole, incoherent_rays, pairs16_consecutive, pairs16_tiles};

const SIDE: u32 = 512;
const INCOHERENT: usize = 1 << 17;
const EDGE: f64 = 1e-5;
const T_REL: f32 = 1e-4;

/// The smallest barycentric coordinate of `o + t·d` on `tri` (computed in f64): its distance
/// to the nearest edge line over the height of the triangle on that edge.
fn edge_closeness(tri: &Triangle, ray: &Ray, t: f32) -> f64 {
    let f = |v: [f32; 3]| v.map(f64::from);
    let (a, b, c) = (f(tri.v0), f(tri.v1), f(tri.v2));
    let (o, d) = (f(ray.origin), f(ray.dir));
    let p = [0, 1, 2].map(|k| o[k] + f64::from(t) * d[k]);
    let sub = |x: [f64; 3], y: [f64; 3]| [x[0] - y[0], x[1] - y[1], x[2] - y[2]];
    let cross = |x: [f64; 3], y: [f64; 3]| {
        [
            x[1] * y[2] - x[2] * y[1],
            x[2] * y[0] - x[0] * y[2],
            x[0] * y[1] - x[1] * y[0],
        ]
    };
    let dot = |x: [f64; 3], y: [f64; 3]| x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
    let n = cross(sub(b, a), sub(c, a));
    let nn = dot(n, n);
    if nn == 0.0 {
        return 0.0;
    }
    let l0 = dot(cross(sub(c, b), sub(p, b)), n) / nn;
    let l1 = dot(cross(sub(a, c), sub(p, c)), n) / nn;
    let l2 = dot(cross(sub(b, a), sub(p, a)), n) / nn;
    l0.min(l1).min(l2)
}

#[derive(Debug, Default)]
struct Counts {
    rays: usize,
    hits: usize,
    /// Hit on one side, miss on the other, near an edge of the hit triangle (allowed).
    hit_miss_at_edge: usize,
    /// Hit on one side, miss on the other, elsewhere (not allowed).
    hit_miss: usize,
    /// Both hit: another triangle at the same `t` (allowed).
    other_prim_same_t: usize,
    /// Both hit: another triangle at another `t` (not allowed).
    disagree: usize,
    /// Both hit the same triangle: the largest difference of `t` over `max(t, |origin|∞)` (the
    /// scale of the hit point's rounding; unit directions).
    max_t_err: f32,
}

struct Case {
    name: &'static str,
    tris: Vec<Triangle>,
    rays: Vec<Ray>,
    pairs16: Vec<[u32; 2]>,
    coherence: Coherence,
}

fn cases() -> Vec<Case> {
    let cornell = bdpm_host::scene::builtin::cornell_box_classic();
    let cornell_cam = Pinhole::look_at(
        [278.0, 273.0, -800.0],
        [278.0, 273.0, -799.0],
        [0.0, 1.0, 0.0],
        39.3077,
    );
    let sphere = bdpm_host::mesh::icosphere(4, 1.0, [0.0; 3]);
    let sphere_cam = Pinhole::look_at([0.0, 0.0, -3.0], [0.0; 3], [0.0, 1.0, 0.0], 45.0);
    let mut out = Vec::new();
    for (name, tris, cam) in [
        ("cornell", cornell, cornell_cam),
        ("icosphere(4)", sphere, sphere_cam),
    ] {
        let primary = cam.primary_rays(SIDE, SIDE);
        let incoherent = incoherent_rays(bdpm_host::mesh::bounds(&tris), INCOHERENT, 7);
        let n_inc = incoherent.len().div_ceil(8);
        out.push(Case {
            name,
            tris: tris.clone(),
            rays: primary,
            pairs16: pairs16_tiles(SIDE, SIDE),
            coherence: Coherence::Coherent,
        });
        out.push(Case {
            name,
            tris,
            rays: incoherent,
            pairs16: pairs16_consecutive(n_inc),
            coherence: Coherence::Incoherent,
        });
    }
    out
}

#[test]
fn every_embree_kernel_agrees_with_wide_intersect1_per_ray()
-> Result<(), Box<dyn std::error::Error>> {
    for case in cases() {
        let bvh = Bvh::build(&case.tris, BuildQuality::Medium)?;
        let wide = WideBvh::from_bvh2(&bvh)?;
        let view: WideBvhView<'_> = wide.view()?;
        let mut stack = vec![StackEntry::default(); view.stack_len()];
        let reference: Vec<_> = case
            .rays
            .iter()
            .map(|r| view.intersect1(r, &mut stack))
            .collect();
        let scene = Scene::build(&case.tris, Quality::High, 1)?;
        let sets = [
            ("1", RaySet::singles(&case.rays)?),
            ("8", RaySet::packets8(&case.rays)?),
            ("16", RaySet::packets16(&case.rays, &case.pairs16)?),
        ];
        let n = case.rays.len();
        // Embree's single-ray closest hit, to place an occlusion that bdpm misses.
        let (mut prim1, mut t1) = (vec![0; n], vec![0.0; n]);
        scene.intersect_into(&sets[0].1, case.coherence, &mut prim1, &mut t1)?;
        for (width, set) in &sets {
            assert_eq!(set.rays(), n);
            let (mut prim, mut t) = (vec![0; n], vec![0.0; n]);
            let hits = scene.intersect_into(set, case.coherence, &mut prim, &mut t)?;
            let mut occluded = vec![false; n];
            let occluded_hits = scene.occluded_into(set, case.coherence, &mut occluded)?;
            assert_eq!(hits, prim.iter().filter(|&&p| p != u32::MAX).count() as u64);
            assert_eq!(
                occluded_hits,
                occluded.iter().filter(|&&o| o).count() as u64
            );
            let (mut ci, mut co) = (Counts::default(), Counts::default());
            for (i, (r, ray)) in reference.iter().zip(&case.rays).enumerate() {
                // Closest hit.
                ci.rays += 1;
                let ehit = prim[i] != u32::MAX;
                ci.hits += usize::from(ehit);
                if ehit != r.is_hit() {
                    let (p, tt) = if ehit { (prim[i], t[i]) } else { (r.prim, r.t) };
                    if edge_closeness(&case.tris[p as usize], ray, tt) < EDGE {
                        ci.hit_miss_at_edge += 1;
                    } else {
                        ci.hit_miss += 1;
                    }
                } else if ehit && prim[i] == r.prim {
                    let scale = ray.origin.iter().fold(r.t.abs(), |m, c| m.max(c.abs()));
                    ci.max_t_err = ci.max_t_err.max((t[i] - r.t).abs() / scale);
                } else if ehit {
                    if (t[i] - r.t).abs() <= T_REL * r.t.abs().max(f32::MIN_POSITIVE) {
                        ci.other_prim_same_t += 1;
                    } else {
                        ci.disagree += 1;
                    }
                }
                // Occlusion (tmax = ∞: occluded = any hit).
                co.rays += 1;
                co.hits += usize::from(occluded[i]);
                if occluded[i] != r.is_hit() {
                    let near = if r.is_hit() {
                        edge_closeness(&case.tris[r.prim as usize], ray, r.t) < EDGE
                    } else {
                        prim1[i] != u32::MAX
                            && edge_closeness(&case.tris[prim1[i] as usize], ray, t1[i]) < EDGE
                    };
                    if near {
                        co.hit_miss_at_edge += 1;
                    } else {
                        co.hit_miss += 1;
                    }
                }
            }
            let kind = match case.coherence {
                Coherence::Coherent => "primary",
                Coherence::Incoherent => "incoherent",
            };
            println!("{} {kind}: embree intersect{width}: {ci:?}", case.name);
            println!("{} {kind}: embree occluded{width}: {co:?}", case.name);
            for (what, c) in [("intersect", &ci), ("occluded", &co)] {
                assert_eq!(
                    (c.hit_miss, c.disagree),
                    (0, 0),
                    "{} {kind}: embree {what}{width}: {c:?}",
                    case.name
                );
            }
        }
    }
    Ok(())
}

#[test]
fn harness_hit_counts_agree_and_splits_cover_each_ray_once()
-> Result<(), Box<dyn std::error::Error>> {
    for kind in [RayKind::Primary, RayKind::Incoherent] {
        // Side 256: 128 rows of 4×2 tiles, all paired; side 38: 19 rows of 10 tiles (the
        // last column clamped), the last row with no partner.
        for side in [256, 38] {
            let setup = Setup::new(
                &MeshChoice::Cornell,
                kind,
                side,
                40_003,
                BuildQuality::Medium,
            )?;
            let view = setup.bvh.view()?;
            let wide = setup.wide.view()?;
            let n = setup.packets.len();
            let full = trace_range(&setup, &view, &wide, Kernel::Wide1, 0..n);
            for k in Kernel::ALL {
                assert_eq!(
                    trace_range(&setup, &view, &wide, k, 0..n),
                    full,
                    "{} {kind:?} side {side}",
                    k.name()
                );
                // Uneven splits, as `measure` makes with 1–3 threads and by hand.
                for parts in [vec![0, n / 3, n / 2 + 1, n], vec![0, 1, n - 1, n]] {
                    let sum: u64 = parts
                        .windows(2)
                        .map(|w| trace_range(&setup, &view, &wide, k, w[0]..w[1]))
                        .sum();
                    assert_eq!(sum, full, "{} {kind:?} side {side} {parts:?}", k.name());
                }
                for threads in [2, 3] {
                    assert_eq!(measure(&setup, k, threads, 1)?.hits, full, "{}", k.name());
                }
            }
        }
    }
    Ok(())
}

#[test]
fn bad_packets_and_outputs_are_typed_errors() -> Result<(), Box<dyn std::error::Error>> {
    let tris = bdpm_host::mesh::icosphere(1, 1.0, [0.0; 3]);
    let rays = incoherent_rays(bdpm_host::mesh::bounds(&tris), 20, 1);
    // 20 rays = 3 packets of 8: packet 3 does not exist.
    assert!(matches!(
        RaySet::packets16(&rays, &[[0, 3]]),
        Err(EmbreeError::Lane { packet: 0, .. })
    ));
    let scene = Scene::build(&tris, Quality::Medium, 1)?;
    let set = RaySet::singles(&rays)?;
    let (mut prim, mut t) = (vec![0; 19], vec![0.0; 20]);
    let e = scene.intersect_into(&set, Coherence::Incoherent, &mut prim, &mut t);
    assert!(matches!(
        e,
        Err(EmbreeError::OutputLength { got: 19, want: 20 })
    ));
    // Ranges past the set are clamped.
    assert_eq!(
        scene.intersect(&set, 0..1000, Coherence::Incoherent),
        scene.intersect(&set, 0..20, Coherence::Incoherent)
    );
    assert_eq!(scene.intersect(&set, 30..40, Coherence::Incoherent), 0);
    assert!(scene.build_time() <= std::time::Duration::from_secs(60));
    assert_eq!(scene.info().version_string().split('.').next(), Some("3"));
    Ok(())
}
