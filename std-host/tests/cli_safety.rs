//! The `bdpm` binary on bad inputs and hostile output situations: every case of the safety
//! table in `docs/safety.md` that is about files or signals, driven through the real binary
//! in a fresh temporary directory. Each must give a clear error or a correct result, and
//! never lose or mix an existing output.

use std::fs;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bdpm(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bdpm"))
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .output()
        .expect("spawn bdpm")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A 16×16 Cornell box as a scene file in `dir`.
fn small_scene(dir: &Path, file: &str, name: &str) -> String {
    let o = bdpm(dir, &["scenes", "--export", "cornell"]);
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout)
        .unwrap()
        .replace("width = 512", "width = 16")
        .replace("height = 512", "height = 16")
        .replace("name = \"cornell\"", &format!("name = \"{name}\""));
    fs::write(dir.join(file), text).unwrap();
    file.to_string()
}

const QUICK: [&str; 5] = ["--iterations", "1", "--photons", "2000", "--quiet"];

fn render(dir: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["render"];
    args.extend_from_slice(extra);
    args.extend_from_slice(&QUICK);
    bdpm(dir, &args)
}

fn hidden_files(dir: &Path) -> Vec<String> {
    fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect()
}

fn assert_no_temporaries(d: &Path) {
    let left = hidden_files(d);
    assert!(left.is_empty(), "temporaries left: {left:?}");
}

#[test]
fn concurrent_renders_to_one_name_leave_one_whole_set() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = small_scene(d, "s.toml", "s");
    // The two expected sets, rendered alone (same seed ⇒ same bytes).
    for seed in ["1", "2"] {
        let o = render(
            d,
            &[
                "--scene",
                &scene,
                "--seed",
                seed,
                "--out",
                &format!("ref{seed}.exr"),
            ],
        );
        assert!(o.status.success(), "{}", stderr(&o));
    }
    for _round in 0..3 {
        let spawn = |seed: &str| {
            let mut args = vec![
                "render", "--scene", &scene, "--seed", seed, "--out", "a.exr",
            ];
            args.extend_from_slice(&QUICK);
            Command::new(env!("CARGO_BIN_EXE_bdpm"))
                .args(&args)
                .current_dir(d)
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        };
        let (a, b) = (spawn("1"), spawn("2"));
        for c in [a, b] {
            let o = c.wait_with_output().unwrap();
            assert!(o.status.success(), "{}", stderr(&o));
        }
        let exr = fs::read(d.join("a.exr")).unwrap();
        let json = fs::read_to_string(d.join("a.json")).unwrap();
        let seed = if exr == fs::read(d.join("ref1.exr")).unwrap() {
            "1"
        } else if exr == fs::read(d.join("ref2.exr")).unwrap() {
            "2"
        } else {
            panic!("a.exr is neither render: mixed bytes");
        };
        assert!(
            json.contains(&format!("\"seed\": {seed}")),
            "a.json is not seed {seed}'s"
        );
        assert_eq!(
            fs::read(d.join("a.png")).unwrap(),
            fs::read(d.join(format!("ref{seed}.png"))).unwrap(),
            "a.png is not seed {seed}'s"
        );
        assert_no_temporaries(d);
    }
}

