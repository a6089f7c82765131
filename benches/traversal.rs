//! Ray traversal throughput: our kernels against obvhs's own `Bvh2` and `CwBvh` traversal on
//! the same rays in the same run, one criterion group per mesh (`docs/scenes.md`):
//! (a) icosahedron subdivided 8 times (1,310,720 triangles), (b) 10⁶ random small triangles,
//! (c) the 32-triangle classic Cornell box; coherent primary rays (1024×1024, 45° FOV, 4×2
//! tiles) and incoherent rays (2¹⁸, origins uniform in the bounds, directions uniform).
//! Throughput is in rays ("elements") per second. Single thread. Also BVH build time.
//!
//! With `--features embree` (needs `apt-get install libembree-dev`), Embree 3.13's
//! `rtcIntersect1/8/16` and `rtcOccluded1/8/16` on the same rays (the `embree *` kernels of
//! `Kernel::ALL`: 8-ray packets are ours, 16-ray packets 4×4 tiles of the same primary rays),
//! and in `build/*` Embree's `RTC_BUILD_QUALITY_HIGH` and `MEDIUM` builds of the same
//! triangles: the wall time of `rtcCommitScene` alone, on a device with `threads=1` (obvhs's
//! build is single-threaded too).
//!
//! Run: `cargo bench -p bdpm-benches --bench traversal [--features embree]` (add
//! `RUSTFLAGS="-C target-cpu=native"` for the AVX build). `BDPM_BENCH_MESHES=cornell,soup`
//! restricts the meshes.

use std::hint::black_box;
use std::time::Duration;

use bdpm_host::accel::{BuildQuality, Bvh, WideBvh, to_obvhs_triangles};
use bdpm_host::bench_rays::{Kernel, MeshChoice, RayKind, Setup, mesh_and_camera, trace_range};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

const INCOHERENT_RAYS: usize = 1 << 18;

fn meshes() -> Vec<(&'static str, MeshChoice)> {
    let wanted =
        std::env::var("BDPM_BENCH_MESHES").unwrap_or_else(|_| "sphere,soup,cornell".into());
    [
        ("sphere", MeshChoice::Sphere),
        ("soup", MeshChoice::Soup),
        ("cornell", MeshChoice::Cornell),
    ]
    .into_iter()
    .filter(|(n, _)| wanted.split(',').any(|w| w == *n))
    .collect()
}

fn traversal(c: &mut Criterion) {
    for (name, mesh) in meshes() {
        for kind in [RayKind::Primary, RayKind::Incoherent] {
            let setup = Setup::new(&mesh, kind, 1024, INCOHERENT_RAYS, BuildQuality::Medium)
                .unwrap_or_else(|e| panic!("bench set-up for {name}: {e}"));
            let view = setup.bvh.view().unwrap_or_else(|e| panic!("{e}"));
            let wide = setup.wide.view().unwrap_or_else(|e| panic!("{e}"));
            let kind_name = match kind {
                RayKind::Primary => "primary",
                RayKind::Incoherent => "incoherent",
            };
            let mut g = c.benchmark_group(format!("traversal/{name}/{kind_name}"));
            g.throughput(Throughput::Elements(setup.rays.len() as u64));
            g.sample_size(10);
            g.warm_up_time(Duration::from_millis(500));
            g.measurement_time(Duration::from_secs(3));
            for k in Kernel::ALL {
                g.bench_function(k.name(), |b| {
                    b.iter(|| {
                        black_box(trace_range(&setup, &view, &wide, k, 0..setup.packets.len()))
                    })
                });
            }
            g.finish();
        }
    }
}

fn build(c: &mut Criterion) {
    for (name, mesh) in meshes() {
        let (tris, _) = mesh_and_camera(&mesh).unwrap_or_else(|e| panic!("{e}"));
        let mut g = c.benchmark_group(format!("build/{name}"));
        g.throughput(Throughput::Elements(tris.len() as u64));
        g.sample_size(10);
        g.warm_up_time(Duration::from_millis(200));
        g.measurement_time(Duration::from_secs(3));
        g.bench_function("bdpm Bvh (obvhs medium + reorder)", |b| {
            b.iter(|| black_box(Bvh::build(&tris, BuildQuality::Medium).map(|b| b.nodes.len())))
        });
        let bvh = Bvh::build(&tris, BuildQuality::Medium).unwrap_or_else(|e| panic!("{e}"));
        g.bench_function("bdpm WideBvh collapse", |b| {
            b.iter(|| black_box(WideBvh::from_bvh2(&bvh).map(|w| w.nodes.len())))
        });
        let otris = to_obvhs_triangles(&tris);
        g.bench_function("obvhs build_cwbvh_from_tris medium", |b| {
            b.iter(|| {
                let mut t = Duration::default();
                black_box(
                    obvhs::cwbvh::builder::build_cwbvh_from_tris(
                        &otris,
                        BuildQuality::Medium.params(),
                        &mut t,
                    )
                    .nodes
                    .len(),
                )
            })
        });
        #[cfg(feature = "embree")]
        for quality in [
            bdpm_host::embree::Quality::High,
            bdpm_host::embree::Quality::Medium,
        ] {
            let threads = bdpm_host::bench_rays::EMBREE_BUILD_THREADS;
            g.bench_function(
                format!(
                    "embree {} build (rtcCommitScene, threads={threads})",
                    quality.name()
                ),
                |b| {
                    // Only the commit is timed: not the device, not the copy of the vertices.
                    b.iter_custom(|iters| {
                        (0..iters)
                            .map(|_| {
                                bdpm_host::embree::Scene::build(&tris, quality, threads)
                                    .map(|s| s.build_time())
                                    .unwrap_or_else(|e| panic!("{e}"))
                            })
                            .sum()
                    })
                },
            );
        }
        g.finish();
    }
}

criterion_group!(benches, traversal, build);
criterion_main!(benches);
