//! Mitsuba 3 XML scenes and PLY meshes: the Cornell box written as Mitsuba XML renders the
//! built-in `cornell`'s exact bits; transforms, `<default>` and `-D`, `ref`, `include`, every
//! shape and every BSDF mapping give the values `docs/mitsuba.md` states; malformed XML,
//! unknown plugins and out-of-range values are errors naming file, line and element, and
//! `--lenient` turns refusals into warnings with their substitutes; PLY files in ASCII and
//! both binary byte orders load to the same triangles, from XML and from TOML.

use std::path::{Path, PathBuf};

use bdpm_host::accel::BuildQuality;
use bdpm_host::render::{Prepared, RenderSettings};
use bdpm_host::scene::meshfile::write_ply;
use bdpm_host::scene::mitsuba::{self, LoadOptions, XmlError};
use bdpm_host::scene::{MaterialKind, Scene};

use crate::support::image_hash;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("data/mitsuba")
        .join(name)
}

fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("bdpm-mitsuba-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn render_small(scene: &mut Scene, settings_of: &Scene) -> Vec<[f32; 3]> {
    scene.desc.camera.width = 24;
    scene.desc.camera.height = 24;
    let prepared = Prepared::new(scene, BuildQuality::Medium).unwrap();
    let mut s = RenderSettings::from_scene(settings_of);
    s.iterations = Some(1);
    s.light_paths = 4000;
    s.threads = 2;
    prepared.render(&s, |_| {}).unwrap().image
}

/// A scene text with the usual sensor around `body`.
fn scene_xml(body: &str) -> String {
    format!(
        r#"<scene version="3.0.0">
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world"><lookat origin="0, 0, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="8"/><rfilter type="box"/></film>
    </sensor>
    <emitter type="point"><point name="position" x="0" y="0" z="3"/><rgb name="intensity" value="1"/></emitter>
{body}
</scene>
"#
    )
}

fn load_text(
    text: &str,
    dir: Option<&Path>,
    opts: &LoadOptions,
) -> Result<mitsuba::Loaded, XmlError> {
    mitsuba::load_str(text, "test.xml", dir, opts)
}

