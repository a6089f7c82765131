//! The fixed-BDD renderer against known answers. Every test is statistical in the
//! same way: R renders with seeds 1..=R (independent keyed streams), one number per render
//! (the mean luminance over a pixel window), and the tolerance is `K_SIGMA` standard errors
//! of the mean over the R renders, plus, where the scene has one, a stated systematic
//! allowance (tessellation of a sphere, kernel bias). Seeds are fixed, so the outcome is
//! reproducible; with K_SIGMA = 4 a correct renderer fails a given check with probability
//! ≈ 6·10⁻⁵ per fresh seed set.

use bdpm_core::sampling::lum;
use bdpm_core::transport::AreaDirect;
use bdpm_host::render::{Method, Prepared, RenderSettings};
use bdpm_host::scene::{
    CameraDesc, LightDesc, MaterialDesc, MaterialKind, MeshDesc, RenderDesc, Scene, SceneDesc,
    triangle_area,
};

const K_SIGMA: f64 = 4.0;

/// A pixel window `[x0, x1) × [y0, y1)`.
type Window = (u32, u32, u32, u32);

fn small(mut scene: Scene, side: u32) -> Scene {
    scene.desc.camera.width = side;
    scene.desc.camera.height = side;
    scene
}

/// Mean luminance over `window` of each of `runs` renders (seeds 1..=runs).
fn window_means(scene: &Scene, s: &RenderSettings, window: Window, runs: u64) -> Vec<f64> {
    let prepared = Prepared::new(scene, s.quality).unwrap();
    (1..=runs)
        .map(|seed| {
            let mut s = s.clone();
            s.seed = seed;
            let out = prepared.render(&s, |_| {}).unwrap();
            window_mean(&out.image, out.width, window)
        })
        .collect()
}

fn window_mean(img: &[[f32; 3]], w: u32, (x0, y0, x1, y1): Window) -> f64 {
    let mut sum = 0.0f64;
    for y in y0..y1 {
        for x in x0..x1 {
            sum += f64::from(lum(img[(y * w + x) as usize]));
        }
    }
    sum / f64::from((x1 - x0) * (y1 - y0))
}

