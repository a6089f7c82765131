//! The pinhole camera: primary rays (single, jittered, and 4×2 packets for
//! [`crate::bvh::BvhView::intersect8`]) and the inverse projection for light tracing.
//!
//! ## Conventions (`docs/scenes.md`)
//!
//! * A camera is given by position, forward, up and the **horizontal** field of view. The
//!   basis is `f = forward/|forward|`, `right = cross(f, up)/|…|`, and the true up
//!   `u = cross(right, f)` (so `up` need only be non-parallel to `forward`).
//! * Pixels are square. Continuous pixel coordinates `(px, py)` run over `[0, W] × [0, H]`,
//!   `x` to the right and **`y` down**; pixel `(x, y)` covers `[x, x+1) × [y, y+1)` and the
//!   image centre is `(W/2, H/2)`. With `s = 2·tan(hfov/2)/W` (the pixel pitch on the image
//!   plane at distance 1), the ray through `(px, py)` has direction
//!   `normalize(f + (px − W/2)·s·right + (H/2 − py)·s·u)`, so the left and right image edges
//!   are exactly `hfov` apart and the vertical field of view follows from the aspect ratio.
//! * Box pixel filter: [`Camera::jittered_ray`] is uniform within the pixel.
//! * Ray directions are unit vectors; rays start at the camera position with
//!   `(tmin, tmax) = (0, ∞)`.
//!
//! The packet builder computes every lane with the scalar [`Camera::jittered_ray`], so lanes
//! equal single rays bit for bit.

use crate::geometry::{Ray, RayPacket8};
use crate::vector::{cross, dot, finite3, length, normalize_div as normalize};

/// A pinhole camera (see the module documentation for the conventions).
///
/// # Examples
/// ```
/// use bdpm_core::camera::Camera;
/// // The classic Cornell box camera: looks along +z, up +y, so right = −x.
/// let cam = Camera::new([278.0, 273.0, -800.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0], 39.3077, 512, 512)
///     .unwrap();
/// let r = cam.ray(256.0, 256.0);
/// assert_eq!(r.dir, [0.0, 0.0, 1.0]);
/// assert_eq!(cam.right(), [-1.0, 0.0, 0.0]);
/// let (px, py) = cam.project(r.at(1000.0)).unwrap();
/// assert!((px - 256.0).abs() < 1e-3 && (py - 256.0).abs() < 1e-3);
/// assert!(Camera::new([0.0; 3], [0.0; 3], [0.0, 1.0, 0.0], 45.0, 8, 8).is_none());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    position: [f32; 3],
    forward: [f32; 3],
    right: [f32; 3],
    up: [f32; 3],
    width: u32,
    height: u32,
    hfov_deg: f32,
    /// Pixel pitch at distance 1: `2·tan(hfov/2)/W`.
    pitch: f32,
}

impl Camera {
    /// A camera at `position` looking along `forward`, with `up` giving the image's up side,
    /// horizontal field of view `hfov_deg` (degrees) and `width × height` pixels.
    ///
    /// `None` for non-finite input, a zero `forward`, `up` (nearly) parallel to `forward`
    /// (`|cross(f̂, ûp)| < 10⁻⁶`), `hfov_deg` outside the open interval `(0, 180)`, or a zero
    /// dimension.
    pub fn new(
        position: [f32; 3],
        forward: [f32; 3],
        up: [f32; 3],
        hfov_deg: f32,
        width: u32,
        height: u32,
    ) -> Option<Camera> {
        if !(finite3(position) && hfov_deg > 0.0 && hfov_deg < 180.0) || width == 0 || height == 0 {
            return None;
        }
        let f = normalize(forward)?;
        let up_n = normalize(up)?;
        let c = cross(f, up_n);
        if length(c).partial_cmp(&1.0e-6) != Some(core::cmp::Ordering::Greater) {
            return None;
        }
        let right = normalize(c)?;
        let true_up = normalize(cross(right, f))?;
        let half = 0.5 * hfov_deg.to_radians();
        let pitch = 2.0 * libm::tanf(half) / width as f32;
        if !(pitch > 0.0 && pitch.is_finite()) {
            return None;
        }
        Some(Camera {
            position,
            forward: f,
            right,
            up: true_up,
            width,
            height,
            hfov_deg,
            pitch,
        })
    }

    /// The camera position (the origin of every ray).
    #[inline]
    pub fn position(&self) -> [f32; 3] {
        self.position
    }

