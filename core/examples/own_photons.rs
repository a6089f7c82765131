//! An engine that brings its own photons (say, from a GPU light pass) and uses only the
//! photon grid and the weight solver of `bdpm-core`: it sizes and lends the grid buffers,
//! gathers with the visitor and the collect forms (the latter reports overflow instead of
//! truncating), and computes variance-optimal BDD/BDD+1 weights from its own photon sums.
//!
//! The photons are uniform on the unit square z = 0, all arriving straight down, so a disc
//! of radius r holds N·πr² of them on average; the weights use the furnace case of
//! `docs/method.md` §5.2 (P1), where the optimum is 1/(1 + a) whatever the density.
//!
//! Run: `cargo run --release -p bdpm-core --example own_photons`; `cargo test -p bdpm-core
//! --examples` runs the checks.

use bdpm_core::CapacityError;
use bdpm_core::mis::{BallTerm, WeightContext, denominator, eta_lambda};
use bdpm_core::photon::{
    GridBlock, GridBuffers, HashGrid, KindMask, Photon, PhotonKind, QueryFilter,
};
use bdpm_core::rng::{Domain, KeyedRng};

fn run() {
    // The engine's photons.
    let n = 200_000usize;
    let mut rng = KeyedRng::new(3, Domain::LightPath, 0, 0);
    let photons: Vec<Photon> = (0..n)
        .map(|i| {
            let [x, y] = rng.next_2d();
            let mut p = Photon::new(
                [x, y, 0.0],
                [0.0, 0.0, 1.0],
                [0.0, 0.0, -1.0],
                [1.0; 3],
                [x, y, 1.0],
                PhotonKind::Diffuse,
            );
            p.path = i as u32;
            p
        })
        .collect();

    // Grid buffers sized by `requirements`, owned by the engine.
    let r = 0.01f32;
    let req = HashGrid::requirements(n);
    let (mut cell_end, mut slots) = (vec![0u32; req.table_len], vec![GridBlock::ZERO; req.blocks]);
    let grid = HashGrid::build(
        &photons,
        r,
        GridBuffers {
            cell_end: &mut cell_end,
            blocks: &mut slots,
        },
    )
    .expect("buffers sized by requirements");

    // Gather by visitor at 400 points: the mean count is N·πr² = 62.8.
    let filter = QueryFilter {
        kinds: KindMask::ALL,
        normal: Some(([0.0, 0.0, 1.0], 0.0)),
    };
    let mut total = 0usize;
    for k in 0..400 {
        let q = [
            0.05 + 0.9 * (k % 20) as f32 / 19.0,
            0.05 + 0.9 * (k / 20) as f32 / 19.0,
            0.0,
        ];
        grid.query(q, r, &filter, |_, d2| {
            assert!(d2 <= r * r);
            total += 1;
        });
    }
    let mean = total as f64 / 400.0;
    let expected = n as f64 * std::f64::consts::PI * f64::from(r * r);
    assert!(
        (mean - expected).abs() < 0.1 * expected,
        "{mean} vs {expected}"
    );

    // The collect form never truncates silently: a short buffer is an error with the count.
    let mut small = [0u32; 8];
    match grid.query_collect([0.5, 0.5, 0.0], r, &filter, &mut small) {
        Err(CapacityError { needed, available }) => assert!(needed > available && available == 8),
        Ok(k) => assert!(k <= 8),
    }

    // Weights from the engine's own sums (Lambertian z of albedo a_z sampled by cosine, and
    // Lambertian y of albedo a under uniform light, in the q-form: f = a_z/π, q = cos/π).
    let (a, a_z, nbar) = (0.5f64, 0.8f64, 40.0f64);
    let pi = std::f64::consts::PI;
    let k = 200usize; // weighted photons found at z
    let nu = nbar * a / k as f64;
    let (eta, lambda) = eta_lambda(
        nu,
        nbar * a / pi / nu,
        (nbar * a / pi / nu) * a / pi,
        a / pi,
    );
    let (f, cos, q) = (a_z / pi, 0.5, 0.5 / pi);
    let terms = vec![
        BallTerm {
            f,
            d: denominator(1.0, f, cos, q, lambda, eta),
            e: 1.0,
            p: 0.0,
        };
        k
    ];
    let unconstrained = WeightContext::optimal(&terms, nu, 1.0);
    let mut scratch = vec![BallTerm::default(); k];
    let boxed = WeightContext::optimal_box(&terms, nu, 1.0, &mut scratch).expect("scratch fits");
    let w_un = unconstrained.weight(f, cos, q, lambda, eta);
    let w_box = boxed.weight(f, cos, q, lambda, eta);
    assert!((w_un - 1.0 / (1.0 + a)).abs() < 1e-9 && (w_box - w_un).abs() < 1e-9);
    // A scratch that is too short is an error, not a wrong answer.
    assert!(WeightContext::optimal_box(&terms, nu, 1.0, &mut scratch[..10]).is_err());
    println!(
        "own photons: {n} photons, mean {mean:.1} per disc (expected {expected:.1}); w1 = {w_un:.6} = 1/(1 + a) for a = {a}"
    );
}

fn main() {
    run();
}

#[cfg(test)]
mod tests {
    #[test]
    fn engine_photons_and_weights() {
        super::run();
    }
}
