//! `BvhView::new` and `WideBvhView::new` from arbitrary bytes, then traversal of rays taken
//! from the same bytes on every view they accept. Properties: no panic; a rejected array is
//! an `Err`; on accepted binary views, `intersect1`/`occluded1` equal a brute-force scan over
//! the triangle slots reachable from the root, and every lane of `intersect8`/`occluded8`
//! equals the single-ray result. Shared with `tests/fuzz_replay.rs`, which replays
//! `fuzz/corpus/bvh_view/` under plain `cargo test`.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../../tests/fuzz_bvh_view_body.rs"]
mod body;

fuzz_target!(|data: &[u8]| {
    body::check(data);
});
