//! The ray-throughput harness behind `bdpm bench-rays`: builds the BVHs (ours through obvhs,
//! and obvhs's own `Bvh2` and `CwBvh`), traces one ray set with every kernel and reports
//! Mrays/s, so anyone can measure their own machine and meshes. The criterion benchmark in
//! `benches/` uses the same [`Setup`], so both measure the same rays.
//!
//! With the `embree` feature the [`Setup`] also holds Embree 3's scene of the same triangles
//! (`RTC_BUILD_QUALITY_HIGH`, built on a one-thread device like obvhs's single-threaded build)
//! and the same rays in Embree's layouts, and [`Kernel::ALL`] has the six `embree *` kernels:
//! `rtcIntersect1/8/16` and `rtcOccluded1/8/16`. The 8-ray packets are bdpm's own; the 16-ray
//! packets pair them into 4×4-pixel tiles for primary rays (`rays::pairs16_tiles`) and 16
//! consecutive rays otherwise.

use std::time::{Duration, Instant};

use bdpm_core::BvhError;
use bdpm_core::bvh::{BvhView, PacketStackEntry, StackEntry, WideBvhView};
use bdpm_core::geometry::{Ray, RayPacket8, Triangle};
use obvhs::bvh2::Bvh2;
use obvhs::cwbvh::CwBvh;
use obvhs::ray::RayHit;

use crate::accel::{AccelError, BuildQuality, Bvh, WideBvh, to_obvhs_triangles};
use crate::mesh;
use crate::rays::{Pinhole, incoherent_rays, packets};
use crate::scene::obj::ObjError;

#[cfg(feature = "embree")]
use crate::embree::{self, Coherence, EmbreeError, RaySet};

