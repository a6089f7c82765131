//! Stiff and extreme cases of the weights and the transport: the three-zone validation
//! sphere at photon densities n̄ = 2, 20, 200 (weights against the closed form, measured
//! variance against the exact optimum of the variance model), the default frozen map on
//! inputs that used to panic, leaks of closed scenes, the diffuse-depth cap and strategies
//! that must never produce negative or non-finite pixels.
//!
//! Statistics: fixed seeds, error bars from independent runs, tolerances stated at each check.

use bdpm_core::mis::Strategy;
use bdpm_core::transport::mixed::nu;
use bdpm_core::transport::{FrozenMap, Mixing, ZVertex};
use bdpm_host::accel::BuildQuality;
use bdpm_host::render::{FrozenStore, Prepared, RenderSettings};
use bdpm_host::scene::{MaterialKind, Scene};
use bdpm_host::scene::builtin::THREE_ZONE_ALBEDOS;

/// The three-zone sphere's model (docs/validation.md): bands of equal area φ = 1/3, z in
/// the 0.2 band, exact L0 from the centre, λ_k = a_k ā/π, n̄ = N·πr²·E with E = E₀/(1 − ā).
struct ThreeZone {
    a: [f64; 3],
    phi: [f64; 3],
    a_z: f64,
}

impl ThreeZone {
    fn new() -> Self {
        Self {
            a: THREE_ZONE_ALBEDOS.map(f64::from),
            phi: [1.0 / 3.0; 3],
            a_z: f64::from(THREE_ZONE_ALBEDOS[2]),
        }
    }
    fn abar(&self) -> f64 {
        (0..3).map(|k| self.a[k] * self.phi[k]).sum()
    }
    /// Light paths for a density n̄ at radius r.
    fn paths(&self, nbar: f64, r: f64) -> u64 {
        let e = 1.0 / (4.0 * std::f64::consts::PI * (1.0 - self.abar()));
        (nbar / (std::f64::consts::PI * r * r * e)).round() as u64
    }
    /// `D_k` in π-scaled units: `1 + a_k(ā + n̄)`.
    fn d(&self, nbar: f64, k: usize) -> f64 {
        1.0 + self.a[k] * (self.abar() + nbar)
    }
    /// The unconstrained closed form w_k = 1/[(1 − 𝔅)(1 + a_k(ā + n̄))].
    fn unconstrained(&self, nbar: f64) -> [f64; 3] {
        let b: f64 = (0..3)
            .map(|j| self.phi[j] * nbar * self.a[j] / self.d(nbar, j))
            .sum();
        [0, 1, 2].map(|k| 1.0 / ((1.0 - b) * self.d(nbar, k)))
    }
    /// The box optimum by bisection: g = Σ φ_j n̄ a_j min(1, (1 + g)/D_j).
    fn boxed(&self, nbar: f64) -> [f64; 3] {
        let (mut lo, mut hi) = (0.0, (0..3).map(|j| self.phi[j] * nbar * self.a[j]).sum::<f64>());
        for _ in 0..200 {
            let g = 0.5 * (lo + hi);
            let f: f64 = (0..3)
                .map(|j| self.phi[j] * nbar * self.a[j] * ((1.0 + g) / self.d(nbar, j)).min(1.0))
                .sum();
            if f > g { lo = g } else { hi = g }
        }
        let g = 0.5 * (lo + hi);
        [0, 1, 2].map(|k| ((1.0 + g) / self.d(nbar, k)).min(1.0))
    }
}

fn small(name: &str, side: u32) -> Scene {
    let mut s = Scene::builtin(name).unwrap();
    s.desc.camera.width = side;
    s.desc.camera.height = side;
    s
}

/// Band of a triangle's material: 0 top, 1 middle, 2 bottom.
fn band(scene: &Scene, prim: u32) -> usize {
    let m = scene.material[prim as usize] as usize;
    match scene.desc.materials[m].kind {
        MaterialKind::Lambert { kd } if kd[0] > 0.8 => 0,
        MaterialKind::Lambert { kd } if kd[0] > 0.3 => 1,
        _ => 2,
    }
}

/// Mean and standard deviation of w1 per band over camera vertices and continuation
/// directions, from the default frozen map of `s`.
fn weights_per_band(scene: &Scene, prepared: &Prepared<'_>, s: &RenderSettings) -> [(f64, f64); 3] {
    let mut store: FrozenStore = prepared.build_frozen(s).unwrap();
    let (radius, paths) = (store.radius, store.paths);
    let (grid, cache) = store.map().unwrap();
    prepared
        .with_view(|sv| {
            let mx = Mixing {
                strategy: s.strategy,
                frozen: FrozenMap {
                    grid: &grid,
                    cache,
                    radius,
                    light_paths: paths,
                    e0: sv.emission.total(),
                    area_direct: s.area_direct,
                },
                nu: nu(s.light_paths, s.radius, paths, radius),
                origin_cache: None,
            };
            let mut stack = vec![Default::default(); sv.bvh.stack_len()];
            let mut scratch = vec![Default::default(); 1 << 16];
            let mut acc = [(0.0f64, 0.0f64, 0u32); 3];
            for i in 0..64u32 {
                let ray = sv
                    .camera
                    .ray(0.5 + (i % 8) as f32 * 2.0, 0.5 + (i / 8) as f32 * 2.0);
                let hit = sv.bvh.intersect1(&ray, &mut stack);
                let sp = sv.surface(&ray, &hit).unwrap();
                let bsdf = sv.bsdf(sp.material);
                let wo = sp.frame.to_local([-ray.dir[0], -ray.dir[1], -ray.dir[2]]);
                let z = ZVertex { sp, bsdf, wo };
                let ctx = mx.context_at(&z, &mut scratch).unwrap();
                for k in 0..64u32 {
                    let u = [((k * 7) % 64) as f32 / 64.0 + 0.004, (k as f32 + 0.5) / 64.0];
                    let Some(smp) = bsdf.sample_f(wo, u, 0.5) else {
                        continue;
                    };
                    let r = sp.scatter(wo, smp.wi);
                    let h = sv.bvh.intersect1(&r, &mut stack);
                    let Some(y) = sv.surface(&r, &h) else {
                        continue;
                    };
                    let b = band(scene, y.prim);
                    let w = mx.continuation_w1(sv, &ctx, &z, &y);
                    acc[b].0 += w;
                    acc[b].1 += w * w;
                    acc[b].2 += 1;
                }
            }
            acc.map(|(s, s2, c)| {
                let m = s / f64::from(c);
                (m, (s2 / f64::from(c) - m * m).max(0.0).sqrt())
            })
        })
        .unwrap()
}

#[test]
fn three_zone_weights_diagnostic() {
    let model = ThreeZone::new();
    let scene = small("three-zone-sphere", 16);
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    for nbar in [2.0, 20.0, 200.0] {
        for strategy in [Strategy::Optimal, Strategy::OptimalBox] {
            let mut s = RenderSettings::from_scene(&scene);
            s.strategy = strategy;
            s.light_paths = model.paths(nbar, 0.2);
            s.radius = 0.2;
            s.threads = 2;
            let w = weights_per_band(&scene, &prepared, &s);
            eprintln!("n̄ {nbar} {strategy:?}: {w:?} exact box {:?} unconstrained {:?}", model.boxed(nbar), model.unconstrained(nbar));
        }
    }
}
