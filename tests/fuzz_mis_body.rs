//! Body of the `mis` fuzz target, shared with the corpus replay test: the weight solver with
//! arbitrary ball terms (NaN, ∞, zero, negative, denormal, huge), ν, κ and direction inputs.
//! Properties (the documented ranges): no panic; `denominator` is > 0 (∞ for the zero-pdf
//! rule); the box root and its bisection reference are both fixed points of `box_map` to
//! within its rounding (where the terms are finite); box weights lie in [0, 1]; every other
//! strategy's weight is finite and ≥ 0; a direction with f = 0 or q = 0 gets weight 0; a
//! short scratch is an `Err`, never a truncation.

use bdpm_core::mis::{
    BallTerm, WeightContext, box_map, box_root_bisection, box_root_breakpoints, denominator,
    eta_lambda,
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
    fn value(&mut self) -> f64 {
        match self.u8() {
            250 => f64::NAN,
            251 => f64::INFINITY,
            252 => f64::NEG_INFINITY,
            253 => 0.0,
            254 => 1e300,
            255 => 1e-310,
            b => 10f64.powf(f64::from(b) / 16.0 - 8.0),
        }
    }
}

pub fn check(data: &[u8]) {
    let mut b = Bytes { data, pos: 0 };
    let nu = b.value();
    let kappa = if b.u8().is_multiple_of(4) {
        b.value()
    } else {
        1.0
    };
    let n = (b.u8() as usize) % 64;
    let mut terms = Vec::with_capacity(n);
    for _ in 0..n {
        let (f, cos, q, lam, eta, e) = (
            b.value(),
            b.value(),
            b.value(),
            b.value(),
            b.value(),
            b.value(),
        );
        let d = denominator(kappa, f, cos, q, lam, eta);
        assert!(d > 0.0, "D′ = {d}");
        let (eta2, lam2) = eta_lambda(nu, f, lam, eta);
        assert!(eta2 >= 0.0 && lam2 >= 0.0 && !eta2.is_nan() && !lam2.is_nan());
        terms.push(BallTerm { f, d, e, p: 0.0 });
    }
    let mut scratch = vec![BallTerm::default(); n];
    if n > 0 {
        assert!(box_root_breakpoints(&terms, nu, kappa, &mut scratch[..n - 1]).is_err());
    }
    let sane =
        nu.is_finite() && nu > 0.0 && kappa.is_finite() && kappa > 0.0 && kappa < 1e30 && nu < 1e30;
    let g = box_root_breakpoints(&terms, nu, kappa, &mut scratch).expect("scratch fits");
    assert!(g.is_finite() && g >= 0.0, "Ĝ {g}");
    let finite_terms = terms
        .iter()
        .all(|t| t.f.is_finite() && t.e.is_finite() && t.f < 1e30 && t.e < 1e30 && t.f > 1e-30);
    if sane && finite_terms && g < 1e30 {
        // Both roots must be fixed points of F to within F's own rounding (ε of its largest
        // possible value, F_max = ν Σ e′f): near a root whose slope is close to 1, rounding
        // alone moves the root far (a fuzz finding: 1.1246e8 vs 1.1245e8, both fixed points).
        let fmax: f64 = nu
            * terms
                .iter()
                .filter(|t| t.d.is_finite())
                .map(|t| t.e * t.f)
                .sum::<f64>();
        let gb = box_root_bisection(&terms, nu, kappa);
        for (name, root) in [("breakpoints", g), ("bisection", gb)] {
            let fr = box_map(&terms, nu, kappa, root);
            let tol = 1e-9 * (1.0 + root) + 1e-12 * fmax;
            assert!(
                (fr - root).abs() <= tol,
                "{name}: F({root}) = {fr}, tolerance {tol}; ν {nu} κ {kappa} terms {terms:?}"
            );
        }
    }
    let ctxs = [
        WeightContext::optimal(&terms, nu, kappa),
        WeightContext::optimal_box(&terms, nu, kappa, &mut scratch).expect("fits"),
        WeightContext::balance(kappa),
        WeightContext::constant(0.25),
    ];
    for _ in 0..4 {
        let (f, cos, q, lam, eta) = (b.value(), b.value(), b.value(), b.value(), b.value());
        for (k, ctx) in ctxs.iter().enumerate() {
            let w = ctx.weight(f, cos, q, lam, eta);
            assert!(w.is_finite() && w >= 0.0, "strategy {k}: {w}");
            if k == 1 {
                assert!(w <= 1.0, "box weight {w}");
            }
            if !(f > 0.0 && q > 0.0 && f.is_finite() && q.is_finite()) {
                assert_eq!(w, 0.0, "zero-pdf rule, strategy {k}");
            }
        }
    }
}
