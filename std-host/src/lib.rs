//! # bdpm-host
//!
//! The `std` side of bdpm: BVH construction with `obvhs` ([`accel`]), built-in meshes and the
//! canonical scene geometry ([`mesh`]), ray generators for benchmarks and tests ([`rays`]),
//! image output ([`image_io`]) and the ray-throughput harness behind `bdpm bench-rays`
//! ([`bench_rays`]).

pub mod accel;
pub mod bench_rays;
pub mod compare;
pub mod image_io;
pub mod input;
pub mod interrupt;
pub mod memory;
pub mod mesh;
pub mod output;
pub mod preview;
pub mod rays;
pub mod render;
pub mod report;
pub mod scene;
pub mod session;
