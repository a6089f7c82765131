//! Body of the `scene` fuzz target, shared with the corpus replay test: the TOML scene-file
//! parser and scene builder, and the Mitsuba XML loader (text that contains `<scene`, strict
//! and lenient), on arbitrary text. Properties: no panic; an error names the file
//! (`fuzz.toml`, `fuzz.xml`) and says what is wrong; a scene that loads has finite
//! triangles, one material index per triangle in range, shading normals for every triangle,
//! and exports to TOML that parses again.

use bdpm_host::scene::{Scene, export_toml, mitsuba, parse_toml};

fn check_scene(s: &Scene) {
    assert_eq!(s.material.len(), s.triangles.len());
    assert_eq!(s.normals.len(), s.triangles.len());
    for (t, &m) in s.triangles.iter().zip(&s.material) {
        assert!((m as usize) < s.desc.materials.len());
        assert!(t.v0.iter().chain(&t.v1).chain(&t.v2).all(|c| c.is_finite()));
    }
    let out = export_toml(&s.desc).expect("a loaded scene exports");
    parse_toml(&out, "export.toml").expect("an exported scene parses");
}

fn check_xml(text: &str) {
    // No files (the loader is given no directory, so includes and meshes are refused
    // anyway); spheres are 81 920 triangles each, so keep a few.
    if text.matches("sphere").count() > 4 || text.matches("disk").count() > 64 {
        return;
    }
    for lenient in [false, true] {
        let opts = mitsuba::LoadOptions {
            defines: vec![("fuzz".into(), "1".into())],
            lenient,
        };
        match mitsuba::load_str(text, "fuzz.xml", None, &opts) {
            Err(e) => {
                let m = e.to_string();
                assert!(
                    m.contains("fuzz.xml") && m.len() > 12,
                    "unhelpful error: {m}"
                );
            }
            Ok(l) => {
                check_scene(&l.scene);
                for w in &l.warnings {
                    assert!(w.file == "fuzz.xml" && w.line >= 1, "{w}");
                }
            }
        }
    }
}

pub fn check(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if text.contains("<scene") {
        check_xml(text);
        return;
    }
    // Mesh files are not fuzzed here (the OBJ loader has its own tests): leave out scenes that
    // reference files, so the target never reads the disk.
    if text.contains("obj") {
        return;
    }
    let desc = match parse_toml(text, "fuzz.toml") {
        Ok(d) => d,
        Err(e) => {
            let m = e.to_string();
            assert!(
                m.contains("fuzz.toml") && m.len() > 12,
                "unhelpful error: {m}"
            );
            return;
        }
    };
    // Huge tessellations would only measure memory (the builder allows 8 levels, 1.3 M
    // triangles per sphere): keep the fuzzed scenes under 2 M sphere triangles.
    let sphere_tris: u64 = desc
        .spheres
        .iter()
        .map(|s| 20u64 << (2 * s.subdivisions.min(8)))
        .sum();
    if sphere_tris > 2_000_000 {
        return;
    }
    match Scene::from_desc(desc, "fuzz.toml", Some(text), None) {
        Err(e) => {
            let m = e.to_string();
            assert!(m.contains("fuzz.toml"), "unhelpful error: {m}");
        }
        Ok(s) => check_scene(&s),
    }
}
