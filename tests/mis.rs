//! The weight solver (`bdpm_core::mis`) on stiff and extreme inputs, its exact properties
//! P1–P4 and limits of `docs/method.md` §5.2 (as the formula gives them), and the partition of unity
//! of one synthetic join path through the renderer's own weight functions.
//!
//! Units: the q-form of `docs/method.md` rule 9. For a Lambertian z of albedo a_z sampled by
//! cosine, `f = a_z/π`, `q = cos/π`, so `h = f cos/q = a_z`, and with y Lambertian of albedo
//! a_y under uniform irradiance, `λ = a_y/π` and `η = n̄ a_y/π` (n̄: mean photon count of a
//! render-radius disc). `D′ = (a_z/π)(1 + a_y(1 + n̄))`.

use std::f64::consts::PI;

use bdpm_core::bsdf::Bsdf;
use bdpm_core::mis::{
    BallTerm, WeightContext, box_map, box_root_bisection, box_root_breakpoints, denominator,
    eta_lambda,
};

/// Terms of `k` weighted frozen photons from a Lambertian region of albedo `a_y` seen by a
/// Lambertian z of albedo `a_z` (cos = 1 is irrelevant: `h` only needs f/q = a_z/cos).
fn region_terms(k: usize, a_z: f64, a_y: f64, nbar: f64) -> Vec<BallTerm> {
    let f = a_z / PI;
    let d = denominator(1.0, f, 0.5, 0.5 / PI, a_y / PI, nbar * a_y / PI);
    vec![
        BallTerm {
            f,
            d,
            e: 1.0,
            p: 0.0
        };
        k
    ]
}

/// w1 of the unconstrained and box contexts for a direction towards region `a_y`.
fn weights(terms: &[BallTerm], nu: f64, a_z: f64, a_y: f64, nbar: f64) -> (f64, f64) {
    let f = a_z / PI;
    let un = WeightContext::optimal(terms, nu, 1.0);
    let mut scratch = vec![BallTerm::default(); terms.len()];
    let bx = WeightContext::optimal_box(terms, nu, 1.0, &mut scratch).unwrap();
    let (lam, eta) = (a_y / PI, nbar * a_y / PI);
    (
        un.weight(f, 0.5, 0.5 / PI, lam, eta),
        bx.weight(f, 0.5, 0.5 / PI, lam, eta),
    )
}

/// `(κf + Ĝ)/D′` of the unconstrained form before the clip at 1 (same inputs as [`weights`]).
fn raw_unconstrained(terms: &[BallTerm], nu: f64, a_z: f64, a_y: f64, nbar: f64) -> f64 {
    let f = a_z / PI;
    let un = WeightContext::optimal(terms, nu, 1.0);
    let d = bdpm_core::mis::denominator(1.0, f, 0.5, 0.5 / PI, a_y / PI, nbar * a_y / PI);
    (f + un.g) / d
}

#[test]
fn p1_uniform_furnace_gives_one_over_one_plus_albedo_for_every_density() {
    // Uniform irradiance, one albedo a: weighted (indirect) photons in ball(z) are a fraction
    // a of all, so ν K = n̄ a; then w1 = 1/(1 + a) for every n̄ (`docs/method.md` §5.2 P1), at any a_z
    // (P2: the albedo at z cancels).
    for &a in &[0.05, 0.5, 0.9, 1.0] {
        for &nbar in &[1e-6, 1e-3, 0.2, 2.0, 20.0, 200.0, 1e4, 1e9] {
            for &a_z in &[1e-3, 0.3, 1.0] {
                let k = 64;
                let nu = nbar * a / k as f64;
                let t = region_terms(k, a_z, a, nbar);
                let (w_un, w_box) = weights(&t, nu, a_z, a, nbar);
                let exact = 1.0 / (1.0 + a);
                // Tolerance: 1 − 𝔅 = (1 + a)/(1 + a(1 + n̄)) is formed by cancellation (the
                // catastrophic difference of `docs/method.md` §5.3), so the relative error is about
                // K·ε_f64/(1 − 𝔅); 1e-9 plus 64·ε/(1 − 𝔅) bounds it.
                let one_minus_b = (1.0 + a) / (1.0 + a * (1.0 + nbar));
                let tol = (1e-9 + 64.0 * f64::EPSILON / one_minus_b) * exact;
                assert!(
                    (w_un - exact).abs() <= tol,
                    "a {a} n̄ {nbar} a_z {a_z}: {w_un} vs {exact}"
                );
                assert!((w_box - exact.min(1.0)).abs() <= tol, "box {w_box}");
            }
        }
    }
}

