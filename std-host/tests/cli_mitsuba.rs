#![cfg(feature = "cli")]
//! The `bdpm` binary on Mitsuba XML scenes: the positional scene argument, `-D`, strict
//! refusals with file and line, `--lenient` warnings on stderr and in the JSON summary,
//! `check` notes, and `scenes --export FILE` writing a TOML file that loads back.

use std::fs;
use std::path::Path;
use std::process::{Command, Output, Stdio};

fn bdpm(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bdpm"))
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .output()
        .expect("spawn bdpm")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A small closed box lit by a rectangle, with `bsdf` on its floor.
fn scene(bsdf: &str) -> String {
    format!(
        r#"<scene version="3.0.0">
    <default name="res" value="32"/>
    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world"><lookat origin="0, 1, 3" target="0, 1, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="2"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/><rfilter type="box"/></film>
    </sensor>
    <shape type="cube"><boolean name="flip_normals" value="true"/>
        <transform name="to_world"><scale value="4"/></transform>
        <bsdf type="diffuse"/></shape>
    <shape type="rectangle"><transform name="to_world"><rotate x="1" angle="-90"/></transform>
        {bsdf}</shape>
    <shape type="rectangle"><transform name="to_world"><scale value="0.3"/><rotate x="1" angle="90"/><translate y="2"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="10"/></emitter></shape>
</scene>
"#
    )
}

const QUICK: [&str; 6] = [
    "--iterations",
    "1",
    "--photons",
    "2000",
    "--quiet",
    "--threads",
];

#[test]
fn render_check_and_export_an_xml_scene() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    fs::write(dir.join("box.xml"), scene(r#"<bsdf type="roughplastic"/>"#)).unwrap();
    // check: positional, with notes.
    let o = bdpm(dir, &["check", "box.xml", "-D", "res=8"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    assert!(out.starts_with("box.xml: "), "{out}");
    assert!(out.contains("note: roughplastic"), "{out}");
    // render: positional scene, -D, JSON summary with the notes.
    let mut args = vec![
        "render", "box.xml", "-D", "res=8", "--json", "--out", "box.exr",
    ];
    args.extend_from_slice(&QUICK);
    args.push("1");
    let o = bdpm(dir, &args);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc["width"], 8);
    assert!(doc["scene_notes"].as_array().is_some_and(|n| !n.is_empty()));
    assert!(doc.get("scene_warnings").is_none());
    assert!(dir.join("box.exr").is_file());
    // scenes --export FILE: a TOML scene that loads to the same triangles.
    let o = bdpm(dir, &["scenes", "--export", "box.xml"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    fs::write(dir.join("box.toml"), &o.stdout).unwrap();
    let a = bdpm_host::scene::mitsuba::load(
        &dir.join("box.xml"),
        &bdpm_host::scene::mitsuba::LoadOptions::default(),
    )
    .unwrap();
    let b = bdpm_host::scene::Scene::load(&dir.join("box.toml")).unwrap();
    assert_eq!(a.scene.triangles, b.triangles);
    assert_eq!(a.scene.normals, b.normals);
    // --scene and the positional argument together are refused.
    let o = bdpm(dir, &["render", "box.xml", "--scene", "cornell"]);
    assert!(!o.status.success());
    // -D and --lenient belong to XML scenes.
    let o = bdpm(dir, &["check", "cornell", "-D", "a=1"]);
    assert!(!o.status.success());
    assert!(
        text(&o.stderr).contains("apply to Mitsuba XML"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn strict_refusals_and_lenient_warnings() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    fs::write(dir.join("p.xml"), scene(r#"<bsdf type="principled"/>"#)).unwrap();
    let mut args = vec!["render", "p.xml", "-D", "res=8", "--out", "p.exr"];
    args.extend_from_slice(&QUICK);
    args.push("1");
    let o = bdpm(dir, &args);
    assert!(!o.status.success());
    let err = text(&o.stderr);
    assert!(
        err.contains("p.xml:13: bsdf type 'principled' is not supported (supported: diffuse,"),
        "{err}"
    );
    assert!(!dir.join("p.exr").exists());
    args.extend_from_slice(&["--lenient", "--json"]);
    let o = bdpm(dir, &args);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(
        err.contains("warning: p.xml:13: bsdf type 'principled' is not supported; using diffuse"),
        "{err}"
    );
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let w = &doc["scene_warnings"][0];
    assert_eq!(w["file"], "p.xml");
    assert_eq!(w["line"], 13);
    assert!(w["substitute"].as_str().unwrap().contains("diffuse"));
    // The sidecar JSON keeps them too, in its summary.
    let side: serde_json::Value =
        serde_json::from_slice(&fs::read(dir.join("p.json")).unwrap()).unwrap();
    assert_eq!(side["summary"]["scene_warnings"], doc["scene_warnings"]);
    // check --lenient lists them.
    let o = bdpm(dir, &["check", "p.xml", "--lenient"]);
    assert!(o.status.success());
    assert!(text(&o.stdout).contains("warning: p.xml:13:"));
}
