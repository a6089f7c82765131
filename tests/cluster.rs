//! A render split across processes: parts rendered by separate processes at once and merged
//! give the bits of one render of all their iterations (fixed BDD and `optimal-box`, whose
//! frozen map every process builds from the seed alone; a shrinking radius, which depends on
//! the global iteration index only); so do parts of the optimal strategies with their
//! default continuation roulette and weight memo, at any thread count; a part of another
//! scene or setting (continuation and weights included) is refused; a
//! resumed render equals an uninterrupted one; a corrupt, truncated or foreign accumulation
//! file is an error naming the file, never a wrong image.
//!
//! The three processes are this test binary itself, re-run on [`part_child`] with the part
//! to render in `BDPM_CLUSTER_CHILD` (a plain run of the suite sees no such variable and
//! passes it at once).

use std::path::{Path, PathBuf};
use std::process::Command;

use bdpm_core::mis::Strategy;
use bdpm_host::accel::BuildQuality;
use bdpm_host::accum::{
    AccumError, AccumHeader, Accumulation, Fingerprint, decode_accum, encode_accum, read_accum,
};
use bdpm_host::cluster::{MergeError, merge_parts};
use bdpm_host::render::{
    ContinuationRule, Prepared, ROULETTE_COST_RATIO, ROULETTE_FLOOR, RenderSettings, Weights,
};
use bdpm_host::scene::Scene;

use crate::support::small_builtin;

const SIDE: u32 = 10;
const TOTAL: u32 = 6;
const CHILD_VAR: &str = "BDPM_CLUSTER_CHILD";

fn strategy_of(label: &str) -> Strategy {
    match label {
        "optimal-box" => Strategy::OptimalBox,
        _ => Strategy::Fixed,
    }
}

/// Small settings with a shrinking radius (α = 0.75: each iteration's radius depends on
/// its global index).
fn settings(
    scene: &Scene,
    strategy: Strategy,
    seed: u64,
    end: u32,
    threads: usize,
) -> RenderSettings {
    let mut s = RenderSettings::from_scene(scene);
    s.iterations = Some(end);
    s.light_paths = 1500;
    s.alpha = 0.75;
    s.threads = threads;
    s.seed = seed;
    s.strategy = strategy;
    s
}

/// Renders iterations `start..end` of `scene` and returns the accumulation file's bytes.
fn part_bytes(scene: &Scene, strategy: Strategy, seed: u64, range: [u32; 2]) -> Vec<u8> {
    part_bytes_with(scene, &settings(scene, strategy, seed, range[1], 1), range)
}

/// [`part_bytes`] with the settings given (their iteration budget replaced by the range's
/// end).
fn part_bytes_with(scene: &Scene, s: &RenderSettings, range: [u32; 2]) -> Vec<u8> {
    let prepared = Prepared::new(scene, BuildQuality::Medium).unwrap();
    let mut s = s.clone();
    s.iterations = Some(range[1]);
    let cam = &scene.desc.camera;
    let start = Accumulation::new(cam.width, cam.height, range[0]);
    let out = prepared.render_from(&s, start, |_| {}).unwrap();
    let mut header = AccumHeader::new(Fingerprint::new(scene, &s), &scene.source, &out.accum);
    header.target = Some(range);
    encode_accum(&header, &out.accum)
}

/// The child process: renders the part named in `BDPM_CLUSTER_CHILD`
/// (`scene strategy start end file`) and writes its accumulation file.
#[test]
fn part_child() {
    let Ok(spec) = std::env::var(CHILD_VAR) else {
        return;
    };
    let f: Vec<&str> = spec.split(' ').collect();
    let scene = small_builtin(f[0], SIDE);
    let range = [f[2].parse().unwrap(), f[3].parse().unwrap()];
    let bytes = part_bytes(&scene, strategy_of(f[1]), 1, range);
    std::fs::write(f[4], bytes).unwrap();
}

fn full_render(scene: &Scene, strategy: Strategy, end: u32) -> bdpm_host::render::RenderOutput {
    let prepared = Prepared::new(scene, BuildQuality::Medium).unwrap();
    prepared
        .render(&settings(scene, strategy, 1, end, 2), |_| {})
        .unwrap()
}

