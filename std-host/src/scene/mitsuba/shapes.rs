//! Mitsuba's built-in shapes as triangle meshes in their object space, with Mitsuba's
//! vertex order and winding (`src/shapes/rectangle.cpp`, `cube.cpp`, `disk.cpp`):
//!
//! * `rectangle`: the square `[-1, 1]²` at `z = 0`, normal `+z`, two triangles (exact);
//! * `cube`: `[-1, 1]³`, 24 vertices (four per face, each face flat) and 12 outward
//!   triangles (exact);
//! * `disk`: the unit disk at `z = 0`, normal `+z`, a fan of [`DISK_SEGMENTS`] triangles
//!   inscribed in the circle (Mitsuba intersects the exact disk). The rim lies within
//!   `1 − cos(π/N)` = 7.5·10⁻⁵ radii of the circle and the area is `N/(2π)·sin(2π/N)` =
//!   0.99990 of the disk's, so an emitting disk emits 1.0·10⁻⁴ less power.
//!
//! The sphere is not here: it becomes the scene format's icosphere (`[[spheres]]`).

/// Triangles of the tessellated disk.
pub const DISK_SEGMENTS: u32 = 256;

/// Object-space positions and triangles of a shape.
pub struct LocalMesh {
    /// Positions.
    pub positions: Vec<[f64; 3]>,
    /// Triangles (counter-clockwise seen from the outside).
    pub faces: Vec<[u32; 3]>,
}

/// Mitsuba's rectangle: vertices (−1,−1), (1,−1), (−1,1), (1,1) and faces (1,2,0), (1,3,2).
pub fn rectangle() -> LocalMesh {
    LocalMesh {
        positions: vec![
            [-1.0, -1.0, 0.0],
            [1.0, -1.0, 0.0],
            [-1.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
        ],
        faces: vec![[1, 2, 0], [1, 3, 2]],
    }
}

/// Mitsuba's cube: corner `c` at (±1, ±1, ±1) with bit `k` of `c` the sign of axis `k`;
/// face `s` has vertices `4s..4s+3` and triangles `(4s, 4s+1, 4s+2)`, `(4s+3, 4s, 4s+2)`.
pub fn cube() -> LocalMesh {
    const POSITION_INDEX: [u32; 24] = [
        1, 5, 4, 0, 3, 2, 6, 7, 1, 3, 7, 5, 5, 7, 6, 4, 4, 6, 2, 0, 3, 1, 0, 2,
    ];
    let corner = |c: u32| {
        [
            if c & 1 != 0 { 1.0 } else { -1.0 },
            if c & 2 != 0 { 1.0 } else { -1.0 },
            if c & 4 != 0 { 1.0 } else { -1.0 },
        ]
    };
    let positions = POSITION_INDEX.iter().map(|&c| corner(c)).collect();
    let mut faces = Vec::with_capacity(12);
    for s in 0..6u32 {
        let v = 4 * s;
        faces.push([v, v + 1, v + 2]);
        faces.push([v + 3, v, v + 2]);
    }
    LocalMesh { positions, faces }
}

/// The unit disk as a fan around its centre (vertex 0), rim vertices at angles
/// `2πk/N`, counter-clockwise seen from `+z`.
pub fn disk() -> LocalMesh {
    let n = DISK_SEGMENTS;
    let mut positions = Vec::with_capacity(n as usize + 1);
    positions.push([0.0, 0.0, 0.0]);
    for k in 0..n {
        let (s, c) = (std::f64::consts::TAU * f64::from(k) / f64::from(n)).sin_cos();
        positions.push([c, s, 0.0]);
    }
    let faces = (0..n).map(|k| [0, 1 + k, 1 + (k + 1) % n]).collect();
    LocalMesh { positions, faces }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn normal(m: &LocalMesh, f: [u32; 3]) -> [f64; 3] {
        let p = f.map(|i| m.positions[i as usize]);
        let e1 = [0, 1, 2].map(|a| p[1][a] - p[0][a]);
        let e2 = [0, 1, 2].map(|a| p[2][a] - p[0][a]);
        super::super::values::cross3(e1, e2)
    }

    #[test]
    fn windings_face_outwards() {
        for f in rectangle().faces {
            assert!(normal(&rectangle(), f)[2] > 0.0);
        }
        let c = cube();
        for f in &c.faces {
            let n = normal(&c, *f);
            let centre: Vec<f64> = (0..3)
                .map(|a| f.iter().map(|&i| c.positions[i as usize][a]).sum::<f64>() / 3.0)
                .collect();
            let d: f64 = (0..3).map(|a| n[a] * centre[a]).sum();
            assert!(d > 0.0, "cube face {f:?} faces inwards");
        }
        let d = disk();
        for f in &d.faces {
            assert!(normal(&d, *f)[2] > 0.0);
        }
    }
}
