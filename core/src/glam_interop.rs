//! Conversions between the core's plain-array types and `glam` (feature `glam`), for engines
//! whose math is `glam`. The core's API stays plain arrays (`[f32; 3]`, which `glam::Vec3`
//! converts to and from for free); these cover the compound types.

use crate::geometry::{Aabb, Ray, Triangle};
use glam::Vec3;

impl From<[Vec3; 3]> for Triangle {
    /// # Examples
    /// ```
    /// use bdpm_core::geometry::Triangle;
    /// use glam::Vec3;
    /// let t = Triangle::from([Vec3::ZERO, Vec3::X, Vec3::Y]);
    /// assert_eq!(t.v1, [1.0, 0.0, 0.0]);
    /// ```
    #[inline]
    fn from(v: [Vec3; 3]) -> Self {
        Triangle {
            v0: v[0].to_array(),
            v1: v[1].to_array(),
            v2: v[2].to_array(),
        }
    }
}

impl From<Triangle> for [Vec3; 3] {
    #[inline]
    fn from(t: Triangle) -> Self {
        [Vec3::from(t.v0), Vec3::from(t.v1), Vec3::from(t.v2)]
    }
}

impl From<(Vec3, Vec3)> for Ray {
    /// `(origin, direction)` with `tmin = 0`, `tmax = +∞` (as [`Ray::new`]).
    ///
    /// # Examples
    /// ```
    /// use bdpm_core::geometry::Ray;
    /// use glam::Vec3;
    /// let r = Ray::from((Vec3::ZERO, Vec3::Z));
    /// assert_eq!((r.dir, r.tmin), ([0.0, 0.0, 1.0], 0.0));
    /// ```
    #[inline]
    fn from((origin, dir): (Vec3, Vec3)) -> Self {
        Ray::new(origin.to_array(), dir.to_array())
    }
}

impl From<Aabb> for (Vec3, Vec3) {
    /// `(min, max)` corners.
    #[inline]
    fn from(b: Aabb) -> Self {
        (Vec3::from(b.min), Vec3::from(b.max))
    }
}
