//! # bdpm-core
//!
//! `no_std`, allocation-free kernels for bidirectional photon mapping with variance-optimal
//! BDD/BDD+1 MIS weights (Ershov et al. 2020, see `docs/method.md`).
//!
//! | module | what it holds |
//! |---|---|
//! | [`geometry`], [`bvh`] | rays, 8-ray packets, the watertight triangle test; binary and 8-wide BVH views over node arrays the caller builds (e.g. with `obvhs`) and lends as flat `Pod` slices |
//! | [`photon`] | the photon record and the hash grid with exact radius queries |
//! | [`bsdf`], [`light`], [`camera`], [`direct`], [`sampling`] | materials, lights, the pinhole camera, exact delta-light L0, warps |
//! | [`rng`] | keyed random streams (seed, domain, iteration, index) |
//! | [`scene`] | [`scene::SceneView`]: the caller's arrays as the transport kernels see them |
//! | [`transport`] | the photon pass, the camera pass (fixed BDD or the BDD/BDD+1 mixture), a reference path tracer, the frozen-map weight function |
//! | [`mis`] | the variance-optimal weight solver (`docs/method.md` §3.7–§5.3, `docs/method.md` (weight pseudo-code)) |
//!
//! The examples `own_bvh`, `own_photons` and `minimal_render` (`cargo run -p bdpm-core
//! --example NAME`) show an engine lending its own BVH, its own photons, and running a whole
//! render loop from this crate alone.
//!
//! ## Promises
//!
//! * **`no_std`, no `alloc`.** Every library build is `no_std`; the crate never allocates.
//!   All memory (node arrays, triangles, traversal stacks, photon and grid buffers, weight
//!   scratch) is lent by the caller, and its previous contents are ignored.
//! * **No panics on any input.** `unwrap`, `expect` and `panic!` are denied outside tests.
//!   Malformed BVH arrays are rejected once by [`bvh::BvhView::new`] with an `Err`; rays with
//!   NaN/∞ components or a zero direction never hit (their lanes are masked off).
//! * **Capacity is checked once.** A buffer that is too short gives
//!   `Err(CapacityError { needed, available })` before any work starts.
//! * **Determinism.** Kernels are pure functions of their inputs. The packet kernels write the
//!   same operations in the same order as the scalar references and never use `mul_add`, so a
//!   packet lane equals the single-ray result bit for bit on the same build. Random numbers
//!   come from streams keyed by the work item, never from shared state, so results do not
//!   depend on how work is split among threads.
//! * **SIMD width.** Packets are 8 lanes (`PACKET_WIDTH`), through `wide::f32x8`: one AVX
//!   register under `-C target-feature=+avx` (or `target-cpu=native`), two SSE registers
//!   otherwise. The ISA is chosen at compile time only; `wide` types never appear in the API.
//!
//! ## Features
//!
//! | feature | effect |
//! |---|---|
//! | `glam` | `From` conversions between `glam::Vec3` and the compound types: `[Vec3; 3]` ↔ [`geometry::Triangle`], `(origin, dir)` → [`geometry::Ray`], [`geometry::Aabb`] → `(min, max)` (plain `[f32; 3]` already converts with glam's own `From`) |
//! | `debug-checks` | internal invariant checks for fuzz and test builds: a violated invariant panics with its name (grid build and bucket lists, BVH hit intervals, stored photons, weight-solver ranges, camera-sample results). Off by default: the checks cost time, and release kernels never panic |
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
#![deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
#![warn(missing_debug_implementations, missing_copy_implementations)]

/// `invariant!(condition, message…)`: with the `debug-checks` feature, panics when the
/// condition is false (fuzzers report it as a crash); without it, the condition is not even
/// compiled in. Conditions must be free of side effects.
macro_rules! invariant {
    ($cond:expr, $($msg:tt)+) => {
        #[cfg(feature = "debug-checks")]
        {
            #[allow(clippy::panic)]
            if !$cond {
                panic!(concat!("bdpm-core invariant violated: ", $($msg)+));
            }
        }
    };
}

pub mod bsdf;
pub mod bvh;
pub mod camera;
pub mod direct;
pub mod error;
pub mod geometry;
#[cfg(feature = "glam")]
mod glam_interop;
pub mod light;
pub mod mis;
pub mod photon;
pub mod rng;
pub mod sampling;
pub mod scene;
pub(crate) mod simd;
pub mod vector;

pub mod transport;

pub use error::{BvhError, CapacityError};

/// Number of rays in a packet (the lane count of `f32x8`).
pub const PACKET_WIDTH: usize = 8;

#[cfg(test)]
mod invariant_tests {
    /// The checks are wired to the feature: live with `debug-checks`, compiled out without.
    #[test]
    fn invariant_fires_only_with_debug_checks() {
        let fired = std::panic::catch_unwind(|| {
            invariant!(1 + 1 == 3, "arithmetic");
        })
        .is_err();
        assert_eq!(fired, cfg!(feature = "debug-checks"));
    }
}
