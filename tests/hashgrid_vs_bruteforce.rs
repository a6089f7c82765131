//! `HashGrid` queries against a brute-force scan of every photon, as multisets (each photon
//! within r reported exactly once), for uniform, clustered, planar and single-point photon
//! sets, query points on cell faces, edges and corners, forced bucket collisions (tiny
//! tables), bad input, filters, capacity errors, determinism and dirty buffers. The predicate
//! is the documented one, `dx·dx + dy·dy + dz·dz <= r·r` in `f32`, so the comparison is exact.

use bdpm_core::CapacityError;
use bdpm_core::photon::{
    GridBlock, GridBuffers, GridError, HashGrid, KindMask, Photon, PhotonKind, QueryFilter,
};
use rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// Grid buffers; every build is done twice — `build` and `build_with_scratch` (into a second
/// set of buffers, with a dirty scratch) — and the two must agree bit for bit, so every test
/// below also checks the scratch path.
struct Bufs {
    cells: Vec<u32>,
    blocks: Vec<GridBlock>,
    cells2: Vec<u32>,
    blocks2: Vec<GridBlock>,
    scratch: Vec<GridBlock>,
}

impl Bufs {
    fn new(n: usize, table: usize, fill: f32) -> Self {
        let block: GridBlock = bytemuck::cast([fill.to_bits(); 16]);
        Bufs {
            cells: vec![fill.to_bits(); table],
            blocks: vec![block; n],
            cells2: vec![fill.to_bits(); table],
            blocks2: vec![block; n],
            scratch: vec![bytemuck::cast([0x7fc0_0001u32; 16]); n],
        }
    }
    fn grid<'a>(&'a mut self, photons: &'a [Photon], r: f32) -> Result<HashGrid<'a>, GridError> {
        let Bufs {
            cells,
            blocks,
            cells2,
            blocks2,
            scratch,
        } = self;
        let fast = HashGrid::build_with_scratch(
            photons,
            r,
            GridBuffers {
                cell_end: cells2,
                blocks: blocks2,
            },
            scratch,
        );
        let plain = HashGrid::build(
            photons,
            r,
            GridBuffers {
                cell_end: cells,
                blocks,
            },
        );
        match (&plain, &fast) {
            (Ok(p), Ok(f)) => {
                let bits = |g: &HashGrid<'_>| -> Vec<[u32; 16]> {
                    g.blocks().iter().map(|b| bytemuck::cast(*b)).collect()
                };
                assert_eq!(bits(p), bits(f), "build_with_scratch differs from build");
                assert_eq!(
                    (p.stored(), p.rejected(), p.cell_size().to_bits()),
                    (f.stored(), f.rejected(), f.cell_size().to_bits())
                );
            }
            (Err(a), Err(b)) => assert_eq!(a, b),
            _ => panic!(
                "build {:?} vs build_with_scratch {:?}",
                plain.is_ok(),
                fast.is_ok()
            ),
        }
        plain
    }
}

fn u(rng: &mut impl RngCore) -> f32 {
    (rng.next_u32() >> 8) as f32 / 16_777_216.0
}

fn photon(p: [f32; 3], kind: PhotonKind, normal: [f32; 3]) -> Photon {
    Photon::new(
        p,
        normal,
        [0.0, 0.0, -1.0],
        [1.0; 3],
        [p[0], p[1], p[2] + 1.0],
        kind,
    )
}

fn brute(photons: &[Photon], q: [f32; 3], r: f32, f: &QueryFilter) -> Vec<u32> {
    let r2 = r * r;
    let mut out: Vec<u32> = photons
        .iter()
        .enumerate()
        .filter(|(_, p)| p.has_finite_position() && f.accepts(p))
        .filter(|(_, p)| {
            let dx = p.position[0] - q[0];
            let dy = p.position[1] - q[1];
            let dz = p.position[2] - q[2];
            dx * dx + dy * dy + dz * dz <= r2
        })
        .map(|(i, _)| i as u32)
        .collect();
    out.sort_unstable();
    out
}