/// `docs/method.md` §7.3 / P3: w_k = 1/[(1 − 𝔅)(1 + a_k(1 + n̄))], 𝔅 = Σ_j φ_j n̄ a_j/(1 + a_j(1 + n̄)).
fn p3(a: [f64; 2], phi: [f64; 2], nbar: f64) -> [f64; 2] {
    let b: f64 = (0..2)
        .map(|j| phi[j] * nbar * a[j] / (1.0 + a[j] * (1.0 + nbar)))
        .sum();
    [0, 1].map(|k| 1.0 / ((1.0 - b) * (1.0 + a[k] * (1.0 + nbar))))
}

/// The box optimum of the two-albedo sphere by an independent bisection in π-scaled units
/// (`validation/sphere_mc.py`, `predicted_box`).
fn p3_box(a: [f64; 2], phi: [f64; 2], nbar: f64) -> [f64; 2] {
    let d = a.map(|ak| 1.0 + ak * (1.0 + nbar));
    let (mut lo, mut hi) = (0.0, (0..2).map(|j| phi[j] * nbar * a[j]).sum::<f64>());
    for _ in 0..200 {
        let g = 0.5 * (lo + hi);
        let f: f64 = (0..2)
            .map(|j| phi[j] * nbar * a[j] * ((1.0 + g) / d[j]).min(1.0))
            .sum();
        if f > g {
            lo = g;
        } else {
            hi = g;
        }
    }
    let g = 0.5 * (lo + hi);
    [0, 1].map(|k| ((1.0 + g) / d[k]).min(1.0))
}

#[test]
fn p3_two_albedo_sphere_closed_form_and_box_match_the_table() {
    // Two regions, φ = ½ each, albedos (0.9, 0.1), z in the 0.1 half. Weighted photons from
    // region j: ν K_j = φ_j n̄ a_j (indirect radiance a_j E/π over half the lobe).
    let a = [0.9, 0.1];
    let phi = [0.5, 0.5];
    // `docs/method.md` §7.3 table, predicted column.
    let table = [
        (0.2, [0.507, 0.942]),
        (2.0, [0.398, 1.131]),
        (20.0, [0.223, 1.433]),
        (200.0, [0.176, 1.515]),
    ];
    for (nbar, expected) in table {
        let k = 1000usize;
        let mut terms = Vec::new();
        let mut nus = Vec::new();
        for j in 0..2 {
            // Different counts per region carry φ_j n̄ a_j with one ν: K_j = ν⁻¹ φ_j n̄ a_j.
            nus.push(phi[j] * nbar * a[j]);
        }
        let nu = nus[0] / k as f64; // region 0 gets k photons
        let k1 = (nus[1] / nu).round() as usize; // region 1: 1000 · (0.05/0.45) ≈ 111
        terms.extend(region_terms(k, 0.1, a[0], nbar));
        terms.extend(region_terms(k1, 0.1, a[1], nbar));
        // Rounding K_1 to an integer changes φ_1 slightly: predict with the realised φ.
        let phi_real = [phi[0], k1 as f64 * nu / (nbar * a[1])];
        let exact = p3(a, phi_real, nbar);
        let exact_box = p3_box(a, phi_real, nbar);
        for j in 0..2 {
            let (w_un, w_box) = weights(&terms, nu, 0.1, a[j], nbar);
            // The unconstrained closed form (which exceeds 1 towards the dark half), and the
            // `optimal` strategy's weight: the same, clipped at 1 so w0 stays ≥ 0.
            let raw = raw_unconstrained(&terms, nu, 0.1, a[j], nbar);
            assert!(
                (raw - exact[j]).abs() <= 1e-9,
                "n̄ {nbar} region {j}: {raw} vs {}",
                exact[j]
            );
            assert_eq!(w_un, raw.min(1.0), "n̄ {nbar} region {j}: clipping");
            assert!(
                (w_box - exact_box[j]).abs() <= 1e-9,
                "box n̄ {nbar} region {j}: {w_box} vs {}",
                exact_box[j]
            );
            assert!((0.0..=1.0).contains(&w_box));
            // The table's three digits (its φ is exactly ½).
            let table_value = p3(a, phi, nbar)[j];
            assert!(
                (table_value - expected[j]).abs() < 6e-4,
                "table n̄ {nbar}: {table_value}"
            );
        }
    }
}

