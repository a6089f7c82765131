//! Embree 3 as an in-run traversal baseline (feature `embree`): a safe wrapper over the C shim
//! `std-host/embree/shim.c`, which holds every Embree struct. This module is the only place in
//! `bdpm-host` with `unsafe`.
//!
//! * [`Scene`] — one device and one scene with one triangle geometry (3 vertices per triangle,
//!   index buffer `0..3n`, so Embree's `primID` is the input index — the same id bdpm's
//!   `Hit::prim` reports), built at [`Quality::High`] or [`Quality::Medium`] with
//!   `RTC_SCENE_FLAG_NONE`; the wall and CPU time of `rtcCommitScene` are kept.
//! * [`RaySet`] — bdpm [`Ray`]s converted once into Embree's layout: single rays, 8-ray packets
//!   (bdpm's own packets) or 16-ray packets (pairs of bdpm packets), aligned as Embree needs.
//! * [`Scene::intersect`] / [`Scene::occluded`] — `rtcIntersect1/8/16`, `rtcOccluded1/8/16`
//!   over a range of a set, returning the hit count; [`Scene::intersect_into`] and
//!   [`Scene::occluded_into`] also return per-ray results.
//!
//! Errors (`rtcGetDeviceError` and the device's error message) become [`EmbreeError`].

#![warn(clippy::undocumented_unsafe_blocks)]

use std::ffi::{CStr, CString, c_char, c_int};
use std::marker::{PhantomData, PhantomPinned};
use std::ops::Range;
use std::ptr::NonNull;
use std::time::Duration;

use bdpm_core::geometry::{Ray, Triangle};

mod ffi {
    use super::*;

    /// `struct bdpm_embree_scene` (opaque).
    #[repr(C)]
    pub struct RawScene {
        _data: [u8; 0],
        _marker: PhantomData<(*mut u8, PhantomPinned)>,
    }

    /// `struct bdpm_embree_rays` (opaque).
    #[repr(C)]
    pub struct RawRays {
        _data: [u8; 0],
        _marker: PhantomData<(*mut u8, PhantomPinned)>,
    }

    unsafe extern "C" {
        pub fn bdpm_embree_scene_new(
            config: *const c_char,
            vertices: *const f32,
            triangle_count: usize,
            quality: c_int,
            out: *mut *mut RawScene,
        ) -> c_int;
        pub fn bdpm_embree_scene_commit(s: *mut RawScene, wall: *mut f64, cpu: *mut f64) -> c_int;
        pub fn bdpm_embree_scene_message(s: *const RawScene) -> *const c_char;
        pub fn bdpm_embree_device_info(s: *const RawScene, out: *mut i64);
        pub fn bdpm_embree_scene_free(s: *mut RawScene);
        pub fn bdpm_embree_rays_new(
            rays: *const f32,
            n_rays: usize,
            width: u32,
            lanes: *const u32,
            n_packets: usize,
            out: *mut *mut RawRays,
        ) -> c_int;
        pub fn bdpm_embree_rays_free(r: *mut RawRays);
        pub fn bdpm_embree_intersect(
            s: *const RawScene,
            r: *const RawRays,
            first: usize,
            count: usize,
            coherent: c_int,
            out_prim: *mut u32,
            out_t: *mut f32,
        ) -> u64;
        pub fn bdpm_embree_occluded(
            s: *const RawScene,
            r: *const RawRays,
            first: usize,
            count: usize,
            coherent: c_int,
            out_occluded: *mut u8,
        ) -> u64;
    }
}

/// Embree's `RTCError` codes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorCode {
    /// `RTC_ERROR_UNKNOWN`.
    Unknown,
    /// `RTC_ERROR_INVALID_ARGUMENT`.
    InvalidArgument,
    /// `RTC_ERROR_INVALID_OPERATION`.
    InvalidOperation,
    /// `RTC_ERROR_OUT_OF_MEMORY`.
    OutOfMemory,
    /// `RTC_ERROR_UNSUPPORTED_CPU`.
    UnsupportedCpu,
    /// `RTC_ERROR_CANCELLED`.
    Cancelled,
    /// A code this wrapper does not know.
    Other(i32),
}

