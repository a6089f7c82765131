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

/// Mitsuba's named conductors (`material="Au"`, …) as its RGB variants resolve their
/// tabulated spectra: `(name, eta, k)` per channel, read from Mitsuba 3.9.1's `scalar_rgb`
/// variant (`mi.traverse` of a `conductor` with that `material`). Mitsuba's `V` fails to
/// load there and is not listed.
pub const CONDUCTOR_TABLE: [(&str, [f64; 3], [f64; 3]); 35] = [
    (
        "Ag",
        [0.155276, 0.116728, 0.138388],
        [4.82835, 3.12222, 2.1469],
    ),
    ("Al", [1.6575, 0.880405, 0.521244], [9.22381, 6.2695, 4.837]),
    (
        "AlAs",
        [3.6053, 3.23294, 2.21632],
        [0.000679437, 0.0, 0.00751271],
    ),
    ("AlSb", [0.0, 4.13937, 4.66925], [0.0, 0.0940091, 1.30057]),
    (
        "Au",
        [0.143036, 0.375307, 1.44205],
        [3.983, 2.38556, 1.60336],
    ),
    (
        "Be",
        [4.18501, 3.18503, 2.78406],
        [3.83547, 3.01012, 2.86899],
    ),
    ("Cr", [4.36967, 2.91651, 1.6549], [5.20655, 4.23131, 3.7547]),
    ("CsI", [2.1449, 1.70232, 1.66243], [0.0, 0.0, 0.0]),
    (
        "Cu",
        [0.201005, 0.92375, 1.10222],
        [3.91326, 2.45305, 2.14209],
    ),
    (
        "Cu2O",
        [3.55177, 2.94987, 2.75188],
        [0.114207, 0.193897, 0.606134],
    ),
    (
        "CuO",
        [3.24754, 2.44781, 2.21022],
        [0.52109, 0.570031, 0.722179],
    ),
    ("d-C", [2.70872, 2.31883, 2.2289], [0.0, 0.0, 0.0]),
    (
        "Hg",
        [2.39894, 1.44003, 0.90957],
        [6.32759, 4.37192, 3.42176],
    ),
    (
        "HgTe",
        [4.77904, 3.2312, 2.6599],
        [1.63161, 1.58081, 1.72929],
    ),
    (
        "Ir",
        [3.0863, 2.08219, 1.61791],
        [5.59215, 4.06709, 3.26731],
    ),
    (
        "K",
        [0.0640432, 0.0464098, 0.0381849],
        [2.1042, 1.34894, 0.913126],
    ),
    (
        "Li",
        [0.265791, 0.195618, 0.220949],
        [3.54015, 2.31112, 1.66861],
    ),
    (
        "MgO",
        [2.08958, 1.65072, 1.59488],
        [4.3327e-12, 0.0, 2.49865e-11],
    ),
    (
        "Mo",
        [4.48397, 3.52513, 2.77631],
        [4.11144, 3.42083, 3.15061],
    ),
    (
        "Na_palik",
        [0.0602694, 0.0561409, 0.0619884],
        [3.17927, 2.11249, 1.57904],
    ),
    (
        "Nb",
        [3.42007, 2.79009, 2.39563],
        [3.44139, 2.73767, 2.57975],
    ),
    (
        "Ni_palik",
        [2.3673, 1.66337, 1.46708],
        [4.49881, 3.05015, 2.34544],
    ),
    (
        "Rh",
        [2.58579, 1.86022, 1.55426],
        [6.78226, 4.70299, 3.97607],
    ),
    (
        "Se",
        [4.05831, 2.84294, 2.82085],
        [0.75405, 0.638444, 0.521808],
    ),
    (
        "SiC",
        [3.17234, 2.52597, 2.47937],
        [7.53766e-07, 0.0, 1.01925e-05],
    ),
    ("SnTe", [4.52425, 1.98164, 1.28159], [0.0, 0.0, 0.0]),
    (
        "Ta",
        [2.06272, 2.39294, 2.62793],
        [2.40836, 1.74149, 1.94703],
    ),
    (
        "Te",
        [7.39023, 4.4821, 2.63711],
        [3.25602, 3.52706, 3.29205],
    ),
    ("ThF4", [1.83071, 1.44223, 1.38765], [0.0, 0.0, 0.0]),
    (
        "TiC",
        [3.70053, 2.83742, 2.58229],
        [3.26564, 2.35159, 2.17279],
    ),
    (
        "TiN",
        [1.64845, 1.15052, 1.37982],
        [3.36833, 1.9435, 1.10207],
    ),
    (
        "TiO2",
        [3.45661, 2.80174, 2.90517],
        [0.000105265, 0.0, 0.000652887],
    ),
    (
        "VC",
        [3.65757, 2.75274, 2.53267],
        [3.0683, 2.19869, 1.96319],
    ),
    (
        "VN",
        [2.8656, 2.11919, 1.94009],
        [3.03224, 2.05612, 1.61631],
    ),
    (
        "W",
        [4.37082, 3.30025, 2.99841],
        [3.50064, 2.60487, 2.27323],
    ),
];

/// The RGB `eta`, `k` of one of Mitsuba's named conductors.
pub fn named_conductor(name: &str) -> Option<([f64; 3], [f64; 3])> {
    CONDUCTOR_TABLE
        .iter()
        .find(|(n, _, _)| *n == name)
        .map(|&(_, e, k)| (e, k))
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
        // 2/α² − 2 (0.1² is not exact in f64, hence the tolerance).
        assert!((phong_exponent(0.1) - 198.0).abs() < 1e-9);
        assert_eq!(phong_exponent(1.0), 0.0);
        assert_eq!(phong_exponent(0.0), MAX_PHONG_EXPONENT);
        assert_eq!(conductor_f0(0.0, 1.0), 1.0);
        assert!((dielectric_f0(1.5) - 0.04).abs() < 1e-12);
        assert_eq!(named_ior("BK7"), Some(1.5046));
        let f = fresnel_diffuse_reflectance(1.0 / 1.49);
        assert!((0.55..0.62).contains(&f), "{f}");
    }
}
