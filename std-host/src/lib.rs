//! # bdpm-host
//!
//! The `std` side of bdpm.
//!
//! Always built (the lean library an engine embeds, `default-features = false`):
//! * [`accel`] — BVH construction with `obvhs` and the collapse into the core's 8-wide BVH;
//! * [`mesh`] — meshes from parameters (icosphere, random soup);
//! * [`rays`] — ray generators for benchmarks and tests;
//! * [`isa`] — the instruction set compiled in, and the start-up check that the CPU has it;
//! * [`error`] — the error types of every module, and [`Error`], any of them.
//!
//! With the default `cli` feature:
//! * [`scene`] — built-in scenes, the TOML scene format, OBJ/MTL loading and validation;
//! * [`render`] — the render driver (light pass, maps, frozen map, camera pass, threads);
//! * [`session`], [`report`], [`compare`], [`preview`] — what the `bdpm` commands run:
//!   checkpoints and error against time, strategy comparisons, geometry previews;
//! * [`image_io`], [`output`], [`input`], [`memory`], [`interrupt`] — EXR/PNG I/O, outputs
//!   written as one set, bounded reads, the memory estimate, SIGINT/SIGTERM;
//! * [`accum`], [`cluster`] — exact sums and accumulation files, partial renders
//!   (`--iterations A..B`, `--part K/N`), their merge and resume;
//! * [`bench_rays`] — the ray-throughput harness behind `bdpm bench-rays`.
//!
//! With the `embree` feature (off by default; needs `libembree-dev`):
//! * `embree` — Embree 3 as an in-run traversal baseline, the only module with `unsafe`
//!   (a C shim over Embree's API, linked with `embree3`).

#![deny(unsafe_code)]

pub mod accel;
pub mod error;
pub mod isa;
pub mod mesh;
pub mod rays;

pub use error::Error;

#[cfg(feature = "embree")]
#[allow(unsafe_code)]
pub mod embree;

#[cfg(feature = "cli")]
pub mod accum;
#[cfg(feature = "cli")]
pub mod bench_rays;
#[cfg(feature = "cli")]
pub mod cluster;
#[cfg(feature = "cli")]
pub mod compare;
#[cfg(feature = "cli")]
pub mod image_io;
#[cfg(feature = "cli")]
pub mod input;
#[cfg(feature = "cli")]
pub mod interrupt;
#[cfg(feature = "cli")]
pub mod memory;
#[cfg(feature = "cli")]
pub mod output;
#[cfg(feature = "cli")]
pub mod preview;
#[cfg(feature = "cli")]
pub mod render;
#[cfg(feature = "cli")]
pub mod report;
#[cfg(feature = "cli")]
pub mod scene;
#[cfg(feature = "cli")]
pub mod session;