impl ErrorCode {
    /// The code of an `RTCError` value (`None` for `RTC_ERROR_NONE`).
    fn from_raw(code: c_int) -> Option<Self> {
        Some(match code {
            0 => return None,
            1 => Self::Unknown,
            2 => Self::InvalidArgument,
            3 => Self::InvalidOperation,
            4 => Self::OutOfMemory,
            5 => Self::UnsupportedCpu,
            6 => Self::Cancelled,
            c => Self::Other(c),
        })
    }
}

impl std::fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Unknown => f.write_str("RTC_ERROR_UNKNOWN"),
            Self::InvalidArgument => f.write_str("RTC_ERROR_INVALID_ARGUMENT (invalid argument)"),
            Self::InvalidOperation => {
                f.write_str("RTC_ERROR_INVALID_OPERATION (operation not allowed now)")
            }
            Self::OutOfMemory => f.write_str("RTC_ERROR_OUT_OF_MEMORY (out of memory)"),
            Self::UnsupportedCpu => f.write_str(
                "RTC_ERROR_UNSUPPORTED_CPU (this CPU lacks the instructions the Embree library was built for)",
            ),
            Self::Cancelled => f.write_str("RTC_ERROR_CANCELLED"),
            Self::Other(c) => write!(f, "RTCError {c}"),
        }
    }
}

/// Why an Embree call failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EmbreeError {
    /// Embree reported an error (`rtcGetDeviceError`, with the device's message if it gave one).
    #[error("Embree: {during} failed: {code}{}", if message.is_empty() { String::new() } else { format!(": {message}") })]
    Device {
        /// What was being done ("creating the device", "building the BVH", …).
        during: &'static str,
        /// The error code.
        code: ErrorCode,
        /// The message of Embree's error callback ("" if none).
        message: String,
    },
    /// More triangles (or rays) than Embree's 32-bit ids can name.
    #[error("Embree: {count} {what} is more than 32-bit ids can name")]
    TooMany {
        /// What ("triangles", "rays").
        what: &'static str,
        /// How many were given.
        count: usize,
    },
    /// A packet lane names a ray outside the set.
    #[error(
        "Embree ray set: packet {packet} lane {lane} names ray {ray}, but there are {rays} rays"
    )]
    Lane {
        /// The packet.
        packet: usize,
        /// The lane.
        lane: usize,
        /// The ray it names.
        ray: u32,
        /// The number of rays.
        rays: usize,
    },
    /// An output slice whose length is not the ray set's ray count.
    #[error("Embree: output holds {got} rays, the ray set has {want}")]
    OutputLength {
        /// Length given.
        got: usize,
        /// The set's ray count.
        want: usize,
    },
}

/// Embree's build quality (`RTCBuildQuality`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quality {
    /// `RTC_BUILD_QUALITY_MEDIUM` (Embree's default: binned SAH).
    Medium,
    /// `RTC_BUILD_QUALITY_HIGH` (with spatial splits).
    High,
}

impl Quality {
    fn raw(self) -> c_int {
        match self {
            Quality::Medium => 1,
            Quality::High => 2,
        }
    }

    /// `"MEDIUM"` or `"HIGH"`.
    pub fn name(self) -> &'static str {
        match self {
            Quality::Medium => "MEDIUM",
            Quality::High => "HIGH",
        }
    }
}

/// Whether a traversal call's rays are coherent (`RTC_INTERSECT_CONTEXT_FLAG_COHERENT`, for
/// primary rays) or not (`…_INCOHERENT`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Coherence {
    /// Camera rays in pixel tiles.
    Coherent,
    /// Anything else.
    Incoherent,
}

impl Coherence {
    /// The shim's `coherent` argument.
    fn raw(self) -> c_int {
        c_int::from(self == Coherence::Coherent)
    }
}

/// What the device reports about itself.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DeviceInfo {
    /// `major * 10000 + minor * 100 + patch` (31305 for 3.13.5).
    pub version: i64,
    /// Native (not emulated) 4-, 8- and 16-ray packet support of the library's best ISA on
    /// this CPU.
    pub native_ray4: bool,
    /// See `native_ray4`.
    pub native_ray8: bool,
    /// See `native_ray4`.
    pub native_ray16: bool,
    /// 0 internal, 1 TBB, 2 PPL.
    pub tasking_system: i64,
    /// Ray masks compiled in.
    pub ray_mask: bool,
}