/// Why a [`Setup`] could not be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BenchError {
    /// The OBJ file could not be loaded.
    #[error(transparent)]
    Mesh(#[from] ObjError),
    /// The BVH could not be built.
    #[error(transparent)]
    Accel(#[from] AccelError),
    /// Embree's scene or rays could not be set up.
    #[cfg(feature = "embree")]
    #[error(transparent)]
    Embree(#[from] EmbreeError),
}

/// The device `threads=` setting of [`Setup::new`]'s Embree builds: one build thread, as
/// obvhs builds (bdpm-host uses obvhs without its `parallel` feature). `0` would be Embree's
/// default, every hardware thread.
#[cfg(feature = "embree")]
pub const EMBREE_BUILD_THREADS: usize = 1;

/// Embree's side of a [`Setup`]: the scene of the same triangles and the same rays.
#[cfg(feature = "embree")]
pub struct EmbreeSetup {
    /// The traced scene: `RTC_BUILD_QUALITY_HIGH`.
    pub scene: embree::Scene,
    /// Wall time of the `RTC_BUILD_QUALITY_MEDIUM` build of the same triangles on the same
    /// device setting (that scene is not kept).
    pub medium_build_time: Duration,
    /// CPU time of that build (all threads).
    pub medium_build_cpu_time: Duration,
    /// The rays one by one.
    pub rays1: RaySet,
    /// The rays in bdpm's 8-ray packets.
    pub rays8: RaySet,
    /// The rays in 16-ray packets (pairs of bdpm packets, see `pairs16`).
    pub rays16: RaySet,
    /// The bdpm packets of each 16-ray packet, first packets ascending.
    pub pairs16: Vec<[u32; 2]>,
    /// Coherent for primary rays.
    pub coherence: Coherence,
}

#[cfg(feature = "embree")]
impl EmbreeSetup {
    /// Builds Embree's HIGH scene (kept) and MEDIUM scene (timed, dropped) of `triangles`
    /// with `threads` build threads, and converts `rays`; `pairs16` as in
    /// [`embree::RaySet::packets16`].
    ///
    /// # Errors
    /// Embree's error.
    pub fn new(
        triangles: &[Triangle],
        rays: &[Ray],
        pairs16: Vec<[u32; 2]>,
        coherence: Coherence,
        threads: usize,
    ) -> Result<Self, EmbreeError> {
        let medium = embree::Scene::build(triangles, embree::Quality::Medium, threads)?;
        let (medium_build_time, medium_build_cpu_time) =
            (medium.build_time(), medium.build_cpu_time());
        drop(medium);
        let scene = embree::Scene::build(triangles, embree::Quality::High, threads)?;
        Ok(Self {
            scene,
            medium_build_time,
            medium_build_cpu_time,
            rays1: RaySet::singles(rays)?,
            rays8: RaySet::packets8(rays)?,
            rays16: RaySet::packets16(rays, &pairs16)?,
            pairs16,
            coherence,
        })
    }

    /// The 16-ray packets whose first half is one of the 8-ray packets `range` (see
    /// [`range16`]).
    pub fn range16(&self, range: std::ops::Range<usize>) -> std::ops::Range<usize> {
        range16(&self.pairs16, range)
    }
}

/// The pairs (16-ray packets) whose first half is one of the 8-ray packets `range`: ranges
/// that split the 8-ray packets split the 16-ray ones, each ray in exactly one part.
pub fn range16(pairs16: &[[u32; 2]], range: std::ops::Range<usize>) -> std::ops::Range<usize> {
    let lo = pairs16.partition_point(|p| (p[0] as usize) < range.start);
    let hi = pairs16.partition_point(|p| (p[0] as usize) < range.end);
    lo..hi.max(lo)
}

/// Which mesh to trace.
#[derive(Clone, Debug, PartialEq)]
pub enum MeshChoice {
    /// Icosahedron subdivided 8 times on the unit sphere (1,310,720 triangles).
    Sphere,
    /// 10⁶ random triangles in the unit cube, vertices within ±0.01 of their centre.
    Soup,
    /// The 32-triangle classic Cornell box.
    Cornell,
    /// An OBJ file.
    Obj(std::path::PathBuf),
}

/// Which rays.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RayKind {
    /// 1024×1024 pinhole primary rays, 45° FOV, in 4×2 tiles.
    Primary,
    /// Origins uniform in the mesh bounds, directions uniform on the sphere.
    Incoherent,
}

/// The mesh, its BVHs, and the rays.
pub struct Setup {
    /// Triangles as given.
    pub triangles: Vec<Triangle>,
    /// Our BVH (obvhs build, core layout).
    pub bvh: Bvh,
    /// `bvh` collapsed to 8-wide nodes.
    pub wide: WideBvh,
    /// obvhs's BVH2 (same build as `bvh`, kept for its own traversal).
    pub obvhs_bvh2: Bvh2,
    /// obvhs triangles in `obvhs_bvh2` leaf order.
    pub obvhs_bvh2_tris: Vec<obvhs::triangle::Triangle>,
    /// obvhs's compressed wide BVH.
    pub obvhs_cwbvh: CwBvh,
    /// obvhs triangles in `obvhs_cwbvh` leaf order.
    pub obvhs_cwbvh_tris: Vec<obvhs::triangle::Triangle>,
    /// The rays (packets are consecutive runs of 8).
    pub rays: Vec<Ray>,
    /// The rays as packets.
    pub packets: Vec<RayPacket8>,
    /// The 16-ray packets as pairs of `packets` (4×4 tiles of primary rays, see
    /// [`crate::rays::pairs16_tiles`]; consecutive pairs of incoherent ones), first packets
    /// ascending; a missing second half is `u32::MAX`.
    pub pairs16: Vec<[u32; 2]>,
    /// Build time of `obvhs_cwbvh`.
    pub cwbvh_build_time: Duration,
    /// Embree's scene and rays.
    #[cfg(feature = "embree")]
    pub embree: EmbreeSetup,
}

/// The mesh triangles and a camera that frames them.
///
/// # Errors
/// The OBJ loader's error (naming the file) when a mesh file cannot be loaded.
pub fn mesh_and_camera(choice: &MeshChoice) -> Result<(Vec<Triangle>, Pinhole), ObjError> {
    Ok(match choice {
        MeshChoice::Sphere => (
            mesh::icosphere(8, 1.0, [0.0; 3]),
            Pinhole::look_at([0.0, 0.0, -3.0], [0.0; 3], [0.0, 1.0, 0.0], 45.0),
        ),
        MeshChoice::Soup => (
            mesh::random_soup(1_000_000, 0.01, 1),
            Pinhole::look_at([0.5, 0.5, -1.5], [0.5; 3], [0.0, 1.0, 0.0], 45.0),
        ),
        MeshChoice::Cornell => (
            crate::scene::builtin::cornell_box_classic(),
            Pinhole::look_at(
                [278.0, 273.0, -800.0],
                [278.0, 273.0, -799.0],
                [0.0, 1.0, 0.0],
                39.3077,
            ),
        ),
        MeshChoice::Obj(path) => {
            let tris = crate::scene::obj::load_obj(path)?;
            let b = mesh::bounds(&tris);
            let c = [0, 1, 2].map(|a| 0.5 * (b.min[a] + b.max[a]));
            let d = b.diagonal().max(1e-3);
            (
                tris,
                Pinhole::look_at([c[0], c[1], c[2] - 1.5 * d], c, [0.0, 1.0, 0.0], 45.0),
            )
        }
    })
}

impl Setup {
    /// Builds everything: `rays` incoherent rays, or `side`×`side` primary rays (and, with
    /// the `embree` feature, Embree's scenes on a device of `EMBREE_BUILD_THREADS` threads).
    ///
    /// # Errors
    /// The mesh's error (see [`mesh_and_camera`]) or a BVH build/validation error.
    pub fn new(
        choice: &MeshChoice,
        kind: RayKind,
        side: u32,
        incoherent_count: usize,
        quality: BuildQuality,
    ) -> Result<Self, BenchError> {
        #[cfg(feature = "embree")]
        let threads = EMBREE_BUILD_THREADS;
        #[cfg(not(feature = "embree"))]
        let threads = 0;
        Self::build(choice, kind, side, incoherent_count, quality, threads)
    }

    /// [`Setup::new`] with Embree's device `threads=` setting (`0` = Embree's default, all
    /// hardware threads) instead of `EMBREE_BUILD_THREADS`.
    ///
    /// # Errors
    /// As [`Setup::new`], and Embree's error.
    #[cfg(feature = "embree")]
    pub fn with_embree_threads(
        choice: &MeshChoice,
        kind: RayKind,
        side: u32,
        incoherent_count: usize,
        quality: BuildQuality,
        embree_threads: usize,
    ) -> Result<Self, BenchError> {
        Self::build(
            choice,
            kind,
            side,
            incoherent_count,
            quality,
            embree_threads,
        )
    }

    fn build(
        choice: &MeshChoice,
        kind: RayKind,
        side: u32,
        incoherent_count: usize,
        quality: BuildQuality,
        #[cfg_attr(not(feature = "embree"), allow(unused_variables))] embree_threads: usize,
    ) -> Result<Self, BenchError> {
        let (triangles, cam) = mesh_and_camera(choice)?;
        let bvh = Bvh::build(&triangles, quality)?;
        let wide = WideBvh::from_bvh2(&bvh)?;
        let otris = to_obvhs_triangles(&triangles);
        let mut t = Duration::default();
        let obvhs_bvh2 =
            obvhs::bvh2::builder::build_bvh2_from_tris(&otris, quality.params(), &mut t);
        let obvhs_bvh2_tris = obvhs_bvh2
            .primitive_indices
            .iter()
            .map(|&i| otris[i as usize])
            .collect();
        let start = Instant::now();
        let obvhs_cwbvh =
            obvhs::cwbvh::builder::build_cwbvh_from_tris(&otris, quality.params(), &mut t);
        let cwbvh_build_time = start.elapsed();
        let obvhs_cwbvh_tris = obvhs_cwbvh
            .primitive_indices
            .iter()
            .map(|&i| otris[i as usize])
            .collect();
        let rays = match kind {
            RayKind::Primary => cam.primary_rays(side, side),
            RayKind::Incoherent => incoherent_rays(mesh::bounds(&triangles), incoherent_count, 7),
        };
        let packets = packets(&rays);
        let pairs16 = match kind {
            RayKind::Primary => crate::rays::pairs16_tiles(side, side),
            RayKind::Incoherent => crate::rays::pairs16_consecutive(packets.len()),
        };
        #[cfg(feature = "embree")]
        let embree = {
            let coherence = match kind {
                RayKind::Primary => Coherence::Coherent,
                RayKind::Incoherent => Coherence::Incoherent,
            };
            EmbreeSetup::new(
                &triangles,
                &rays,
                pairs16.clone(),
                coherence,
                embree_threads,
            )?
        };
        Ok(Self {
            triangles,
            bvh,
            wide,
            obvhs_bvh2,
            obvhs_bvh2_tris,
            obvhs_cwbvh,
            obvhs_cwbvh_tris,
            rays,
            packets,
            pairs16,
            cwbvh_build_time,
            #[cfg(feature = "embree")]
            embree,
        })
    }
}

/// A traversal kernel of the comparison.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Kernel {
    /// `BvhView::intersect1` on each ray.
    Intersect1,
    /// `BvhView::intersect8` on each packet.
    Intersect8,
    /// `BvhView::occluded1`.
    Occluded1,
    /// `WideBvhView::intersect1` (8-wide nodes).
    Wide1,
    /// `WideBvhView::occluded1`.
    WideOccluded1,
    /// `WideBvhView::intersect8` (packets over 8-wide nodes).
    Wide8,
    /// `WideBvhView::occluded8`.
    WideOccluded8,
    /// `WideBvhView::intersect16` on 16-ray packets (the pairs of `Setup::pairs16`).
    Wide16,
    /// `WideBvhView::occluded16`.
    WideOccluded16,
    /// `BvhView::occluded8`.
    Occluded8,
    /// obvhs `Bvh2::ray_traverse` (closest hit).
    ObvhsBvh2,
    /// obvhs `Bvh2::ray_traverse_miss` (occlusion).
    ObvhsBvh2Occluded,
    /// obvhs `CwBvh::ray_traverse` (closest hit).
    ObvhsCwBvh,
    /// obvhs `CwBvh::ray_traverse_miss` (occlusion).
    ObvhsCwBvhOccluded,
    /// Embree `rtcIntersect1` on each ray.
    #[cfg(feature = "embree")]
    EmbreeIntersect1,
    /// Embree `rtcIntersect8` on bdpm's 8-ray packets.
    #[cfg(feature = "embree")]
    EmbreeIntersect8,
    /// Embree `rtcIntersect16` on 16-ray packets (4×4 tiles of primary rays).
    #[cfg(feature = "embree")]
    EmbreeIntersect16,
    /// Embree `rtcOccluded1`.
    #[cfg(feature = "embree")]
    EmbreeOccluded1,
    /// Embree `rtcOccluded8`.
    #[cfg(feature = "embree")]
    EmbreeOccluded8,
    /// Embree `rtcOccluded16`.
    #[cfg(feature = "embree")]
    EmbreeOccluded16,
}

