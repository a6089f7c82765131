//! A geometry preview: traces the primary rays of a built-in scene as 8-ray packets and
//! shades each hit by its geometric normal and the cosine to the eye. This is what
//! `bdpm preview` writes until the photon-mapping renderer lands; it exercises the whole
//! path mesh → obvhs build → core view → packet traversal → EXR/PNG.

use std::path::Path;

use bdpm_core::bvh::{PacketStackEntry, StackEntry};

use crate::accel::{BuildQuality, Bvh};
use crate::image_io::{write_exr, write_png};
use crate::mesh;
use crate::rays::{Pinhole, packets};

/// Scenes the preview knows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PreviewScene {
    /// The SmallVCM box with a mirror and a glass sphere (geometry of the default scene).
    SvcmPoint,
    /// The classic Cornell box.
    Cornell,
}

/// The scene's triangles and camera (SCENES.md).
pub fn scene(s: PreviewScene) -> (Vec<bdpm_core::geometry::Triangle>, Pinhole) {
    match s {
        PreviewScene::SvcmPoint => (
            mesh::svcm_point_geometry(),
            Pinhole {
                position: [-0.0439815, -4.12529, 0.222539],
                forward: [0.00688625, 0.998505, -0.0542161],
                right: [1.0, 0.0, 0.0],
                up: [3.73896e-4, 0.0542148, 0.998529],
                hfov_deg: 45.0,
            },
        ),
        PreviewScene::Cornell => (
            mesh::cornell_box_classic(),
            Pinhole::look_at(
                [278.0, 273.0, -800.0],
                [278.0, 273.0, -799.0],
                [0.0, 1.0, 0.0],
                39.3077,
            ),
        ),
    }
}

/// Renders the preview image (row-major linear RGB).
pub fn render(s: PreviewScene, w: u32, h: u32) -> Result<Vec<[f32; 3]>, String> {
    let (tris, cam) = scene(s);
    let bvh = Bvh::build(&tris, BuildQuality::Medium).map_err(|e| e.to_string())?;
    let view = bvh.view().map_err(|e| e.to_string())?;
    let rays = cam.primary_rays(w, h);
    let mut img = vec![[0.0f32; 3]; (w * h) as usize];
    let mut stack = vec![StackEntry::default(); view.stack_len()];
    let mut pstack = vec![PacketStackEntry::default(); view.stack_len()];
    let tiles_x = w.div_ceil(4);
    for (k, p) in packets(&rays).iter().enumerate() {
        let hits = view.intersect8(p, &mut pstack, &mut stack);
        let (tx, ty) = (k as u32 % tiles_x, k as u32 / tiles_x);
        for lane in 0..8u32 {
            let (x, y) = (tx * 4 + lane % 4, ty * 2 + lane / 4);
            if x >= w || y >= h {
                continue;
            }
            let hit = hits.hit(lane as usize);
            let Some(t) = tris.get(hit.prim as usize) else {
                continue;
            };
            let e1 = [0, 1, 2].map(|a| t.v1[a] - t.v0[a]);
            let e2 = [0, 1, 2].map(|a| t.v2[a] - t.v0[a]);
            let n = [
                e1[1] * e2[2] - e1[2] * e2[1],
                e1[2] * e2[0] - e1[0] * e2[2],
                e1[0] * e2[1] - e1[1] * e2[0],
            ];
            let ln = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt().max(1e-30);
            let n = n.map(|c| c / ln);
            let d = p.ray(lane as usize).dir;
            let cos = (n[0] * d[0] + n[1] * d[1] + n[2] * d[2]).abs();
            img[(y * w + x) as usize] = n.map(|c| (0.5 + 0.5 * c) * (0.25 + 0.75 * cos));
        }
    }
    Ok(img)
}

/// Renders and writes `<out>.exr` and `<out>.png` (the extension of `out` is replaced).
pub fn run(s: PreviewScene, w: u32, h: u32, out: &Path) -> Result<(), String> {
    let img = render(s, w, h)?;
    write_exr(&out.with_extension("exr"), w, h, &img).map_err(|e| e.to_string())?;
    write_png(&out.with_extension("png"), w, h, &img).map_err(|e| e.to_string())?;
    Ok(())
}