impl DeviceInfo {
    /// "3.13.5".
    pub fn version_string(&self) -> String {
        let v = self.version;
        format!("{}.{}.{}", v / 10000, v / 100 % 100, v % 100)
    }

    /// "internal", "TBB" or "PPL".
    pub fn tasking_name(&self) -> &'static str {
        match self.tasking_system {
            0 => "internal",
            1 => "TBB",
            2 => "PPL",
            _ => "unknown",
        }
    }
}

/// A committed Embree scene (and its device) of one triangle geometry.
pub struct Scene {
    raw: NonNull<ffi::RawScene>,
    triangles: usize,
    quality: Quality,
    threads: usize,
    build_time: Duration,
    build_cpu_time: Duration,
    info: DeviceInfo,
}

// SAFETY: the scene is only read after `rtcCommitScene` (in `build`): Embree documents
// rtcIntersect*/rtcOccluded* on a committed scene as thread-safe, and nothing mutates it until
// `Drop`, which needs ownership. The device is retained by the scene and used by no one else.
unsafe impl Send for Scene {}
// SAFETY: as for `Send`: every `&self` method only traces or reads device properties.
unsafe impl Sync for Scene {}

/// The message kept by the device's error callback.
fn message(raw: *const ffi::RawScene) -> String {
    // SAFETY: `raw` is a live scene from `bdpm_embree_scene_new`; the shim's message is a
    // NUL-terminated buffer inside it (zeroed at allocation, written once by the callback),
    // copied before the scene can be freed.
    unsafe { CStr::from_ptr(ffi::bdpm_embree_scene_message(raw)) }
        .to_string_lossy()
        .into_owned()
}

impl Scene {
    /// Builds Embree's BVH of `tris` (input order: `primID` = index in `tris`) at `quality`
    /// on a device with `threads` build threads (`0` = Embree's default, all hardware threads;
    /// `threads=N` in the device config otherwise).
    ///
    /// # Errors
    /// [`EmbreeError::Device`] naming the stage that failed (device creation — e.g. an
    /// unsupported CPU —, scene or geometry set-up, the build), [`EmbreeError::TooMany`] over
    /// 2³² − 1 vertices.
    pub fn build(tris: &[Triangle], quality: Quality, threads: usize) -> Result<Self, EmbreeError> {
        if tris.len().saturating_mul(3) >= u32::MAX as usize {
            return Err(EmbreeError::TooMany {
                what: "triangles",
                count: tris.len(),
            });
        }
        let mut config = if threads == 0 {
            String::new()
        } else {
            format!("threads={threads}")
        };
        // More device settings for experiments, e.g. `BDPM_EMBREE_CONFIG=max_isa=avx2` to pin
        // Embree to the ISA bdpm's default build uses, or `verbose=1` to print the one it picked.
        if let Ok(extra) = std::env::var("BDPM_EMBREE_CONFIG") {
            if !config.is_empty() {
                config.push(',');
            }
            config.push_str(&extra);
        }
        // A NUL in the environment value makes the config empty (Embree's defaults).
        let config = CString::new(config).unwrap_or_default();
        let vertices: Vec<f32> = tris
            .iter()
            .flat_map(|t| t.v0.into_iter().chain(t.v1).chain(t.v2))
            .collect();
        let mut raw: *mut ffi::RawScene = std::ptr::null_mut();
        // SAFETY: `config` is NUL-terminated; `vertices` holds 9 floats per triangle as the shim
        // reads (it copies them into Embree's own buffer before returning); `raw` is a valid
        // out-pointer.
        let code = unsafe {
            ffi::bdpm_embree_scene_new(
                config.as_ptr(),
                vertices.as_ptr(),
                tris.len(),
                quality.raw(),
                &mut raw,
            )
        };
        let Some(ptr) = NonNull::new(raw) else {
            return Err(EmbreeError::Device {
                during: "creating the device (rtcNewDevice)",
                code: ErrorCode::from_raw(code).unwrap_or(ErrorCode::Unknown),
                message: String::new(),
            });
        };
        let fail = |during, code| {
            let message = message(ptr.as_ptr());
            // SAFETY: `ptr` came from `bdpm_embree_scene_new` and is freed once, here, on the
            // error path (no `Scene` owns it yet).
            unsafe { ffi::bdpm_embree_scene_free(ptr.as_ptr()) };
            EmbreeError::Device {
                during,
                code,
                message,
            }
        };
        if let Some(code) = ErrorCode::from_raw(code) {
            return Err(fail("setting up the scene and triangle geometry", code));
        }
        let (mut wall, mut cpu) = (0.0f64, 0.0f64);
        // SAFETY: `ptr` is a live, not yet committed scene; the out-pointers are valid.
        let code = unsafe { ffi::bdpm_embree_scene_commit(ptr.as_ptr(), &mut wall, &mut cpu) };
        if let Some(code) = ErrorCode::from_raw(code) {
            return Err(fail("building the BVH (rtcCommitScene)", code));
        }
        let mut props = [0i64; 6];
        // SAFETY: `ptr` is live; the shim writes exactly 6 values.
        unsafe { ffi::bdpm_embree_device_info(ptr.as_ptr(), props.as_mut_ptr()) };
        Ok(Self {
            raw: ptr,
            triangles: tris.len(),
            quality,
            threads,
            build_time: Duration::from_secs_f64(wall.max(0.0)),
            build_cpu_time: Duration::from_secs_f64(cpu.max(0.0)),
            info: DeviceInfo {
                version: props[0],
                native_ray4: props[1] != 0,
                native_ray8: props[2] != 0,
                native_ray16: props[3] != 0,
                tasking_system: props[4],
                ray_mask: props[5] != 0,
            },
        })
    }

