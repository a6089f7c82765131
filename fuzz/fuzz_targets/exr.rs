//! Fuzz target: the reference-image EXR reader on arbitrary bytes; properties in
//! `tests/fuzz_exr_body.rs`, replayed over `fuzz/corpus/exr/` by
//! `tests/fuzz_replay.rs` under plain `cargo test`.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../../tests/fuzz_exr_body.rs"]
mod body;

fuzz_target!(|data: &[u8]| {
    body::check(data);
});
