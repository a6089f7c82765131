//! Replays the committed fuzz corpora (`fuzz/corpus/<target>/`) through the same bodies the
//! cargo-fuzz targets run, so stable `cargo test` catches regressions without nightly; and
//! runs each body on seeded random inputs.

#[path = "fuzz_bsdf_body.rs"]
mod bsdf_body;
#[path = "fuzz_bvh_view_body.rs"]
mod bvh_view_body;
#[path = "fuzz_exr_body.rs"]
mod exr_body;
#[path = "fuzz_hashgrid_body.rs"]
mod hashgrid_body;
#[path = "fuzz_mis_body.rs"]
mod mis_body;
#[path = "fuzz_scene_body.rs"]
mod scene_body;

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

#[test]
fn mis_corpus_replays() {
    replay("mis", mis_body::check);
}

#[test]
fn mis_random_inputs() {
    random_inputs(0xD1B5_4A32_D192_ED03, 20_000, 400, mis_body::check);
}

#[test]
fn scene_corpus_replays() {
    replay("scene", scene_body::check);
}

#[test]
fn scene_random_inputs() {
    // Random bytes are mostly not TOML; mutate a valid scene file instead.
    let base =
        bdpm_host::scene::export_toml(&bdpm_host::scene::builtin::builtin("cornell").unwrap())
            .unwrap();
    let mut s = 0x2545_F491_4F6C_DD1Du64;
    for _ in 0..300 {
        let mut bytes = base.clone().into_bytes();
        for _ in 0..4 {
            s ^= s >> 12;
            s ^= s << 25;
            s ^= s >> 27;
            let r = s.wrapping_mul(0x2545_F491_4F6C_DD1D);
            let i = (r as usize) % bytes.len();
            let alphabet = b"0123456789.-e[]{}=,\"abcxyz \n";
            bytes[i] = alphabet[(r >> 32) as usize % alphabet.len()];
        }
        scene_body::check(&bytes);
    }
}

#[test]
fn scene_xml_random_inputs() {
    // Mutations of a Mitsuba scene with every shape, BSDF and light of the subset.
    let base = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fuzz/corpus/scene/shapes.xml"),
    )
    .unwrap();
    let mut s = 0x9E37_79B9_7F4A_7C15u64;
    for _ in 0..200 {
        let mut bytes = base.clone().into_bytes();
        for _ in 0..2 {
            s ^= s >> 12;
            s ^= s << 25;
            s ^= s >> 27;
            let r = s.wrapping_mul(0x2545_F491_4F6C_DD1D);
            let i = (r as usize) % bytes.len();
            // Numbers mostly stay numbers (so most scenes load and the values are odd);
            // elsewhere the XML's own characters break its structure.
            let alphabet: &[u8] = if bytes[i].is_ascii_digit() {
                b"0123456789.-e"
            } else {
                b"0123456789.-e<>/=\"$ \nxyz"
            };
            bytes[i] = alphabet[(r >> 32) as usize % alphabet.len()];
        }
        scene_body::check(&bytes);
    }
}

#[test]
fn exr_corpus_replays() {
    replay("exr", exr_body::check);
}

#[test]
fn exr_random_inputs() {
    random_inputs(0x94D0_49BB_1331_11EB, 2000, 600, exr_body::check);
    // Every prefix of a valid file (truncation at every length).
    let good = std::fs::read(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fuzz/corpus/exr/rgb_float.exr"),
    )
    .unwrap();
    for n in 0..good.len() {
        exr_body::check(&good[..n]);
    }
}