    /// Wall time of `rtcCommitScene` (the BVH build proper: not the device, not the copy of
    /// the vertices).
    pub fn build_time(&self) -> Duration {
        self.build_time
    }

    /// CPU time of the process during `rtcCommitScene`, all threads: `build_cpu_time /
    /// build_time` is about the number of threads the build used.
    pub fn build_cpu_time(&self) -> Duration {
        self.build_cpu_time
    }

    /// The build quality.
    pub fn quality(&self) -> Quality {
        self.quality
    }

    /// The device's `threads=` setting (0 = Embree's default).
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Number of triangles.
    pub fn triangles(&self) -> usize {
        self.triangles
    }

    /// What the device reports about itself.
    pub fn info(&self) -> DeviceInfo {
        self.info
    }

    /// Closest hit (`rtcIntersect1/8/16` by the set's width) over `packets` (in the set's
    /// packets — rays for single rays —, clamped to the set); returns the number of hits.
    pub fn intersect(&self, rays: &RaySet, packets: Range<usize>, coherence: Coherence) -> u64 {
        let (first, count) = rays.clamp(packets);
        // SAFETY: both objects are live; `first + count <= n_packets` (clamped); null outputs
        // are not written.
        unsafe {
            ffi::bdpm_embree_intersect(
                self.raw.as_ptr(),
                rays.raw.as_ptr(),
                first,
                count,
                coherence.raw(),
                std::ptr::null_mut(),
                std::ptr::null_mut(),
            )
        }
    }

    /// Occlusion (`rtcOccluded1/8/16`) over `packets` (as in [`Scene::intersect`]); returns
    /// the number of occluded rays.
    pub fn occluded(&self, rays: &RaySet, packets: Range<usize>, coherence: Coherence) -> u64 {
        let (first, count) = rays.clamp(packets);
        // SAFETY: as in `intersect`.
        unsafe {
            ffi::bdpm_embree_occluded(
                self.raw.as_ptr(),
                rays.raw.as_ptr(),
                first,
                count,
                coherence.raw(),
                std::ptr::null_mut(),
            )
        }
    }