/// Checks SIMD query, scalar query and brute force agree as multisets (duplicates kept, so a
/// double visit fails).
fn check(grid: &HashGrid<'_>, photons: &[Photon], q: [f32; 3], r: f32, f: &QueryFilter) -> usize {
    let mut simd = Vec::new();
    grid.query(q, r, f, |i, _| simd.push(i));
    let mut scalar = Vec::new();
    grid.query_scalar(q, r, f, |i, _| scalar.push(i));
    assert_eq!(
        simd, scalar,
        "packet and scalar query differ at {q:?} r={r}"
    );
    simd.sort_unstable();
    let want = brute(photons, q, r, f);
    assert_eq!(
        simd, want,
        "grid query differs from brute force at {q:?} r={r}"
    );
    simd.len()
}

fn uniform(n: usize, seed: u64) -> Vec<Photon> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            let kind = PhotonKind::from_u8((i % 3) as u8);
            photon(
                [u(&mut rng), u(&mut rng), u(&mut rng)],
                kind,
                [0.0, 0.0, 1.0],
            )
        })
        .collect()
}

fn run_set(photons: &[Photon], radii: &[f32], queries: &[[f32; 3]]) -> usize {
    let mut total = 0;
    for &r in radii {
        let req = HashGrid::requirements(photons.len());
        let mut b = Bufs::new(req.blocks, req.table_len, 0.0);
        let grid = b.grid(photons, r).unwrap();
        for &q in queries {
            total += check(&grid, photons, q, r, &QueryFilter::ALL);
            // A query radius other than the build radius stays exact.
            check(&grid, photons, q, r * 0.5, &QueryFilter::ALL);
            check(&grid, photons, q, r * 3.0 + 0.01, &QueryFilter::ALL);
        }
    }
    total
}

fn random_queries(n: usize, seed: u64, lo: f32, hi: f32) -> Vec<[f32; 3]> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    (0..n)
        .map(|_| [0; 3].map(|_| lo + (hi - lo) * u(&mut rng)))
        .collect()
}

#[test]
fn uniform_photons_match_brute_force() {
    let photons = uniform(4000, 1);
    let found = run_set(
        &photons,
        &[0.01, 0.05, 0.2],
        &random_queries(300, 2, -0.1, 1.1),
    );
    assert!(
        found > 10_000,
        "too few photons found ({found}) for the test to mean anything"
    );
}

#[test]
fn clustered_planar_and_single_point_sets() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    // Everything inside one cell.
    let cluster: Vec<Photon> = (0..2000)
        .map(|_| {
            photon(
                [0.5 + 1e-3 * u(&mut rng), 0.5 + 1e-3 * u(&mut rng), 0.5],
                PhotonKind::Diffuse,
                [0.0, 0.0, 1.0],
            )
        })
        .collect();
    run_set(&cluster, &[0.01, 0.1], &random_queries(100, 4, 0.49, 0.51));
    // A plane.
    let plane: Vec<Photon> = (0..3000)
        .map(|_| {
            photon(
                [u(&mut rng), u(&mut rng), 0.25],
                PhotonKind::Diffuse,
                [0.0, 0.0, 1.0],
            )
        })
        .collect();
    let mut qs = random_queries(100, 5, 0.0, 1.0);
    for q in &mut qs {
        q[2] = 0.25;
    }
    run_set(&plane, &[0.02, 0.1], &qs);
    // All at one point; queries at that point and around it.
    let point: Vec<Photon> = (0..500)
        .map(|_| photon([0.3, 0.3, 0.3], PhotonKind::Caustic, [0.0, 0.0, 1.0]))
        .collect();
    let found = run_set(
        &point,
        &[0.0, 0.05],
        &[[0.3, 0.3, 0.3], [0.3, 0.3, 0.35], [0.36, 0.3, 0.3]],
    );
    assert!(
        found >= 500 * 3,
        "the single-point set must be found ({found})"
    );
}

#[test]
fn queries_on_cell_faces_edges_and_corners() {
    let photons = uniform(3000, 6);
    let r = 0.05;
    let req = HashGrid::requirements(photons.len());
    let mut b = Bufs::new(req.blocks, req.table_len, 0.0);
    let grid = b.grid(&photons, r).unwrap();
    let c = grid.cell_size();
    let mut n = 0;
    for i in 0..=8 {
        for j in 0..=8 {
            let (a, bb) = (i as f32 * c, j as f32 * c);
            // Corner, edge midpoint and face centre of the cell lattice.
            for q in [
                [a, bb, 2.0 * c],
                [a + 0.5 * c, bb, 3.0 * c],
                [a + 0.5 * c, bb + 0.5 * c, 4.0 * c],
            ] {
                n += check(&grid, &photons, q, r, &QueryFilter::ALL);
            }
        }
    }
    assert!(n > 0);
}

