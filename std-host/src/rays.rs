//! Ray sets for benchmarks and tests: coherent primary rays of a pinhole camera, grouped in
//! 4×2-pixel tiles so that 8 consecutive rays form one packet, and incoherent rays (origins
//! uniform in a box, directions uniform on the sphere).

use bdpm_core::geometry::{Aabb, Ray, RayPacket8};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::mesh::unit_f32;

/// A pinhole camera with a horizontal field of view.
#[derive(Clone, Copy, Debug)]
pub struct Pinhole {
    /// Eye position.
    pub position: [f32; 3],
    /// Unit forward vector.
    pub forward: [f32; 3],
    /// Unit right vector (image +x).
    pub right: [f32; 3],
    /// Unit up vector (image −y).
    pub up: [f32; 3],
    /// Horizontal field of view in degrees.
    pub hfov_deg: f32,
}

use bdpm_core::vector::{cross, sub};

/// `v/|v|` (`+z` for a zero vector).
fn norm(v: [f32; 3]) -> [f32; 3] {
    bdpm_core::vector::normalize_or(v, [0.0, 0.0, 1.0])
}

impl Pinhole {
    /// A camera at `eye` looking at `target`, with `up` as the approximate up direction.
    pub fn look_at(eye: [f32; 3], target: [f32; 3], up: [f32; 3], hfov_deg: f32) -> Self {
        let forward = norm(sub(target, eye));
        let right = norm(cross(forward, up));
        let up = cross(right, forward);
        Self {
            position: eye,
            forward,
            right,
            up,
            hfov_deg,
        }
    }

    /// The ray through image position `(px, py)` in pixels (0..w, 0..h, y down).
    pub fn ray(&self, px: f32, py: f32, w: u32, h: u32) -> Ray {
        let tan = (self.hfov_deg.to_radians() * 0.5).tan();
        let sx = (px / w as f32 * 2.0 - 1.0) * tan;
        let sy = (1.0 - py / h as f32 * 2.0) * tan * h as f32 / w as f32;
        let d = [
            self.forward[0] + self.right[0] * sx + self.up[0] * sy,
            self.forward[1] + self.right[1] * sx + self.up[1] * sy,
            self.forward[2] + self.right[2] * sx + self.up[2] * sy,
        ];
        Ray::new(self.position, norm(d))
    }

    /// Pixel-centre rays of a `w`×`h` image in tile order: each run of 8 rays is a 4×2 tile
    /// (`w` divisible by 4 and `h` by 2 keeps every tile full; edge tiles are clamped).
    pub fn primary_rays(&self, w: u32, h: u32) -> Vec<Ray> {
        let mut out = Vec::with_capacity((w * h) as usize);
        for ty in (0..h).step_by(2) {
            for tx in (0..w).step_by(4) {
                for dy in 0..2 {
                    for dx in 0..4 {
                        let x = (tx + dx).min(w - 1);
                        let y = (ty + dy).min(h - 1);
                        out.push(self.ray(x as f32 + 0.5, y as f32 + 0.5, w, h));
                    }
                }
            }
        }
        out
    }
}

/// `count` rays with origins uniform in `bounds` and directions uniform on the unit sphere.
pub fn incoherent_rays(bounds: Aabb, count: usize, seed: u64) -> Vec<Ray> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    (0..count)
        .map(|_| {
            let o = [0, 1, 2]
                .map(|a| bounds.min[a] + unit_f32(&mut rng) * (bounds.max[a] - bounds.min[a]));
            let z = 1.0 - 2.0 * unit_f32(&mut rng);
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = 2.0 * std::f32::consts::PI * unit_f32(&mut rng);
            Ray::new(o, [r * phi.cos(), r * phi.sin(), z])
        })
        .collect()
}

