//! Built-in scenes, the TOML scene format and the OBJ loader: every built-in builds with the
//! features `docs/scenes.md` implies; `export → parse → build` gives the same scene bit for bit;
//! bad files give errors that name the file, line and field; OBJ quads, missing normals, MTL
//! materials and bad indices; the validation spheres' cap emits exactly 1 W; the sphere
//! tessellation error is what `scene::builtin::SVCM_SPHERE_LEVELS` documents.

use bdpm_host::scene::{MaterialKind, Scene, SceneError, builtin, export_toml, parse_toml};
use std::io::Write;

fn tmpdir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("bdpm-scenes-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn every_builtin_builds_with_expected_features() {
    for name in builtin::NAMES {
        let s = Scene::builtin(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s.triangles.len(), s.normals.len());
        assert_eq!(s.triangles.len(), s.material.len());
        let f = s.features;
        let (spec, glossy, delta, area, env) = match name {
            "svcm-point" => (true, true, true, false, false),
            "svcm-sun" => (true, true, true, false, false),
            "svcm-area" => (true, true, false, true, false),
            "svcm-env" => (true, true, false, false, true),
            "cornell" => (false, false, false, true, false),
            "cornell-glossy" => (false, true, false, true, false),
            "cornell-point" => (false, false, true, false, false),
            "furnace-sphere" | "two-albedo-sphere" => (false, false, false, true, false),
            "three-zone-sphere" => (false, false, true, false, false),
            _ => unreachable!(),
        };
        assert_eq!(
            (
                f.specular,
                f.glossy,
                f.delta_lights,
                f.triangle_lights,
                f.has_environment()
            ),
            (spec, glossy, delta, area, env),
            "{name}"
        );
        // Shading normals are unit length.
        for n in s.normals.iter().flatten() {
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((l - 1.0).abs() < 1e-5, "{name}: normal {n:?}");
        }
    }
    // Triangle counts from `docs/scenes.md`: 10 box walls + 2·81,920 sphere triangles; cornell 32.
    assert_eq!(
        Scene::builtin("svcm-point").unwrap().triangles.len(),
        10 + 2 * 81_920
    );
    assert_eq!(
        Scene::builtin("svcm-sun").unwrap().triangles.len(),
        10 + 10 + 2 * 81_920
    );
    assert_eq!(Scene::builtin("cornell").unwrap().triangles.len(), 32);
    assert_eq!(Scene::builtin("cornell-point").unwrap().triangles.len(), 30);
    let summary =
        bdpm_host::scene::features_summary(&Scene::builtin("cornell").unwrap().features).join("\n");
    assert!(summary.contains("no caustic-photon storage"), "{summary}");
}

#[test]
fn export_round_trips_bit_for_bit() {
    for name in builtin::NAMES {
        let desc = builtin::builtin(name).unwrap();
        let text = export_toml(&desc).unwrap();
        let back =
            parse_toml(&text, "export.toml").unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
        assert_eq!(back, desc, "{name}: description changed in the round trip");
        let a = Scene::builtin(name).unwrap();
        let b = Scene::from_desc(back, "export.toml", Some(&text), None).unwrap();
        let bits = |s: &Scene| -> Vec<u32> {
            s.triangles
                .iter()
                .flat_map(|t| [t.v0, t.v1, t.v2])
                .flatten()
                .map(f32::to_bits)
                .collect()
        };
        assert_eq!(bits(&a), bits(&b), "{name}: triangles differ");
        assert_eq!(a.material, b.material, "{name}");
        assert_eq!(a.desc.materials, b.desc.materials, "{name}");
        assert_eq!(a.features, b.features, "{name}");
    }
}

#[test]
fn validation_cap_emits_one_watt() {
    for name in ["furnace-sphere", "two-albedo-sphere"] {
        let s = Scene::builtin(name).unwrap();
        let mut flux = 0.0f64;
        for &t in &s.emitters {
            let MaterialKind::Emitter { radiance } =
                s.desc.materials[s.material[t as usize] as usize].kind
            else {
                panic!()
            };
            flux += std::f64::consts::PI
                * radiance[0] as f64
                * bdpm_host::scene::triangle_area(&s.triangles[t as usize]) as f64;
        }
        assert!((flux - 1.0).abs() < 1e-5, "{name}: cap flux {flux}");
        // The camera at the centre looking down with 90° never sees the cap (z > 0.95).
        assert!(
            s.emitters
                .iter()
                .all(|&t| s.triangles[t as usize].v0[2] > 0.9)
        );
    }
}