    /// Closest hit of the whole set with per-ray results, indexed by the ray's index in the
    /// slice the set was made from: `prim[i]` = Embree's `primID` (`u32::MAX` on a miss),
    /// `t[i]` = the hit distance (`+∞` on a miss). Returns the number of hits.
    ///
    /// # Errors
    /// [`EmbreeError::OutputLength`] unless both slices hold exactly the set's ray count.
    pub fn intersect_into(
        &self,
        rays: &RaySet,
        coherence: Coherence,
        prim: &mut [u32],
        t: &mut [f32],
    ) -> Result<u64, EmbreeError> {
        for len in [prim.len(), t.len()] {
            rays.check_output(len)?;
        }
        prim.fill(u32::MAX);
        t.fill(f32::INFINITY);
        // SAFETY: both objects are live; the whole set is traced; the shim writes
        // `out[lane index]` only, and every lane index is `< n_rays` (checked in `RaySet::new`),
        // the length of both slices (checked above).
        Ok(unsafe {
            ffi::bdpm_embree_intersect(
                self.raw.as_ptr(),
                rays.raw.as_ptr(),
                0,
                rays.n_packets,
                coherence.raw(),
                prim.as_mut_ptr(),
                t.as_mut_ptr(),
            )
        })
    }

    /// Occlusion of the whole set with per-ray results (`true` = occluded), indexed as in
    /// [`Scene::intersect_into`]. Returns the number of occluded rays.
    ///
    /// # Errors
    /// [`EmbreeError::OutputLength`] unless `occluded` holds exactly the set's ray count.
    pub fn occluded_into(
        &self,
        rays: &RaySet,
        coherence: Coherence,
        occluded: &mut [bool],
    ) -> Result<u64, EmbreeError> {
        rays.check_output(occluded.len())?;
        let mut out = vec![0u8; occluded.len()];
        // SAFETY: as in `intersect_into`, for the one `u8` output of `n_rays` entries.
        let hits = unsafe {
            ffi::bdpm_embree_occluded(
                self.raw.as_ptr(),
                rays.raw.as_ptr(),
                0,
                rays.n_packets,
                coherence.raw(),
                out.as_mut_ptr(),
            )
        };
        for (o, v) in occluded.iter_mut().zip(out) {
            *o = v != 0;
        }
        Ok(hits)
    }
}

impl Drop for Scene {
    fn drop(&mut self) {
        // SAFETY: `raw` came from `bdpm_embree_scene_new`, is owned by this `Scene` alone and is
        // freed once; the shim releases the scene, then the device.
        unsafe { ffi::bdpm_embree_scene_free(self.raw.as_ptr()) }
    }
}

/// bdpm rays converted once into Embree's layout: single `RTCRay`s (16-byte aligned), or
/// `RTCRay8` / `RTCRay16` packets (32- / 64-byte aligned) with their lane masks.
pub struct RaySet {
    raw: NonNull<ffi::RawRays>,
    width: usize,
    n_rays: usize,
    n_packets: usize,
}

// SAFETY: the converted rays are written once in `RaySet::new` and only read afterwards (each
// trace copies a packet to its own stack before Embree writes to it); `Drop` needs ownership.
unsafe impl Send for RaySet {}
// SAFETY: as for `Send`.
unsafe impl Sync for RaySet {}

impl RaySet {
    /// One `RTCRay` per ray (for `rtcIntersect1` / `rtcOccluded1`).
    ///
    /// # Errors
    /// [`EmbreeError::TooMany`] over 2³² − 1 rays; an out-of-memory [`EmbreeError::Device`].
    pub fn singles(rays: &[Ray]) -> Result<Self, EmbreeError> {
        Self::new(rays, 1, &[])
    }

    /// 8-ray packets of consecutive rays: packet `k` = rays `8k..8k+8` (bdpm's `RayPacket8`s
    /// of the same slice; the last one partly inactive).
    ///
    /// # Errors
    /// As [`RaySet::singles`].
    pub fn packets8(rays: &[Ray]) -> Result<Self, EmbreeError> {
        let lanes: Vec<u32> = (0..rays.len().div_ceil(8) * 8)
            .map(|i| if i < rays.len() { i as u32 } else { u32::MAX })
            .collect();
        Self::new(rays, 8, &lanes)
    }

