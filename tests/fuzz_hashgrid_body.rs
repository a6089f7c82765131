//! Body of the `hashgrid` fuzz target, shared with the corpus replay test: arbitrary photon
//! positions (NaN, ∞, denormals, duplicates, huge values), radii, table sizes and query
//! points. Properties: no panic; build errors exactly when documented; rejected count equals
//! the non-finite photons; every query equals a brute-force scan as a multiset (each photon
//! within r exactly once) in both the packet and the scalar form; `query_collect` reports
//! the full count on overflow.

use bdpm_core::photon::{
    GridBlock, GridBuffers, GridError, HashGrid, Photon, PhotonKind, QueryFilter,
};

struct Bytes<'a> {
    data: &'a [u8],
    pos: usize,
}

impl Bytes<'_> {
    fn u8(&mut self) -> u8 {
        let b = self.data.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        b
    }
    fn value(&mut self) -> f32 {
        match self.u8() {
            240 => f32::NAN,
            241 => f32::INFINITY,
            242 => f32::NEG_INFINITY,
            243 => -0.0,
            244 => 1e30,
            245 => -1e30,
            246 => 1e-40,
            247 => 3.0e9,
            248 => f32::MAX,
            249 => f32::MIN_POSITIVE,
            b => (b as i8) as f32 / 32.0,
        }
    }
}

fn brute(photons: &[Photon], q: [f32; 3], r: f32) -> Vec<u32> {
    if r.is_nan() || r < 0.0 || q.iter().any(|c| c.is_nan()) {
        return Vec::new();
    }
    let r2 = r * r;
    let mut v: Vec<u32> = photons
        .iter()
        .enumerate()
        .filter(|(_, p)| {
            p.has_finite_position() && {
                let d = [0, 1, 2].map(|a| p.position[a] - q[a]);
                d[0] * d[0] + d[1] * d[1] + d[2] * d[2] <= r2
            }
        })
        .map(|(i, _)| i as u32)
        .collect();
    v.sort_unstable();
    v
}

/// Runs every property on `data`; panics (a fuzz finding) when one fails.
pub fn check(data: &[u8]) {
    let mut b = Bytes { data, pos: 0 };
    let n = (b.u8() % 64) as usize;
    let table = 1usize << (b.u8() % 7);
    let radius = b.value().abs() * if b.u8().is_multiple_of(2) { 1.0 } else { 0.01 };
    let mut photons = Vec::with_capacity(n);
    for i in 0..n {
        let p = if i > 0 && b.u8().is_multiple_of(4) {
            photons[(b.u8() as usize) % i]
        } else {
            let pos = [b.value(), b.value(), b.value()];
            Photon::new(
                pos,
                [0.0, 0.0, 1.0],
                [0.0, 0.0, -1.0],
                [1.0; 3],
                pos,
                PhotonKind::from_u8(b.u8() % 3),
            )
        };
        photons.push(p);
    }
    let mut cells = vec![7u32; table];
    let mut garbage = [f32::NAN.to_bits(); 16];
    garbage[12..].copy_from_slice(&[9, 0, u32::MAX, 1 << 30]);
    let mut blocks = vec![bytemuck::cast::<_, GridBlock>(garbage); n.div_ceil(4)];
    let grid = HashGrid::build(
        &photons,
        radius,
        GridBuffers {
            cell_end: &mut cells,
            blocks: &mut blocks,
        },
    );
    let grid = match grid {
        Ok(g) => g,
        Err(e) => {
            assert!(
                radius.is_nan() || radius < 0.0,
                "unexpected build error {e:?}"
            );
            assert_eq!(e, GridError::Radius);
            return;
        }
    };
    // The one-read build gives the same grid bit for bit (dirty scratch and buffers).
    let (mut cells2, mut blocks2) = (
        vec![7u32; table],
        vec![bytemuck::cast::<_, GridBlock>(garbage); n.div_ceil(4)],
    );
    let mut scratch = vec![bytemuck::cast::<_, GridBlock>(garbage); n.div_ceil(4)];
    let fast = HashGrid::build_with_scratch(
        &photons,
        radius,
        GridBuffers {
            cell_end: &mut cells2,
            blocks: &mut blocks2,
        },
        &mut scratch,
    )
    .expect("the scratch build accepts what the plain build accepts");
    let bits = |g: &HashGrid<'_>| -> Vec<[u32; 16]> {
        g.blocks().iter().map(|b| bytemuck::cast(*b)).collect()
    };
    assert_eq!(
        bits(&grid),
        bits(&fast),
        "build_with_scratch differs from build"
    );
    let finite = photons.iter().filter(|p| p.has_finite_position()).count();
    assert_eq!(grid.stored(), finite);
    assert_eq!(grid.rejected(), n - finite);
    let queries = 1 + (b.u8() % 8) as usize;
    for _ in 0..queries {
        let q = if n > 0 && b.u8().is_multiple_of(2) {
            photons[(b.u8() as usize) % n].position
        } else {
            [b.value(), b.value(), b.value()]
        };
        let r = match b.u8() % 4 {
            0 => radius,
            1 => radius * 0.5,
            2 => radius * 3.0,
            _ => b.value().abs(),
        };
        let mut simd = Vec::new();
        grid.query(q, r, &QueryFilter::ALL, |i, _| simd.push(i));
        let mut scalar = Vec::new();
        grid.query_scalar(q, r, &QueryFilter::ALL, |i, _| scalar.push(i));
        assert_eq!(simd, scalar, "packet and scalar query differ");
        simd.sort_unstable();
        if simd != brute(&photons, q, r) && std::env::var("BDPM_FUZZ_DEBUG").is_ok() {
            eprintln!(
                "cell {} radius {radius} photons {:?}",
                grid.cell_size(),
                photons.iter().map(|p| p.position).collect::<Vec<_>>()
            );
        }
        assert_eq!(
            simd,
            brute(&photons, q, r),
            "query differs from brute force at {q:?} r={r}"
        );
        let cap = (b.u8() % 8) as usize;
        let mut out = vec![0u32; cap];
        match grid.query_collect(q, r, &QueryFilter::ALL, &mut out) {
            Ok(k) => assert_eq!(k, simd.len()),
            Err(e) => {
                assert_eq!(e.needed, simd.len());
                assert_eq!(e.available, cap);
            }
        }
    }
}