/// Mean and standard error of the mean.
fn mean_se(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

fn settings(scene: &Scene, method: Method, photons: u64, iterations: u32) -> RenderSettings {
    let mut s = RenderSettings::from_scene(scene);
    s.method = method;
    s.light_paths = photons;
    s.iterations = Some(iterations);
    s.threads = 2;
    s
}

fn full(scene: &Scene) -> Window {
    (0, 0, scene.desc.camera.width, scene.desc.camera.height)
}

/// The furnace sphere's exact wall radiance: the irradiance of a sphere's interior is the
/// same everywhere for any Lambertian emission on its wall (cos θ_x cos θ_y / d² = 1/(4R²)),
/// so E = Φ/(A (1 − ā)) with ā the area-weighted albedo (the cap counts 0) and the camera,
/// which sees only wall of albedo a, sees L = a E/π (`docs/method.md` §7.2).
fn furnace_radiance(scene: &Scene) -> f64 {
    let (mut area, mut albedo_area, mut flux) = (0.0f64, 0.0f64, 0.0f64);
    let mut wall = 0.0f64;
    for (t, &m) in scene.triangles.iter().zip(&scene.material) {
        let a = f64::from(triangle_area(t));
        area += a;
        match scene.desc.materials[m as usize].kind {
            MaterialKind::Lambert { kd } => {
                albedo_area += f64::from(lum(kd)) * a;
                wall = f64::from(lum(kd));
            }
            MaterialKind::Emitter { radiance } => {
                flux += std::f64::consts::PI * a * f64::from(lum(radiance));
            }
            _ => unreachable!(),
        }
    }
    let e = flux / (area * (1.0 - albedo_area / area));
    wall * e / std::f64::consts::PI
}

/// Systematic allowance for the furnace sphere: the level-5 icosphere is an inscribed
/// polyhedron, not a sphere, so the uniform-irradiance identity holds only to the facets'
/// flatness (relative sagitta ≈ 10⁻⁴ per facet, summed over bounces): 0.3 % of the radiance.
const FURNACE_GEOMETRY: f64 = 0.003;

fn check(name: &str, measured: (f64, f64), expected: f64, allowance: f64) {
    let (m, se) = measured;
    let tol = K_SIGMA * se + allowance;
    eprintln!(
        "{name}: measured {m:.6} ± {se:.6} (se), expected {expected:.6}, |diff| {:.6}, tolerance {tol:.6}",
        (m - expected).abs()
    );
    assert!(
        (m - expected).abs() <= tol,
        "{name}: measured {m} ± {se}, expected {expected}, tolerance {tol}"
    );
}

#[test]
fn furnace_sphere_radiance_is_exact_for_every_bdd_and_owner() {
    let scene = small(Scene::builtin("furnace-sphere").unwrap(), 32);
    let expected = furnace_radiance(&scene);
    for (bdd, owner) in [
        (1, AreaDirect::Nee),
        (2, AreaDirect::Nee),
        (3, AreaDirect::Nee),
        (1, AreaDirect::Photons),
    ] {
        let mut s = settings(&scene, Method::Bdpm, 20_000, 2);
        s.bdd = bdd;
        s.area_direct = owner;
        let v = window_means(&scene, &s, full(&scene), 10);
        check(
            &format!("furnace BDD {bdd} {owner:?}"),
            mean_se(&v),
            expected,
            FURNACE_GEOMETRY * expected,
        );
    }
    let s = settings(&scene, Method::PathTracer, 0, 8);
    let v = window_means(&scene, &s, full(&scene), 10);
    check(
        "furnace path tracer",
        mean_se(&v),
        expected,
        FURNACE_GEOMETRY * expected,
    );
}

#[test]
fn bdd_m_and_m_plus_1_agree_on_the_two_albedo_sphere() {
    // No kernel bias here (uniform irradiance, a 3-D ball cuts πr² from the sphere), so
    // BDD = 1 and BDD = 2 estimate the same image (`docs/method.md` rule 1): compare the two
    // halves of the image separately (the camera looks down at the 0.1 hemisphere's pole
    // with a 90° field of view; the window is the whole image).
    let scene = small(Scene::builtin("two-albedo-sphere").unwrap(), 32);
    let mut means = Vec::new();
    for bdd in [1, 2] {
        let mut s = settings(&scene, Method::Bdpm, 20_000, 2);
        s.bdd = bdd;
        means.push(mean_se(&window_means(&scene, &s, full(&scene), 10)));
    }
    let ((m1, se1), (m2, se2)) = (means[0], means[1]);
    let se = (se1 * se1 + se2 * se2).sqrt();
    eprintln!("two-albedo BDD 1 {m1:.6} ± {se1:.6}, BDD 2 {m2:.6} ± {se2:.6}");
    assert!((m1 - m2).abs() <= K_SIGMA * se, "{m1} vs {m2} ± {se}");
    // And both equal the analytic a_bottom·E/π.
    check(
        "two-albedo BDD 1",
        means[0],
        furnace_radiance_lower(&scene),
        0.0 + FURNACE_GEOMETRY * m1,
    );
}

/// Wall radiance of the lower (a = 0.1) half of the two-albedo sphere.
fn furnace_radiance_lower(scene: &Scene) -> f64 {
    let (mut area, mut albedo_area, mut flux) = (0.0f64, 0.0f64, 0.0f64);
    let mut lower = f64::INFINITY;
    for (t, &m) in scene.triangles.iter().zip(&scene.material) {
        let a = f64::from(triangle_area(t));
        area += a;
        match scene.desc.materials[m as usize].kind {
            MaterialKind::Lambert { kd } => {
                albedo_area += f64::from(lum(kd)) * a;
                lower = lower.min(f64::from(lum(kd)));
            }
            MaterialKind::Emitter { radiance } => {
                flux += std::f64::consts::PI * a * f64::from(lum(radiance));
            }
            _ => unreachable!(),
        }
    }
    lower * flux / (area * (1.0 - albedo_area / area)) / std::f64::consts::PI
}

/// A 4 × 4 Lambertian square (kd 0.5) at z = 0 under a point light at height 1, seen from
/// above by a camera at height 3 looking down.
fn plane_scene() -> Scene {
    let desc = SceneDesc {
        name: "plane-under-point-light".into(),
        camera: CameraDesc {
            position: [0.0, 0.0, 3.0],
            forward: [0.0, 0.0, -1.0],
            up: [0.0, 1.0, 0.0],
            hfov_deg: 60.0,
            width: 32,
            height: 32,
        },
        materials: vec![MaterialDesc {
            name: "white".into(),
            kind: MaterialKind::Lambert { kd: [0.5; 3] },
        }],
        meshes: vec![MeshDesc {
            material: Some("white".into()),
            vertices: vec![
                [-2.0, -2.0, 0.0],
                [2.0, -2.0, 0.0],
                [2.0, 2.0, 0.0],
                [-2.0, 2.0, 0.0],
            ],
            triangles: Vec::new(),
            quads: vec![[0, 1, 2, 3]],
            ..MeshDesc::default()
        }],
        spheres: Vec::new(),
        lights: vec![LightDesc::Point {
            position: [0.3, -0.2, 1.0],
            intensity: [2.0; 3],
        }],
        render: RenderDesc {
            bdd: 1,
            radius: 0.05,
            photons: 10_000,
            iterations: 4,
        },
    };
    Scene::from_desc(desc, "test:plane", None, None).unwrap()
}

#[test]
fn diffuse_plane_under_a_point_light_matches_the_analytic_irradiance() {
    // L(p) = kd/π · I cos θ / d² at every plane point (one plane: no indirect light, so BDPM
    // at any BDD and the path tracer both see exactly L0). The expected window mean is the
    // analytic radiance averaged over each pixel's footprint (box filter, 8 × 8 points per
    // pixel; the midpoint rule's error is < 10⁻⁴ relative here).
    let scene = plane_scene();
    let cam = scene.core_camera().unwrap();
    let window: Window = (8, 8, 24, 24);
    let mut expected = 0.0f64;
    for y in window.1..window.3 {
        for x in window.0..window.2 {
            for sy in 0..8 {
                for sx in 0..8 {
                    let r = cam.ray(
                        x as f32 + (sx as f32 + 0.5) / 8.0,
                        y as f32 + (sy as f32 + 0.5) / 8.0,
                    );
                    let t = -r.origin[2] / r.dir[2];
                    let p = r.at(t);
                    let d = [0.3 - p[0], -0.2 - p[1], 1.0 - p[2]];
                    let d2 = f64::from(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
                    let cos = f64::from(d[2]) / d2.sqrt();
                    expected += 0.5 / std::f64::consts::PI * 2.0 * cos / d2;
                }
            }
        }
    }
    expected /= 64.0 * 16.0 * 16.0;
    for method in [Method::Bdpm, Method::PathTracer] {
        let s = settings(&scene, method, 10_000, 4);
        let v = window_means(&scene, &s, window, 8);
        check(
            &format!("plane {method:?}"),
            mean_se(&v),
            expected,
            1e-4 * expected,
        );
    }
}

#[test]
fn bdpm_matches_the_path_tracer_on_cornell_within_the_kernel_bias() {
    // `cornell` has an area light and no specular surface, so the path tracer (NEE + MIS)
    // sees all of its light. BDPM's mean differs from it by the kernel bias, which is
    // O(r²) for smooth irradiance: measured here as bias(r) ≈ (4/3)(mean(r) − mean(r/2))
    // (Richardson), and allowed in full on top of the noise.
    let scene = small(Scene::builtin("cornell").unwrap(), 32);
    let window = full(&scene);
    let pt = mean_se(&window_means(
        &scene,
        &settings(&scene, Method::PathTracer, 0, 16),
        window,
        8,
    ));
    let mut bd = Vec::new();
    for r in [10.0f32, 5.0] {
        let mut s = settings(&scene, Method::Bdpm, 20_000, 4);
        s.radius = r;
        bd.push(mean_se(&window_means(&scene, &s, window, 8)));
    }
    let bias = (4.0 / 3.0) * (bd[0].0 - bd[1].0).abs();
    let se_bias = (4.0 / 3.0) * (bd[0].1.powi(2) + bd[1].1.powi(2)).sqrt();
    let se = (pt.1.powi(2) + bd[0].1.powi(2)).sqrt();
    eprintln!(
        "cornell: PT {:.6} ± {:.6}; BDPM r=10 {:.6} ± {:.6}, r=5 {:.6} ± {:.6}; bias estimate {bias:.6} ± {se_bias:.6}",
        pt.0, pt.1, bd[0].0, bd[0].1, bd[1].0, bd[1].1
    );
    let tol = K_SIGMA * (se * se + se_bias * se_bias).sqrt() + bias;
    assert!(
        (bd[0].0 - pt.0).abs() <= tol,
        "BDPM {} vs PT {}: tolerance {tol}",
        bd[0].0,
        pt.0
    );
}

#[test]
fn photon_mapping_catches_the_caustic_the_path_tracer_misses() {
    // svcm-point's glass sphere (IOR 1.6, R 0.5) focuses the point light: its paraxial focus
    // is n R/(2(n − 1)) = 0.67 behind the centre along the light's direction, and the floor,
    // 0.55 along it, cuts the converging beam in a bright disc around the point where the
    // line light → centre meets the floor — just under the sphere's bottom, behind it as seen
    // from the scene camera. A path tracer cannot reach a point light through glass (the path
    // has a specular vertex right before a delta light), so there BDPM must be brighter by
    // many standard errors. For a clean view the camera is moved behind the sphere, looking
    // down at that spot through the gap under the sphere (20° field of view), and the floor
    // is made Lambertian (kd 0.5): the glossy floor sends most of the caustic along its
    // mirror direction, away from any one camera.
    let light = [0.0f32, -0.5, 1.0];
    let centre = [0.55831f32, 0.02453, -0.78002];
    let d = [0, 1, 2].map(|a| centre[a] - light[a]);
    let t = (-1.28002 - light[2]) / d[2];
    let spot = [0, 1, 2].map(|a| light[a] + t * d[a]);
    let mut desc = Scene::builtin("svcm-point").unwrap().desc;
    for m in &mut desc.materials {
        if matches!(m.kind, MaterialKind::Phong { .. }) {
            m.kind = MaterialKind::Lambert { kd: [0.5; 3] };
        }
    }
    let eye = [0.9f32, 1.2, -0.9];
    desc.camera = CameraDesc {
        position: eye,
        forward: [0, 1, 2].map(|a| spot[a] - eye[a]),
        up: [0.0, 0.0, 1.0],
        hfov_deg: 20.0,
        width: 32,
        height: 32,
    };
    let scene = Scene::from_desc(desc, "test:svcm-point-caustic-view", None, None).unwrap();
    let window: Window = (12, 12, 20, 20);
    let mut s = settings(&scene, Method::Bdpm, 50_000, 4);
    s.radius = 0.02;
    let bd = mean_se(&window_means(&scene, &s, window, 6));
    let pt = mean_se(&window_means(
        &scene,
        &settings(&scene, Method::PathTracer, 0, 16),
        window,
        6,
    ));
    let se = (bd.1 * bd.1 + pt.1 * pt.1).sqrt();
    eprintln!(
        "caustic spot {spot:?}: BDPM {:.4} ± {:.4}, PT {:.4} ± {:.4}",
        bd.0, bd.1, pt.0, pt.1
    );
    assert!(bd.0 - pt.0 > 5.0 * se, "no caustic: BDPM {bd:?} PT {pt:?}");
}

#[test]
fn one_thread_and_two_threads_give_the_same_bits() {
    let scene = small(Scene::builtin("svcm-point").unwrap(), 48);
    let prepared = Prepared::new(&scene, bdpm_host::accel::BuildQuality::Medium).unwrap();
    for method in [Method::Bdpm, Method::PathTracer] {
        let mut s = settings(&scene, method, 9_000, 2);
        s.threads = 1;
        let a = prepared.render(&s, |_| {}).unwrap();
        s.threads = 2;
        let b = prepared.render(&s, |_| {}).unwrap();
        s.threads = 3;
        let c = prepared.render(&s, |_| {}).unwrap();
        let bits = |img: &[[f32; 3]]| {
            img.iter()
                .flat_map(|p| p.map(f32::to_bits))
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&a.image), bits(&b.image), "{method:?}: 1 vs 2 threads");
        assert_eq!(bits(&a.image), bits(&c.image), "{method:?}: 1 vs 3 threads");
        assert!(a.image.iter().any(|p| lum(*p) > 0.0));
        if method == Method::Bdpm {
            assert_eq!(a.stats.photons_by_kind, b.stats.photons_by_kind);
        }
    }
}

#[test]
fn a_diffuse_only_scene_allocates_no_caustic_storage() {
    let scene = small(Scene::builtin("cornell").unwrap(), 16);
    let prepared = Prepared::new(&scene, bdpm_host::accel::BuildQuality::Medium).unwrap();
    let out = prepared
        .render(&settings(&scene, Method::Bdpm, 5_000, 1), |_| {})
        .unwrap();
    assert_eq!(out.stats.photons_by_kind[1], 0);
    assert_eq!(out.stats.caustic_map_bytes, 0);
    assert!(out.stats.diffuse_map_bytes > 0);
    assert!(out.stats.left_out.iter().any(|l| l.contains("caustic")));
    // svcm-point does need it.
    let scene = small(Scene::builtin("svcm-point").unwrap(), 16);
    let prepared = Prepared::new(&scene, bdpm_host::accel::BuildQuality::Medium).unwrap();
    let out = prepared
        .render(&settings(&scene, Method::Bdpm, 5_000, 1), |_| {})
        .unwrap();
    assert!(out.stats.photons_by_kind[1] > 0 && out.stats.caustic_map_bytes > 0);
}

#[test]
fn photon_chunks_are_retraced_not_dropped() {
    // Many photons per path (a furnace of albedo 0.95: ≈ 17 per path): the first buffer guess (4 per path) is
    // exceeded, the chunk is retraced at the exact size, and the result equals a run whose
    // photon count is the same for any thread count.
    let mut desc = Scene::builtin("furnace-sphere").unwrap().desc;
    desc.materials[0].kind = MaterialKind::Lambert { kd: [0.95; 3] };
    desc.camera.width = 8;
    desc.camera.height = 8;
    let scene = Scene::from_desc(desc, "test:bright-furnace", None, None).unwrap();
    let prepared = Prepared::new(&scene, bdpm_host::accel::BuildQuality::Medium).unwrap();
    let mut s = settings(&scene, Method::Bdpm, 10_000, 1);
    s.threads = 1;
    let a = prepared.render(&s, |_| {}).unwrap();
    s.threads = 2;
    let b = prepared.render(&s, |_| {}).unwrap();
    assert!(a.stats.retraced_chunks > 0, "{:?}", a.stats);
    assert_eq!(a.stats.light.photons, b.stats.light.photons);
    assert_eq!(
        a.stats.light.photons,
        a.stats.photons_by_kind.iter().sum::<u64>()
    );
}

#[test]
fn bad_settings_and_arrays_are_refused() {
    use bdpm_core::scene::{NO_LIGHT, SceneArrays, SceneView, SceneViewError};
    let scene = small(Scene::builtin("cornell").unwrap(), 8);
    let good = RenderSettings::from_scene(&scene);
    assert!(good.validate().is_ok());
    let cases: Vec<(RenderSettings, &str)> = vec![
        (
            RenderSettings {
                bdd: 0,
                ..good.clone()
            },
            "bdd 0",
        ),
        (
            RenderSettings {
                radius: 0.0,
                ..good.clone()
            },
            "radius 0",
        ),
        (
            RenderSettings {
                radius: f32::NAN,
                ..good.clone()
            },
            "radius NaN",
        ),
        (
            RenderSettings {
                alpha: 2.0,
                ..good.clone()
            },
            "alpha 2",
        ),
        (
            RenderSettings {
                light_paths: 0,
                ..good.clone()
            },
            "photons 0",
        ),
        (
            RenderSettings {
                samples_per_pixel: 0,
                ..good.clone()
            },
            "spp 0",
        ),
        (
            RenderSettings {
                threads: 0,
                ..good.clone()
            },
            "threads 0",
        ),
        (
            RenderSettings {
                iterations: Some(0),
                ..good.clone()
            },
            "iterations 0",
        ),
        (
            RenderSettings {
                iterations: None,
                time: None,
                ..good.clone()
            },
            "no budget",
        ),
    ];
    let prepared = Prepared::new(&scene, bdpm_host::accel::BuildQuality::Medium).unwrap();
    for (s, msg) in cases {
        let e = s.validate().unwrap_err().to_string();
        assert!(e.starts_with(msg), "{e} should name {msg}");
        // The driver refuses them too, before any work.
        assert_eq!(
            prepared
                .render(&s, |_| panic!("ran"))
                .unwrap_err()
                .to_string(),
            e
        );
    }
    // SceneView::new checks lengths and indices.
    let view = prepared.wide.view().unwrap();
    let cam = scene.core_camera().unwrap();
    let n = scene.triangles.len();
    let bsdfs = scene.core_bsdfs();
    let lights = scene.core_lights();
    let no_light = vec![NO_LIGHT; n];
    let mut c1 = vec![0.0; lights.len()];
    let mut c2 = vec![0.0; lights.len()];
    let arrays = SceneArrays {
        triangles: &scene.triangles,
        shading_normals: &scene.normals[..n - 1],
        material: &scene.material,
        bsdfs: &bsdfs,
        lights: &lights,
        light_of_triangle: &no_light,
    };
    match SceneView::new(
        &view,
        arrays,
        cam,
        &mut c1,
        &mut c2,
        &mut vec![bdpm_core::light::ResolvedLight::default(); 8],
    ) {
        Err(SceneViewError::Capacity(e)) => assert_eq!((e.needed, e.available), (n, n - 1)),
        other => panic!("{other:?}"),
    }
    let mut bad_material = scene.material.clone();
    bad_material[3] = bsdfs.len() as u32;
    let arrays = SceneArrays {
        shading_normals: &scene.normals,
        material: &bad_material,
        ..arrays
    };
    match SceneView::new(
        &view,
        arrays,
        cam,
        &mut c1,
        &mut c2,
        &mut vec![bdpm_core::light::ResolvedLight::default(); 8],
    ) {
        Err(SceneViewError::Material { triangle: 3, .. }) => {}
        other => panic!("{other:?}"),
    }
    let mut bad_light = no_light.clone();
    bad_light[5] = lights.len() as u32;
    let arrays = SceneArrays {
        material: &scene.material,
        light_of_triangle: &bad_light,
        ..arrays
    };
    match SceneView::new(
        &view,
        arrays,
        cam,
        &mut c1,
        &mut c2,
        &mut vec![bdpm_core::light::ResolvedLight::default(); 8],
    ) {
        Err(SceneViewError::Light { triangle: 5, .. }) => {}
        other => panic!("{other:?}"),
    }
    let mut short = vec![0.0; lights.len() - 1];
    let arrays = SceneArrays {
        light_of_triangle: &no_light,
        ..arrays
    };
    assert!(matches!(
        SceneView::new(
            &view,
            arrays,
            cam,
            &mut short,
            &mut c2,
            &mut vec![bdpm_core::light::ResolvedLight::default(); 8]
        ),
        Err(SceneViewError::Capacity(_))
    ));
}

/// The kernel effect of the one-sided gather on a curved wall (docs/validation.md): a photon
/// that lands within r of z on a unit sphere, coming from an origin y nearer z's tangent plane
/// than where it landed, arrives from below z's tangent plane, where the one-sided BSDF at z
/// is 0, and is not counted. For uniform Lambertian illumination of the inside of a sphere
/// of radius R that loses a fraction (r/R)²/8 of the radiance gathered from photons whose
/// origin is on the wall near z (DIFFUSE photons); photons from a distant light (the cap at
/// the opposite pole) arrive steeply and lose nothing.
fn kernel_loss(r: f64) -> f64 {
    r * r / 8.0
}

#[test]
fn furnace_at_a_wide_radius_reads_its_value_less_the_stated_kernel_effect() {
    // r = 0.4 on the unit furnace sphere: the indirect part (a fraction ā of the radiance,
    // gathered from DIFFUSE photons whichever owner the cap's direct light has) is short by
    // (r/R)²/8 = 2 %, nothing else (no leak since the side rule). Tolerance: 4 standard
    // errors over 10 runs + the tessellation allowance.
    let scene = small(Scene::builtin("furnace-sphere").unwrap(), 32);
    let exact = furnace_radiance(&scene);
    let abar = {
        let (mut area, mut aa) = (0.0f64, 0.0f64);
        for (t, &m) in scene.triangles.iter().zip(&scene.material) {
            let a = f64::from(triangle_area(t));
            area += a;
            if let MaterialKind::Lambert { kd } = scene.desc.materials[m as usize].kind {
                aa += f64::from(lum(kd)) * a;
            }
        }
        aa / area
    };
    for owner in [AreaDirect::Nee, AreaDirect::Photons] {
        let mut s = settings(&scene, Method::Bdpm, 20_000, 2);
        s.radius = 0.4;
        s.area_direct = owner;
        let v = window_means(&scene, &s, full(&scene), 10);
        let expected = exact * (1.0 - abar * kernel_loss(0.4));
        check(
            &format!("furnace r 0.4 {owner:?}"),
            mean_se(&v),
            expected,
            FURNACE_GEOMETRY * expected,
        );
    }
}