    /// Unit viewing direction.
    #[inline]
    pub fn forward(&self) -> [f32; 3] {
        self.forward
    }

    /// Unit right vector, `cross(forward, up)` normalised (image `x` grows along it).
    #[inline]
    pub fn right(&self) -> [f32; 3] {
        self.right
    }

    /// Unit true up vector, `cross(right, forward)` (image `y` grows against it).
    #[inline]
    pub fn up(&self) -> [f32; 3] {
        self.up
    }

    /// Image width in pixels.
    #[inline]
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Image height in pixels.
    #[inline]
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Horizontal field of view in degrees.
    #[inline]
    pub fn hfov_deg(&self) -> f32 {
        self.hfov_deg
    }

    /// The ray through the continuous pixel position `(px, py)` (see the module
    /// documentation). Positions outside the image give rays outside the field of view;
    /// non-finite ones give an invalid ray (it never hits, see [`Ray::is_valid`]).
    #[inline]
    pub fn ray(&self, px: f32, py: f32) -> Ray {
        let x = (px - 0.5 * self.width as f32) * self.pitch;
        let y = (0.5 * self.height as f32 - py) * self.pitch;
        let d = [
            self.forward[0] + x * self.right[0] + y * self.up[0],
            self.forward[1] + x * self.right[1] + y * self.up[1],
            self.forward[2] + x * self.right[2] + y * self.up[2],
        ];
        let len = crate::simd::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        let inv = 1.0 / len;
        Ray::new(self.position, [d[0] * inv, d[1] * inv, d[2] * inv])
    }

    /// The solid-angle pdf of a primary ray in unit direction `dir` when the pixel and the
    /// offset within it are uniform over the image: `1/(A cos³θ)`, `A` the image's area at
    /// unit distance and θ the angle to the view direction; 0 behind the camera.
    ///
    /// # Examples
    /// ```
    /// use bdpm_core::camera::Camera;
    /// let c = Camera::new([0.0; 3], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0], 90.0, 4, 4).unwrap();
    /// // 90° wide and square: the image spans 2 × 2 at unit distance.
    /// assert!((c.direction_pdf([0.0, 0.0, 1.0]) - 0.25).abs() < 1e-5);
    /// assert_eq!(c.direction_pdf([0.0, 0.0, -1.0]), 0.0);
    /// ```
    pub fn direction_pdf(&self, dir: [f32; 3]) -> f32 {
        let c = dir[0] * self.forward[0] + dir[1] * self.forward[1] + dir[2] * self.forward[2];
        let area = self.width as f32 * self.height as f32 * self.pitch * self.pitch;
        let pdf = 1.0 / (area * c * c * c);
        if c > 0.0 && pdf.is_finite() { pdf } else { 0.0 }
    }

    /// The ray through pixel `(x, y)` at offset `u ∈ [0, 1)²` within it (box filter):
    /// `ray(x + u₀, y + u₁)`.
    #[inline]
    pub fn jittered_ray(&self, x: u32, y: u32, u: [f32; 2]) -> Ray {
        self.ray(x as f32 + u[0], y as f32 + u[1])
    }

    /// The 4×2 pixel tile whose top-left pixel is `(4·tile_x, 2·tile_y)`: lane `i` is pixel
    /// `(4·tile_x + i % 4, 2·tile_y + i / 4)` with jitter `u[i]`, equal bit for bit to
    /// [`Self::jittered_ray`]. Lanes outside the image are inactive (and zero).
    pub fn packet_4x2(&self, tile_x: u32, tile_y: u32, u: &[[f32; 2]; 8]) -> RayPacket8 {
        let mut p = RayPacket8::zeroed();
        let x0 = u64::from(tile_x) * 4;
        let y0 = u64::from(tile_y) * 2;
        for (i, ui) in u.iter().enumerate() {
            let x = x0 + (i % 4) as u64;
            let y = y0 + (i / 4) as u64;
            if x < u64::from(self.width) && y < u64::from(self.height) {
                // In range of u32: below width / height.
                p.set(i, &self.jittered_ray(x as u32, y as u32, *ui));
            }
        }
        p
    }

    /// Tiles across and down for [`Self::packet_4x2`]: `(⌈W/4⌉, ⌈H/2⌉)`.
    #[inline]
    pub fn tiles_4x2(&self) -> (u32, u32) {
        (self.width.div_ceil(4), self.height.div_ceil(2))
    }