#[cfg(not(feature = "embree"))]
const KERNEL_COUNT: usize = 14;
#[cfg(feature = "embree")]
const KERNEL_COUNT: usize = 20;

impl Kernel {
    /// Every kernel, closest-hit ones first (with the `embree` feature, Embree's after
    /// obvhs's of each kind).
    pub const ALL: [Kernel; KERNEL_COUNT] = [
        Kernel::Intersect1,
        Kernel::Intersect8,
        Kernel::Wide1,
        Kernel::Wide8,
        Kernel::Wide16,
        Kernel::ObvhsBvh2,
        Kernel::ObvhsCwBvh,
        #[cfg(feature = "embree")]
        Kernel::EmbreeIntersect1,
        #[cfg(feature = "embree")]
        Kernel::EmbreeIntersect8,
        #[cfg(feature = "embree")]
        Kernel::EmbreeIntersect16,
        Kernel::Occluded1,
        Kernel::Occluded8,
        Kernel::WideOccluded1,
        Kernel::WideOccluded8,
        Kernel::WideOccluded16,
        Kernel::ObvhsBvh2Occluded,
        Kernel::ObvhsCwBvhOccluded,
        #[cfg(feature = "embree")]
        Kernel::EmbreeOccluded1,
        #[cfg(feature = "embree")]
        Kernel::EmbreeOccluded8,
        #[cfg(feature = "embree")]
        Kernel::EmbreeOccluded16,
    ];

