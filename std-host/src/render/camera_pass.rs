//! Step 2 of an iteration: the camera pass over 4×2 pixel tiles (8-ray primary packets,
//! then each lane alone), one keyed stream per sample, per-worker scratch.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use bdpm_core::bvh::{PacketStackEntry, StackEntry};
use bdpm_core::mis::BallTerm;
use bdpm_core::rng::{Domain, KeyedRng};
use bdpm_core::scene::SceneView;

use super::*;

/// Per-thread buffers of the camera pass.
#[derive(Debug, Default)]
pub struct Worker {
    /// Traversal stack.
    pub stack: Vec<StackEntry>,
    /// Weight-context terms (grown on demand).
    pub terms: Vec<BallTerm>,
    /// Samples retraced with a larger `terms`.
    pub retraced: u64,
}

/// The camera pass of iteration `t`: fills `out` (row-major) with each pixel's mean over its
/// N_B samples of `sample(rng, primary ray, primary hit, worker)`. Rows of 4×2 tiles are
/// handed to workers; every pixel's value depends only on its keyed streams. Returns the
/// workers' summed `retraced` counts.
pub fn camera_pass<F>(
    sv: &SceneView<'_>,
    settings: &RenderSettings,
    t: u32,
    out: &mut [[f32; 3]],
    sample: F,
) -> u64
where
    F: Fn(
            &mut KeyedRng,
            bdpm_core::geometry::Ray,
            bdpm_core::geometry::Hit,
            &mut Worker,
        ) -> [f32; 3]
        + Sync,
{
    let cam = sv.camera;
    let (w, h) = (cam.width(), cam.height());
    let spp = settings.samples_per_pixel;
    let (tiles_x, _) = cam.tiles_4x2();
    let rows: Vec<(usize, &mut [[f32; 3]])> = out.chunks_mut(2 * w as usize).enumerate().collect();
    let rows = Mutex::new(rows);
    let inv_spp = 1.0 / spp as f32;
    let retraced = AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..settings.threads {
            s.spawn(|| {
                let mut wk = Worker {
                    stack: vec![StackEntry::default(); sv.bvh.stack_len()],
                    terms: vec![BallTerm::default(); 256],
                    retraced: 0,
                };
                let mut pstack = vec![PacketStackEntry::default(); sv.bvh.stack_len()];
                while let Some((ty, row)) = rows.lock().ok().and_then(|mut r| r.pop()) {
                    row.fill([0.0; 3]);
                    for tx in 0..tiles_x {
                        for si in 0..spp {
                            let mut rngs: [Option<KeyedRng>; 8] = Default::default();
                            let mut jitter = [[0.5f32; 2]; 8];
                            for lane in 0..8u32 {
                                let (x, y) = (tx * 4 + lane % 4, ty as u32 * 2 + lane / 4);
                                if x >= w || y >= h {
                                    continue;
                                }
                                let pixel = u64::from(y) * u64::from(w) + u64::from(x);
                                let mut rng = KeyedRng::new(
                                    settings.seed,
                                    Domain::CameraPath,
                                    t,
                                    pixel * u64::from(spp) + u64::from(si),
                                );
                                jitter[lane as usize] = rng.next_2d();
                                rngs[lane as usize] = Some(rng);
                            }
                            let packet = cam.packet_4x2(tx, ty as u32, &jitter);
                            let hits = sv.bvh.intersect8(&packet, &mut pstack, &mut wk.stack);
                            for (lane, rng) in rngs.iter_mut().enumerate() {
                                let Some(rng) = rng.as_mut() else {
                                    continue;
                                };
                                let x = tx as usize * 4 + lane % 4;
                                let local_y = lane / 4;
                                let v = sample(rng, packet.ray(lane), hits.hit(lane), &mut wk);
                                let px = &mut row[local_y * w as usize + x];
                                for c in 0..3 {
                                    px[c] += v[c] * inv_spp;
                                }
                            }
                        }
                    }
                }
                retraced.fetch_add(wk.retraced as usize, Ordering::Relaxed);
            });
        }
    });
    retraced.into_inner() as u64
}
