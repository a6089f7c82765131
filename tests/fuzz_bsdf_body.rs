//! Body of the `bsdf` fuzz target, shared with the corpus replay test: arbitrary BSDF
//! parameters (NaN, ∞, negative, huge exponents, any IOR), directions (zero, denormal,
//! unnormalised, below the surface) and random numbers. Properties (the API's promises):
//! no panic; `f`, `pdf`, `albedo`, `f_normalized` and `lambda_prior` are finite and ≥ 0;
//! a returned sample has a finite unit `wi`, finite `f ≥ 0`, a finite `pdf > 0` and a finite
//! weight ≥ 0; for the non-delta BSDFs its `f` and `pdf` equal evaluation at `wi`.

use bdpm_core::bsdf::Bsdf;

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
            245 => 1e-40,
            246 => 1e5,
            247 => 1.0,
            b => (b as i8) as f32 / 100.0,
        }
    }
    fn vec3(&mut self) -> [f32; 3] {
        [self.value(), self.value(), self.value()]
    }
    fn unit(&mut self) -> f32 {
        match self.u8() {
            255 => f32::NAN,
            254 => 1.0,
            b => b as f32 / 254.0,
        }
    }
}

/// Unit length where that is possible; otherwise the raw value (degenerate inputs stay in the
/// test: the promises about finiteness hold for them too).
fn normalize(v: [f32; 3]) -> [f32; 3] {
    let l = bdpm_core::vector::length(v);
    if l.is_finite() && l > 1e-3 {
        bdpm_core::vector::normalize_or(v, v)
    } else {
        v
    }
}

fn finite_nonneg(v: [f32; 3]) -> bool {
    v.iter().all(|c| c.is_finite() && *c >= 0.0)
}

/// Runs every property on `data`; panics (a fuzz finding) when one fails.
pub fn check(data: &[u8]) {
    let mut b = Bytes { data, pos: 0 };
    let bsdf = match b.u8() % 4 {
        0 => Bsdf::Lambert { kd: b.vec3() },
        1 => Bsdf::Phong {
            kd: b.vec3(),
            ks: b.vec3(),
            n: b.value().abs() * 1000.0,
        },
        2 => Bsdf::Mirror,
        _ => Bsdf::Dielectric {
            ior: b.value() * 3.0,
        },
    };
    for _ in 0..4 {
        let (raw_wo, raw_wi) = (b.vec3(), b.vec3());
        // Raw directions: only "no panic, finite, ≥ 0" is promised (the BSDFs document unit
        // directions; others give finite, meaningless values).
        let _ = (
            bsdf.f(raw_wo, raw_wi),
            bsdf.pdf(raw_wo, raw_wi),
            bsdf.sample_f(raw_wo, [0.5, 0.5], 0.5),
        );
        let (wo, wi) = (normalize(raw_wo), normalize(raw_wi));
        let f = bsdf.f(wo, wi);
        assert!(finite_nonneg(f), "{bsdf:?}: f({wo:?}, {wi:?}) = {f:?}");
        let pdf = bsdf.pdf(wo, wi);
        assert!(pdf.is_finite() && pdf >= 0.0, "{bsdf:?}: pdf = {pdf}");
        assert!(finite_nonneg(bsdf.albedo(wo)), "{bsdf:?}: albedo({wo:?})");
        let fnorm = bsdf.f_normalized(wo, wi);
        assert!(fnorm.is_finite() && fnorm >= 0.0, "{bsdf:?}: f̃ = {fnorm}");
        let lp = bsdf.lambda_prior(wo);
        assert!(lp.is_finite() && lp >= 0.0, "{bsdf:?}: λ_prior = {lp}");
        let u = [b.unit(), b.unit()];
        let unit_wo = (wo[0] * wo[0] + wo[1] * wo[1] + wo[2] * wo[2] - 1.0).abs() < 1e-4;
        if let Some(s) = bsdf.sample_f(wo, u, b.unit()).filter(|_| unit_wo) {
            let l = (s.wi[0] * s.wi[0] + s.wi[1] * s.wi[1] + s.wi[2] * s.wi[2]).sqrt();
            assert!(
                s.wi.iter().all(|c| c.is_finite()) && (l - 1.0).abs() < 1e-3,
                "{bsdf:?}: wi {:?}",
                s.wi
            );
            assert!(finite_nonneg(s.f), "{bsdf:?}: sample f {:?}", s.f);
            assert!(
                s.pdf.is_finite() && s.pdf > 0.0,
                "{bsdf:?}: sample pdf {}",
                s.pdf
            );
            assert!(
                finite_nonneg(s.weight()),
                "{bsdf:?}: weight {:?}",
                s.weight()
            );
            if !bsdf.is_delta() {
                let fe = bsdf.f(wo, s.wi);
                let pe = bsdf.pdf(wo, s.wi);
                for c in 0..3 {
                    assert!(
                        (fe[c] - s.f[c]).abs() <= 1e-4 * fe[c].abs().max(1e-6),
                        "{bsdf:?}: f {fe:?} vs sample {:?}",
                        s.f
                    );
                }
                assert!(
                    (pe - s.pdf).abs() <= 1e-4 * pe.max(1e-6),
                    "{bsdf:?}: pdf {pe} vs sample {}",
                    s.pdf
                );
            }
        }
    }
}