    /// True for occlusion (any-hit) kernels, false for closest hit.
    pub fn is_occlusion(self) -> bool {
        match self {
            Kernel::Occluded1
            | Kernel::Occluded8
            | Kernel::WideOccluded1
            | Kernel::WideOccluded8
            | Kernel::WideOccluded16
            | Kernel::ObvhsBvh2Occluded
            | Kernel::ObvhsCwBvhOccluded => true,
            #[cfg(feature = "embree")]
            Kernel::EmbreeOccluded1 | Kernel::EmbreeOccluded8 | Kernel::EmbreeOccluded16 => true,
            _ => false,
        }
    }

    /// True for Embree's kernels.
    pub fn is_embree(self) -> bool {
        self.name().starts_with("embree")
    }

    /// A short name.
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Intersect1 => "bdpm intersect1",
            Kernel::Intersect8 => "bdpm intersect8",
            Kernel::Occluded1 => "bdpm occluded1",
            Kernel::Occluded8 => "bdpm occluded8",
            Kernel::Wide1 => "bdpm wide8 intersect1",
            Kernel::WideOccluded1 => "bdpm wide8 occluded1",
            Kernel::Wide8 => "bdpm wide8 intersect8",
            Kernel::WideOccluded8 => "bdpm wide8 occluded8",
            Kernel::Wide16 => "bdpm wide8 intersect16",
            Kernel::WideOccluded16 => "bdpm wide8 occluded16",
            Kernel::ObvhsBvh2 => "obvhs Bvh2 closest",
            Kernel::ObvhsBvh2Occluded => "obvhs Bvh2 occluded",
            Kernel::ObvhsCwBvh => "obvhs CwBvh closest",
            Kernel::ObvhsCwBvhOccluded => "obvhs CwBvh occluded",
            #[cfg(feature = "embree")]
            Kernel::EmbreeIntersect1 => "embree intersect1",
            #[cfg(feature = "embree")]
            Kernel::EmbreeIntersect8 => "embree intersect8",
            #[cfg(feature = "embree")]
            Kernel::EmbreeIntersect16 => "embree intersect16",
            #[cfg(feature = "embree")]
            Kernel::EmbreeOccluded1 => "embree occluded1",
            #[cfg(feature = "embree")]
            Kernel::EmbreeOccluded8 => "embree occluded8",
            #[cfg(feature = "embree")]
            Kernel::EmbreeOccluded16 => "embree occluded16",
        }
    }
}