fn strict(text: &str) -> mitsuba::Loaded {
    load_text(text, None, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

fn strict_err(text: &str) -> String {
    match load_text(text, None, &LoadOptions::default()) {
        Ok(_) => panic!("loaded, expected an error:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn cornell_xml_renders_the_builtin_bits() {
    let xml = mitsuba::load(&data("cornell.xml"), &LoadOptions::default()).unwrap();
    assert!(xml.warnings.is_empty());
    let mut a = xml.scene;
    let mut b = Scene::builtin("cornell").unwrap();
    assert_eq!(a.triangles, b.triangles);
    assert_eq!(a.normals, b.normals);
    assert_eq!(a.emitters, b.emitters);
    let kinds = |s: &Scene| -> Vec<MaterialKind> {
        s.material
            .iter()
            .map(|&m| s.desc.materials[m as usize].kind.clone())
            .collect()
    };
    assert_eq!(kinds(&a), kinds(&b));
    assert_eq!(a.desc.camera, b.desc.camera);
    assert_eq!(a.desc.render.iterations, b.desc.render.iterations);
    assert_eq!(a.features, b.features);
    let reference = Scene::builtin("cornell").unwrap();
    let ia = render_small(&mut a, &reference);
    let ib = render_small(&mut b, &reference);
    assert!(ia.iter().flatten().any(|&c| c > 0.0));
    assert_eq!(image_hash(&ia), image_hash(&ib));
    assert!(ia == ib);
}

#[test]
fn the_same_xml_through_scene_resolve_and_export() {
    let path = data("cornell.xml");
    let s = Scene::resolve(path.to_str().unwrap()).unwrap();
    assert_eq!(s.triangles.len(), 32);
    // The exported TOML loads back (mesh paths relative to the XML's directory).
    let toml = bdpm_host::scene::export_toml(&s.desc).unwrap();
    let dir = tmpdir("export");
    for f in std::fs::read_dir(data("")).unwrap() {
        let f = f.unwrap().path();
        if f.extension().is_some_and(|e| e == "obj") {
            std::fs::copy(&f, dir.join(f.file_name().unwrap())).unwrap();
        }
    }
    let t = dir.join("cornell.toml");
    std::fs::write(&t, &toml).unwrap();
    let back = Scene::load(&t).unwrap();
    assert_eq!(back.triangles, s.triangles);
    assert_eq!(back.normals, s.normals);
    assert_eq!(back.desc.render.radius, s.desc.render.radius);
}

#[test]
fn transforms_apply_in_the_order_written() {
    // scale 2, then rotate 90° about z, then translate (1, 0, 0): (1, 0, 0) → (2, 0, 0) →
    // (0, 2, 0) → (1, 2, 0).
    let l = strict(&scene_xml(
        r#"<shape type="rectangle">
            <transform name="to_world">
                <scale value="2"/>
                <rotate z="1" angle="90"/>
                <translate x="1" y="0" z="0"/>
            </transform>
        </shape>"#,
    ));
    let m = &l.scene.desc.meshes[0];
    // Rectangle vertex 1 is (1, −1, 0) → (2, −2, 0) → (2, 2, 0) → (3, 2, 0).
    let v = m.vertices[1];
    assert!(
        (v[0] - 3.0).abs() < 1e-6 && (v[1] - 2.0).abs() < 1e-6 && v[2].abs() < 1e-6,
        "{v:?}"
    );
    // A matrix is row-major, and a 9-value matrix is the linear part.
    let l = strict(&scene_xml(
        r#"<shape type="rectangle"><transform name="to_world">
            <matrix value="1 0 0 5  0 1 0 6  0 0 1 7  0 0 0 1"/>
            <matrix value="2 0 0  0 2 0  0 0 2"/>
        </transform></shape>"#,
    ));
    assert_eq!(l.scene.desc.meshes[0].vertices[3], [12.0, 14.0, 14.0]);
    // The camera: lookat from +z towards the origin looks along −z, right = −x... as in
    // Mitsuba, image right = −(to_world · x̂) = dir × up.
    let c = &l.scene.desc.camera;
    assert_eq!(c.position, [0.0, 0.0, 5.0]);
    assert_eq!(c.forward, [0.0, 0.0, -1.0]);
    assert_eq!(c.up, [0.0, 1.0, 0.0]);
    // A mirroring transform on a rectangle keeps its normal where the transform puts it
    // (the winding is reversed, as Mitsuba's meshes do).
    let l = strict(&scene_xml(
        r#"<shape type="rectangle"><transform name="to_world"><scale x="-1"/></transform></shape>"#,
    ));
    let t = l.scene.triangles[0];
    let n = l.scene.normals[0][0];
    assert!(n[2] > 0.99, "{n:?} {t:?}");
}

#[test]
fn fov_axis_and_focal_length() {
    let cam = |sensor: &str| {
        let text = format!(
            r#"<scene version="3.0.0"><sensor type="perspective">{sensor}
            <film type="hdrfilm"><integer name="width" value="200"/><integer name="height" value="100"/><rfilter type="box"/></film></sensor>
            <emitter type="constant"/><shape type="rectangle"/></scene>"#
        );
        strict(&text).scene.desc.camera.hfov_deg as f64
    };
    let t = |deg: f64| (deg.to_radians() * 0.5).tan();
    assert!((cam(r#"<float name="fov" value="40"/>"#) - 40.0).abs() < 1e-5);
    // y: tan(h/2) = tan(v/2)·aspect.
    assert!(
        (t(cam(
            r#"<float name="fov" value="40"/><string name="fov_axis" value="y"/>"#
        )) - 2.0 * t(40.0))
        .abs()
            < 1e-6
    );
    // smaller = y for a landscape film.
    assert_eq!(
        cam(r#"<float name="fov" value="40"/><string name="fov_axis" value="smaller"/>"#),
        cam(r#"<float name="fov" value="40"/><string name="fov_axis" value="y"/>"#)
    );
    assert_eq!(
        cam(r#"<float name="fov" value="40"/><string name="fov_axis" value="larger"/>"#),
        40.0f32 as f64
    );
    // diagonal: tan(h/2) = tan(d/2)·w/√(w²+h²).
    let d = cam(r#"<float name="fov" value="40"/><string name="fov_axis" value="diagonal"/>"#);
    assert!((t(d) - t(40.0) * 200.0 / (200.0f64 * 200.0 + 100.0 * 100.0).sqrt()).abs() < 1e-6);
    // focal_length 50mm on the 36×24 mm diagonal.
    let f = cam(r#"<string name="focal_length" value="50mm"/>"#);
    let diag = (36.0f64 * 36.0 + 24.0 * 24.0).sqrt() / 100.0;
    assert!((t(f) - diag * 200.0 / (200.0f64 * 200.0 + 100.0 * 100.0).sqrt()).abs() < 1e-6);
}

#[test]
fn defaults_and_defines() {
    let text = r#"<scene version="3.0.0">
        <default name="w" value="32"/>
        <default name="w" value="99"/>
        <default name="refl" value="0.25"/>
        <sensor type="perspective">
            <film type="hdrfilm"><integer name="width" value="$w"/><integer name="height" value="$w"/><rfilter type="box"/></film>
        </sensor>
        <emitter type="constant"/>
        <shape type="rectangle"><bsdf type="diffuse"><rgb name="reflectance" value="$refl $refl \$"/></bsdf></shape>
    </scene>"#;
    // The escaped dollar is not a parameter; a value with it is a malformed rgb.
    let e = strict_err(text);
    assert!(
        e.starts_with("test.xml:9:") && e.contains("could not parse"),
        "{e}"
    );
    let text = text.replace(r" \$", " 1");
    let l = strict(&text);
    assert_eq!(l.scene.desc.camera.width, 32, "the first default wins");
    assert_eq!(
        l.scene.desc.materials[0].kind,
        MaterialKind::Lambert {
            kd: [0.25, 0.25, 1.0]
        }
    );
    let opts = LoadOptions {
        defines: vec![("w".into(), "8".into()), ("refl".into(), "0.5".into())],
        lenient: false,
    };
    let l = load_text(&text, None, &opts).unwrap();
    assert_eq!(l.scene.desc.camera.width, 8, "-D wins over <default>");
    assert_eq!(
        l.scene.desc.materials[0].kind,
        MaterialKind::Lambert {
            kd: [0.5, 0.5, 1.0]
        }
    );
    // (`$w` would match inside `$width`, as in Mitsuba: substitution is textual.)
    let e = strict_err(&text.replace("$w\"/><integer", "$height_px\"/><integer"));
    assert!(e.contains("undefined parameter $height_px"), "{e}");
    assert!(mitsuba::parse_define("a=1").is_ok());
    assert!(mitsuba::parse_define("a").is_err());
    assert!(mitsuba::parse_define("a b=1").is_err());
}

#[test]
fn refs_and_includes() {
    let dir = tmpdir("include");
    std::fs::write(
        dir.join("materials.xml"),
        r#"<scene version="3.0.0">
            <bsdf type="diffuse" id="grey"><rgb name="reflectance" value="0.3"/></bsdf>
            <default name="side" value="4"/>
        </scene>"#,
    )
    .unwrap();
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    std::fs::write(
        dir.join("sub/shape.xml"),
        r#"<shape version="3.0.0" type="rectangle"><ref id="grey"/></shape>"#,
    )
    .unwrap();
    let text = scene_xml(
        r#"<include filename="materials.xml"/>
        <include filename="sub/shape.xml"/>
        <shape type="cube"><ref id="grey"/><transform name="to_world"><scale value="$side"/></transform></shape>
        <shape type="rectangle"><ref id="alias_grey"/></shape>
        <alias id="grey" as="alias_grey"/>"#,
    );
    let l = load_text(&text, Some(&dir), &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let d = &l.scene.desc;
    assert_eq!(d.materials.len(), 1, "one material for every ref of 'grey'");
    assert_eq!(d.materials[0].name, "grey");
    assert_eq!(d.meshes.len(), 3);
    assert_eq!(d.meshes[1].vertices[0], [4.0, -4.0, -4.0]);
    // An include of itself is refused, and so is one with no directory to read.
    std::fs::write(
        dir.join("loop.xml"),
        r#"<scene version="3.0.0"><include filename="loop.xml"/></scene>"#,
    )
    .unwrap();
    let e = load_text(
        &scene_xml(r#"<include filename="loop.xml"/>"#),
        Some(&dir),
        &LoadOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("includes itself"), "{e}");
    let e = strict_err(&scene_xml(r#"<include filename="materials.xml"/>"#));
    assert!(e.contains("no directory"), "{e}");
    let e = strict_err(&scene_xml(
        r#"<shape type="rectangle"><ref id="nope"/></shape>"#,
    ));
    assert!(
        e.starts_with("test.xml:8:") && e.contains("no object has this id"),
        "{e}"
    );
}

fn area(t: &bdpm_core::geometry::Triangle) -> f64 {
    bdpm_host::scene::triangle_area(t) as f64
}

#[test]
fn every_shape() {
    let l = strict(&scene_xml(
        r#"<shape type="rectangle"/>
        <shape type="cube"/>
        <shape type="disk"><transform name="to_world"><scale value="2"/></transform></shape>
        <shape type="sphere"><point name="center" x="1" y="2" z="3"/><float name="radius" value="0.5"/></shape>
        <shape type="sphere"><transform name="to_world"><scale value="2"/><translate x="1"/></transform><boolean name="flip_normals" value="true"/></shape>"#,
    ));
    let s = &l.scene;
    let d = &s.desc;
    assert_eq!(d.meshes.len(), 3);
    assert_eq!(d.meshes[0].triangles.len(), 2);
    assert_eq!(d.meshes[1].triangles.len(), 12);
    assert_eq!(d.meshes[2].triangles.len(), 256);
    let by_mesh = |k: usize| -> f64 {
        let start: usize = d.meshes[..k].iter().map(|m| m.triangles.len()).sum();
        s.triangles[start..start + d.meshes[k].triangles.len()]
            .iter()
            .map(area)
            .sum()
    };
    assert!((by_mesh(0) - 4.0).abs() < 1e-5);
    assert!((by_mesh(1) - 24.0).abs() < 1e-4);
    let disk = by_mesh(2);
    let exact = std::f64::consts::PI * 4.0;
    assert!(
        ((exact - disk) / exact - 1.0e-4).abs() < 0.05e-4,
        "disk area {disk}"
    );
    // Every rectangle and disk triangle faces +z, every cube face outwards.
    for k in (0..2).chain(14..270) {
        assert!(s.normals[k][0][2] > 0.99, "triangle {k}");
    }
    for k in 2..14 {
        let t = s.triangles[k];
        let c = [0, 1, 2].map(|a| (t.v0[a] + t.v1[a] + t.v2[a]) / 3.0);
        let n = s.normals[k][0];
        assert!(c[0] * n[0] + c[1] * n[1] + c[2] * n[2] > 0.0);
    }
    assert_eq!(d.spheres[0].center, [1.0, 2.0, 3.0]);
    assert_eq!(d.spheres[0].radius, 0.5);
    assert!(!d.spheres[0].inside);
    assert_eq!(d.spheres[1].center, [1.0, 0.0, 0.0]);
    assert_eq!(d.spheres[1].radius, 2.0);
    assert!(d.spheres[1].inside);
    assert!(l.notes.iter().any(|n| n.contains("icosphere")));
    assert!(l.notes.iter().any(|n| n.contains("disk")));
    // An ellipsoid is refused.
    let e = strict_err(&scene_xml(
        r#"<shape type="sphere"><transform name="to_world"><scale x="1" y="2" z="1"/></transform></shape>"#,
    ));
    assert!(
        e.starts_with("test.xml:8:") && e.contains("non-uniform"),
        "{e}"
    );
}

#[test]
fn bsdf_mappings() {
    let kind = |bsdf: &str| -> MaterialKind {
        let l = strict(&scene_xml(&format!(
            r#"<shape type="rectangle">{bsdf}</shape>"#
        )));
        l.scene.desc.materials[0].kind.clone()
    };
    assert_eq!(kind(""), MaterialKind::Lambert { kd: [0.5; 3] });
    assert_eq!(
        kind(
            r#"<bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.1 0.2 0.3"/></bsdf></bsdf>"#
        ),
        MaterialKind::Lambert {
            kd: [0.1, 0.2, 0.3]
        }
    );
    assert_eq!(kind(r#"<bsdf type="conductor"/>"#), MaterialKind::Mirror);
    // A twosided conductor is exact (the core's mirror reflects on both sides): neither the
    // twosided note nor the one-sided conductor's. A twosided dielectric is refused, as
    // Mitsuba's twosided refuses transmitting BSDFs.
    let notes = |bsdf: &str| {
        strict(&scene_xml(&format!(
            r#"<shape type="rectangle">{bsdf}</shape>"#
        )))
        .notes
    };
    let two_mirror = r#"<bsdf type="twosided"><bsdf type="conductor"/></bsdf>"#;
    assert_eq!(kind(two_mirror), MaterialKind::Mirror);
    let n = notes(two_mirror);
    assert!(
        n.iter()
            .all(|n| !n.starts_with("twosided") && !n.starts_with("conductor")),
        "{n:?}"
    );
    assert!(
        notes(r#"<bsdf type="conductor"/>"#)
            .iter()
            .any(|n| n.contains("reflecting on both sides"))
    );
    let e = strict_err(&scene_xml(
        r#"<shape type="rectangle"><bsdf type="twosided"><bsdf type="dielectric"/></bsdf></shape>"#,
    ));
    assert!(
        e.starts_with("test.xml:8:") && e.contains("twosided: the nested BSDF transmits"),
        "{e}"
    );
    assert_eq!(
        kind(
            r#"<bsdf type="conductor"><rgb name="eta" value="0"/><rgb name="k" value="1"/></bsdf>"#
        ),
        MaterialKind::Mirror
    );
    assert_eq!(
        kind(r#"<bsdf type="dielectric"/>"#),
        MaterialKind::Glass {
            ior: (1.5046f64 / 1.000277) as f32
        }
    );
    assert_eq!(
        kind(
            r#"<bsdf type="dielectric"><string name="int_ior" value="water"/><float name="ext_ior" value="1"/></bsdf>"#
        ),
        MaterialKind::Glass { ior: 1.333 }
    );
    // roughconductor: ks = R0(eta, k) · specular_reflectance, n = 2/α² − 2.
    let MaterialKind::Phong { kd, ks, exponent } = kind(
        r#"<bsdf type="roughconductor"><float name="alpha" value="0.2"/><rgb name="eta" value="0.2 0.9 1.1"/><rgb name="k" value="3.9 2.4 2.2"/><string name="distribution" value="ggx"/></bsdf>"#,
    ) else {
        panic!("roughconductor is Phong")
    };
    assert_eq!(kd, [0.0; 3]);
    assert_eq!(exponent, 48.0);
    let r0 =
        |e: f64, k: f64| (((e - 1.0) * (e - 1.0) + k * k) / ((e + 1.0) * (e + 1.0) + k * k)) as f32;
    assert_eq!(ks, [r0(0.2, 3.9), r0(0.9, 2.4), r0(1.1, 2.2)]);
    // A named conductor takes Mitsuba's RGB eta/k.
    let MaterialKind::Phong { ks, .. } =
        kind(r#"<bsdf type="roughconductor"><string name="material" value="Au"/></bsdf>"#)
    else {
        panic!("roughconductor is Phong")
    };
    assert_eq!(
        ks,
        [
            r0(0.143036, 3.983),
            r0(0.375307, 2.38556),
            r0(1.44205, 1.60336)
        ]
    );
    let e = strict_err(&scene_xml(
        r#"<shape type="rectangle"><bsdf type="roughconductor"><string name="material" value="Unobtainium"/></bsdf></shape>"#,
    ));
    assert!(e.contains("named conductors") && e.contains("Au"), "{e}");
    // plastic / roughplastic: Phong by the stated rule.
    let MaterialKind::Phong { kd, ks, exponent } = kind(r#"<bsdf type="roughplastic"/>"#) else {
        panic!("roughplastic is Phong")
    };
    let eta = 1.49f64 / 1.000277;
    let f0 = ((eta - 1.0) / (eta + 1.0)).powi(2);
    assert_eq!(ks, [f0 as f32; 3]);
    assert_eq!(exponent, 198.0);
    assert!(kd[0] > 0.45 && kd[0] < 0.6, "{kd:?}");
    let MaterialKind::Phong { exponent, .. } = kind(r#"<bsdf type="plastic"/>"#) else {
        panic!("plastic is Phong")
    };
    assert_eq!(exponent, 19998.0);
    // An ideal mirror only: a coloured conductor is refused, lenient gives a mirror.
    let gold = r#"<bsdf type="conductor"><rgb name="eta" value="0.14 0.43 1.44"/><rgb name="k" value="3.98 2.38 1.60"/></bsdf>"#;
    let e = strict_err(&scene_xml(&format!(
        r#"<shape type="rectangle">{gold}</shape>"#
    )));
    assert!(e.starts_with("test.xml:8:") && e.contains("not 1"), "{e}");
    let lenient = LoadOptions {
        lenient: true,
        ..LoadOptions::default()
    };
    let l = load_text(
        &scene_xml(&format!(r#"<shape type="rectangle">{gold}</shape>"#)),
        None,
        &lenient,
    )
    .unwrap();
    assert_eq!(l.scene.desc.materials[0].kind, MaterialKind::Mirror);
    assert_eq!(l.warnings.len(), 1);
    assert!(l.warnings[0].substitute.contains("ideal mirror"));
}

#[test]
fn emitters_and_integrator() {
    let l = strict(&scene_xml(
        r#"<emitter type="directional"><vector name="direction" x="0" y="0" z="-2"/><rgb name="irradiance" value="3"/></emitter>
        <emitter type="constant"><rgb name="radiance" value="0.5"/></emitter>
        <emitter type="point"><transform name="to_world"><translate x="1" y="2" z="3"/></transform></emitter>
        <integrator type="path"><integer name="max_depth" value="-1"/><integer name="rr_depth" value="5"/></integrator>
        <shape type="rectangle"><bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf><emitter type="area"><rgb name="radiance" value="2"/></emitter></shape>"#,
    ));
    use bdpm_host::scene::LightDesc;
    let d = &l.scene.desc;
    assert_eq!(d.lights.len(), 4);
    assert_eq!(
        d.lights[1],
        LightDesc::Directional {
            direction: [0.0, 0.0, -2.0],
            irradiance: [3.0; 3]
        }
    );
    assert_eq!(d.lights[2], LightDesc::Environment { radiance: [0.5; 3] });
    assert_eq!(
        d.lights[3],
        LightDesc::Point {
            position: [1.0, 2.0, 3.0],
            intensity: [1.0; 3]
        }
    );
    assert_eq!(l.scene.emitters.len(), 2);
    assert_eq!(
        d.materials[0].kind,
        MaterialKind::Emitter { radiance: [2.0; 3] }
    );
    // A spot light (the core has none), a finite max_depth and a reflecting emitter are
    // refused.
    let e = strict_err(&scene_xml(
        r#"<emitter type="spot"/><shape type="rectangle"/>"#,
    ));
    assert_eq!(
        e,
        "test.xml:8: emitter type 'spot' is not supported (supported: area (inside a shape), point, directional, constant)"
    );
    let e = strict_err(&scene_xml(
        r#"<integrator type="path"><integer name="max_depth" value="8"/></integrator><shape type="rectangle"/>"#,
    ));
    assert!(e.contains("max_depth 8"), "{e}");
    let e = strict_err(&scene_xml(
        r#"<shape type="rectangle"><emitter type="area"><rgb name="radiance" value="2"/></emitter></shape>"#,
    ));
    assert!(
        e.starts_with("test.xml:8:") && e.contains("do not reflect"),
        "{e}"
    );
    // A scene-level area emitter with an id is a declaration: the shapes that <ref> it emit
    // (as in mitsuba-data's cbox-rgb.xml); without a shape referring to it, it emits nothing,
    // as in Mitsuba.
    let two = r#"<emitter type="area" id="lamp"><rgb name="radiance" value="3"/></emitter>
        <bsdf type="diffuse" id="black"><rgb name="reflectance" value="0"/></bsdf>
        <shape type="rectangle"><ref id="black"/><ref id="lamp"/></shape>
        <shape type="rectangle"><transform name="to_world"><translate z="-1"/></transform><ref id="black"/><ref id="lamp"/></shape>"#;
    let l = strict(&scene_xml(two));
    assert_eq!(l.scene.emitters.len(), 4);
    let radiances: Vec<_> = l
        .scene
        .desc
        .materials
        .iter()
        .filter_map(|m| match m.kind {
            MaterialKind::Emitter { radiance } => Some(radiance),
            _ => None,
        })
        .collect();
    assert_eq!(
        radiances,
        vec![[3.0; 3]],
        "one emitter material for both shapes"
    );
    let l = strict(&scene_xml(
        r#"<emitter type="area" id="lamp"/><shape type="rectangle"/>"#,
    ));
    assert!(l.scene.emitters.is_empty());
    // Without an id a scene-level area emitter is a mistake, and refused.
    let e = strict_err(&scene_xml(
        r#"<emitter type="area"/><shape type="rectangle"/>"#,
    ));
    assert!(e.contains("must be nested in a <shape>"), "{e}");
}

#[test]
fn perspective_focus_distance_is_read_and_changes_nothing() {
    let with = scene_xml(r#"<shape type="rectangle"/>"#).replace(
        r#"<float name="fov" value="45"/>"#,
        r#"<float name="fov" value="45"/><float name="focus_distance" value="7"/>"#,
    );
    let a = strict(&with);
    let b = strict(&scene_xml(r#"<shape type="rectangle"/>"#));
    assert_eq!(a.scene.desc.camera, b.scene.desc.camera);
    assert!(
        a.notes.iter().all(|n| !n.contains("focus")),
        "{:?}",
        a.notes
    );
    let e = strict_err(&with.replace(r#"value="7""#, r#"value="-1""#));
    assert!(
        e.contains("focus_distance -1: expected a finite distance > 0"),
        "{e}"
    );
}

#[test]
fn errors_name_file_line_and_element() {
    // Malformed XML.
    let e = strict_err("<scene version=\"3.0.0\">\n<shape type=\"cube\">\n</scene>");
    assert!(e.starts_with("test.xml:3: XML syntax error"), "{e}");
    // No version, an old version.
    let e = strict_err("<scene>\n</scene>");
    assert!(e.starts_with("test.xml:1:") && e.contains("version"), "{e}");
    let e = strict_err("<scene version=\"0.6.0\">\n</scene>");
    assert!(e.contains("Mitsuba 0.x"), "{e}");
    // Deep nesting is refused before any recursion could exhaust the stack.
    let deep = format!(
        "<scene version=\"3.0.0\">{}{}</scene>",
        "<bsdf type=\"twosided\">".repeat(100_000),
        "</bsdf>".repeat(100_000)
    );
    let e = strict_err(&deep);
    assert!(e.contains("nest more than"), "{e}");
    // Unknown plugins, with the exact message form.
    let e = strict_err(&scene_xml(
        r#"<shape type="rectangle"><bsdf type="principled"/></shape>"#,
    ));
    assert_eq!(
        e,
        "test.xml:8: bsdf type 'principled' is not supported (supported: diffuse, conductor, roughconductor, dielectric, thindielectric (--lenient only, as dielectric), plastic, roughplastic, twosided)"
    );
    let e = strict_err(&scene_xml(r#"<shape type="cylinder"/>"#));
    assert!(
        e.starts_with("test.xml:8: shape type 'cylinder' is not supported"),
        "{e}"
    );
    // Unknown parameters, textures, spectra.
    let e = strict_err(&scene_xml(
        r#"<shape type="rectangle"><bsdf type="diffuse"><rgb name="reflectanse" value="0.5"/></bsdf></shape>"#,
    ));
    assert!(
        e.starts_with("test.xml:8:") && e.contains("'reflectanse'"),
        "{e}"
    );
    let e = strict_err(&scene_xml(
        "<shape type=\"rectangle\"><bsdf type=\"diffuse\">\n<texture name=\"reflectance\" type=\"bitmap\"/></bsdf></shape>",
    ));
    assert!(e.starts_with("test.xml:9:") && e.contains("texture"), "{e}");
    // Out-of-range values: negative reflectance goes through the scene validation and
    // points at the BSDF.
    let e = strict_err(&scene_xml(
        r#"<shape type="rectangle"><bsdf type="diffuse"><rgb name="reflectance" value="-1"/></bsdf></shape>"#,
    ));
    assert!(
        e.starts_with("test.xml:8: bsdf type 'diffuse': materials[0].kd"),
        "{e}"
    );
    let e = strict_err(&scene_xml(
        "<shape type=\"sphere\">\n<float name=\"radius\" value=\"0\"/></shape>",
    ));
    assert!(
        e.starts_with("test.xml:8:") && e.contains("radius > 0"),
        "{e}"
    );
    // A negative radius is a mirrored sphere: inside out, as in Mitsuba.
    let l = strict(&scene_xml(
        r#"<shape type="sphere"><float name="radius" value="-2"/></shape>"#,
    ));
    assert!(l.scene.desc.spheres[0].inside && l.scene.desc.spheres[0].radius == 2.0);
    let e = strict_err(&scene_xml("<shape type=\"obj\"/>"));
    assert!(e.contains("filename"), "{e}");
    let e = strict_err(
        "<scene version=\"3.0.0\"><sensor type=\"perspective\"><float name=\"fov\" value=\"200\"/></sensor><shape type=\"cube\"/><emitter type=\"constant\"/></scene>",
    );
    assert!(e.contains("(0, 180)"), "{e}");
    let e = strict_err(&scene_xml(
        r#"<shape type="ply"><string name="filename" value="missing.ply"/></shape>"#,
    ));
    assert!(
        e.starts_with("test.xml:8: shape type 'ply'") && e.contains("missing.ply"),
        "{e}"
    );
}

#[test]
fn lenient_lists_every_substitute() {
    let text = scene_xml(
        r#"<shape type="rectangle"><bsdf type="principled"/></shape>
        <shape type="rectangle"><bsdf type="diffuse"><texture name="reflectance" type="bitmap"/></bsdf></shape>
        <shape type="cylinder"/>
        <emitter type="spot"/>
        <shape type="rectangle"><bsdf type="thindielectric"/></shape>"#,
    );
    let opts = LoadOptions {
        lenient: true,
        ..LoadOptions::default()
    };
    let l = load_text(&text, None, &opts).unwrap();
    let w: Vec<String> = l.warnings.iter().map(ToString::to_string).collect();
    assert_eq!(w.len(), 5, "{w:#?}");
    assert!(
        w[0].starts_with("test.xml:8: bsdf type 'principled' is not supported; using diffuse"),
        "{w:#?}"
    );
    assert!(
        w[1].contains("texture") && w[1].contains("default"),
        "{w:#?}"
    );
    assert!(
        w[2].contains("cylinder") && w[2].contains("left out"),
        "{w:#?}"
    );
    assert!(w[3].contains("spot"), "{w:#?}");
    assert!(
        w[4].contains("thindielectric") && w[4].contains("dielectric"),
        "{w:#?}"
    );
    assert_eq!(l.scene.desc.meshes.len(), 3);
}

/// Positions, normals and polygons of a test mesh.
type PlyFixture = (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<Vec<u32>>);

fn ply_fixture() -> PlyFixture {
    // A unit square (a quad) and a pentagon above it, with normals.
    let mut p = vec![
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    for k in 0..5 {
        let a = std::f32::consts::TAU * k as f32 / 5.0;
        p.push([a.cos(), a.sin(), 1.0 / 3.0]);
    }
    let n = vec![[0.0, 0.0, 1.0]; p.len()];
    (
        p,
        n,
        vec![vec![0, 1, 2, 3], vec![4, 5, 6, 7, 8], vec![0, 1, 4]],
    )
}

#[test]
fn ply_round_trips_in_every_format() {
    let dir = tmpdir("ply");
    let (p, n, faces) = ply_fixture();
    let mut loaded = Vec::new();
    for fmt in ["ascii", "binary_little_endian", "binary_big_endian"] {
        for with_normals in [false, true] {
            let name = format!("m-{fmt}-{with_normals}.ply");
            let mut f = std::fs::File::create(dir.join(&name)).unwrap();
            write_ply(
                &mut f,
                fmt,
                &p,
                with_normals.then_some(n.as_slice()),
                &faces,
            )
            .unwrap();
            drop(f);
            let mesh = bdpm_host::scene::meshfile::load_ply(&dir.join(&name)).unwrap();
            assert_eq!(mesh.positions, p);
            assert_eq!(mesh.normals.is_some(), with_normals);
            // Quad → 2, pentagon → 3, triangle → 1, fans around the first corner.
            assert_eq!(
                mesh.faces,
                vec![
                    [0, 1, 2],
                    [0, 2, 3],
                    [4, 5, 6],
                    [4, 6, 7],
                    [4, 7, 8],
                    [0, 1, 4]
                ]
            );
            // Through XML, with face normals.
            let xml = scene_xml(&format!(
                r#"<shape type="ply"><string name="filename" value="{name}"/><boolean name="face_normals" value="true"/></shape>"#
            ));
            let l = load_text(&xml, Some(&dir), &LoadOptions::default())
                .unwrap_or_else(|e| panic!("{e}"));
            loaded.push(l.scene.triangles.clone());
            // Through TOML.
            let toml = format!(
                "name = \"p\"\n[camera]\nposition = [0.0, 0.0, 5.0]\nforward = [0.0, 0.0, -1.0]\nup = [0.0, 1.0, 0.0]\nhfov_deg = 40.0\nwidth = 8\nheight = 8\n[[materials]]\nname = \"w\"\ntype = \"lambert\"\nkd = [0.5, 0.5, 0.5]\n[[meshes]]\nmaterial = \"w\"\nply = \"{name}\"\n[[lights]]\ntype = \"environment\"\nradiance = [1.0, 1.0, 1.0]\n"
            );
            let t = dir.join(format!("{name}.toml"));
            std::fs::write(&t, toml).unwrap();
            let s = Scene::load(&t).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(s.triangles, l.scene.triangles);
            if with_normals {
                assert!(s.normals.iter().flatten().all(|v| *v == [0.0, 0.0, 1.0]));
            }
        }
    }
    assert!(loaded.windows(2).all(|w| w[0] == w[1]));
    // A mesh named in an included file in a subdirectory resolves against the main file's
    // directory, as Mitsuba resolves it (after parsing, with the main file's directory
    // on its resolver path); the include itself is found beside the including file.
    std::fs::create_dir_all(dir.join("frag")).unwrap();
    std::fs::write(
        dir.join("frag/shapes.xml"),
        r#"<scene version="3.0.0"><shape type="ply"><string name="filename" value="m-ascii-false.ply"/><boolean name="face_normals" value="true"/></shape></scene>"#,
    )
    .unwrap();
    let l = load_text(
        &scene_xml(r#"<include filename="frag/shapes.xml"/>"#),
        Some(&dir),
        &LoadOptions::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(l.scene.triangles, loaded[0]);
    // Bad files: truncated binary, index out of range, a two-corner face, no faces.
    let mut bytes = Vec::new();
    write_ply(&mut bytes, "binary_little_endian", &p, None, &faces).unwrap();
    std::fs::write(dir.join("cut.ply"), &bytes[..bytes.len() - 3]).unwrap();
    let e = bdpm_host::scene::meshfile::load_ply(&dir.join("cut.ply"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("cut.ply"), "{e}");
    for (name, faces, want) in [
        ("range.ply", vec![vec![0, 1, 99]], "out of range"),
        ("two.ply", vec![vec![0, 1]], "2 corners"),
    ] {
        let mut f = std::fs::File::create(dir.join(name)).unwrap();
        write_ply(&mut f, "ascii", &p, None, &faces).unwrap();
        drop(f);
        let e = bdpm_host::scene::meshfile::load_ply(&dir.join(name))
            .unwrap_err()
            .to_string();
        assert!(e.contains(want), "{e}");
    }
    std::fs::write(
        dir.join("points.ply"),
        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n",
    )
    .unwrap();
    let e = bdpm_host::scene::meshfile::load_ply(&dir.join("points.ply"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("no face element"), "{e}");
}

#[test]
fn smooth_normals_and_mesh_transforms() {
    let dir = tmpdir("smooth");
    // A tetrahedron-like cap with shared vertices: smooth normals differ from face normals.
    let p = vec![
        [0.0, 0.0, 1.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [-1.0, -1.0, 0.0],
    ];
    let faces = vec![vec![0, 1, 2], vec![0, 2, 3], vec![0, 3, 1]];
    let mut f = std::fs::File::create(dir.join("cap.ply")).unwrap();
    write_ply(&mut f, "ascii", &p, None, &faces).unwrap();
    drop(f);
    let xml = |extra: &str| {
        scene_xml(&format!(
            r#"<shape type="ply"><string name="filename" value="cap.ply"/>{extra}</shape>"#
        ))
    };
    let smooth = load_text(&xml(""), Some(&dir), &LoadOptions::default())
        .unwrap()
        .scene;
    let face = load_text(
        &xml(r#"<boolean name="face_normals" value="true"/>"#),
        Some(&dir),
        &LoadOptions::default(),
    )
    .unwrap()
    .scene;
    // At the apex the smooth normal is shared by all three faces and points up.
    let apex = smooth.normals[0][0];
    assert_eq!(smooth.normals[1][0], apex);
    assert!(apex[2] > 0.9, "{apex:?}");
    assert_ne!(face.normals[0][0], face.normals[1][0]);
    // flip_normals reverses the winding and the normals; a translation moves the vertices
    // and leaves the normals.
    let flipped = load_text(
        &xml(r#"<boolean name="flip_normals" value="true"/><transform name="to_world"><translate z="2"/></transform>"#),
        Some(&dir),
        &LoadOptions::default(),
    )
    .unwrap()
    .scene;
    assert_eq!(flipped.triangles[0].v0, [0.0, 0.0, 3.0]);
    assert_eq!(flipped.triangles[0].v1, [0.0, 1.0, 2.0]);
    let f = flipped.normals[0][0];
    assert!(
        (0..3).all(|a| (f[a] + apex[a]).abs() < 1e-6),
        "{f:?} {apex:?}"
    );
    // A non-uniform scale maps normals by the inverse transpose.
    let scaled = load_text(
        &xml(r#"<boolean name="face_normals" value="true"/><transform name="to_world"><scale x="2"/></transform>"#),
        Some(&dir),
        &LoadOptions::default(),
    )
    .unwrap()
    .scene;
    let t = scaled.triangles[0];
    let e1 = [0, 1, 2].map(|a| t.v1[a] - t.v0[a]);
    let e2 = [0, 1, 2].map(|a| t.v2[a] - t.v0[a]);
    let n = scaled.normals[0][0];
    assert!((0..3).map(|a| n[a] * e1[a]).sum::<f32>().abs() < 1e-6);
    assert!((0..3).map(|a| n[a] * e2[a]).sum::<f32>().abs() < 1e-6);
    // A TOML mesh with a singular transform is an error naming the field.
    let toml = "name = \"p\"\n[camera]\nposition = [0.0, 0.0, 5.0]\nforward = [0.0, 0.0, -1.0]\nup = [0.0, 1.0, 0.0]\nhfov_deg = 40.0\nwidth = 8\nheight = 8\n[[materials]]\nname = \"w\"\ntype = \"lambert\"\nkd = [0.5, 0.5, 0.5]\n[[meshes]]\nmaterial = \"w\"\nply = \"cap.ply\"\ntransform = [[0.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]\n[[lights]]\ntype = \"environment\"\nradiance = [1.0, 1.0, 1.0]\n";
    std::fs::write(dir.join("bad.toml"), toml).unwrap();
    let e = Scene::load(&dir.join("bad.toml")).unwrap_err().to_string();
    assert!(e.contains("meshes[0].ply") && e.contains("singular"), "{e}");
}
