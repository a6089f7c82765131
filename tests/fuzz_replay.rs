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

#[test]
fn bvh_view_corpus_replays() {
    let files = corpus("bvh_view");
    assert!(!files.is_empty(), "the bvh_view corpus is empty");
    for (path, bytes) in files {
        let r = std::panic::catch_unwind(|| bvh_view_body::check(&bytes));
        assert!(r.is_ok(), "fuzz regression: {}", path.display());
    }
}

#[test]
fn bvh_view_random_inputs() {
    // xorshift64*: 3000 inputs of 0..1200 bytes.
    let mut s = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = || {
        s ^= s >> 12;
        s ^= s << 25;
        s ^= s >> 27;
        s.wrapping_mul(0x2545_F491_4F6C_DD1D)
    };
    for _ in 0..3000 {
        let len = (next() % 1200) as usize;
        let bytes: Vec<u8> = (0..len).map(|_| next() as u8).collect();
        bvh_view_body::check(&bytes);
    }
}

#[test]
fn hashgrid_corpus_replays() {
    let files = corpus("hashgrid");
    assert!(!files.is_empty(), "the hashgrid corpus is empty");
    for (path, bytes) in files {
        let r = std::panic::catch_unwind(|| hashgrid_body::check(&bytes));
        assert!(r.is_ok(), "fuzz regression: {}", path.display());
    }
}

#[test]
fn hashgrid_random_inputs() {
    let mut s = 0x1234_5678_9ABC_DEF1u64;
    let mut next = || {
        s ^= s >> 12;
        s ^= s << 25;
        s ^= s >> 27;
        s.wrapping_mul(0x2545_F491_4F6C_DD1D)
    };
    for _ in 0..3000 {
        let len = (next() % 700) as usize;
        let bytes: Vec<u8> = (0..len).map(|_| next() as u8).collect();
        hashgrid_body::check(&bytes);
    }
}

#[test]
fn bsdf_corpus_replays() {
    let files = corpus("bsdf");
    assert!(!files.is_empty(), "the bsdf corpus is empty");
    for (path, bytes) in files {
        let r = std::panic::catch_unwind(|| bsdf_body::check(&bytes));
        assert!(r.is_ok(), "fuzz regression: {}", path.display());
    }
}

#[test]
fn bsdf_random_inputs() {
    let mut s = 0x0DDB_1A5E_5BAD_5EEDu64;
    let mut next = || {
        s ^= s >> 12;
        s ^= s << 25;
        s ^= s >> 27;
        s.wrapping_mul(0x2545_F491_4F6C_DD1D)
    };
    for _ in 0..20_000 {
        let len = (next() % 96) as usize;
        let bytes: Vec<u8> = (0..len).map(|_| next() as u8).collect();
        bsdf_body::check(&bytes);
    }
}
