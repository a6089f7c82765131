//! Fuzz target: the weight solver with arbitrary ball terms, ν, κ and directions; properties in
//! `tests/fuzz_mis_body.rs`, replayed over `fuzz/corpus/mis/` by
//! `tests/fuzz_replay.rs` under plain `cargo test`.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../../tests/fuzz_mis_body.rs"]
mod body;

fuzz_target!(|data: &[u8]| {
    body::check(data);
});
