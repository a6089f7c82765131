//! Fuzz target: the TOML scene parser and builder, and the Mitsuba XML loader, on arbitrary
//! text; properties in `tests/fuzz_scene_body.rs`, replayed over `fuzz/corpus/scene/` by
//! `tests/fuzz_replay.rs` under plain `cargo test`.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../../tests/fuzz_scene_body.rs"]
mod body;

fuzz_target!(|data: &[u8]| {
    body::check(data);
});