fn bits(img: &[[f32; 3]]) -> Vec<u32> {
    img.iter().flatten().map(|c| c.to_bits()).collect()
}

fn three_processes_merge_to_one_render(scene_name: &str, label: &str) {
    let dir = tempfile::tempdir().unwrap();
    let exe = std::env::current_exe().unwrap();
    let ranges = [[0u32, 2], [2, 4], [4, TOTAL]];
    let paths: Vec<PathBuf> = (0..3)
        .map(|k| dir.path().join(format!("part{k}.accum")))
        .collect();
    let children: Vec<_> = ranges
        .iter()
        .zip(&paths)
        .map(|(r, p)| {
            Command::new(&exe)
                .args(["cluster::part_child", "--exact", "--test-threads=1"])
                .env(
                    CHILD_VAR,
                    format!("{scene_name} {label} {} {} {}", r[0], r[1], p.display()),
                )
                .stdout(std::process::Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    for mut c in children {
        assert!(c.wait().unwrap().success(), "a part's process failed");
    }
    // Given out of order: the merge sorts them.
    let parts: Vec<(PathBuf, _)> = [2usize, 0, 1]
        .iter()
        .map(|&k| (paths[k].clone(), read_accum(&paths[k]).unwrap()))
        .collect();
    let merged = merge_parts(&parts, false).unwrap();
    assert!(merged.missing.is_empty());
    assert_eq!(merged.sums.ranges(), &[[0, TOTAL]]);
    let scene = small_builtin(scene_name, SIDE);
    let full = full_render(&scene, strategy_of(label), TOTAL);
    assert_eq!(
        merged.sums, full.accum,
        "{scene_name} {label}: the sums differ"
    );
    assert_eq!(
        bits(&merged.sums.mean_image()),
        bits(&full.image),
        "{scene_name} {label}: the merged image differs from the single render"
    );
    assert_eq!(
        merged.sums.split_half_rmse(None),
        full.accum.split_half_rmse(None)
    );
}

#[test]
fn three_processes_fixed_bdd_merge_to_the_single_render() {
    three_processes_merge_to_one_render("svcm-point", "fixed");
}

#[test]
fn three_processes_optimal_box_merge_to_the_single_render() {
    three_processes_merge_to_one_render("svcm-point", "optimal-box");
}

/// The optimal strategies' defaults — the continuation roulette and the weight memo — keep a
/// split render exact: iterations 0..N rendered in one go equal parts 0..k and k..N merged,
/// bit for bit, whatever the thread counts of the parts and of the whole. The roulette's λ
/// is a function of the scene, the settings and the frozen map; a memo value is a pure
/// function of its key, so a part that starts with an empty memo reads the same weights as
/// the whole render whose memo was filled by earlier iterations (α = 1: ν never changes and
/// the memo is kept across all iterations) or emptied at every iteration (α = 0.75).
#[test]
fn parts_with_the_default_roulette_and_memo_merge_to_the_single_render() {
    let scene = small_builtin("svcm-point", SIDE);
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    for strategy in [Strategy::OptimalBox, Strategy::Optimal] {
        for alpha in [1.0, 0.75] {
            let mut s = settings(&scene, strategy, 1, TOTAL, 2);
            s.alpha = alpha;
            assert_eq!(
                (s.continuation, s.weights),
                (
                    ContinuationRule::Roulette {
                        floor: ROULETTE_FLOOR,
                        cost_ratio: ROULETTE_COST_RATIO
                    },
                    Weights::Cached
                ),
                "the defaults of the optimal strategies"
            );
            let label = format!("{strategy:?} α = {alpha}");
            let whole: Vec<_> = [1usize, 2]
                .iter()
                .map(|&threads| {
                    let mut s = s.clone();
                    s.threads = threads;
                    prepared.render(&s, |_| {}).unwrap()
                })
                .collect();
            let st = &whole[1].stats;
            assert!(st.roulette_lambda > 0.0, "{label}: the roulette is off");
            assert!(st.memo_entries > 0, "{label}: the memo is unused");
            assert_eq!(whole[0].accum, whole[1].accum, "{label}: 1 vs 2 threads");
            for (k, threads) in [(1u32, [1usize, 2]), (3, [2, 1]), (5, [2, 2])] {
                let parts: Vec<_> = [[0, k], [k, TOTAL]]
                    .iter()
                    .zip(threads)
                    .enumerate()
                    .map(|(i, (&range, t))| {
                        let mut s = s.clone();
                        s.threads = t;
                        decoded(&format!("p{i}.accum"), &part_bytes_with(&scene, &s, range))
                    })
                    .collect();
                let merged = merge_parts(&parts, false).unwrap();
                assert!(merged.missing.is_empty());
                assert_eq!(
                    merged.sums, whole[1].accum,
                    "{label}: parts 0..{k} and {k}..{TOTAL} ({threads:?} threads)"
                );
                assert_eq!(
                    bits(&merged.sums.mean_image()),
                    bits(&whole[0].image),
                    "{label}: the merged image at k = {k}"
                );
            }
        }
    }
}

fn decoded(name: &str, bytes: &[u8]) -> (PathBuf, bdpm_host::accum::AccumFile) {
    let p = PathBuf::from(name);
    let f = decode_accum(&p, bytes).unwrap();
    (p, f)
}

#[test]
fn a_part_of_another_scene_or_setting_is_refused() {
    let scene = small_builtin("svcm-point", SIDE);
    let a = decoded("a.accum", &part_bytes(&scene, Strategy::Fixed, 1, [0, 1]));
    let seed2 = decoded("b.accum", &part_bytes(&scene, Strategy::Fixed, 2, [1, 2]));
    let other = small_builtin("cornell", SIDE);
    let cornell = decoded("c.accum", &part_bytes(&other, Strategy::Fixed, 1, [1, 2]));
    let mut moved = small_builtin("svcm-point", SIDE);
    moved.triangles[0].v0[0] += 1e-3;
    let edited = decoded("d.accum", &part_bytes(&moved, Strategy::Fixed, 1, [1, 2]));
    // The continuation rule and the weights change an optimal strategy's bits: parts that
    // differ in either are refused too.
    let base = settings(&scene, Strategy::OptimalBox, 1, 2, 1);
    let opt = decoded("o.accum", &part_bytes_with(&scene, &base, [0, 1]));
    let mut s = base.clone();
    s.continuation = ContinuationRule::Always;
    let always = decoded("always.accum", &part_bytes_with(&scene, &s, [1, 2]));
    let mut s = base.clone();
    s.weights = Weights::Exact;
    let exact = decoded("exact.accum", &part_bytes_with(&scene, &s, [1, 2]));
    let mut s = base.clone();
    s.continuation = ContinuationRule::Roulette {
        floor: 0.25,
        cost_ratio: ROULETTE_COST_RATIO,
    };
    let floor = decoded("floor.accum", &part_bytes_with(&scene, &s, [1, 2]));
    for (first, part, field) in [
        (&opt, always, "continuation"),
        (&opt, exact, "weights"),
        (&opt, floor, "continuation"),
        (&a, seed2, "seed"),
        (&a, cornell, "scene_hash"),
        (&a, edited, "scene_hash"),
    ] {
        let (name, first_name) = (part.0.display().to_string(), first.0.display().to_string());
        let e = merge_parts(&[first.clone(), part], false).unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, MergeError::Mismatch { .. }), "{msg}");
        assert!(
            msg.contains(&name) && msg.contains(&first_name) && msg.contains(field),
            "{msg}"
        );
    }
    // Overlapping and repeated ranges, and a gap unless allowed.
    let b = decoded("b.accum", &part_bytes(&scene, Strategy::Fixed, 1, [0, 2]));
    let e = merge_parts(&[a.clone(), b], false).unwrap_err();
    assert!(matches!(e, MergeError::Overlap { .. }), "{e}");
    let e = merge_parts(&[a.clone(), a.clone()], false).unwrap_err();
    assert!(matches!(e, MergeError::Repeated { .. }), "{e}");
    let c = decoded("c.accum", &part_bytes(&scene, Strategy::Fixed, 1, [2, 3]));
    let e = merge_parts(&[a.clone(), c.clone()], false).unwrap_err();
    assert!(
        matches!(&e, MergeError::Missing { missing, .. } if missing == &vec![[1, 2]]),
        "{e}"
    );
    let m = merge_parts(&[a, c], true).unwrap();
    assert_eq!(m.missing, vec![[1, 2]]);
    assert_eq!(m.header.missing, vec![[1, 2]]);
    assert_eq!(m.sums.count(), 2);
}

#[test]
fn a_resumed_render_equals_an_uninterrupted_one() {
    for label in ["fixed", "optimal-box"] {
        let scene = small_builtin("svcm-point", SIDE);
        let strategy = strategy_of(label);
        // "Interrupted" after 2 of 5 iterations: the sums go through the file format.
        let (path, file) = decoded("r.accum", &part_bytes(&scene, strategy, 1, [0, 2]));
        let resumed_settings = file.header.fingerprint.settings(&path, 5).unwrap();
        let mut s = settings(&scene, strategy, 1, 5, 2);
        s.threads = 1;
        assert_eq!(resumed_settings, s, "the file records every setting");
        let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
        let resumed = prepared.render_from(&s, file.sums, |_| {}).unwrap();
        let full = full_render(&scene, strategy, 5);
        assert_eq!(resumed.accum, full.accum, "{label}");
        assert_eq!(bits(&resumed.image), bits(&full.image), "{label}");
    }
}

fn expect_err(path: &Path, bytes: &[u8], what: &str) -> AccumError {
    let e = decode_accum(path, bytes).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains(&path.display().to_string()),
        "{what}: the error does not name the file: {msg}"
    );
    e
}