fn obvhs_ray(r: &Ray) -> obvhs::ray::Ray {
    obvhs::ray::Ray::new(r.origin.into(), r.dir.into(), r.tmin, r.tmax)
}

/// Traces `range` of the ray set (whole packets: `range` is in 8-ray packets) with `kernel`
/// and returns the number of hits (or occluded rays). The 16-ray kernels trace the 16-ray
/// packets whose first half is in `range` (`EmbreeSetup::range16`; for primary rays the
/// second half is the tile below, possibly outside `range`), so ranges that split the packets
/// still trace every ray exactly once in total.
pub fn trace_range(
    setup: &Setup,
    view: &BvhView<'_>,
    wide: &WideBvhView<'_>,
    kernel: Kernel,
    range: std::ops::Range<usize>,
) -> u64 {
    let mut stack = vec![StackEntry::default(); view.stack_len().max(wide.stack_len())];
    let mut pstack = vec![PacketStackEntry::default(); view.stack_len().max(wide.stack_len())];
    let rays = &setup.rays[range.start * 8..(range.end * 8).min(setup.rays.len())];
    let mut hits = 0u64;
    #[cfg(feature = "embree")]
    let e = &setup.embree;
    #[cfg(feature = "embree")]
    let singles = range.start * 8..(range.end * 8).min(setup.rays.len());
    match kernel {
        #[cfg(feature = "embree")]
        Kernel::EmbreeIntersect1 => hits = e.scene.intersect(&e.rays1, singles, e.coherence),
        #[cfg(feature = "embree")]
        Kernel::EmbreeIntersect8 => hits = e.scene.intersect(&e.rays8, range, e.coherence),
        #[cfg(feature = "embree")]
        Kernel::EmbreeIntersect16 => {
            hits = e.scene.intersect(&e.rays16, e.range16(range), e.coherence)
        }
        #[cfg(feature = "embree")]
        Kernel::EmbreeOccluded1 => hits = e.scene.occluded(&e.rays1, singles, e.coherence),
        #[cfg(feature = "embree")]
        Kernel::EmbreeOccluded8 => hits = e.scene.occluded(&e.rays8, range, e.coherence),
        #[cfg(feature = "embree")]
        Kernel::EmbreeOccluded16 => {
            hits = e.scene.occluded(&e.rays16, e.range16(range), e.coherence)
        }
        Kernel::Intersect1 => {
            for r in rays {
                hits += view.intersect1(r, &mut stack).is_hit() as u64;
            }
        }
        Kernel::Occluded1 => {
            for r in rays {
                hits += view.occluded1(r, &mut stack) as u64;
            }
        }
        Kernel::Wide1 => {
            for r in rays {
                hits += wide.intersect1(r, &mut stack).is_hit() as u64;
            }
        }
        Kernel::WideOccluded1 => {
            for r in rays {
                hits += wide.occluded1(r, &mut stack) as u64;
            }
        }
        Kernel::Wide8 => {
            for p in &setup.packets[range.clone()] {
                let h = wide.intersect8(p, &mut pstack, &mut stack);
                hits += h.prim.iter().filter(|&&id| id != u32::MAX).count() as u64;
            }
        }
        Kernel::WideOccluded8 => {
            for p in &setup.packets[range.clone()] {
                hits += wide.occluded8(p, &mut pstack, &mut stack).count_ones() as u64;
            }
        }
        Kernel::Wide16 | Kernel::WideOccluded16 => {
            let packet = |k: u32| {
                setup
                    .packets
                    .get(k as usize)
                    .copied()
                    .unwrap_or_else(RayPacket8::zeroed)
            };
            for pair in &setup.pairs16[range16(&setup.pairs16, range.clone())] {
                let p = [packet(pair[0]), packet(pair[1])];
                hits += if kernel == Kernel::Wide16 {
                    let h = wide.intersect16(&p, &mut pstack, &mut stack);
                    h.iter()
                        .flat_map(|h| h.prim)
                        .filter(|&id| id != u32::MAX)
                        .count() as u64
                } else {
                    wide.occluded16(&p, &mut pstack, &mut stack).count_ones() as u64
                };
            }
        }
        Kernel::Intersect8 => {
            for p in &setup.packets[range] {
                let h = view.intersect8(p, &mut pstack, &mut stack);
                hits += h.prim.iter().filter(|&&id| id != u32::MAX).count() as u64;
            }
        }
        Kernel::Occluded8 => {
            for p in &setup.packets[range] {
                hits += view.occluded8(p, &mut pstack, &mut stack).count_ones() as u64;
            }
        }
        Kernel::ObvhsBvh2 => {
            for r in rays {
                let mut hit = RayHit::none();
                let tris = &setup.obvhs_bvh2_tris;
                hits += setup
                    .obvhs_bvh2
                    .ray_traverse(obvhs_ray(r), &mut hit, |ray, id| tris[id].intersect(ray))
                    as u64;
            }
        }
        Kernel::ObvhsBvh2Occluded => {
            for r in rays {
                let tris = &setup.obvhs_bvh2_tris;
                hits += !setup
                    .obvhs_bvh2
                    .ray_traverse_miss(obvhs_ray(r), |ray, id| tris[id].intersect(ray))
                    as u64;
            }
        }
        Kernel::ObvhsCwBvh => {
            for r in rays {
                let mut hit = RayHit::none();
                let tris = &setup.obvhs_cwbvh_tris;
                hits += setup
                    .obvhs_cwbvh
                    .ray_traverse(obvhs_ray(r), &mut hit, |ray, id| tris[id].intersect(ray))
                    as u64;
            }
        }
        Kernel::ObvhsCwBvhOccluded => {
            for r in rays {
                let tris = &setup.obvhs_cwbvh_tris;
                hits += !setup
                    .obvhs_cwbvh
                    .ray_traverse_miss(obvhs_ray(r), |ray, id| tris[id].intersect(ray))
                    as u64;
            }
        }
    }
    hits
}

