//! A complete BDPM render loop from `bdpm-core` alone — no host crate: the engine owns every
//! array (triangles, normals, materials, a hand-built 8-wide BVH, photon and grid buffers,
//! the image), lends them to the core, and writes a PPM.
//!
//! Scene: a closed Lambertian box (albedo 0.7, the floor red) lit by a point light under the
//! ceiling, seen by a pinhole camera. One iteration: 20 000 light paths into a caller buffer
//! (retraced at the exact size on a capacity error), a hash grid over them, then one camera
//! sample per pixel with fixed BDD 1.
//!
//! Run: `cargo run --release -p bdpm-core --example minimal_render` (writes
//! `minimal_render.ppm`); `cargo test -p bdpm-core --examples` runs the same loop as a test.

use bdpm_core::bsdf::Bsdf;
use bdpm_core::bvh::{StackEntry, TrianglePack8, WideBvhView, WideNode};
use bdpm_core::camera::Camera;
use bdpm_core::geometry::Triangle;
use bdpm_core::light::Light;
use bdpm_core::mis::BallTerm;
use bdpm_core::photon::{GridBlock, GridBuffers, HashGrid, Photon};
use bdpm_core::rng::{Domain, KeyedRng};
use bdpm_core::scene::{NO_LIGHT, SceneArrays, SceneView};
use bdpm_core::transport::{
    AreaDirect, CameraConfig, LightPathConfig, PhotonMaps, trace_camera_sample, trace_light_paths,
};

/// The box: 6 quads facing inwards (two triangles each), corners at ±1.
fn box_triangles() -> (Vec<Triangle>, Vec<u32>) {
    let c = |x: f32, y: f32, z: f32| [x, y, z];
    // (quad corners in counter-clockwise order seen from inside, material)
    let quads = [
        (
            [
                c(-1., -1., -1.),
                c(1., -1., -1.),
                c(1., 1., -1.),
                c(-1., 1., -1.),
            ],
            1,
        ), // floor z = −1
        (
            [
                c(-1., -1., 1.),
                c(-1., 1., 1.),
                c(1., 1., 1.),
                c(1., -1., 1.),
            ],
            0,
        ), // ceiling
        (
            [
                c(-1., 1., -1.),
                c(1., 1., -1.),
                c(1., 1., 1.),
                c(-1., 1., 1.),
            ],
            0,
        ), // back y = 1
        (
            [
                c(-1., -1., -1.),
                c(-1., -1., 1.),
                c(1., -1., 1.),
                c(1., -1., -1.),
            ],
            0,
        ), // front
        (
            [
                c(-1., -1., -1.),
                c(-1., 1., -1.),
                c(-1., 1., 1.),
                c(-1., -1., 1.),
            ],
            0,
        ), // left
        (
            [
                c(1., -1., -1.),
                c(1., -1., 1.),
                c(1., 1., 1.),
                c(1., 1., -1.),
            ],
            0,
        ), // right
    ];
    let mut tris = Vec::new();
    let mut mats = Vec::new();
    for (q, m) in quads {
        tris.push(Triangle {
            v0: q[0],
            v1: q[1],
            v2: q[2],
        });
        tris.push(Triangle {
            v0: q[0],
            v1: q[2],
            v2: q[3],
        });
        mats.extend([m, m]);
    }
    (tris, mats)
}

/// The simplest valid 8-wide BVH: one root whose single leaf child holds every triangle in
/// packs of 8. Fine for a dozen triangles; a real engine collapses its own BVH2 instead.
fn flat_bvh(tris: &[Triangle]) -> (Vec<WideNode>, Vec<TrianglePack8>) {
    let mut packs = Vec::new();
    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for (chunk_index, chunk) in tris.chunks(8).enumerate() {
        let mut p = TrianglePack8::EMPTY;
        for (lane, t) in chunk.iter().enumerate() {
            for a in 0..3 {
                p.v0[a][lane] = t.v0[a];
                p.v1[a][lane] = t.v1[a];
                p.v2[a][lane] = t.v2[a];
                for v in [t.v0, t.v1, t.v2] {
                    lo[a] = lo[a].min(v[a]);
                    hi[a] = hi[a].max(v[a]);
                }
            }
            p.prim[lane] = (chunk_index * 8 + lane) as u32;
        }
        packs.push(p);
    }
    let mut root = WideNode::EMPTY;
    root.child_count = 1;
    root.child[0] = 0;
    root.pack_count[0] = packs.len() as u16;
    for a in 0..3 {
        root.min[a][0] = lo[a];
        root.max[a][0] = hi[a];
    }
    (vec![root], packs)
}