#[test]
fn forced_bucket_collisions_are_visited_once() {
    let photons = uniform(1500, 7);
    for table in [1usize, 2, 4, 16] {
        let mut b = Bufs::new(photons.len().div_ceil(4), table, 0.0);
        let grid = b.grid(&photons, 0.1).unwrap();
        for q in random_queries(60, 8, 0.0, 1.0) {
            check(&grid, &photons, q, 0.1, &QueryFilter::ALL);
        }
    }
}

#[test]
fn non_finite_photons_are_excluded_and_counted() {
    let mut photons = uniform(1000, 9);
    for (i, bad) in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY]
        .into_iter()
        .enumerate()
    {
        photons[i * 10].position[i] = bad;
    }
    let req = HashGrid::requirements(photons.len());
    let mut b = Bufs::new(req.blocks, req.table_len, 0.0);
    let grid = b.grid(&photons, 0.1).unwrap();
    assert_eq!(grid.rejected(), 3);
    assert_eq!(grid.stored(), 997);
    for q in random_queries(50, 10, 0.0, 1.0) {
        check(&grid, &photons, q, 0.1, &QueryFilter::ALL);
    }
    // NaN queries and radii visit nothing; ∞ query points find nothing.
    let mut n = 0;
    grid.query([f32::NAN, 0.5, 0.5], 0.1, &QueryFilter::ALL, |_, _| n += 1);
    grid.query([0.5, 0.5, 0.5], f32::NAN, &QueryFilter::ALL, |_, _| n += 1);
    grid.query([f32::INFINITY, 0.5, 0.5], 0.1, &QueryFilter::ALL, |_, _| {
        n += 1
    });
    assert_eq!(n, 0);
}

#[test]
fn degenerate_radii_and_sizes() {
    // Zero photons and one photon.
    let none: Vec<Photon> = Vec::new();
    let mut b = Bufs::new(0, 1, 0.0);
    let grid = b.grid(&none, 0.1).unwrap();
    assert_eq!(check(&grid, &none, [0.0; 3], 0.1, &QueryFilter::ALL), 0);
    let one = vec![photon([0.2, 0.2, 0.2], PhotonKind::Direct, [0.0, 0.0, 1.0])];
    let mut b = Bufs::new(1, 1, 0.0);
    let grid = b.grid(&one, 0.1).unwrap();
    assert_eq!(
        check(&grid, &one, [0.25, 0.2, 0.2], 0.1, &QueryFilter::ALL),
        1
    );
    assert_eq!(
        check(&grid, &one, [0.35, 0.2, 0.2], 0.1, &QueryFilter::ALL),
        0
    );
    // Radius 0 finds exactly coincident photons; a radius larger than the scene finds all.
    let photons = uniform(800, 11);
    let req = HashGrid::requirements(photons.len());
    let mut b = Bufs::new(req.blocks, req.table_len, 0.0);
    let grid = b.grid(&photons, 0.0).unwrap();
    assert_eq!(
        check(&grid, &photons, photons[5].position, 0.0, &QueryFilter::ALL),
        1
    );
    let mut b = Bufs::new(req.blocks, req.table_len, 0.0);
    let grid = b.grid(&photons, 100.0).unwrap();
    assert_eq!(
        check(&grid, &photons, [0.5; 3], 100.0, &QueryFilter::ALL),
        800
    );
    // Huge coordinates stay exact (saturated cells, distance test decides).
    let far: Vec<Photon> = [1e30f32, -1e30, 3e9, -3e9]
        .iter()
        .map(|&c| photon([c, 0.0, 0.0], PhotonKind::Diffuse, [0.0, 0.0, 1.0]))
        .collect();
    let mut b = Bufs::new(far.len().div_ceil(4), 4, 0.0);
    let grid = b.grid(&far, 1.0).unwrap();
    for q in [[1e30, 0.0, 0.0], [3e9, 0.5, 0.0], [0.0; 3]] {
        check(&grid, &far, q, 1.0, &QueryFilter::ALL);
    }
}