    /// The continuous pixel position `(px, py)` at which `p` appears, the inverse of
    /// [`Self::ray`]: `ray(px, py)` passes through `p`. `None` when `p` is not in front of the
    /// camera (`(p − position)·forward ≤ 0`), non-finite, or outside `[0, W) × [0, H)`.
    pub fn project(&self, p: [f32; 3]) -> Option<(f32, f32)> {
        let d = [
            p[0] - self.position[0],
            p[1] - self.position[1],
            p[2] - self.position[2],
        ];
        let z = dot(d, self.forward);
        if !(z > 0.0 && z.is_finite()) {
            return None;
        }
        let x = dot(d, self.right) / z;
        let y = dot(d, self.up) / z;
        let px = 0.5 * self.width as f32 + x / self.pitch;
        let py = 0.5 * self.height as f32 - y / self.pitch;
        let inside = px >= 0.0 && px < self.width as f32 && py >= 0.0 && py < self.height as f32;
        inside.then_some((px, py))
    }

    /// Solid angle (sr) of an infinitesimal pixel-sized patch at `(px, py)`:
    /// `s²·cos³θ`, `θ` the angle between the ray and `forward` (`dω = dA·cos θ/r²` on the
    /// image plane at distance 1, `r = 1/cos θ`). Summed over all pixel centres it
    /// approximates the solid angle of the image. Non-finite input gives NaN.
    pub fn pixel_solid_angle(&self, px: f32, py: f32) -> f32 {
        let x = (px - 0.5 * self.width as f32) * self.pitch;
        let y = (0.5 * self.height as f32 - py) * self.pitch;
        let cos = 1.0 / crate::simd::sqrt(1.0 + x * x + y * y);
        self.pitch * self.pitch * cos * cos * cos
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::needless_range_loop)] // tests: unwrap is the assertion
mod tests {
    use super::*;