#[test]
fn p4_and_the_small_density_limit_give_the_balance_heuristic() {
    // P4: nothing lit (no terms, η = 0): w1 = f/(f + hλ) — also the N_S → 0 limit, and the
    // "balance" baseline.
    let (a_z, a_y) = (0.7, 0.4);
    let f = a_z / PI;
    let bal = f / (f + a_z * a_y / PI);
    let un = WeightContext::optimal(&[], 1.0, 1.0);
    let bx = WeightContext::optimal_box(&[], 1.0, 1.0, &mut []).unwrap();
    let b = WeightContext::balance(1.0);
    for w in [
        un.weight(f, 0.5, 0.5 / PI, a_y / PI, 0.0),
        bx.weight(f, 0.5, 0.5 / PI, a_y / PI, 0.0),
        b.weight(f, 0.5, 0.5 / PI, a_y / PI, 123.0),
    ] {
        assert!((w - bal).abs() < 1e-12, "{w} vs {bal}");
    }
    // N_S → 0 with photons present: the optimum tends to the balance weight.
    let t = region_terms(50, a_z, a_y, 1e-7);
    let (w_un, _) = weights(&t, 1e-7 * a_y / 50.0, a_z, a_y, 1e-7);
    assert!((w_un - bal).abs() < 1e-6);
}

#[test]
fn partially_dark_lobe_drives_lit_weights_to_zero_as_density_grows() {
    // `docs/method.md` §5.2 row "N or S very large", case (a): a fraction δ of the lobe sees nothing,
    // so 1 − 𝔅 → δ and w1 = O(1/N_S) towards the lit part. Dark directions carry no photons
    // (no terms) but belong to the lobe: the finite K below plays that role through ν.
    let (a_z, a_y) = (0.5, 0.5);
    let mut last = f64::INFINITY;
    for &nbar in &[10.0, 100.0, 1e3, 1e4, 1e5, 1e6] {
        // Lit half: ν K = ½ n̄ a (φ = ½ lit).
        let k = 100;
        let nu = 0.5 * nbar * a_y / k as f64;
        let t = region_terms(k, a_z, a_y, nbar);
        let (w_un, w_box) = weights(&t, nu, a_z, a_y, nbar);
        assert!(
            w_un.is_finite() && w_un > 0.0 && w_un < last,
            "n̄ {nbar}: {w_un}"
        );
        assert!(w_box <= w_un + 1e-12 && w_box >= 0.0);
        // ~ c/n̄: n̄·w stays bounded.
        assert!(w_un * nbar < 10.0, "n̄ {nbar}: w {w_un}");
        last = w_un;
    }
}

