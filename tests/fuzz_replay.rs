//! Replays the committed fuzz corpora (`fuzz/corpus/<target>/`) through the same bodies the
//! cargo-fuzz targets run, so stable `cargo test` catches regressions without nightly; and
//! runs each body on seeded random inputs.

#[path = "fuzz_bsdf_body.rs"]
mod bsdf_body;
#[path = "fuzz_bvh_view_body.rs"]
mod bvh_view_body;
#[path = "fuzz_hashgrid_body.rs"]
mod hashgrid_body;

use std::path::PathBuf;

fn corpus(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../fuzz/corpus")
        .join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("corpus {}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            (p, bytes)
        })
        .collect()
}

/// Replays every file of `fuzz/corpus/<target>/` through `check`.
fn replay(target: &str, check: fn(&[u8])) {
    let files = corpus(target);
    assert!(!files.is_empty(), "the {target} corpus is empty");
    for (path, bytes) in files {
        let r = std::panic::catch_unwind(|| check(&bytes));
        assert!(r.is_ok(), "fuzz regression: {}", path.display());
    }
}

/// Runs `check` on `count` seeded xorshift64* inputs of `0..max_len` bytes.
fn random_inputs(seed: u64, count: usize, max_len: u64, check: fn(&[u8])) {
    let mut s = seed;
    let mut next = || {
        s ^= s >> 12;
        s ^= s << 25;
        s ^= s >> 27;
        s.wrapping_mul(0x2545_F491_4F6C_DD1D)
    };
    for _ in 0..count {
        let len = (next() % max_len) as usize;
        let bytes: Vec<u8> = (0..len).map(|_| next() as u8).collect();
        check(&bytes);
    }
}

#[test]
fn bvh_view_corpus_replays() {
    replay("bvh_view", bvh_view_body::check);
}

#[test]
fn bvh_view_random_inputs() {
    random_inputs(0x9E37_79B9_7F4A_7C15, 3000, 1200, bvh_view_body::check);
}

#[test]
fn hashgrid_corpus_replays() {
    replay("hashgrid", hashgrid_body::check);
}

#[test]
fn hashgrid_random_inputs() {
    random_inputs(0x1234_5678_9ABC_DEF1, 3000, 700, hashgrid_body::check);
}

#[test]
fn bsdf_corpus_replays() {
    replay("bsdf", bsdf_body::check);
}

#[test]
fn bsdf_random_inputs() {
    random_inputs(0x0DDB_1A5E_5BAD_5EED, 20_000, 96, bsdf_body::check);
}