    /// splitmix64 → a uniform `f32` in `[0, 1)`.
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> f32 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^= z >> 31;
            (z >> 40) as f32 * (1.0 / 16_777_216.0)
        }
    }

    fn svcm() -> Camera {
        Camera::new(
            [-0.0439815, -4.12529, 0.222539],
            [0.00688625, 0.998505, -0.0542161],
            [3.73896e-4, 0.0542148, 0.998529],
            45.0,
            512,
            512,
        )
        .unwrap()
    }

    fn cameras() -> [Camera; 3] {
        [
            svcm(),
            Camera::new(
                [278.0, 273.0, -800.0],
                [0.0, 0.0, 1.0],
                [0.0, 1.0, 0.0],
                39.3077,
                256,
                256,
            )
            .unwrap(),
            // Non-square, oblique, non-orthogonal up.
            Camera::new(
                [1.0, 2.0, 3.0],
                [-1.0, 0.3, 0.2],
                [0.2, 0.1, 1.0],
                70.0,
                37,
                21,
            )
            .unwrap(),
        ]
    }

    fn angle(a: [f32; 3], b: [f32; 3]) -> f64 {
        let d = |a: [f32; 3], b: [f32; 3]| {
            f64::from(a[0]) * f64::from(b[0])
                + f64::from(a[1]) * f64::from(b[1])
                + f64::from(a[2]) * f64::from(b[2])
        };
        let c = d(a, b) / (d(a, a) * d(b, b)).sqrt();
        // atan2 form, accurate for small angles too.
        let s = (1.0 - c * c).max(0.0).sqrt();
        s.atan2(c)
    }

    /// The centre ray is `forward`; the basis is orthonormal and right-handed as specified
    /// (svcm: right ≈ +x; Cornell: right = −x).
    #[test]
    fn basis_and_centre_ray() {
        for cam in cameras() {
            let r = cam.ray(0.5 * cam.width() as f32, 0.5 * cam.height() as f32);
            for k in 0..3 {
                assert!((r.dir[k] - cam.forward()[k]).abs() < 1e-6);
            }
            assert_eq!(r.origin, cam.position());
            assert_eq!((r.tmin, r.tmax), (0.0, f32::INFINITY));
            for (a, b) in [
                (cam.forward(), cam.right()),
                (cam.forward(), cam.up()),
                (cam.right(), cam.up()),
            ] {
                assert!(dot(a, b).abs() < 1e-6);
            }
            for v in [cam.forward(), cam.right(), cam.up()] {
                assert!((length(v) - 1.0).abs() < 1e-6);
            }
            let c = cross(cam.forward(), cam.up());
            assert!(dot(c, cam.right()) > 0.999_999);
        }
        let r = svcm().right();
        assert!((r[0] - 1.0).abs() < 1e-3, "{r:?}");
        assert_eq!(cameras()[1].right(), [-1.0, 0.0, 0.0]);
        // A pixel to the right / below the centre goes right / down.
        let cam = svcm();
        let d = cam.ray(400.0, 400.0).dir;
        assert!(dot(d, cam.right()) > 0.0 && dot(d, cam.up()) < 0.0);
    }

    /// The left and right edges are exactly hfov apart (1e-5 rad); top and bottom are the
    /// vertical fov 2·atan(tan(hfov/2)·H/W).
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn edges_span_the_fov() {
        for cam in cameras() {
            let (w, h) = (cam.width() as f32, cam.height() as f32);
            let hfov = f64::from(cam.hfov_deg()).to_radians();
            let a = angle(cam.ray(0.0, 0.5 * h).dir, cam.ray(w, 0.5 * h).dir);
            assert!((a - hfov).abs() < 1e-5, "{a} vs {hfov}");
            let vfov = 2.0 * ((0.5 * hfov).tan() * f64::from(h) / f64::from(w)).atan();
            let b = angle(cam.ray(0.5 * w, 0.0).dir, cam.ray(0.5 * w, h).dir);
            assert!((b - vfov).abs() < 1e-5, "{b} vs {vfov}");
            // Half of it on each side of forward.
            let c = angle(cam.ray(0.0, 0.5 * h).dir, cam.forward());
            assert!((c - 0.5 * hfov).abs() < 1e-5);
        }
    }

    /// `project(ray(px, py).at(t)) == (px, py)` within 1e-3 px for 10⁴ random pixels and
    /// distances `t ∈ [0.5, 100]·max(1, |position|∞)` per camera (closer than that, `f32`
    /// positions cannot resolve a millipixel: the point's rounding, ~ulp(|position|), is a
    /// larger angle); points behind, outside or non-finite give `None`.
    #[test]
    fn project_inverts_ray() {
        let mut rng = Rng(4);
        for cam in cameras() {
            let (w, h) = (cam.width() as f32, cam.height() as f32);
            let p0 = cam.position();
            let scale = p0[0].abs().max(p0[1].abs()).max(p0[2].abs()).max(1.0);
            for _ in 0..10_000 {
                let px = rng.next() * w;
                let py = rng.next() * h;
                let t = scale * 0.5 * 200f32.powf(rng.next());
                let p = cam.ray(px, py).at(t);
                let Some((qx, qy)) = cam.project(p) else {
                    // Only on the far edges, by rounding.
                    assert!(px > w - 1e-3 || py > h - 1e-3, "{px} {py} {t}");
                    continue;
                };
                assert!(
                    (qx - px).abs() < 1e-3 && (qy - py).abs() < 1e-3,
                    "{px},{py} → {qx},{qy} at {t}"
                );
            }
            let behind = cam.ray(0.5 * w, 0.5 * h).at(-1.0);
            assert!(cam.project(behind).is_none());
            assert!(cam.project(cam.position()).is_none());
            assert!(cam.project([f32::NAN; 3]).is_none());
            assert!(cam.project(cam.ray(-1.0, 0.5 * h).at(2.0)).is_none());
            assert!(cam.project(cam.ray(0.5 * w, h + 1.0).at(2.0)).is_none());
        }
    }

    /// Packet lanes equal `jittered_ray` bit for bit; lanes outside the image are inactive.
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn packet_lanes_equal_single_rays() {
        let mut rng = Rng(9);
        for cam in cameras() {
            let (tx, ty) = cam.tiles_4x2();
            for tile_y in 0..ty + 1 {
                for tile_x in 0..tx + 1 {
                    let mut u = [[0.0f32; 2]; 8];
                    for v in u.iter_mut() {
                        *v = [rng.next(), rng.next()];
                    }
                    let p = cam.packet_4x2(tile_x, tile_y, &u);
                    for i in 0..8 {
                        let x = 4 * tile_x + i as u32 % 4;
                        let y = 2 * tile_y + i as u32 / 4;
                        let inside = x < cam.width() && y < cam.height();
                        assert_eq!(p.active & (1 << i) != 0, inside);
                        if inside {
                            let r = cam.jittered_ray(x, y, u[i]);
                            let l = p.ray(i);
                            assert_eq!(l.origin.map(f32::to_bits), r.origin.map(f32::to_bits));
                            assert_eq!(l.dir.map(f32::to_bits), r.dir.map(f32::to_bits));
                            assert_eq!(
                                (l.tmin.to_bits(), l.tmax.to_bits()),
                                (r.tmin.to_bits(), r.tmax.to_bits())
                            );
                        } else {
                            assert_eq!(p.ray(i), Ray::segment([0.0; 3], [0.0; 3], 0.0, 0.0));
                        }
                    }
                }
            }
            // Far-away tiles: no overflow, nothing active.
            assert_eq!(cam.packet_4x2(u32::MAX, u32::MAX, &[[0.5; 2]; 8]).active, 0);
        }
        // Jitter stays within the pixel: it projects back into it.
        let cam = svcm();
        for _ in 0..1000 {
            let (x, y) = (rng.next() * 512.0, rng.next() * 512.0);
            let (x, y) = (x as u32, y as u32);
            let u = [rng.next(), rng.next()];
            let (qx, qy) = cam.project(cam.jittered_ray(x, y, u).at(3.0)).unwrap();
            assert!(qx >= x as f32 - 1e-3 && qx < x as f32 + 1.0 + 1e-3);
            assert!(qy >= y as f32 - 1e-3 && qy < y as f32 + 1.0 + 1e-3);
        }
    }

    /// The pixel solid angles sum to the image's solid angle 4·asin(sin a·sin b) (half-angles
    /// a, b), relative 10⁻³.
    #[test]
    #[cfg_attr(miri, ignore = "statistical or large: too slow under Miri")]
    fn pixel_solid_angles_sum_to_the_image() {
        for cam in cameras() {
            let mut sum = 0.0f64;
            for y in 0..cam.height() {
                for x in 0..cam.width() {
                    sum += f64::from(cam.pixel_solid_angle(x as f32 + 0.5, y as f32 + 0.5));
                }
            }
            let ta = (0.5 * f64::from(cam.hfov_deg()).to_radians()).tan();
            let tb = ta * f64::from(cam.height()) / f64::from(cam.width());
            let (a, b) = (ta.atan(), tb.atan());
            let want = 4.0 * (a.sin() * b.sin()).asin();
            assert!((sum - want).abs() < 1e-3 * want, "{sum} vs {want}");
        }
    }

    /// Degenerate input gives `None`; non-finite pixel positions give invalid rays.
    #[test]
    fn bad_input() {
        let (p, f, u) = ([0.0f32; 3], [0.0f32, 1.0, 0.0], [0.0f32, 0.0, 1.0]);
        let nan = f32::NAN;
        let inf = f32::INFINITY;
        assert!(Camera::new(p, f, u, 45.0, 4, 4).is_some());
        for (p, f, u, fov, w, h) in [
            ([nan, 0.0, 0.0], f, u, 45.0, 4, 4),
            ([inf, 0.0, 0.0], f, u, 45.0, 4, 4),
            (p, [0.0; 3], u, 45.0, 4, 4),
            (p, [inf, 1.0, 0.0], u, 45.0, 4, 4),
            (p, f, [0.0; 3], 45.0, 4, 4),
            (p, f, [0.0, 2.0, 0.0], 45.0, 4, 4),
            (p, f, [0.0, -1.0, 1.0e-9], 45.0, 4, 4),
            (p, f, [nan; 3], 45.0, 4, 4),
            (p, f, u, 0.0, 4, 4),
            (p, f, u, -10.0, 4, 4),
            (p, f, u, 180.0, 4, 4),
            (p, f, u, nan, 4, 4),
            (p, f, u, inf, 4, 4),
            (p, f, u, 45.0, 0, 4),
            (p, f, u, 45.0, 4, 0),
        ] {
            assert!(
                Camera::new(p, f, u, fov, w, h).is_none(),
                "{p:?} {f:?} {u:?} {fov} {w} {h}"
            );
        }
        // Denormal, huge but finite vectors and extreme sizes still work.
        assert!(Camera::new(p, [1.0e-40, 0.0, 0.0], u, 45.0, 4, 4).is_some());
        let cam = Camera::new(
            p,
            [0.0, 3.0e38, 0.0],
            [0.0, 0.0, 1.0e-30],
            179.9,
            u32::MAX,
            1,
        )
        .unwrap();
        assert!(cam.ray(0.5, 0.5).is_valid());
        let cam = svcm();
        assert!(!cam.ray(nan, 3.0).is_valid());
        assert!(!cam.ray(inf, 3.0).is_valid());
        assert!(cam.pixel_solid_angle(nan, 0.0).is_nan());
    }
}