#[test]
fn stiff_and_extreme_inputs_stay_finite_and_in_range() {
    // Random photon lists with ν over 10⁻⁶..10⁹, Phong exponents 1..10⁵ at z and y, albedo 0
    // and 1, grazing directions, one photon, every photon from one direction, and black or
    // back-facing y (λ = η = 0). Box weights are always in [0, 1]; unconstrained ones finite;
    // the breakpoint root equals the bisection root and is a fixed point of F.
    let mut seed = 0x9E3779B97F4A7C15u64;
    let mut rnd = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut scratch = vec![BallTerm::default(); 512];
    for case in 0..3000 {
        let exponent = 10f64.powf(5.0 * rnd()) as f32;
        let kd = if case % 7 == 0 {
            0.0
        } else {
            rnd() as f32 * 0.3
        };
        let ks = if case % 11 == 0 {
            1.0 - kd
        } else {
            rnd() as f32 * (1.0 - kd)
        };
        let z = Bsdf::Phong {
            kd: [kd; 3],
            ks: [ks; 3],
            n: exponent,
        };
        let y = Bsdf::Phong {
            kd: [0.2; 3],
            ks: [0.6; 3],
            n: 10f64.powf(5.0 * rnd()) as f32,
        };
        let nu = 10f64.powf(-6.0 + 15.0 * rnd());
        let theta_o = rnd() * 0.9999 * std::f64::consts::FRAC_PI_2;
        let wo = [theta_o.sin() as f32, 0.0, theta_o.cos() as f32];
        let n = match case % 5 {
            0 => 0,
            1 => 1,
            _ => 1 + (rnd() * 300.0) as usize,
        };
        let one_direction = case % 13 == 0;
        let dir = |r1: f64, r2: f64| {
            // Cosine-ish directions, some grazing.
            let ct = if case % 3 == 0 { r1 * 1e-4 } else { r1 };
            let st = (1.0 - ct * ct).sqrt();
            let ph = 2.0 * PI * r2;
            [(st * ph.cos()) as f32, (st * ph.sin()) as f32, ct as f32]
        };
        let fixed = dir(rnd(), rnd());
        let mut terms = Vec::new();
        for _ in 0..n {
            let wi = if one_direction {
                fixed
            } else {
                dir(rnd(), rnd())
            };
            let f = f64::from(bdpm_core::sampling::lum(z.f(wo, wi)));
            let q = f64::from(z.pdf(wo, wi));
            let wo_y = dir(rnd(), rnd());
            let s1 = if case % 17 == 0 { 0.0 } else { rnd() * 50.0 };
            let s2 = s1 * rnd() * 100.0;
            let (eta, lam) = eta_lambda(nu, s1, s2, f64::from(y.lambda_prior(wo_y)));
            let d = denominator(1.0, f, f64::from(wi[2]), q, lam, eta);
            assert!(d > 0.0, "case {case}: D′ {d}");
            terms.push(BallTerm {
                f,
                d,
                e: 1.0,
                p: 0.0,
            });
        }
        let un = WeightContext::optimal(&terms, nu, 1.0);
        let bx = WeightContext::optimal_box(&terms, nu, 1.0, &mut scratch).unwrap();
        let g_bis = box_root_bisection(&terms, nu, 1.0);
        let fg = box_map(&terms, nu, 1.0, bx.g);
        assert!(un.g.is_finite() && un.g >= 0.0, "case {case}: Ĝ {}", un.g);
        assert!(
            (bx.g - g_bis).abs() <= 1e-9 * (1.0 + bx.g) && (fg - bx.g).abs() <= 1e-9 * (1.0 + bx.g),
            "case {case}: breakpoints {} bisection {g_bis} F {fg}",
            bx.g
        );
        for _ in 0..8 {
            let wi = dir(rnd(), rnd());
            let f = f64::from(bdpm_core::sampling::lum(z.f(wo, wi)));
            let q = f64::from(z.pdf(wo, wi));
            let black = case % 19 == 0;
            let (lam, eta) = if black {
                (0.0, 0.0)
            } else {
                (rnd(), nu * rnd() * 10.0)
            };
            let w_un = un.weight(f, f64::from(wi[2]), q, lam, eta);
            let w_box = bx.weight(f, f64::from(wi[2]), q, lam, eta);
            assert!(w_un.is_finite() && w_un >= 0.0, "case {case}: {w_un}");
            assert!((0.0..=1.0).contains(&w_box), "case {case}: {w_box}");
            if f == 0.0 || q == 0.0 {
                assert_eq!((w_un, w_box), (0.0, 0.0), "zero-pdf rule");
            }
        }
    }
}