/// One measured kernel.
#[derive(Clone, Debug, serde::Serialize)]
pub struct KernelResult {
    /// Kernel name.
    pub kernel: String,
    /// Threads used.
    pub threads: usize,
    /// Rays traced per pass.
    pub rays: usize,
    /// Rays that hit (or were occluded).
    pub hits: u64,
    /// Best wall time of the passes, seconds.
    pub seconds: f64,
    /// Million rays per second (rays / best time).
    pub mrays_per_s: f64,
}

/// Traces the whole set `passes` times with `threads` threads and keeps the best time.
///
/// # Errors
/// The core's error if a BVH view cannot be made (does not happen for a built `Setup`).
pub fn measure(
    setup: &Setup,
    kernel: Kernel,
    threads: usize,
    passes: usize,
) -> Result<KernelResult, BvhError> {
    let view = setup.bvh.view()?;
    let wide = setup.wide.view()?;
    let threads = threads.max(1);
    let n_packets = setup.packets.len();
    let chunk = n_packets.div_ceil(threads);
    let mut best = f64::INFINITY;
    let mut hits = 0;
    for _ in 0..passes.max(1) {
        let start = Instant::now();
        hits = std::thread::scope(|s| {
            let handles: Vec<_> = (0..threads)
                .map(|t| {
                    let (view, wide) = (&view, &wide);
                    let lo = (t * chunk).min(n_packets);
                    let hi = ((t + 1) * chunk).min(n_packets);
                    s.spawn(move || trace_range(setup, view, wide, kernel, lo..hi))
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().unwrap_or(0))
                .sum::<u64>()
        });
        best = best.min(start.elapsed().as_secs_f64());
    }
    Ok(KernelResult {
        kernel: kernel.name().to_string(),
        threads,
        rays: setup.rays.len(),
        hits,
        seconds: best,
        mrays_per_s: setup.rays.len() as f64 / best / 1e6,
    })
}
