//! Photon hash grid: build throughput and radius queries, against the `kiddo` k-d tree
//! (`ImmutableKdTree`, its fixed-radius `within_unsorted_exclusive` query with the bound
//! included) on the same points in the same run, and brute force on the small case.
//! Photons lie uniformly (by area) on the 32 triangles of the classic Cornell box.
//!
//! Groups: `hashgrid/build/{1e5,1e6,1e7}` (throughput: photons; `build`, `build_with_scratch`
//! and kiddo), and for 10⁶ photons
//! `hashgrid/query/occ{10,100,1000}` (throughput: queries; 4096 queries at photon positions,
//! radius chosen for the stated mean occupancy). Before timing, the set-up checks that both
//! structures return identical result sets for every query, and prints the memory per photon.
//!
//! Run: `cargo bench -p bdpm-benches --bench hashgrid`. `BDPM_BENCH_MAX_PHOTONS=1000000`
//! skips the 10⁷ build.

use std::hint::black_box;
use std::time::Duration;

use bdpm_core::photon::{GridBlock, GridBuffers, HashGrid, Photon, PhotonKind, QueryFilter};
use bdpm_host::scene::builtin::cornell_box_classic;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use kiddo::SquaredEuclidean;
use kiddo::immutable::float::kdtree::ImmutableKdTree;
use rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

fn u(rng: &mut impl RngCore) -> f32 {
    (rng.next_u32() >> 8) as f32 / 16_777_216.0
}

