//! One BDPM iteration on `svcm-point` at 512×512, single thread: the photon pass
//! (512² = 262 144 light paths, as SmallVCM traces one light path per pixel), the two grid
//! builds, the camera pass (one sample per pixel, fixed BDD 1), and the whole iteration —
//! and, in the same run, the reference path tracer's pass over the same pixels as the
//! baseline. Throughputs are paths per second; the share of each pass follows from the
//! per-pass times.
//!
//! Groups: `render/svcm-point-512/{light_pass,grid_build,camera_pass,camera_pass_fixed_bdd2,
//! camera_pass_optimal_box,iteration,path_tracer}` — the mixed pass against fixed BDD 1 and 2
//! gives the weight solver's share.
//! Run: `cargo bench -p bdpm-benches --bench render` (about 2 minutes here).

use std::hint::black_box;
use std::time::Duration;

use bdpm_core::mis::Strategy;
use bdpm_core::photon::PhotonKind;
use bdpm_core::rng::Domain;
use bdpm_core::transport::mixed::density_ratio;
use bdpm_core::transport::{
    AreaDirect, CameraConfig, FrozenMap, LightPathConfig, Mixing, PhotonMaps, path_trace_sample,
    trace_camera_sample,
};
use bdpm_host::accel::BuildQuality;
use bdpm_host::render::{
    FrozenStore, GridStorage, Prepared, RenderSettings, camera_pass, trace_light_pass,
};
use bdpm_host::scene::Scene;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

const RADIUS: f32 = 0.01;

fn bench(c: &mut Criterion) {
    let scene = Scene::builtin("svcm-point").unwrap();
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    let pixels = u64::from(scene.desc.camera.width) * u64::from(scene.desc.camera.height);
    let mut settings = RenderSettings::from_scene(&scene);
    settings.light_paths = pixels;
    settings.threads = 1;
    settings.radius = RADIUS;
    settings.iterations = Some(1);
    let light_cfg = LightPathConfig {
        direct_delta: false,
        direct_area: false,
        caustic: true,
        diffuse: true,
    };
    let mut g = c.benchmark_group("render/svcm-point-512");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(12))
        .warm_up_time(Duration::from_secs(2));
    prepared
        .with_view(|sv| {
            g.throughput(Throughput::Elements(pixels));
            g.bench_function("light_pass", |b| {
                b.iter(|| {
                    black_box(
                        trace_light_pass(sv, &light_cfg, 1, Domain::LightPath, 0, pixels, 1)
                            .unwrap(),
                    )
                })
            });
            let (photons, stats, _) =
                trace_light_pass(sv, &light_cfg, 1, Domain::LightPath, 0, pixels, 1).unwrap();
            let (caustic, diffuse): (Vec<_>, Vec<_>) = photons
                .iter()
                .partition(|p| p.kind() != PhotonKind::Diffuse);
            println!(
                "svcm-point: {} light paths store {} photons ({} caustic, {} diffuse), {} rays",
                pixels,
                photons.len(),
                caustic.len(),
                diffuse.len(),
                stats.rays
            );
            g.throughput(Throughput::Elements(photons.len() as u64));
            g.bench_function("grid_build", |b| {
                b.iter(|| {
                    let mut cs = GridStorage::new(caustic.len());
                    let mut ds = GridStorage::new(diffuse.len());
                    let cg = cs.build(&caustic, RADIUS).unwrap();
                    let dg = ds.build(&diffuse, RADIUS).unwrap();
                    black_box((cg.stored(), dg.stored()))
                })
            });
            let mut cs = GridStorage::new(caustic.len());
            let mut ds = GridStorage::new(diffuse.len());
            let cg = cs.build(&caustic, RADIUS).unwrap();
            let dg = ds.build(&diffuse, RADIUS).unwrap();
            let maps = PhotonMaps {
                caustic: Some(&cg),
                diffuse: Some(&dg),
                radius: RADIUS,
                light_paths: pixels,
            };
            let cam_cfg = CameraConfig {
                bdd: 1,
                area_direct: AreaDirect::Nee,
            };
            let mut img = vec![[0.0f32; 3]; pixels as usize];
            g.throughput(Throughput::Elements(pixels));
            g.bench_function("camera_pass", |b| {
                b.iter(|| {
                    camera_pass(sv, &settings, 0, &mut img, |rng, ray, hit, wk| {
                        trace_camera_sample(
                            sv,
                            &maps,
                            &cam_cfg,
                            None,
                            rng,
                            ray,
                            Some(hit),
                            &mut wk.stack,
                            &mut wk.terms,
                        )
                        .unwrap_or([0.0; 3])
                    });
                    black_box(img[0])
                })
            });
            // The same pass mixing BDD 1 and 2 with the box-optimal weights (the
            // solver's cost), over a frozen map of the same size and r′ = 2r.
            let mut mixed = settings.clone();
            mixed.strategy = Strategy::OptimalBox;
            let mut store = FrozenStore::build(sv, &mixed).unwrap();
            let fr = store.radius;
            let fpaths = store.paths;
            let (fgrid, fcache) = store.map().unwrap();
            let mixing = Mixing {
                strategy: Strategy::OptimalBox,
                frozen: FrozenMap {
                    grid: &fgrid,
                    cache: fcache,
                    radius: fr,
                    light_paths: fpaths,
                    e0: sv.emission.total(),
                    area_direct: AreaDirect::Nee,
                },
                nu: density_ratio(pixels, RADIUS, fpaths, fr),
                origin_memo: None,
                continuation: bdpm_core::transport::mixed::Continuation::Always,
                cache: None,
            };
            g.bench_function("camera_pass_optimal_box", |b| {
                b.iter(|| {
                    camera_pass(sv, &settings, 0, &mut img, |rng, ray, hit, wk| {
                        trace_camera_sample(
                            sv,
                            &maps,
                            &cam_cfg,
                            Some(&mixing),
                            rng,
                            ray,
                            Some(hit),
                            &mut wk.stack,
                            &mut wk.terms,
                        )
                        .unwrap_or([0.0; 3])
                    });
                    black_box(img[0])
                })
            });
            let cam2 = CameraConfig { bdd: 2, ..cam_cfg };
            g.bench_function("camera_pass_fixed_bdd2", |b| {
                b.iter(|| {
                    camera_pass(sv, &settings, 0, &mut img, |rng, ray, hit, wk| {
                        trace_camera_sample(
                            sv,
                            &maps,
                            &cam2,
                            None,
                            rng,
                            ray,
                            Some(hit),
                            &mut wk.stack,
                            &mut wk.terms,
                        )
                        .unwrap_or([0.0; 3])
                    });
                    black_box(img[0])
                })
            });
            g.bench_function("path_tracer", |b| {
                b.iter(|| {
                    camera_pass(sv, &settings, 0, &mut img, |rng, ray, hit, wk| {
                        path_trace_sample(sv, rng, ray, Some(hit), &mut wk.stack)
                    });
                    black_box(img[0])
                })
            });
        })
        .unwrap();
    // A whole iteration through the driver (light pass, split, grids, camera pass, accumulate).
    g.throughput(Throughput::Elements(pixels));
    g.bench_function("iteration", |b| {
        b.iter(|| black_box(prepared.render(&settings, |_| {}).unwrap().stats.iterations))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
