//! Meshes made from nothing but parameters: the subdivided icosahedron (spheres of every
//! scene and the traversal benchmarks) and the random small-triangle soup. It knows nothing
//! of scenes or files: the canonical scenes' geometry is in [`crate::scene::builtin`], OBJ
//! and MTL loading in [`crate::scene::obj`].

use bdpm_core::geometry::{Aabb, Triangle};
use bdpm_core::vector::normalize_or;
use rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// `v/|v|` (the core's [`normalize_or`]; `+z` for a zero vector).
fn normalize(v: [f32; 3]) -> [f32; 3] {
    normalize_or(v, [0.0, 0.0, 1.0])
}

fn mid(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    // a + b is commutative bit for bit, so both triangles sharing an edge get the same
    // midpoint: the tessellation stays watertight without a vertex table.
    normalize([
        (a[0] + b[0]) * 0.5,
        (a[1] + b[1]) * 0.5,
        (a[2] + b[2]) * 0.5,
    ])
}

/// An icosahedron subdivided `levels` times onto the unit sphere (20·4^levels triangles,
/// outward winding), scaled by `radius` and moved to `center`. Levels 8 gives 1,310,720.
pub fn icosphere(levels: u32, radius: f32, center: [f32; 3]) -> Vec<Triangle> {
    let t = (1.0 + 5.0f32.sqrt()) / 2.0;
    let v: Vec<[f32; 3]> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|&p| normalize(p))
    .collect();
    let faces: [[usize; 3]; 20] = [
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let mut tris: Vec<[[f32; 3]; 3]> = faces.iter().map(|f| [v[f[0]], v[f[1]], v[f[2]]]).collect();
    for _ in 0..levels {
        let mut next = Vec::with_capacity(tris.len() * 4);
        for [a, b, c] in tris {
            let ab = mid(a, b);
            let bc = mid(b, c);
            let ca = mid(c, a);
            next.push([a, ab, ca]);
            next.push([b, bc, ab]);
            next.push([c, ca, bc]);
            next.push([ab, bc, ca]);
        }
        tris = next;
    }
    let place = |p: [f32; 3]| {
        [
            p[0] * radius + center[0],
            p[1] * radius + center[1],
            p[2] * radius + center[2],
        ]
    };
    tris.into_iter()
        .map(|[a, b, c]| Triangle {
            v0: place(a),
            v1: place(b),
            v2: place(c),
        })
        .collect()
}

/// A uniform random number in `[0, 1)` from 24 random bits.
pub fn unit_f32(rng: &mut impl RngCore) -> f32 {
    (rng.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// `count` random small triangles: centres uniform in the unit cube `[0, 1]³`, each vertex
/// within ±`half_size` of its centre per axis (the benchmark uses 10⁶ and 0.01).
pub fn random_soup(count: usize, half_size: f32, seed: u64) -> Vec<Triangle> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut r = || unit_f32(&mut rng);
    (0..count)
        .map(|_| {
            let c = [r(), r(), r()];
            let mut vert = || {
                [
                    c[0] + (r() * 2.0 - 1.0) * half_size,
                    c[1] + (r() * 2.0 - 1.0) * half_size,
                    c[2] + (r() * 2.0 - 1.0) * half_size,
                ]
            };
            Triangle {
                v0: vert(),
                v1: vert(),
                v2: vert(),
            }
        })
        .collect()
}

/// Bounds of a triangle list.
pub fn bounds(tris: &[Triangle]) -> Aabb {
    tris.iter().fold(Aabb::EMPTY, |b, t| {
        let tb = t.bounds();
        b.grow(tb.min).grow(tb.max)
    })
}