/// Renders `w × h` and returns the image (row-major linear RGB).
fn render(w: u32, h: u32) -> Vec<[f32; 3]> {
    let (tris, material) = box_triangles();
    let normals: Vec<[[f32; 3]; 3]> = tris
        .iter()
        .map(|t| {
            let e1 = [t.v1[0] - t.v0[0], t.v1[1] - t.v0[1], t.v1[2] - t.v0[2]];
            let e2 = [t.v2[0] - t.v0[0], t.v2[1] - t.v0[1], t.v2[2] - t.v0[2]];
            let n = [
                e1[1] * e2[2] - e1[2] * e2[1],
                e1[2] * e2[0] - e1[0] * e2[2],
                e1[0] * e2[1] - e1[1] * e2[0],
            ];
            [n; 3]
        })
        .collect();
    let bsdfs = [
        Bsdf::Lambert { kd: [0.7; 3] },
        Bsdf::Lambert {
            kd: [0.7, 0.2, 0.2],
        },
    ];
    let lights = [Light::Point {
        position: [0.0, 0.0, 0.8],
        intensity: [2.0; 3],
    }];
    let light_of_triangle = vec![NO_LIGHT; tris.len()];
    let (nodes, packs) = flat_bvh(&tris);
    let mut scratch = vec![StackEntry::default(); WideBvhView::validation_scratch_len(nodes.len())];
    let bvh = WideBvhView::new(&nodes, &packs, &mut scratch).expect("a valid BVH");
    let camera = Camera::new(
        [0.0, -0.95, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        80.0,
        w,
        h,
    )
    .expect("a valid camera");
    let (mut cdf_a, mut cdf_b) = ([0.0f32; 1], [0.0f32; 1]);
    let arrays = SceneArrays {
        triangles: &tris,
        shading_normals: &normals,
        material: &material,
        bsdfs: &bsdfs,
        lights: &lights,
        light_of_triangle: &light_of_triangle,
    };
    let mut resolved = [bdpm_core::light::ResolvedLight::default(); 1];
    let scene = SceneView::new(&bvh, arrays, camera, &mut cdf_a, &mut cdf_b, &mut resolved)
        .expect("valid arrays");
    let mut stack = vec![StackEntry::default(); bvh.stack_len()];

    // Photon pass into a caller buffer; on a capacity error retrace at the exact size.
    let paths = 20_000u64;
    let cfg = LightPathConfig {
        direct_delta: false,
        direct_area: false,
        caustic: false,
        diffuse: true,
    };
    let mut photons = vec![
        Photon::new(
            [0.0; 3],
            [0.0; 3],
            [0.0; 3],
            [0.0; 3],
            [0.0; 3],
            bdpm_core::photon::PhotonKind::Diffuse
        );
        1024
    ];
    let pass = |stack: &mut [StackEntry], out: &mut [Photon]| {
        trace_light_paths(&scene, &cfg, 7, Domain::LightPath, 0, 0, paths, stack, out)
    };
    let stats = match pass(&mut stack, &mut photons) {
        Ok(s) => s,
        Err(e) => {
            photons.resize(e.needed, photons[0]);
            pass(&mut stack, &mut photons).expect("the exact size fits")
        }
    };
    photons.truncate(stats.photons as usize);

    // The grid over caller buffers sized by `requirements`.
    let radius = 0.05;
    let req = HashGrid::requirements(photons.len());
    let (mut cell_end, mut slots) = (vec![0u32; req.table_len], vec![GridBlock::ZERO; req.blocks]);
    let grid = HashGrid::build(
        &photons,
        radius,
        GridBuffers {
            cell_end: &mut cell_end,
            blocks: &mut slots,
        },
    )
    .expect("buffers sized by requirements");
    let maps = PhotonMaps {
        caustic: None,
        diffuse: Some(&grid),
        radius,
        light_paths: paths,
    };

    // Camera pass: one jittered sample per pixel, each from its own keyed stream.
    let cam_cfg = CameraConfig {
        bdd: 1,
        area_direct: AreaDirect::Nee,
    };
    let mut terms: [BallTerm; 0] = [];
    let mut image = vec![[0.0f32; 3]; (w * h) as usize];
    for py in 0..h {
        for px in 0..w {
            let pixel = u64::from(py * w + px);
            let mut rng = KeyedRng::new(7, Domain::CameraPath, 0, pixel);
            let ray = camera.jittered_ray(px, py, rng.next_2d());
            image[pixel as usize] = trace_camera_sample(
                &scene, &maps, &cam_cfg, None, &mut rng, ray, None, &mut stack, &mut terms,
            )
            .expect("no mixing, no scratch needed");
        }
    }
    image
}

fn write_ppm(path: &str, w: u32, h: u32, img: &[[f32; 3]]) -> std::io::Result<()> {
    let mut bytes = format!("P6\n{w} {h}\n255\n").into_bytes();
    for p in img {
        for c in p {
            bytes.push((c.clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0 + 0.5) as u8);
        }
    }
    std::fs::write(path, bytes)
}

fn main() {
    let (w, h) = (128, 128);
    let img = render(w, h);
    write_ppm("minimal_render.ppm", w, h, &img).expect("writable current directory");
    let mean: f32 = img.iter().map(|p| p[1]).sum::<f32>() / img.len() as f32;
    println!("wrote minimal_render.ppm ({w}x{h}), mean green radiance {mean:.4}");
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_loop_renders_a_lit_box() {
        let img = super::render(16, 16);
        assert!(
            img.iter()
                .all(|p| p.iter().all(|c| c.is_finite() && *c >= 0.0))
        );
        // Every pixel sees a wall lit by the point light (direct L0 alone is > 0.01).
        assert!(
            img.iter().all(|p| p[1] > 0.01),
            "{:?}",
            img.iter().map(|p| p[1]).fold(f32::MAX, f32::min)
        );
    }
}
