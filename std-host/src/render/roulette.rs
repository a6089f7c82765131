//! The exchange rate of the continuation roulette (`bdpm_core::transport::mixed::Continuation`):
//! how much variance a continuation must remove to be worth its cost.
//!
//! The roulette minimises `J_z(p) + λ·p` at every camera vertex, which minimises the whole
//! image's cost × variance when `λ` is the image's variance per unit of cost. That needs the
//! image's mean variance per camera vertex in the units of the ball sums, estimated here
//! from fixed BDD M's photon noise `J_0` ([`Mixing::fixed_noise_at`]) at the directly seen
//! Lambertian points of a fixed grid of pixel centres, times `1 +`
//! [`ROULETTE_OTHER_VARIANCE`] for what the mixture cannot change. Nothing here is random or
//! timed, so λ — and the image — depends only on the scene, the settings and the frozen map.

use bdpm_core::bsdf::Bsdf;
use bdpm_core::bvh::StackEntry;
use bdpm_core::mis::BallTerm;
use bdpm_core::scene::SceneView;
use bdpm_core::transport::{Mixing, ZVertex};

use super::{ROULETTE_OTHER_VARIANCE, RenderError, RenderSettings};

/// Pixel centres per axis of the probe grid (at most this squared probes).
pub const ROULETTE_PROBE_SIDE: u32 = 32;

/// `λ = cost_ratio · (1 + ROULETTE_OTHER_VARIANCE) · mean J_0` over the probe points that
/// are directly seen Lambertian surfaces (0 when there are none: the continuation is then
/// free, which is the plain mixture's behaviour).
///
/// # Errors
/// [`RenderError::RouletteProbe`] when a frozen ball holds more than 2^24 photons.
pub fn roulette_exchange_rate(
    sv: &SceneView<'_>,
    mixing: &Mixing<'_>,
    cost_ratio: f32,
) -> Result<f32, RenderError> {
    let (w, h) = (sv.camera.width(), sv.camera.height());
    let mut stack = vec![StackEntry::default(); sv.bvh.stack_len()];
    let mut scratch = vec![BallTerm::default(); 1 << 12];
    let (mut sum, mut count) = (0.0f64, 0u64);
    for j in 0..ROULETTE_PROBE_SIDE {
        for i in 0..ROULETTE_PROBE_SIDE {
            let x = (f64::from(i) + 0.5) / f64::from(ROULETTE_PROBE_SIDE) * f64::from(w);
            let y = (f64::from(j) + 0.5) / f64::from(ROULETTE_PROBE_SIDE) * f64::from(h);
            let ray = sv.camera.ray(x as f32, y as f32);
            let hit = sv.bvh.intersect1(&ray, &mut stack);
            let Some(sp) = sv.surface(&ray, &hit) else {
                continue;
            };
            let bsdf = sv.bsdf(sp.material);
            if !matches!(bsdf, Bsdf::Lambert { .. }) {
                continue;
            }
            let wo = sp.frame.to_local([-ray.dir[0], -ray.dir[1], -ray.dir[2]]);
            if wo[2] <= 0.0 {
                continue;
            }
            let z = ZVertex { sp, bsdf, wo };
            let j0 = loop {
                match mixing.fixed_noise_at(&z, &mut scratch) {
                    Ok(v) => break v,
                    Err(e) if e.needed <= 1 << 24 => {
                        scratch.resize(e.needed.next_power_of_two(), BallTerm::default())
                    }
                    Err(e) => return Err(RenderError::RouletteProbe(e)),
                }
            };
            if j0.is_finite() {
                sum += j0;
                count += 1;
            }
        }
    }
    if count == 0 {
        return Ok(0.0);
    }
    let lambda =
        f64::from(cost_ratio) * (1.0 + f64::from(ROULETTE_OTHER_VARIANCE)) * sum / count as f64;
    Ok(if lambda.is_finite() {
        lambda as f32
    } else {
        0.0
    })
}

/// The core's continuation for this iteration's mixing under `settings`.
///
/// # Errors
/// As [`roulette_exchange_rate`].
pub fn continuation_for(
    sv: &SceneView<'_>,
    mixing: &Mixing<'_>,
    settings: &RenderSettings,
) -> Result<bdpm_core::transport::mixed::Continuation, RenderError> {
    use bdpm_core::transport::mixed::Continuation;
    Ok(match settings.continuation {
        super::ContinuationRule::Always => Continuation::Always,
        super::ContinuationRule::Roulette { floor, cost_ratio } => Continuation::Roulette {
            floor,
            lambda: roulette_exchange_rate(sv, mixing, cost_ratio)?,
        },
    })
}