#[test]
fn bad_buffers_and_radii_are_errors() {
    let photons = uniform(10, 12);
    let mut b = Bufs::new(3, 3, 0.0);
    assert_eq!(b.grid(&photons, 0.1).err(), Some(GridError::TableLength(3)));
    let mut b = Bufs::new(3, 0, 0.0);
    assert_eq!(b.grid(&photons, 0.1).err(), Some(GridError::TableLength(0)));
    // Ten photons need three four-slot blocks.
    let mut b = Bufs::new(2, 16, 0.0);
    assert_eq!(
        b.grid(&photons, 0.1).err(),
        Some(GridError::Capacity(CapacityError {
            needed: 3,
            available: 2
        }))
    );
    let mut b = Bufs::new(3, 16, 0.0);
    assert_eq!(b.grid(&photons, -1.0).err(), Some(GridError::Radius));
    let mut b = Bufs::new(3, 16, 0.0);
    assert_eq!(b.grid(&photons, f32::NAN).err(), Some(GridError::Radius));
}

#[test]
fn collect_form_never_truncates_silently() {
    let photons: Vec<Photon> = (0..20)
        .map(|i| {
            photon(
                [0.5 + i as f32 * 1e-4, 0.5, 0.5],
                PhotonKind::Diffuse,
                [0.0, 0.0, 1.0],
            )
        })
        .collect();
    let mut b = Bufs::new(5, 32, 0.0);
    let grid = b.grid(&photons, 0.1).unwrap();
    let mut out = vec![0u32; 20];
    assert_eq!(
        grid.query_collect([0.5; 3], 0.1, &QueryFilter::ALL, &mut out),
        Ok(20)
    );
    let mut short = vec![0u32; 19];
    assert_eq!(
        grid.query_collect([0.5; 3], 0.1, &QueryFilter::ALL, &mut short),
        Err(CapacityError {
            needed: 20,
            available: 19
        })
    );
}

#[test]
fn kind_and_normal_filters_match_brute_force() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(13);
    let photons: Vec<Photon> = (0..3000)
        .map(|i| {
            let n = if i % 2 == 0 {
                [0.0, 0.0, 1.0]
            } else {
                [0.0, 0.0, -1.0]
            };
            photon(
                [u(&mut rng), u(&mut rng), u(&mut rng)],
                PhotonKind::from_u8((i % 3) as u8),
                n,
            )
        })
        .collect();
    let req = HashGrid::requirements(photons.len());
    let mut b = Bufs::new(req.blocks, req.table_len, 0.0);
    let grid = b.grid(&photons, 0.1).unwrap();
    let filters = [
        QueryFilter {
            kinds: KindMask::only(PhotonKind::Diffuse),
            normal: None,
        },
        QueryFilter {
            kinds: KindMask(0b011),
            normal: None,
        },
        QueryFilter {
            kinds: KindMask::ALL,
            normal: Some(([0.0, 0.0, 1.0], 0.0)),
        },
        QueryFilter {
            kinds: KindMask::only(PhotonKind::Caustic),
            normal: Some(([0.0, 0.0, -1.0], 0.5)),
        },
    ];
    for q in random_queries(80, 14, 0.0, 1.0) {
        for f in &filters {
            check(&grid, &photons, q, 0.1, f);
        }
    }
}

#[test]
fn build_is_deterministic_and_ignores_dirty_buffers() {
    let photons = uniform(2000, 15);
    let req = HashGrid::requirements(photons.len());
    let mut clean = Bufs::new(req.blocks, req.table_len, 0.0);
    let mut dirty = Bufs::new(req.blocks, req.table_len, f32::NAN);
    clean.grid(&photons, 0.05).unwrap();
    dirty.grid(&photons, 0.05).unwrap();
    assert_eq!(clean.cells, dirty.cells);
    let bits =
        |b: &Bufs| -> Vec<[u32; 16]> { b.blocks.iter().map(|s| bytemuck::cast(*s)).collect() };
    assert_eq!(bits(&clean), bits(&dirty));
    // Stable: within a bucket, photon indices ascend.
    let mut start = 0usize;
    for &end in &clean.cells {
        let index = |k: usize| clean.blocks[k / 4].photon_index(k);
        assert!(
            (start + 1..end as usize).all(|k| index(k - 1) < index(k)),
            "bucket not in photon order"
        );
        start = end as usize;
    }
}