#[test]
fn a_corrupt_truncated_or_foreign_part_is_an_error() {
    let scene = small_builtin("svcm-point", SIDE);
    let good = part_bytes(&scene, Strategy::Fixed, 1, [0, 2]);
    let p = Path::new("parts/p1.accum");
    assert!(decode_accum(p, &good).is_ok());
    let n = good.len();
    // A flipped bit in the sums, in the checksum, in the header.
    for at in [n - 100, n - 1, 40] {
        let mut b = good.clone();
        b[at] ^= 0x10;
        let e = expect_err(p, &b, "flipped bit");
        assert!(
            matches!(
                e,
                AccumError::Checksum { .. } | AccumError::Header { .. } | AccumError::Field { .. }
            ),
            "{e}"
        );
    }
    // Truncated anywhere, padded.
    for len in [0, 5, 12, 100, n / 2, n - 1] {
        let e = expect_err(p, &good[..len], "truncated");
        assert!(
            matches!(
                e,
                AccumError::Foreign { .. }
                    | AccumError::Length { .. }
                    | AccumError::TruncatedHeader { .. }
            ),
            "{len}: {e}"
        );
    }
    let mut padded = good.clone();
    padded.push(0);
    assert!(matches!(
        expect_err(p, &padded, "padded"),
        AccumError::Length { .. }
    ));
    // Foreign files and another version.
    let e = expect_err(p, b"v/1\x01 an EXR image", "exr");
    assert!(matches!(e, AccumError::Foreign { .. }), "{e}");
    let e = expect_err(p, b"not an accumulation file at all", "text");
    assert!(matches!(e, AccumError::Foreign { .. }), "{e}");
    let mut v2 = good.clone();
    v2[8] = 2;
    assert!(matches!(
        expect_err(p, &v2, "version"),
        AccumError::Version { version: 2, .. }
    ));
    // A header claiming a huge image is refused before any allocation.
    let text = String::from_utf8_lossy(&good[16..]).into_owned();
    let hlen = u32::from_le_bytes([good[12], good[13], good[14], good[15]]) as usize;
    let json = &text[..hlen];
    let huge = json.replace(&format!("\"width\": {SIDE}"), "\"width\": 4000000000");
    let mut b = good[..12].to_vec();
    b.extend_from_slice(&(huge.len() as u32).to_le_bytes());
    b.extend_from_slice(huge.as_bytes());
    b.extend_from_slice(&good[16 + hlen..]);
    let e = expect_err(p, &b, "huge");
    assert!(matches!(e, AccumError::Field { .. }), "{e}");
    // Through the file system, the bounded reader names the file too.
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("cut.accum");
    std::fs::write(&f, &good[..n - 7]).unwrap();
    let e = read_accum(&f).unwrap_err();
    assert!(e.to_string().contains("cut.accum"), "{e}");
    let e = read_accum(&dir.path().join("missing.accum")).unwrap_err();
    assert!(e.to_string().contains("missing.accum"), "{e}");
}
