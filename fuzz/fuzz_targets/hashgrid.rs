//! `HashGrid` build and query with arbitrary photons (NaN, ∞, denormals, duplicates), radii
//! and table sizes; the properties are in `tests/fuzz_hashgrid_body.rs`, which
//! `tests/fuzz_replay.rs` replays over `fuzz/corpus/hashgrid/` under plain `cargo test`.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../../tests/fuzz_hashgrid_body.rs"]
mod body;

fuzz_target!(|data: &[u8]| {
    body::check(data);
});