#[test]
fn noisy_sums_with_b_at_least_one_keep_the_box_root_unique_and_the_guard_finite() {
    // A bright lobe with 𝔅̂ = ν Σ f/D′ ≥ 1 from noise (`docs/method.md` rule 8): the
    // unconstrained guard keeps Ĝ finite; the box root exists and is the fixed point.
    let terms: Vec<BallTerm> = (0..40)
        .map(|i| BallTerm {
            f: 1.0,
            d: 1.0 + 0.01 * f64::from(i),
            e: 1.0,
            p: 0.0,
        })
        .collect();
    let nu = 0.2; // 𝔅̂ = 0.2 · Σ 1/D′ ≈ 7.4
    let un = WeightContext::optimal(&terms, nu, 1.0);
    assert!(un.b > 1.0 && un.g.is_finite());
    let mut scratch = vec![BallTerm::default(); 40];
    let g = box_root_breakpoints(&terms, nu, 1.0, &mut scratch).unwrap();
    assert!((box_map(&terms, nu, 1.0, g) - g).abs() < 1e-9 * (1.0 + g));
    assert!((g - box_root_bisection(&terms, nu, 1.0)).abs() < 1e-9 * (1.0 + g));
}

#[test]
fn f32_inputs_change_weights_by_less_than_1e_5() {
    // The frozen caches hold s1, s2, λ_prior in f32 and the BSDF values come in f32; the
    // solver runs in f64. Rounding every input to f32 moves a weight by < 10⁻⁵ relative
    // (stated tolerance; f32 has 6·10⁻⁸ relative rounding, amplified at most by 1/(1 − 𝔅)).
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..2000 {
        let n = 1 + (rnd() * 100.0) as usize;
        let nu = 10f64.powf(-3.0 + 5.0 * rnd());
        let raw: Vec<(f64, f64, f64, f64, f64)> = (0..n)
            .map(|_| {
                (
                    rnd() + 0.01,
                    rnd() + 0.05,
                    rnd() + 0.01,
                    rnd() * 2.0,
                    rnd() * 40.0,
                )
            })
            .collect();
        let build = |round: bool| {
            let r = |x: f64| if round { f64::from(x as f32) } else { x };
            raw.iter()
                .map(|&(f, cos, q, lam, s1)| {
                    let (eta, lam) = eta_lambda(nu, r(s1), r(s1 * lam), 0.0);
                    BallTerm {
                        f: r(f),
                        d: denominator(1.0, r(f), r(cos), r(q), lam, eta),
                        e: 1.0,
                        p: 0.0,
                    }
                })
                .collect::<Vec<_>>()
        };
        let (t64, t32) = (build(false), build(true));
        let mut s = vec![BallTerm::default(); n];
        for (a, b) in [
            (
                WeightContext::optimal(&t64, nu, 1.0),
                WeightContext::optimal(&t32, nu, 1.0),
            ),
            (
                WeightContext::optimal_box(&t64, nu, 1.0, &mut s).unwrap(),
                WeightContext::optimal_box(&t32, nu, 1.0, &mut s).unwrap(),
            ),
        ] {
            if a.b > 0.99 {
                continue; // 1/(1 − 𝔅) amplification beyond the stated bound
            }
            let (f, cos, q, lam, eta) = (0.3, 0.6, 0.2, 0.4, nu * 5.0);
            let wa = a.weight(f, cos, q, lam, eta);
            let wb = b.weight(f, cos, q, lam, eta);
            assert!((wa - wb).abs() <= 1e-5 * wa.abs().max(1e-3), "{wa} vs {wb}");
        }
    }
}
