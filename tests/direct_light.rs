//! Exact direct light L0 from delta lights through the real BVH: a Lambertian plane under a
//! point light and under a directional light against the analytic irradiance (tolerance
//! 1e-5 relative: only f32 rounding separates them), shadows from an occluder, mirror and
//! glass opaque to shadow rays, and the `cornell-point` floor lit where the blocks leave it
//! open and black beneath the short block.

use bdpm_core::bvh::StackEntry;
use bdpm_core::direct::direct_delta;
use bdpm_core::light::Light;
use bdpm_core::sampling::Frame;
use bdpm_host::accel::{BuildQuality, Bvh, WideBvh};
use bdpm_host::scene::Scene;

fn plane_scene(extra: &str) -> Scene {
    let text = format!(
        r#"name = "plane"
[camera]
position = [0.0, 0.0, 5.0]
forward = [0.0, 0.0, -1.0]
up = [0.0, 1.0, 0.0]
hfov_deg = 60.0
width = 8
height = 8
[[materials]]
name = "white"
type = "lambert"
kd = [0.5, 0.25, 0.125]
[[materials]]
name = "mirror"
type = "mirror"
[[materials]]
name = "glass"
type = "glass"
ior = 1.6
[[meshes]]
material = "white"
vertices = [[-10.0, -10.0, 0.0], [10.0, -10.0, 0.0], [10.0, 10.0, 0.0], [-10.0, 10.0, 0.0]]
quads = [[0, 1, 2, 3]]
{extra}
[[lights]]
type = "point"
position = [1.0, 2.0, 3.0]
intensity = [7.0, 7.0, 7.0]
"#
    );
    let dir = std::env::temp_dir().join(format!(
        "bdpm-direct-{}-{}",
        std::process::id(),
        extra.len()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("plane.toml");
    std::fs::write(&p, text).unwrap();
    Scene::load(&p).unwrap()
}

fn l0(scene: &Scene, lights: &[Light], p: [f32; 3], n: [f32; 3]) -> [f32; 3] {
    let bvh = Bvh::build(&scene.triangles, BuildQuality::Medium).unwrap();
    let wide = WideBvh::from_bvh2(&bvh).unwrap();
    let view = wide.view().unwrap();
    let mut stack = vec![StackEntry::default(); view.stack_len()];
    let bsdf = scene.core_bsdfs()[0];
    direct_delta(
        lights,
        &view,
        &mut stack,
        p,
        &Frame::from_normal(n),
        &bsdf,
        n,
    )
}

#[test]
fn point_and_directional_light_on_a_plane_are_analytic() {
    let s = plane_scene("");
    let kd = [0.5f32, 0.25, 0.125];
    let lights = s.core_lights();
    for p in [[0.0f32, 0.0, 0.0], [3.0, -2.0, 0.0], [-7.5, 6.0, 0.0]] {
        let d = [1.0 - p[0], 2.0 - p[1], 3.0 - p[2]];
        let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        let cos = d[2] / d2.sqrt();
        let got = l0(&s, &lights, p, [0.0, 0.0, 1.0]);
        for c in 0..3 {
            let want = kd[c] / std::f32::consts::PI * 7.0 * cos / d2;
            assert!(
                (got[c] - want).abs() <= 1e-5 * want,
                "point light at {p:?}: {} vs {want}",
                got[c]
            );
        }
    }
    // Directional light travelling along (0.6, 0, -0.8): cos θ = 0.8.
    let (center, radius) = s.bounding_sphere();
    let sun = [Light::Directional {
        direction: [0.6, 0.0, -0.8],
        irradiance: [10.0, 4.0, 0.0],
        scene_center: center,
        scene_radius: radius,
    }];
    let got = l0(&s, &sun, [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]);
    let want = [10.0f32, 4.0, 0.0].map(|e| e * 0.8);
    for c in 0..3 {
        let w = kd[c] / std::f32::consts::PI * want[c];
        assert!(
            (got[c] - w).abs() <= 1e-5 * w.max(1e-30),
            "sun channel {c}: {} vs {w}",
            got[c]
        );
    }
    // Back faces and points below the plane get nothing (one-sided BSDF).
    assert_eq!(l0(&s, &lights, [0.0; 3], [0.0, 0.0, -1.0]), [0.0; 3]);
}

#[test]
fn occluders_mirror_and_glass_block_delta_light() {
    for (material, name) in [
        ("white", "diffuse"),
        ("mirror", "mirror"),
        ("glass", "glass"),
    ] {
        // A small quad halfway between the light and the origin.
        let extra = format!(
            "[[meshes]]\nmaterial = \"{material}\"\nvertices = [[0.3, 0.8, 1.5], [0.7, 0.8, 1.5], [0.7, 1.2, 1.5], [0.3, 1.2, 1.5]]\nquads = [[0, 1, 2, 3]]\n"
        );
        let s = plane_scene(&extra);
        let lights = s.core_lights();
        assert_eq!(
            l0(&s, &lights, [0.0; 3], [0.0, 0.0, 1.0]),
            [0.0; 3],
            "{name} occluder must block L0"
        );
        let lit = l0(&s, &lights, [5.0, -5.0, 0.0], [0.0, 0.0, 1.0]);
        assert!(
            lit[0] > 0.0,
            "{name}: a point beside the occluder stays lit"
        );
    }
}

#[test]
fn cornell_point_floor_lit_and_shadowed() {
    let s = Scene::builtin("cornell-point").unwrap();
    let lights = s.core_lights();
    let open = l0(&s, &lights, [150.0, 0.0, 420.0], [0.0, 1.0, 0.0]);
    let (lx, ly, lz) = (278.0f32 - 150.0, 500.0f32, 279.6f32 - 420.0);
    let d2 = lx * lx + ly * ly + lz * lz;
    let want = 0.725 / std::f32::consts::PI * 13650.0 * 17.0 * (ly / d2.sqrt()) / d2;
    assert!(
        (open[0] - want).abs() <= 1e-5 * want,
        "{} vs {want}",
        open[0]
    );
    // Under the short block (its top at y = 165 covers x 82..290, z 65..272).
    assert_eq!(
        l0(&s, &lights, [180.0, 0.0, 170.0], [0.0, 1.0, 0.0]),
        [0.0; 3]
    );
}