#[test]
fn sphere_tessellation_error_is_as_documented() {
    // Largest distance from the unit sphere to the faceted surface is at face centroids.
    let tris =
        bdpm_host::mesh::icosphere(bdpm_host::scene::builtin::SVCM_SPHERE_LEVELS, 1.0, [0.0; 3]);
    let worst = tris
        .iter()
        .map(|t| {
            let c = [0, 1, 2].map(|a| (t.v0[a] + t.v1[a] + t.v2[a]) / 3.0);
            1.0 - (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt()
        })
        .fold(0.0f32, f32::max);
    assert!(worst < 1.2e-4, "chord error {worst} of the radius");
    assert!(worst > 1e-5, "suspiciously small chord error {worst}");
}

fn load_text(text: &str) -> Result<Scene, SceneError> {
    // Tests run in parallel: every call gets its own directory.
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let dir = tmpdir(&format!(
        "err{}",
        N.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
    ));
    let p = dir.join("scene.toml");
    std::fs::write(&p, text).unwrap();
    Scene::load(&p)
}

fn minimal() -> String {
    r#"name = "t"
[camera]
position = [0.0, 0.0, -2.0]
forward = [0.0, 0.0, 1.0]
up = [0.0, 1.0, 0.0]
hfov_deg = 45.0
width = 8
height = 8

[[materials]]
name = "white"
type = "lambert"
kd = [0.5, 0.5, 0.5]

[[meshes]]
material = "white"
vertices = [[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]]
quads = [[0, 1, 2, 3]]

[[lights]]
type = "point"
position = [0.0, 0.0, -1.0]
intensity = [1.0, 1.0, 1.0]
"#
    .to_string()
}

#[test]
fn a_minimal_file_loads() {
    let s = load_text(&minimal()).unwrap();
    assert_eq!(s.triangles.len(), 2);
    assert!(s.features.delta_lights);
}

#[track_caller]
fn expect_err(text: &str, line: Option<usize>, field: &str, needle: &str) {
    let e = load_text(text)
        .err()
        .unwrap_or_else(|| panic!("expected an error for:\n{text}"));
    assert!(e.file.ends_with("scene.toml"), "{e}");
    assert_eq!(e.line, line, "line of {e}");
    assert!(e.field.contains(field), "field of {e}");
    assert!(e.message.to_string().contains(needle), "message of {e}");
}

#[test]
fn bad_files_name_file_line_and_field() {
    let m = minimal();
    // A typo in a field name (deny_unknown_fields): toml's line.
    expect_err(
        &m.replace("hfov_deg", "hfov_degs"),
        Some(6),
        "toml",
        "hfov_degs",
    );
    // A wrong type.
    expect_err(
        &m.replace("width = 8", "width = \"eight\""),
        Some(7),
        "toml",
        "u32",
    );
    // Syntax error.
    expect_err(&m.replace("width = 8", "width = = 8"), Some(7), "toml", "");
    // Unknown material reference: the line of the field.
    expect_err(
        &m.replace("material = \"white\"", "material = \"whit\""),
        Some(16),
        "meshes[0].material",
        "unknown material 'whit'",
    );
    // Index out of range.
    expect_err(
        &m.replace("[[0, 1, 2, 3]]", "[[0, 1, 2, 7]]"),
        Some(18),
        "meshes[0].quads",
        "out of range",
    );
    // Bad values.
    expect_err(
        &m.replace("hfov_deg = 45.0", "hfov_deg = 180.0"),
        Some(6),
        "camera.hfov_deg",
        "(0, 180)",
    );
    expect_err(
        &m.replace("kd = [0.5, 0.5, 0.5]", "kd = [0.5, -0.5, 0.5]"),
        Some(13),
        "materials[0].kd",
        ">= 0",
    );
    expect_err(
        &m.replace("up = [0.0, 1.0, 0.0]", "up = [0.0, 0.0, 2.0]"),
        Some(5),
        "camera.up",
        "parallel",
    );
    expect_err(
        &m.replace("intensity = [1.0, 1.0, 1.0]", "intensity = [1.0, nan, 1.0]"),
        Some(23),
        "lights[0].intensity",
        ">= 0",
    );
    // No light at all.
    let no_light = m[..m.find("[[lights]]").unwrap()].to_string();
    expect_err(&no_light, None, "lights", "no light");
    // Both inline data and an OBJ.
    expect_err(
        &m.replace(
            "quads = [[0, 1, 2, 3]]",
            "quads = [[0, 1, 2, 3]]\nobj = \"x.obj\"",
        ),
        Some(19),
        "meshes[0].obj",
        "not both",
    );
    // A missing OBJ file names the OBJ path.
    let obj = m.replace(
        "vertices = [[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]]\nquads = [[0, 1, 2, 3]]",
        "obj = \"missing.obj\"",
    );
    expect_err(&obj, Some(17), "meshes[0].obj", "missing.obj");
    // An unreadable scene file.
    let e = Scene::load(std::path::Path::new("/nonexistent/scene.toml")).unwrap_err();
    assert!(
        e.to_string().contains("/nonexistent/scene.toml")
            && e.message.to_string().contains("cannot read"),
        "{e}"
    );
    // An unknown built-in / missing file for --scene.
    let e = Scene::resolve("svcm-pint").unwrap_err();
    assert!(e.message.to_string().contains("svcm-point"), "{e}");
}

#[test]
fn obj_with_quads_missing_normals_mtl_and_bad_indices() {
    let dir = tmpdir("obj");
    let mut f = std::fs::File::create(dir.join("m.mtl")).unwrap();
    writeln!(f, "newmtl gray\nKd 0.4 0.4 0.4\nnewmtl shiny\nKd 0.1 0.1 0.1\nKs 0.7 0.7 0.7\nNs 90\nnewmtl lamp\nKd 0 0 0\nKe 5 5 5").unwrap();
    let mut f = std::fs::File::create(dir.join("quad.obj")).unwrap();
    // A quad without normals (gray), a triangle with normals (shiny), a lamp quad.
    writeln!(
        f,
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nusemtl gray\nf 1 2 3 4\no second\nusemtl shiny\nf 1//1 2//1 3//1\no lamp\nusemtl lamp\nf 4 3 2 1"
    )
    .unwrap();
    let o = bdpm_host::scene::obj::load_obj_with_materials(&dir.join("quad.obj")).unwrap();
    assert_eq!(
        o.triangles.len(),
        5,
        "quad → 2, triangle → 1, lamp quad → 2"
    );
    assert_eq!(
        o.normals[0],
        [[0.0, 0.0, 1.0]; 3],
        "missing normals fall back to the geometric normal"
    );
    let kinds: Vec<_> = o.materials.iter().map(|m| m.kind.clone()).collect();
    assert_eq!(kinds.len(), 3, "{kinds:?}");
    assert!(matches!(kinds[0], MaterialKind::Lambert { .. }));
    assert!(matches!(kinds[1], MaterialKind::Phong { exponent, .. } if exponent == 90.0));
    assert!(
        matches!(kinds[2], MaterialKind::Emitter { radiance } if radiance == [5.0; 3]),
        "{kinds:?}"
    );
    // Through a scene file: the OBJ's emitter makes an area light.
    let scene = minimal().replace(
        "material = \"white\"\nvertices = [[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]]\nquads = [[0, 1, 2, 3]]",
        "obj = \"quad.obj\"",
    );
    std::fs::write(dir.join("s.toml"), &scene).unwrap();
    let s = Scene::load(&dir.join("s.toml")).unwrap();
    assert_eq!(s.triangles.len(), 5);
    assert_eq!(s.emitters.len(), 2);
    assert!(s.features.glossy && s.features.area_lights);
    // Bad indices are an error that names the file.
    std::fs::write(dir.join("bad.obj"), "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 9\n").unwrap();
    let e = bdpm_host::scene::obj::load_obj_with_materials(&dir.join("bad.obj"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.obj"), "{e}");
}

#[test]
fn core_lights_and_camera_of_the_builtins() {
    use bdpm_core::light::Light;
    let s = Scene::builtin("svcm-point").unwrap();
    let lights = s.core_lights();
    assert_eq!(lights.len(), 1);
    // Power 70 W per channel (`docs/scenes.md`: intensity 70/(4π) W/sr).
    assert!(
        lights[0].power().iter().all(|&p| (p - 70.0).abs() < 1e-3),
        "{:?}",
        lights[0].power()
    );
    let c = Scene::builtin("cornell").unwrap();
    let lights = c.core_lights();
    assert_eq!(lights.len(), 2, "the light quad is two triangles");
    assert!(lights.iter().all(|l| matches!(l, Light::Triangle { .. })));
    // π·L·A with A = 130 × 105 mm² (`docs/scenes.md`), radiance (17, 12, 4).
    let p: f32 = lights.iter().map(|l| l.power()[0]).sum();
    let want = std::f32::consts::PI * 130.0 * 105.0 * 17.0;
    assert!((p - want).abs() < 1e-4 * want, "{p} vs {want}");
    for name in builtin::NAMES {
        let s = Scene::builtin(name).unwrap();
        let cam = s.core_camera().unwrap_or_else(|| panic!("{name}: camera"));
        // The centre ray looks along `forward`.
        let r = cam.ray(
            s.desc.camera.width as f32 / 2.0,
            s.desc.camera.height as f32 / 2.0,
        );
        let f = s.desc.camera.forward;
        let lf = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
        let dot = (0..3).map(|a| r.dir[a] * f[a] / lf).sum::<f32>();
        assert!(dot > 0.99999, "{name}: centre ray {:?}", r.dir);
        assert!(s.core_lights().iter().all(|l| l.is_valid()), "{name}");
    }
}
