//! Values of the Mitsuba loader: numbers as Mitsuba's parser reads them, `f64` affine
//! transforms built the way `<transform>` builds them (each operation multiplies from the
//! left, so they apply in the order written; angles in degrees; `lookat` with Mitsuba's
//! left/up/forward columns), the named indices of refraction of Mitsuba's `ior.h`, and the
//! rules that map Mitsuba's BSDF parameters onto the core's models (Fresnel reflectance at
//! normal incidence, diffuse Fresnel reflectance, roughness → Phong exponent).

/// A row-major 4×4 matrix in `f64`.
pub type Mat4 = [[f64; 4]; 4];

/// The identity.
pub const IDENTITY: Mat4 = [
    [1.0, 0.0, 0.0, 0.0],
    [0.0, 1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
    [0.0, 0.0, 0.0, 1.0],
];

/// `a·b`.
pub fn mul(a: &Mat4, b: &Mat4) -> Mat4 {
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

/// Translation by `v`.
pub fn translate(v: [f64; 3]) -> Mat4 {
    let mut m = IDENTITY;
    for (row, x) in m.iter_mut().zip(v) {
        row[3] = x;
    }
    m
}

/// Scale by `v`.
pub fn scale(v: [f64; 3]) -> Mat4 {
    let mut m = IDENTITY;
    for (i, x) in v.into_iter().enumerate() {
        m[i][i] = x;
    }
    m
}

/// Rotation by `degrees` about `axis` (right-handed; the axis need not be unit).
pub fn rotate(axis: [f64; 3], degrees: f64) -> Option<Mat4> {
    let l = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    if !(l > 0.0 && l.is_finite() && degrees.is_finite()) {
        return None;
    }
    let [x, y, z] = axis.map(|c| c / l);
    let (s, c) = degrees.to_radians().sin_cos();
    let t = 1.0 - c;
    Some([
        [x * x * t + c, x * y * t - z * s, x * z * t + y * s, 0.0],
        [x * y * t + z * s, y * y * t + c, y * z * t - x * s, 0.0],
        [x * z * t - y * s, y * z * t + x * s, z * z * t + c, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ])
}

fn sub3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// The cross product.
pub fn cross3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// The Euclidean norm.
pub fn norm3(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

fn unit3(a: [f64; 3]) -> Option<[f64; 3]> {
    let l = norm3(a);
    (l > 0.0 && l.is_finite()).then(|| a.map(|c| c / l))
}

/// Mitsuba's `look_at`: columns `left = normalize(up × dir)`, `up' = dir × left`, `dir`,
/// `origin`. An all-zero `up` picks one perpendicular to `dir` (Mitsuba's
/// `coordinate_system`). `None` when `origin = target` or `up ∥ dir`.
pub fn look_at(origin: [f64; 3], target: [f64; 3], up: [f64; 3]) -> Option<Mat4> {
    let dir = unit3(sub3(target, origin))?;
    let up = if up == [0.0; 3] {
        coordinate_system(dir)
    } else {
        up
    };
    let left = unit3(cross3(up, dir))?;
    let new_up = cross3(dir, left);
    let mut m = IDENTITY;
    for r in 0..3 {
        m[r][0] = left[r];
        m[r][1] = new_up[r];
        m[r][2] = dir[r];
        m[r][3] = origin[r];
    }
    Some(m)
}

/// The first vector of Mitsuba's `coordinate_system(n)` (Duff et al.).
fn coordinate_system(n: [f64; 3]) -> [f64; 3] {
    let sign = if n[2] >= 0.0 { 1.0 } else { -1.0 };
    let a = -1.0 / (sign + n[2]);
    let b = n[0] * n[1] * a;
    [n[0] * n[0] * a * sign + 1.0, b * sign, -n[0] * sign]
}

/// `M·(p, 1)`.
pub fn apply_point(m: &Mat4, p: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|r| m[r][0] * p[0] + m[r][1] * p[1] + m[r][2] * p[2] + m[r][3])
}

/// `M·(v, 0)`.
pub fn apply_vector(m: &Mat4, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|r| m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2])
}

/// Column `c` of the linear part.
pub fn column(m: &Mat4, c: usize) -> [f64; 3] {
    [m[0][c], m[1][c], m[2][c]]
}

/// Determinant of the linear part.
pub fn det3(m: &Mat4) -> f64 {
    let a = column(m, 0);
    let b = column(m, 1);
    let c = column(m, 2);
    let x = cross3(b, c);
    a[0] * x[0] + a[1] * x[1] + a[2] * x[2]
}

/// True when `m` is the identity.
pub fn is_identity(m: &Mat4) -> bool {
    *m == IDENTITY
}

/// Splits a Mitsuba number list: whitespace and commas separate.
pub fn tokens(s: &str) -> Vec<&str> {
    s.split(|c: char| c.is_whitespace() || c == ',')
        .filter(|t| !t.is_empty())
        .collect()
}

/// A float as Mitsuba reads one (`stof`: decimal, exponent, `inf`, `nan`); `None` if it
/// is not a number.
pub fn parse_f64(s: &str) -> Option<f64> {
    s.trim().parse::<f64>().ok()
}

/// Mitsuba's named indices of refraction (`include/mitsuba/render/ior.h`).
pub const IOR_TABLE: [(&str, f64); 23] = [
    ("vacuum", 1.0),
    ("helium", 1.000036),
    ("hydrogen", 1.000132),
    ("air", 1.000277),
    ("carbon dioxide", 1.00045),
    ("water", 1.3330),
    ("acetone", 1.36),
    ("ethanol", 1.361),
    ("carbon tetrachloride", 1.461),
    ("glycerol", 1.4729),
    ("benzene", 1.501),
    ("silicone oil", 1.52045),
    ("bromine", 1.661),
    ("water ice", 1.31),
    ("fused quartz", 1.458),
    ("pyrex", 1.470),
    ("acrylic glass", 1.49),
    ("polypropylene", 1.49),
    ("bk7", 1.5046),
    ("sodium chloride", 1.544),
    ("amber", 1.55),
    ("pet", 1.5750),
    ("diamond", 2.419),
];

/// A named index of refraction (case-insensitive, as Mitsuba's lookup).
pub fn named_ior(name: &str) -> Option<f64> {
    let lower = name.to_ascii_lowercase();
    IOR_TABLE.iter().find(|(n, _)| *n == lower).map(|&(_, v)| v)
}

/// Fresnel reflectance of a dielectric at normal incidence, relative index `eta`.
pub fn dielectric_f0(eta: f64) -> f64 {
    let r = (eta - 1.0) / (eta + 1.0);
    r * r
}

/// Fresnel reflectance of a conductor at normal incidence, `eta + i k`.
pub fn conductor_f0(eta: f64, k: f64) -> f64 {
    ((eta - 1.0) * (eta - 1.0) + k * k) / ((eta + 1.0) * (eta + 1.0) + k * k)
}

/// Mitsuba's `fresnel_diffuse_reflectance(eta)`: the hemispherical average of the
/// dielectric Fresnel reflectance, by the fits of Egan and Hilgeman (`eta < 1`) and
/// d'Eon and Irving (`eta ≥ 1`).
pub fn fresnel_diffuse_reflectance(eta: f64) -> f64 {
    if eta < 1.0 {
        -1.4399 * eta * eta + 0.7099 * eta + 0.6681 + 0.0636 / eta
    } else {
        let i = 1.0 / eta;
        let (i2, i3) = (i * i, i * i * i);
        let (i4, i5) = (i3 * i, i3 * i2);
        0.919317 - 3.4793 * i + 6.75335 * i2 - 7.80989 * i3 + 4.98554 * i4 - 1.36881 * i5
    }
}

/// The largest Phong exponent the scene format accepts.
pub const MAX_PHONG_EXPONENT: f64 = 1.0e6;

/// The roughness of Mitsuba's smooth `plastic` when it becomes a Phong lobe.
pub const SMOOTH_PLASTIC_ALPHA: f64 = 0.01;

/// Microfacet roughness α (RMS slope, Beckmann or GGX) → Phong exponent
/// `n = 2/α² − 2` (the Beckmann–Phong correspondence of Walter et al. 2007), clamped to
/// `0..=1e6` (α ≥ 1 gives 0, a uniform lobe; α below about 0.0014 gives 10⁶).
pub fn phong_exponent(alpha: f64) -> f64 {
    if alpha.is_nan() || alpha <= 0.0 {
        return MAX_PHONG_EXPONENT;
    }
    (2.0 / (alpha * alpha) - 2.0).clamp(0.0, MAX_PHONG_EXPONENT)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transforms_follow_mitsuba() {
        // rotate 90° about z maps x to y.
        let r = rotate([0.0, 0.0, 1.0], 90.0).unwrap();
        let p = apply_point(&r, [1.0, 0.0, 0.0]);
        assert!((p[0]).abs() < 1e-12 && (p[1] - 1.0).abs() < 1e-12);
        // translate then scale (written in that order): scale applies last.
        let m = mul(&scale([2.0; 3]), &translate([1.0, 0.0, 0.0]));
        assert_eq!(apply_point(&m, [0.0; 3]), [2.0, 0.0, 0.0]);
        // lookat: +z along the view direction, +x = up × dir.
        let l = look_at([0.0; 3], [0.0, 0.0, 5.0], [0.0, 1.0, 0.0]).unwrap();
        assert_eq!(column(&l, 2), [0.0, 0.0, 1.0]);
        assert_eq!(column(&l, 0), [1.0, 0.0, 0.0]);
        assert!(look_at([0.0; 3], [0.0; 3], [0.0, 1.0, 0.0]).is_none());
        assert!(look_at([0.0; 3], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]).is_none());
        let z = look_at([0.0; 3], [0.0, 0.0, -1.0], [0.0; 3]).unwrap();
        assert!((det3(&z) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn mapping_rules() {
        assert_eq!(phong_exponent(0.1), 2.0 / 0.01 - 2.0);
        assert_eq!(phong_exponent(1.0), 0.0);
        assert_eq!(phong_exponent(0.0), MAX_PHONG_EXPONENT);
        assert_eq!(conductor_f0(0.0, 1.0), 1.0);
        assert!((dielectric_f0(1.5) - 0.04).abs() < 1e-12);
        assert_eq!(named_ior("BK7"), Some(1.5046));
        let f = fresnel_diffuse_reflectance(1.0 / 1.49);
        assert!((0.55..0.62).contains(&f), "{f}");
    }
}