/// Groups rays 8 at a time into packets (the last one partially active).
pub fn packets(rays: &[Ray]) -> Vec<RayPacket8> {
    rays.chunks(8)
        .map(|c| {
            let mut p = RayPacket8::zeroed();
            for (i, r) in c.iter().enumerate() {
                p.set(i, r);
            }
            p
        })
        .collect()
}

/// The 16-ray packets of [`Pinhole::primary_rays`]`(w, h)` as pairs of its 8-ray packets:
/// 4×4-pixel tiles, each the 4×2 tile of an even tile row stacked on the one directly below it
/// (same column, next tile row), so lanes 0–7 and 8–15 are the two 4×2 tiles in row-major
/// order. Pairs come in row-major order of the 4×4 tiles, so their first packets ascend; with an
/// odd number of tile rows the last row's tiles have no partner (`u32::MAX`). Every 8-ray packet
/// is in exactly one pair: a 16-ray kernel traces the same ray set as the 8-ray ones.
pub fn pairs16_tiles(w: u32, h: u32) -> Vec<[u32; 2]> {
    let per_row = w.div_ceil(4);
    let rows = h.div_ceil(2);
    let mut out = Vec::with_capacity((per_row * rows.div_ceil(2)) as usize);
    for row in (0..rows).step_by(2) {
        for tx in 0..per_row {
            let below = if row + 1 < rows {
                (row + 1) * per_row + tx
            } else {
                u32::MAX
            };
            out.push([row * per_row + tx, below]);
        }
    }
    out
}

/// 16-ray packets of consecutive rays as pairs of 8-ray packets: `[2j, 2j + 1]` (the second
/// `u32::MAX` past the last of `n_packets`).
pub fn pairs16_consecutive(n_packets: usize) -> Vec<[u32; 2]> {
    (0..n_packets.div_ceil(2))
        .map(|j| {
            let b = 2 * j + 1;
            [
                2 * j as u32,
                if b < n_packets { b as u32 } else { u32::MAX },
            ]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every packet in exactly one pair, first packets ascending.
    fn check_partition(pairs: &[[u32; 2]], n_packets: usize) {
        let mut seen = vec![0u32; n_packets];
        for p in pairs {
            for &k in p.iter().filter(|&&k| k != u32::MAX) {
                seen[k as usize] += 1;
            }
        }
        assert!(seen.iter().all(|&c| c == 1), "{seen:?}");
        assert!(pairs.windows(2).all(|w| w[0][0] < w[1][0]));
    }

    #[test]
    fn tile_pairs_are_4x4_blocks_covering_each_packet_once() {
        for (w, h) in [(16, 8), (8, 6), (6, 5), (4, 2), (12, 10)] {
            let cam = Pinhole::look_at([0.0; 3], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0], 45.0);
            let rays = cam.primary_rays(w, h);
            let n_packets = rays.len().div_ceil(8);
            let pairs = pairs16_tiles(w, h);
            check_partition(&pairs, n_packets);
            // Pixel of each ray, from the tile order of `primary_rays`.
            let mut pixel = Vec::new();
            for ty in (0..h).step_by(2) {
                for tx in (0..w).step_by(4) {
                    for dy in 0..2 {
                        for dx in 0..4 {
                            pixel.push((tx + dx, ty + dy));
                        }
                    }
                }
            }
            for p in &pairs {
                let (x0, y0) = pixel[p[0] as usize * 8];
                assert_eq!((x0 % 4, y0 % 4), (0, 0), "{w}x{h} {p:?}");
                if p[1] != u32::MAX {
                    assert_eq!(pixel[p[1] as usize * 8], (x0, y0 + 2), "{w}x{h} {p:?}");
                } else {
                    assert!(y0 + 2 >= h, "{w}x{h} {p:?}");
                }
            }
        }
    }

    #[test]
    fn consecutive_pairs_cover_each_packet_once() {
        for n in [0, 1, 2, 7, 8] {
            let pairs = pairs16_consecutive(n);
            check_partition(&pairs, n);
            assert_eq!(pairs.len(), n.div_ceil(2));
        }
    }
}
