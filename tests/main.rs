//! Integration tests of bdpm-core's geometry and BVH kernels against brute-force references.
//!
//! Modules:
//! * `bvh_vs_bruteforce` — `intersect1` / `occluded1` vs a loop over all triangles;
//! * `packet_vs_scalar` — `intersect8` / `occluded8` lanes vs `intersect1` / `occluded1`;
//! * `bad_input` — invalid rays, degenerate triangles, short stacks;
//! * `malformed_bvh` — `BvhView::new` on broken node arrays, and a seeded fuzz loop;
//! * `hand_built` — hand-made node arrays and `max_depth`;
//! * `no_std_link` — the `no_std` staticlib builds (and links into a C program).

mod support;

mod bvh_vs_bruteforce;
mod rays_gen;
mod dbg;
