//! The ray-throughput harness behind `bdpm bench-rays`: builds the BVHs (ours through obvhs,
//! and obvhs's own `Bvh2` and `CwBvh`), traces one ray set with every kernel and reports
//! Mrays/s, so anyone can measure their own machine and meshes. The criterion benchmark in
//! `benches/` uses the same [`Setup`], so both measure the same rays.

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
    /// Build time of `obvhs_cwbvh`.
    pub cwbvh_build_time: Duration,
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
    /// Builds everything: `rays` incoherent rays, or `side`×`side` primary rays.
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
            cwbvh_build_time,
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
}

impl Kernel {
    /// Every kernel, closest-hit ones first.
    pub const ALL: [Kernel; 12] = [
        Kernel::Intersect1,
        Kernel::Intersect8,
        Kernel::Wide1,
        Kernel::Wide8,
        Kernel::ObvhsBvh2,
        Kernel::ObvhsCwBvh,
        Kernel::Occluded1,
        Kernel::Occluded8,
        Kernel::WideOccluded1,
        Kernel::WideOccluded8,
        Kernel::ObvhsBvh2Occluded,
        Kernel::ObvhsCwBvhOccluded,
    ];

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
            Kernel::ObvhsBvh2 => "obvhs Bvh2 closest",
            Kernel::ObvhsBvh2Occluded => "obvhs Bvh2 occluded",
            Kernel::ObvhsCwBvh => "obvhs CwBvh closest",
            Kernel::ObvhsCwBvhOccluded => "obvhs CwBvh occluded",
        }
    }
}

fn obvhs_ray(r: &Ray) -> obvhs::ray::Ray {
    obvhs::ray::Ray::new(r.origin.into(), r.dir.into(), r.tmin, r.tmax)
}

/// Traces `range` of the ray set (whole packets: `range` is in packets) with `kernel` and
/// returns the number of hits (or occluded rays).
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
    match kernel {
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