    /// 16-ray packets, each two of the 8-ray packets of [`RaySet::packets8`]: `pairs[j] = [a,
    /// b]` makes lanes 0–7 packet `a`'s rays and lanes 8–15 packet `b`'s (`u32::MAX` = none:
    /// those lanes inactive). See `crate::rays::pairs16_tiles`.
    ///
    /// # Errors
    /// As [`RaySet::singles`], and [`EmbreeError::Lane`] for a pair naming a packet past the
    /// rays.
    pub fn packets16(rays: &[Ray], pairs: &[[u32; 2]]) -> Result<Self, EmbreeError> {
        let mut lanes = Vec::with_capacity(16 * pairs.len());
        for (j, pair) in pairs.iter().enumerate() {
            for (h, &k) in pair.iter().enumerate() {
                if k != u32::MAX && k as usize >= rays.len().div_ceil(8) {
                    return Err(EmbreeError::Lane {
                        packet: j,
                        lane: 8 * h,
                        ray: k.saturating_mul(8),
                        rays: rays.len(),
                    });
                }
                // Packet `k` is rays 8k..8k+8 (fewer in the last one).
                lanes.extend((0..8).map(|l| {
                    let i = k as usize * 8 + l;
                    if k == u32::MAX || i >= rays.len() {
                        u32::MAX
                    } else {
                        i as u32
                    }
                }));
            }
        }
        Self::new(rays, 16, &lanes)
    }

    fn new(rays: &[Ray], width: usize, lanes: &[u32]) -> Result<Self, EmbreeError> {
        if rays.len() >= u32::MAX as usize {
            return Err(EmbreeError::TooMany {
                what: "rays",
                count: rays.len(),
            });
        }
        for (j, &i) in lanes.iter().enumerate() {
            if i != u32::MAX && i as usize >= rays.len() {
                return Err(EmbreeError::Lane {
                    packet: j / width,
                    lane: j % width,
                    ray: i,
                    rays: rays.len(),
                });
            }
        }
        let flat: Vec<f32> = rays
            .iter()
            .flat_map(|r| {
                [
                    r.origin[0],
                    r.origin[1],
                    r.origin[2],
                    r.dir[0],
                    r.dir[1],
                    r.dir[2],
                    r.tmin,
                    r.tmax,
                ]
            })
            .collect();
        let n_packets = if width == 1 {
            rays.len()
        } else {
            lanes.len() / width
        };
        let mut raw: *mut ffi::RawRays = std::ptr::null_mut();
        // SAFETY: `flat` holds 8 floats per ray, `lanes` `n_packets * width` indices each
        // `< rays.len()` or `u32::MAX` (checked above; unused for width 1); the shim copies
        // both before returning; `raw` is a valid out-pointer.
        let code = unsafe {
            ffi::bdpm_embree_rays_new(
                flat.as_ptr(),
                rays.len(),
                width as u32,
                lanes.as_ptr(),
                n_packets,
                &mut raw,
            )
        };
        match (ErrorCode::from_raw(code), NonNull::new(raw)) {
            (None, Some(raw)) => Ok(Self {
                raw,
                width,
                n_rays: rays.len(),
                n_packets,
            }),
            (code, raw) => {
                if let Some(raw) = raw {
                    // SAFETY: a set the shim returned alongside an error; freed once, here.
                    unsafe { ffi::bdpm_embree_rays_free(raw.as_ptr()) };
                }
                Err(EmbreeError::Device {
                    during: "converting the rays",
                    code: code.unwrap_or(ErrorCode::Unknown),
                    message: String::new(),
                })
            }
        }
    }

    /// Rays per packet: 1, 8 or 16.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Number of rays of the slice the set was made from.
    pub fn rays(&self) -> usize {
        self.n_rays
    }

    /// Number of packets (rays for single rays).
    pub fn packets(&self) -> usize {
        self.n_packets
    }

    fn clamp(&self, r: Range<usize>) -> (usize, usize) {
        let end = r.end.min(self.n_packets);
        let start = r.start.min(end);
        (start, end - start)
    }

    fn check_output(&self, len: usize) -> Result<(), EmbreeError> {
        if len == self.n_rays {
            Ok(())
        } else {
            Err(EmbreeError::OutputLength {
                got: len,
                want: self.n_rays,
            })
        }
    }
}

impl Drop for RaySet {
    fn drop(&mut self) {
        // SAFETY: `raw` came from `bdpm_embree_rays_new`, is owned by this set alone and is
        // freed once.
        unsafe { ffi::bdpm_embree_rays_free(self.raw.as_ptr()) }
    }
}
