//! The cluster workflow through the real binary: parts rendered by three `bdpm render
//! --part K/3` processes at once and `bdpm merge`d give the image bits of one `bdpm render`;
//! `--part auto` reads a Slurm array's or a Kubernetes Indexed Job's index; `--resume`
//! continues a render stopped early to the bits of an uninterrupted one; `merge` refuses
//! mismatched, overlapping, truncated and foreign parts, naming them, reports missing
//! ranges and marks an `--allow-gaps` merge incomplete.

use std::fs;
use std::path::Path;
use std::process::{Command, Output, Stdio};

fn bdpm_cmd(dir: &Path, args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_bdpm"));
    c.args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("JOB_COMPLETION_INDEX");
    c
}

fn bdpm(dir: &Path, args: &[&str]) -> Output {
    bdpm_cmd(dir, args).output().expect("spawn bdpm")
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "bdpm failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn fails(o: &Output) -> String {
    assert!(!o.status.success(), "bdpm succeeded unexpectedly");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A 16×16 svcm-point as a scene file in `dir`.
fn small_scene(dir: &Path) {
    let o = bdpm(dir, &["scenes", "--export", "svcm-point"]);
    let text = ok(&o)
        .replace("width = 512", "width = 16")
        .replace("height = 512", "height = 16");
    assert!(text.contains("width = 16"), "the export changed: {text}");
    fs::write(dir.join("s.toml"), text).unwrap();
}

const QUICK: [&str; 5] = ["--scene", "s.toml", "--photons", "1500", "--quiet"];

/// `render` with [`QUICK`], one thread unless `extra` says otherwise.
fn args<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec!["render"];
    v.extend_from_slice(&QUICK);
    if !extra.contains(&"--threads") {
        v.extend_from_slice(&["--threads", "1"]);
    }
    v.extend_from_slice(extra);
    v
}

fn three_parts_at_once(strategy: &str) {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    small_scene(dir);
    let children: Vec<_> = (1..=3)
        .map(|k| {
            let part = format!("{k}/3");
            let out = format!("p{k}.exr");
            bdpm_cmd(
                dir,
                &args(&[
                    "--iterations",
                    "7",
                    "--alpha",
                    "0.75",
                    "--strategy",
                    strategy,
                    "--part",
                    &part,
                    "--out",
                    &out,
                ]),
            )
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
        })
        .collect();
    for c in children {
        let o = c.wait_with_output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    ok(&bdpm(
        dir,
        &args(&[
            "--iterations",
            "7",
            "--alpha",
            "0.75",
            "--strategy",
            strategy,
            "--threads",
            "2",
            "--out",
            "full.exr",
        ]),
    ));
    let said = ok(&bdpm(
        dir,
        &[
            "merge", "p3.accum", "p1.accum", "p2.accum", "--out", "m.exr",
        ],
    ));
    assert!(said.contains("iterations 0..7 of 0..7"), "{said}");
    assert_eq!(
        fs::read(dir.join("m.exr")).unwrap(),
        fs::read(dir.join("full.exr")).unwrap(),
        "{strategy}: the merged EXR differs from the single render"
    );
    let csv = fs::read_to_string(dir.join("m.csv")).unwrap();
    let full_csv = fs::read_to_string(dir.join("full.csv")).unwrap();
    let split_half = |t: &str| {
        t.lines()
            .last()
            .unwrap()
            .rsplit(',')
            .next()
            .unwrap()
            .to_string()
    };
    assert_eq!(
        split_half(&csv),
        split_half(&full_csv),
        "split-half estimate"
    );
    assert!(
        !dir.join("full.accum").exists(),
        "a full render writes no sums by default"
    );
}

#[test]
fn three_part_processes_merge_to_the_single_render_fixed() {
    three_parts_at_once("fixed");
}

#[test]
fn three_part_processes_merge_to_the_single_render_optimal_box() {
    three_parts_at_once("optimal-box");
}

#[test]
fn part_auto_reads_slurm_and_kubernetes_indices() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    small_scene(dir);
    let render = |env: &[(&str, &str)], out: &str| {
        let mut c = bdpm_cmd(
            dir,
            &args(&["--iterations", "6", "--part", "auto", "--out", out]),
        );
        for (k, v) in env {
            c.env(k, v);
        }
        c.output().unwrap()
    };
    let said = ok(&render(
        &[
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ],
        "slurm.exr",
    ));
    assert!(said.contains("iterations 4..6"), "{said}");
    let said = ok(&render(
        &[("JOB_COMPLETION_INDEX", "0"), ("BDPM_PART_COUNT", "2")],
        "k8s.exr",
    ));
    assert!(said.contains("iterations 0..3"), "{said}");
    let e = fails(&render(&[("JOB_COMPLETION_INDEX", "0")], "x.exr"));
    assert!(e.contains("BDPM_PART_COUNT"), "{e}");
    let e = fails(&render(&[], "x.exr"));
    assert!(e.contains("SLURM_ARRAY_TASK_ID"), "{e}");
}