/// `n` photons uniform by area on the Cornell box, and the total area (mm²).
fn cornell_photons(n: usize, seed: u64) -> (Vec<Photon>, f32) {
    let tris = cornell_box_classic();
    let area = |t: &bdpm_core::geometry::Triangle| {
        let e1 = [0, 1, 2].map(|a| t.v1[a] - t.v0[a]);
        let e2 = [0, 1, 2].map(|a| t.v2[a] - t.v0[a]);
        let c = [
            e1[1] * e2[2] - e1[2] * e2[1],
            e1[2] * e2[0] - e1[0] * e2[2],
            e1[0] * e2[1] - e1[1] * e2[0],
        ];
        0.5 * (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt()
    };
    let areas: Vec<f32> = tris.iter().map(area).collect();
    let total: f32 = areas.iter().sum();
    let mut cdf = Vec::with_capacity(areas.len());
    let mut acc = 0.0;
    for a in &areas {
        acc += a / total;
        cdf.push(acc);
    }
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let photons = (0..n)
        .map(|_| {
            let pick = u(&mut rng);
            let k = cdf
                .iter()
                .position(|&c| pick <= c)
                .unwrap_or(tris.len() - 1);
            let t = tris[k];
            let (mut a, mut b) = (u(&mut rng), u(&mut rng));
            if a + b > 1.0 {
                (a, b) = (1.0 - a, 1.0 - b);
            }
            let p = [0, 1, 2].map(|i| t.v0[i] + a * (t.v1[i] - t.v0[i]) + b * (t.v2[i] - t.v0[i]));
            Photon::new(
                p,
                [0.0, 1.0, 0.0],
                [0.0, -1.0, 0.0],
                [1.0; 3],
                p,
                PhotonKind::Diffuse,
            )
        })
        .collect();
    (photons, total)
}

struct Owned {
    cells: Vec<u32>,
    blocks: Vec<GridBlock>,
    photons: usize,
}

impl Owned {
    fn new(n: usize) -> Self {
        let r = HashGrid::requirements(n);
        Owned {
            cells: vec![0; r.table_len],
            blocks: bytemuck::zeroed_vec(r.blocks),
            photons: n,
        }
    }
    fn build<'a>(&'a mut self, photons: &'a [Photon], r: f32) -> HashGrid<'a> {
        HashGrid::build(
            photons,
            r,
            GridBuffers {
                cell_end: &mut self.cells,
                blocks: &mut self.blocks,
            },
        )
        .unwrap_or_else(|e| panic!("{e}"))
    }
    fn bytes_per_photon(&self) -> f64 {
        (self.cells.len() * 4 + self.blocks.len() * 64) as f64 / self.photons.max(1) as f64
    }
}

fn build(c: &mut Criterion) {
    let max: usize = std::env::var("BDPM_BENCH_MAX_PHOTONS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10_000_000);
    let mut g = c.benchmark_group("hashgrid/build");
    g.sample_size(10);
    g.warm_up_time(Duration::from_millis(300));
    g.measurement_time(Duration::from_secs(4));
    for n in [100_000usize, 1_000_000, 10_000_000]
        .into_iter()
        .filter(|&n| n <= max)
    {
        let (photons, area) = cornell_photons(n, 1);
        let r = (100.0 * area / (n as f32 * std::f32::consts::PI)).sqrt();
        let points: Vec<[f32; 3]> = photons.iter().map(|p| p.position).collect();
        let mut owned = Owned::new(n);
        eprintln!(
            "hashgrid: {n} photons, {:.1} bytes per photon besides the photons (72 B each)",
            owned.bytes_per_photon()
        );
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::new("bdpm HashGrid", n), &n, |b, _| {
            b.iter(|| black_box(owned.build(&photons, r).stored()))
        });
        // The one-read build (16 bytes per photon of reusable scratch), same grid bit for bit.
        let mut scratch = vec![GridBlock::ZERO; HashGrid::requirements(n).blocks];
        let mut twin = Owned::new(n);
        {
            let plain = owned.build(&photons, r);
            let fast = HashGrid::build_with_scratch(
                &photons,
                r,
                GridBuffers {
                    cell_end: &mut twin.cells,
                    blocks: &mut twin.blocks,
                },
                &mut scratch,
            )
            .unwrap_or_else(|e| panic!("{e}"));
            assert!(plain.blocks() == fast.blocks(), "scratch build differs");
        }
        g.bench_with_input(BenchmarkId::new("bdpm HashGrid, scratch", n), &n, |b, _| {
            b.iter(|| {
                black_box(
                    HashGrid::build_with_scratch(
                        &photons,
                        r,
                        GridBuffers {
                            cell_end: &mut twin.cells,
                            blocks: &mut twin.blocks,
                        },
                        &mut scratch,
                    )
                    .map(|g| g.stored())
                    .unwrap_or(0),
                )
            })
        });
        g.bench_with_input(BenchmarkId::new("kiddo ImmutableKdTree", n), &n, |b, _| {
            b.iter(|| black_box(ImmutableKdTree::<f32, u32, 3, 32>::new_from_slice(&points).size()))
        });
    }
    g.finish();
}

fn query(c: &mut Criterion) {
    let n = 1_000_000usize;
    let (photons, area) = cornell_photons(n, 2);
    let points: Vec<[f32; 3]> = photons.iter().map(|p| p.position).collect();
    let kd = ImmutableKdTree::<f32, u32, 3, 32>::new_from_slice(&points);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let queries: Vec<[f32; 3]> = (0..4096)
        .map(|_| points[(rng.next_u32() as usize) % n])
        .collect();
    let mut owned = Owned::new(n);
    for occ in [10.0f32, 100.0, 1000.0] {
        let r = (occ * area / (n as f32 * std::f32::consts::PI)).sqrt();
        let grid = owned.build(&photons, r);
        // Identical result sets, query by query.
        let mut found = 0usize;
        for q in &queries {
            let mut ours: Vec<u32> = Vec::new();
            grid.query(*q, r, &QueryFilter::ALL, |i, _| ours.push(i));
            let mut theirs: Vec<u32> = kd
                .within_unsorted_exclusive::<SquaredEuclidean>(q, r * r, true)
                .iter()
                .map(|nb| nb.item)
                .collect();
            ours.sort_unstable();
            theirs.sort_unstable();
            assert_eq!(ours, theirs, "result sets differ at {q:?}");
            found += ours.len();
        }
        eprintln!(
            "hashgrid query occ {occ}: r = {r:.3} mm, mean found {:.1}",
            found as f64 / queries.len() as f64
        );
        let mut g = c.benchmark_group(format!("hashgrid/query/occ{occ}"));
        g.sample_size(10);
        g.warm_up_time(Duration::from_millis(300));
        g.measurement_time(Duration::from_secs(3));
        g.throughput(Throughput::Elements(queries.len() as u64));
        g.bench_function("bdpm HashGrid", |b| {
            b.iter(|| {
                let mut s = 0u32;
                for q in &queries {
                    grid.query(*q, r, &QueryFilter::ALL, |i, _| s = s.wrapping_add(i));
                }
                black_box(s)
            })
        });
        g.bench_function("kiddo within_unsorted", |b| {
            b.iter(|| {
                let mut s = 0u32;
                for q in &queries {
                    for nb in kd.within_unsorted_exclusive::<SquaredEuclidean>(q, r * r, true) {
                        s = s.wrapping_add(nb.item);
                    }
                }
                black_box(s)
            })
        });
        g.finish();
    }
    // Brute force on the small case: 10⁵ photons, occupancy 10, 256 queries.
    let (small, area) = cornell_photons(100_000, 4);
    let r = (10.0 * area / (small.len() as f32 * std::f32::consts::PI)).sqrt();
    let mut owned = Owned::new(small.len());
    let grid = owned.build(&small, r);
    let qs: Vec<[f32; 3]> = small
        .iter()
        .step_by(390)
        .map(|p| p.position)
        .take(256)
        .collect();
    let mut g = c.benchmark_group("hashgrid/query/small-occ10");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(3));
    g.throughput(Throughput::Elements(qs.len() as u64));
    g.bench_function("bdpm HashGrid", |b| {
        b.iter(|| {
            let mut s = 0u32;
            for q in &qs {
                grid.query(*q, r, &QueryFilter::ALL, |i, _| s = s.wrapping_add(i));
            }
            black_box(s)
        })
    });
    g.bench_function("brute force", |b| {
        b.iter(|| {
            let mut s = 0u32;
            let r2 = r * r;
            for q in &qs {
                for (i, p) in small.iter().enumerate() {
                    let d = [0, 1, 2].map(|a| p.position[a] - q[a]);
                    if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] <= r2 {
                        s = s.wrapping_add(i as u32);
                    }
                }
            }
            black_box(s)
        })
    });
    g.finish();
}

criterion_group!(benches, build, query);
criterion_main!(benches);
