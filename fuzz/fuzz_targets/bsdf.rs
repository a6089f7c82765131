//! BSDF `f`/`pdf`/`sample_f`/`albedo`/`f_normalized`/`lambda_prior` with arbitrary parameters,
//! directions and random numbers; properties in `tests/fuzz_bsdf_body.rs`, replayed over
//! `fuzz/corpus/bsdf/` by `tests/fuzz_replay.rs` under plain `cargo test`.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../../tests/fuzz_bsdf_body.rs"]
mod body;

fuzz_target!(|data: &[u8]| {
    body::check(data);
});
