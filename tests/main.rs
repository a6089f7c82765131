//! Integration tests of bdpm-core's geometry and BVH kernels against brute-force references.
//!
//! Modules:
//! * `support` — seeded RNG, scenes (binary and 8-wide views of every obvhs preset), the
//!   brute-force reference and the exact comparison (`check_hit`, `check_occluded`; bit for
//!   bit, no tolerance and no exceptions);
//! * `rays_gen` — ray sets: incoherent, grazing, edge-on, axis-parallel, on box faces (zero
//!   and subnormal normal components), from vertices, at shared edges/vertices, segments;
//! * `bvh_vs_bruteforce` — `intersect1` / `occluded1` vs a loop over all triangles, and
//!   watertightness of closed icospheres;
//! * `packet_vs_scalar` — `intersect8` / `occluded8` lanes vs `intersect1` / `occluded1`;
//! * `bad_input` — invalid rays, degenerate triangles, short stacks, extreme values;
//! * `malformed_bvh` — `BvhView::new` on broken node arrays, and a seeded fuzz loop;
//! * `hand_built` — hand-made node arrays, `max_depth`, unreachable garbage;
//! * `harness_self_test` — the comparison helpers do reject wrong results;
//! * `regressions` — minimal reproducers of defects this suite found, now fixed (box-culling
//!   rounding, negative far distances, zero-area triangles, non-finite input to the host build);
//! * `no_std_link` — the `no_std` crate builds, as a staticlib too, and links into C;
//! * `hashgrid_vs_bruteforce` — photon grid queries vs a scan of every photon (multisets);
//! * `fuzz_replay` — the committed fuzz corpora replayed through the fuzz targets' bodies;
//! * `scenes` — built-in scenes, the TOML scene format and its errors, the OBJ loader;
//! * `mitsuba` — Mitsuba 3 XML scenes (the Cornell box in XML renders the built-in's bits,
//!   transforms, parameters, includes, shapes, BSDF mappings, errors, `--lenient`) and PLY
//!   meshes in every encoding;
//! * `direct_light` — exact L0 of delta lights through the BVH against analytic irradiance;
//! * `render` — the fixed-BDD renderer and the reference path tracer against known answers
//!   (furnace, plane under a point light, BDD M vs M+1, BDPM vs PT, caustics), determinism
//!   across thread counts, and what a scene leaves out;
//! * `adaptive` — the mixed strategies' weights from the frozen map against closed forms
//!   (furnace, two-albedo sphere), w0 + w1 = 1 on join paths;
//! * `continuation` — the continuation roulette keeps the mixture's mean (bias-free sphere,
//!   paired seeds), the weight memo keeps w0 + w1 = 1, CAMIS weights, determinism;
//! * `mis` — the weight solver against brute force and its limits;
//! * `stiff` — stiff and extreme cases: the three-zone sphere's variance bars, inputs that
//!   used to panic, leaks, the diffuse-depth cap, no negative pixel on any scene;
//! * `report` — error metrics, checkpoints, split-half estimates and output files;
//! * `dirty_buffers` — lent buffers full of garbage give the same results as clean ones;
//! * `golden` — the exact bits of every canonical scene's image, pinned by hash;
//! * `cluster` — parts rendered by three processes and merged equal one render (fixed BDD,
//!   `optimal-box`), refused mismatched parts, resume, corrupt accumulation files.

mod rays_gen;
mod support;

mod adaptive;
mod bad_input;
mod bvh_vs_bruteforce;
mod cluster;
mod continuation;
mod direct_light;
mod dirty_buffers;
mod fuzz_replay;
mod golden;
mod hand_built;
mod harness_self_test;
mod hashgrid_vs_bruteforce;
mod malformed_bvh;
mod mis;
mod mitsuba;
mod no_std_link;
mod packet_vs_scalar;
mod regressions;
mod render;
mod report;
mod scenes;
mod stiff;