#[cfg(unix)]
#[test]
fn planted_symlinks_and_stale_temporaries_are_not_followed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = small_scene(d, "s.toml", "s");
    fs::write(d.join("victim"), b"precious").unwrap();
    // The old predictable temporary names, as symlinks to the victim.
    for name in [".a.exr.exr", ".a.exr.tmp", ".a.png.tmp", ".a.json.tmp"] {
        std::os::unix::fs::symlink(d.join("victim"), d.join(name)).unwrap();
    }
    // A temporary left by a killed process (no process has this id).
    fs::write(d.join(".a.exr.bdpm4000000000-abcdef.tmp"), b"half").unwrap();
    let o = render(d, &["--scene", &scene, "--out", "a.exr"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(fs::read(d.join("victim")).unwrap(), b"precious");
    assert!(
        !d.join(".a.exr.bdpm4000000000-abcdef.tmp").exists(),
        "stale temporary kept"
    );
    assert!(
        fs::read(d.join("a.exr"))
            .unwrap()
            .starts_with(&[0x76, 0x2f, 0x31, 0x01])
    );
}

#[test]
fn default_outputs_never_overwrite_inputs_or_leave_the_directory() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("work");
    fs::create_dir(&d).unwrap();
    let scene = small_scene(&d, "cornell.toml", "cornell");
    let o = render(&d, &["--scene", &scene]);
    assert!(o.status.success(), "{}", stderr(&o));
    let reference = fs::read(d.join("cornell.exr")).unwrap();
    // The default output would be the reference itself: another name is chosen.
    let o = render(
        &d,
        &[
            "--scene",
            &scene,
            "--reference",
            "cornell.exr",
            "--seed",
            "5",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(fs::read(d.join("cornell.exr")).unwrap(), reference);
    assert!(d.join("cornell-2.exr").exists() && d.join("cornell-2.json").exists());
    // An explicit --out onto an input is refused, naming both.
    let o = render(
        &d,
        &[
            "--scene",
            &scene,
            "--reference",
            "cornell.exr",
            "--out",
            "cornell.exr",
        ],
    );
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("would overwrite the --reference"),
        "{}",
        stderr(&o)
    );
    assert_eq!(fs::read(d.join("cornell.exr")).unwrap(), reference);
    // An output named like the scene file's sibling (a scene file called x.json).
    fs::copy(d.join("cornell.toml"), d.join("x.json")).unwrap();
    let o = render(&d, &["--scene", "x.json", "--out", "x.exr"]);
    assert!(
        stderr(&o).contains("would overwrite the scene file"),
        "{}",
        stderr(&o)
    );
    // A scene named "../victim" writes into the current directory only.
    let evil = small_scene(&d, "evil.toml", "../victim");
    let o = render(&d, &["--scene", &evil]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(d.join("_victim.exr").exists());
    assert!(!dir.path().join("victim.exr").exists());
    // preview is named after its scene.
    let o = bdpm(&d, &["preview", "--scene", &scene]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(d.join("cornell-preview.exr").exists() && !d.join("svcm-point.exr").exists());
}

#[test]
fn a_failing_output_keeps_every_old_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = small_scene(d, "s.toml", "s");
    let o = render(d, &["--scene", &scene, "--out", "a.exr"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let old: Vec<Vec<u8>> = ["a.exr", "a.csv", "a.json"]
        .iter()
        .map(|f| fs::read(d.join(f)).unwrap())
        .collect();
    // The PNG cannot be written (a directory took its name): nothing is replaced.
    fs::remove_file(d.join("a.png")).unwrap();
    fs::create_dir(d.join("a.png")).unwrap();
    let o = render(d, &["--scene", &scene, "--out", "a.exr", "--seed", "9"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("a.png"), "{}", stderr(&o));
    for (f, bytes) in ["a.exr", "a.csv", "a.json"].iter().zip(&old) {
        assert_eq!(&fs::read(d.join(f)).unwrap(), bytes, "{f} changed");
    }
    assert_no_temporaries(d);
}

#[test]
fn a_bad_output_path_fails_before_the_render() {
    let dir = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    let o = bdpm(
        dir.path(),
        &["render", "--time", "3600", "--out", "typo/x.exr", "--quiet"],
    );
    assert!(!o.status.success());
    assert!(stderr(&o).contains("typo"), "{}", stderr(&o));
    assert!(t0.elapsed() < Duration::from_secs(60), "it rendered first");
}

#[cfg(unix)]
#[test]
fn sigint_and_sigterm_write_the_completed_iterations_and_exit_130() {
    for signal in ["-INT", "-TERM"] {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let scene = small_scene(d, "s.toml", "s");
        let child = Command::new(env!("CARGO_BIN_EXE_bdpm"))
            .args([
                "render",
                "--scene",
                &scene,
                "--time",
                "600",
                "--photons",
                "2000",
            ])
            .args(["--out", "a.exr", "--quiet", "--checkpoints", "every:1"])
            .current_dir(d)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Let it complete some iterations, then a real signal.
        std::thread::sleep(Duration::from_secs(3));
        let k = Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(k.success());
        let o = child.wait_with_output().unwrap();
        assert_eq!(o.status.code(), Some(130), "{signal}: {}", stderr(&o));
        let json = fs::read_to_string(d.join("a.json")).unwrap();
        assert!(json.contains("\"interrupted\": true"), "{signal}: {json}");
        let csv = fs::read_to_string(d.join("a.csv")).unwrap();
        assert!(csv.contains("# interrupted by a signal"), "{signal}: {csv}");
        assert!(d.join("a.exr").exists() && d.join("a.png").exists());
        assert_no_temporaries(d);
    }
}

#[test]
fn unbounded_inputs_are_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = small_scene(d, "s.toml", "s");
    let check = |args: &[&str], needle: &str| {
        let t0 = Instant::now();
        let o = bdpm(d, args);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "{args:?} took {:?}",
            t0.elapsed()
        );
    };
    check(
        &[
            "render",
            "--photons",
            "100000000",
            "--iterations",
            "1",
            "--quiet",
        ],
        "--max-memory",
    );
    let text = fs::read_to_string(d.join(&scene)).unwrap();
    fs::write(
        d.join("huge.toml"),
        text.replace("width = 16", "width = 16384")
            .replace("height = 16", "height = 16384"),
    )
    .unwrap();
    check(
        &["render", "--scene", "huge.toml", "--iterations", "1"],
        "accumulators",
    );
    let mut spheres = text.clone();
    for k in 0..40 {
        spheres.push_str(&format!(
            "\n[[spheres]]\ncenter = [{k}.0, 100.0, 100.0]\nradius = 1.0\nmaterial = \"white\"\nsubdivisions = 8\n"
        ));
    }
    fs::write(d.join("spheres.toml"), &spheres).unwrap();
    check(&["check", "spheres.toml"], "triangles");
    #[cfg(unix)]
    {
        check(&["render", "--scene", "/dev/zero"], "not a regular file");
        check(
            &["render", "--reference", "/dev/zero", "--iterations", "1"],
            "not a regular file",
        );
        let obj = text.replace(
            "[[meshes]]\nmaterial = \"white\"\nvertices = [[552.8",
            "[[meshes]]\nmaterial = \"white\"\nobj = \"/dev/zero\"\n\n[[meshes]]\nmaterial = \"white\"\nvertices = [[552.8",
        );
        assert_ne!(obj, text);
        fs::write(d.join("zero-obj.toml"), obj).unwrap();
        check(&["check", "zero-obj.toml"], "not a regular file");
    }
}

#[test]
fn silently_wrong_inputs_are_refused_or_said() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = small_scene(d, "s.toml", "s");
    let text = fs::read_to_string(d.join(&scene)).unwrap();
    let refused = |file: &str, body: &str, needles: &[&str]| {
        fs::write(d.join(file), body).unwrap();
        let o = bdpm(d, &["check", file]);
        assert!(!o.status.success(), "{file} loaded");
        for n in needles {
            assert!(stderr(&o).contains(n), "{file}: {}", stderr(&o));
        }
    };
    // OBJ with a NaN vertex; MTL with Kd −5 and Ke NaN.
    let with_obj = |obj: &str| {
        text.replacen(
            "[[meshes]]",
            &format!("[[meshes]]\nobj = \"{obj}\"\nmaterial = \"white\"\n\n[[meshes]]"),
            1,
        )
    };
    fs::write(d.join("nan.obj"), "v 0 0 0\nv 1 0 0\nv 0 nan 0\nf 1 2 3\n").unwrap();
    refused(
        "nan-obj.toml",
        &with_obj("nan.obj"),
        &["nan.obj", "not finite"],
    );
    for (mtl, needle) in [("Kd -5 0.5 0.5", "kd"), ("Ke 1 nan 1", "radiance")] {
        fs::write(d.join("m.mtl"), format!("newmtl bad\n{mtl}\n")).unwrap();
        fs::write(
            d.join("m.obj"),
            "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl bad\nf 1 2 3\n",
        )
        .unwrap();
        let body = text.replacen("[[meshes]]", "[[meshes]]\nobj = \"m.obj\"\n\n[[meshes]]", 1);
        refused("mtl.toml", &body, &["MTL material", needle]);
    }
    let sphere = format!(
        "{text}\n[[spheres]]\ncenter = [3e38, 0.0, 0.0]\nradius = 1.0\nmaterial = \"white\"\nsubdivisions = 1\n"
    );
    refused("far-sphere.toml", &sphere, &["spheres[0].center", "1e8"]);
    let far = text.replace("[552.8, 0.0, 0.0]", "[3e10, 0.0, 0.0]");
    refused("far.toml", &far, &["meshes[0].vertices", "1e8"]);
    let zero = text.replace("iterations = 16", "iterations = 0");
    assert_ne!(zero, text);
    refused("zero.toml", &zero, &["render.iterations"]);
    // Strategy constants outside [0, 1].
    for c in ["constant:1e38", "constant:-1"] {
        let o = render(d, &["--scene", &scene, "--strategy", c]);
        assert!(!o.status.success(), "{c} accepted");
        assert!(stderr(&o).contains("[0, 1]"), "{c}: {}", stderr(&o));
    }
    // A reference with a NaN pixel: finite metrics, the pixel counted in the CSV.
    let o = render(d, &["--scene", &scene, "--out", "r.exr"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut img = bdpm_host::image_io::read_exr(&d.join("r.exr")).unwrap();
    img.pixels[3] = [f32::NAN, 0.0, 0.0];
    bdpm_host::image_io::write_exr(&d.join("nan-ref.exr"), 16, 16, &img.pixels).unwrap();
    let o = render(
        d,
        &[
            "--scene",
            &scene,
            "--reference",
            "nan-ref.exr",
            "--out",
            "m.exr",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = fs::read_to_string(d.join("m.csv")).unwrap();
    assert!(csv.contains("1 reference pixels not finite"), "{csv}");
    let last = csv.lines().last().unwrap();
    assert!(!last.to_lowercase().contains("nan"), "{last}");
}

#[test]
fn messages_name_the_right_flag_field_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = small_scene(d, "s.toml", "s");
    let text = fs::read_to_string(d.join(&scene)).unwrap();
    let o = render(d, &["--scene", &scene, "--radius", "-1"]);
    assert!(
        stderr(&o).contains("--radius -1: expected a finite value > 0"),
        "{}",
        stderr(&o)
    );
    let o = bdpm(d, &["render", "--time", "1e7"]);
    assert!(stderr(&o).contains("1e7"), "{}", stderr(&o));
    // A bad [render] field is the file's, with its line; `check` validates it too.
    fs::write(
        d.join("r.toml"),
        text.replace("radius = 2.0", "radius = -2.0"),
    )
    .unwrap();
    for cmd in ["check", "render"] {
        let o = bdpm(
            d,
            &if cmd == "check" {
                vec!["check", "r.toml"]
            } else {
                vec!["render", "--scene", "r.toml", "--iterations", "1"]
            },
        );
        let e = stderr(&o);
        assert!(
            !o.status.success() && e.contains("r.toml:") && e.contains("render.radius"),
            "{cmd}: {e}"
        );
        assert!(!e.contains("--radius"), "{cmd}: blames a flag: {e}");
    }
    // Duplicate keys are named; an exported file takes an appended [[lights]].
    fs::write(d.join("dup.toml"), format!("name = \"x\"\n{text}")).unwrap();
    let o = bdpm(d, &["check", "dup.toml"]);
    assert!(
        stderr(&o).contains("duplicate key `name`"),
        "{}",
        stderr(&o)
    );
    let o = bdpm(d, &["scenes", "--export", "cornell"]);
    let mut exported = String::from_utf8(o.stdout).unwrap();
    exported.push_str(
        "\n[[lights]]\ntype = \"point\"\nposition = [1.0, 1.0, 1.0]\nintensity = [1.0, 1.0, 1.0]\n",
    );
    fs::write(d.join("lit.toml"), exported).unwrap();
    let o = bdpm(d, &["check", "lit.toml"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // A long but valid camera direction is accepted; a zero one blames `forward`.
    fs::write(
        d.join("far-cam.toml"),
        text.replace("forward = [0.0, 0.0, 1.0]", "forward = [0.0, 0.0, 1e30]"),
    )
    .unwrap();
    let o = bdpm(d, &["check", "far-cam.toml"]);
    assert!(o.status.success(), "{}", stderr(&o));
    fs::write(
        d.join("zero-cam.toml"),
        text.replace("forward = [0.0, 0.0, 1.0]", "forward = [0.0, 0.0, 0.0]"),
    )
    .unwrap();
    let o = bdpm(d, &["check", "zero-cam.toml"]);
    assert!(stderr(&o).contains("camera.forward"), "{}", stderr(&o));
}