#[test]
fn resume_continues_to_the_uninterrupted_bits() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    small_scene(dir);
    // A time budget shorter than one iteration stops after the first: the sums are kept.
    let said = ok(&bdpm(
        dir,
        &args(&["--iterations", "4", "--time", "0.001", "--out", "r.exr"]),
    ));
    assert!(said.contains("iterations 1..4 remain"), "{said}");
    let said = ok(&bdpm(
        dir,
        &["render", "--resume", "r.accum", "--quiet", "--threads", "2"],
    ));
    assert!(said.contains("sums of iterations 0..4"), "{said}");
    ok(&bdpm(
        dir,
        &args(&["--iterations", "4", "--out", "full.exr"]),
    ));
    assert_eq!(
        fs::read(dir.join("r.exr")).unwrap(),
        fs::read(dir.join("full.exr")).unwrap()
    );
    // Resuming a complete render (a re-run cluster task) does nothing, successfully.
    let before = fs::read(dir.join("r.accum")).unwrap();
    let said = ok(&bdpm(dir, &["render", "--resume", "r.accum"]));
    assert!(said.contains("nothing to continue"), "{said}");
    assert_eq!(fs::read(dir.join("r.accum")).unwrap(), before);
    let e = fails(&bdpm(
        dir,
        &["render", "--resume", "r.accum", "--seed", "2"],
    ));
    assert!(e.contains("--seed"), "{e}");
    // The scene file edited since: refused, naming the file.
    let text = fs::read_to_string(dir.join("s.toml")).unwrap();
    fs::write(dir.join("t.toml"), text.replace("width = 16", "width = 17")).unwrap();
    ok(&bdpm(
        dir,
        &args(&["--iterations", "4", "--time", "0.001", "--out", "q.exr"]),
    ));
    let e = fails(&bdpm(
        dir,
        &[
            "render", "--resume", "q.accum", "--scene", "t.toml", "--quiet",
        ],
    ));
    assert!(e.contains("q.accum") && e.contains("width"), "{e}");
}

#[test]
fn merge_refuses_bad_sets_naming_the_files() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    small_scene(dir);
    for part in [
        &["--iterations", "0..2", "--out", "a.exr"][..],
        &["--iterations", "2..3", "--out", "b.exr"],
        &["--iterations", "3..4", "--out", "c.exr"],
        &["--iterations", "1..3", "--out", "over.exr"],
        &["--iterations", "2..3", "--seed", "9", "--out", "seed.exr"],
    ] {
        ok(&bdpm(dir, &args(part)));
    }
    let merge = |parts: &[&str], extra: &[&str]| {
        let mut a = vec!["merge"];
        a.extend_from_slice(parts);
        a.extend_from_slice(&["--out", "m.exr"]);
        a.extend_from_slice(extra);
        bdpm(dir, &a)
    };
    let e = fails(&merge(&["a.accum", "seed.accum"], &[]));
    assert!(
        e.contains("seed.accum") && e.contains("seed: 9 vs 1"),
        "{e}"
    );
    let e = fails(&merge(&["a.accum", "over.accum"], &[]));
    assert!(e.contains("over.accum") && e.contains("overlap"), "{e}");
    let e = fails(&merge(&["a.accum", "a.accum"], &[]));
    assert!(e.contains("given twice"), "{e}");
    let e = fails(&merge(&["a.accum", "c.accum"], &[]));
    assert!(e.contains("missing iterations 2..3"), "{e}");
    assert!(
        !dir.join("m.exr").exists(),
        "a refused merge writes nothing"
    );
    let bytes = fs::read(dir.join("b.accum")).unwrap();
    fs::write(dir.join("cut.accum"), &bytes[..bytes.len() - 10]).unwrap();
    let e = fails(&merge(&["a.accum", "cut.accum", "c.accum"], &[]));
    assert!(e.contains("cut.accum") && e.contains("truncated"), "{e}");
    let e = fails(&merge(&["a.accum", "a.exr"], &[]));
    assert!(
        e.contains("a.exr") && e.contains("not a bdpm accumulation file"),
        "{e}"
    );
    // Its own output may not overwrite a part.
    let e = fails(&bdpm(
        dir,
        &["merge", "a.accum", "b.accum", "--out", "a.exr"],
    ));
    assert!(e.contains("would overwrite"), "{e}");
    // With --allow-gaps: merged and marked.
    let said = ok(&merge(&["a.accum", "c.accum"], &["--allow-gaps"]));
    assert!(said.contains("INCOMPLETE"), "{said}");
    let json = fs::read_to_string(dir.join("m.json")).unwrap();
    assert!(json.contains("\"incomplete\": true"), "{json}");
    assert!(
        fs::read_to_string(dir.join("m.csv"))
            .unwrap()
            .contains("INCOMPLETE")
    );
    // The merged sums merge again (hierarchical merges).
    ok(&bdpm(
        dir,
        &["merge", "m.accum", "b.accum", "--out", "all.exr"],
    ));
    let json = fs::read_to_string(dir.join("all.json")).unwrap();
    assert!(json.contains("\"incomplete\": false"), "{json}");
}
