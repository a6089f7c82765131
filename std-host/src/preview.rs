//! A geometry preview: traces the primary rays of any scene (built-in or file) as 8-ray
//! packets through the 8-wide BVH and shades each hit by its material's albedo and the cosine
//! between the interpolated shading normal and the eye ray ("eye light"). This is what
//! `bdpm preview` writes (a quick look at a scene's geometry; `bdpm render` renders); it exercises the whole
//! path scene → obvhs build → core view → packet traversal → EXR/PNG.

use std::path::{Path, PathBuf};

use bdpm_core::bvh::{PacketStackEntry, StackEntry};

use bdpm_core::BvhError;

use crate::accel::{AccelError, BuildQuality, Bvh, WideBvh};
use crate::image_io::{EncodeError, encode_exr, encode_png};
use crate::output::OutputError;
use crate::rays::{Pinhole, packets};
use crate::scene::{CameraDesc, MaterialKind, Scene, SceneError};

/// Why a preview could not be made or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PreviewError {
    /// The scene could not be loaded.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The BVH could not be built.
    #[error(transparent)]
    Accel(#[from] AccelError),
    /// The core rejected the BVH.
    #[error(transparent)]
    Bvh(#[from] BvhError),
    /// An output cannot be written where `--out` (or the default) puts it.
    #[error("--out: {0}")]
    Out(#[source] OutputError),
    /// The image could not be encoded.
    #[error(transparent)]
    Encode(#[from] EncodeError),
    /// An explicit output would overwrite the scene file, or writing the files failed.
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// The host pinhole of a scene camera (`docs/scenes.md`: right = forward × up).
pub fn pinhole(c: &CameraDesc) -> Pinhole {
    let target = [0, 1, 2].map(|a| c.position[a] + c.forward[a]);
    Pinhole::look_at(c.position, target, c.up, c.hfov_deg)
}

fn albedo(kind: &MaterialKind) -> [f32; 3] {
    match *kind {
        MaterialKind::Lambert { kd } => kd,
        MaterialKind::Phong { kd, ks, .. } => [0, 1, 2].map(|a| kd[a] + ks[a]),
        MaterialKind::Mirror => [0.85; 3],
        MaterialKind::Glass { .. } => [0.7, 0.85, 0.95],
        MaterialKind::Emitter { radiance } => {
            let m = radiance.iter().fold(0.0f32, |m, &c| m.max(c)).max(1e-6);
            radiance.map(|c| c / m)
        }
    }
}

/// Renders the preview of `scene` at its camera's resolution (row-major linear RGB).
///
/// # Errors
/// A BVH build failure.
pub fn render(scene: &Scene) -> Result<(u32, u32, Vec<[f32; 3]>), PreviewError> {
    let (w, h) = (scene.desc.camera.width, scene.desc.camera.height);
    let cam = pinhole(&scene.desc.camera);
    let bvh = Bvh::build(&scene.triangles, BuildQuality::Medium)?;
    let wide = WideBvh::from_bvh2(&bvh)?;
    let view = wide.view()?;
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
            let Some(ns) = scene.normals.get(hit.prim as usize) else {
                continue;
            };
            let (u, v) = (hit.u, hit.v);
            let n = [0, 1, 2].map(|a| (1.0 - u - v) * ns[0][a] + u * ns[1][a] + v * ns[2][a]);
            let ln = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt().max(1e-30);
            let d = p.ray(lane as usize).dir;
            let cos = ((n[0] * d[0] + n[1] * d[1] + n[2] * d[2]) / ln).abs();
            let m = scene.material[hit.prim as usize] as usize;
            let a = albedo(&scene.desc.materials[m].kind);
            img[(y * w + x) as usize] = a.map(|c| c * (0.15 + 0.85 * cos));
        }
    }
    Ok((w, h, img))
}

/// Renders and writes `<out>.exr` and `<out>.png` as one set (the extension of `out` is
/// replaced); without `out`, `<scene name>-preview.exr` in the current directory (never a
/// name of the scene file). Returns the EXR's path.
///
/// # Errors
/// A [`PreviewError`]: a scene, build or write failure (naming the file).
pub fn run(scene: &str, out: Option<&Path>) -> Result<PathBuf, PreviewError> {
    use crate::output::{OutputSet, check_writable, default_output, refuse_collision};
    let exts = ["exr", "png"];
    let scene_file = Path::new(scene);
    let inputs: Vec<&Path> = if scene_file.is_file() {
        vec![scene_file]
    } else {
        Vec::new()
    };
    let loaded = Scene::resolve(scene)?;
    let out = match out {
        Some(p) => {
            let named: Vec<(&str, &Path)> = inputs.iter().map(|p| ("the scene file", *p)).collect();
            refuse_collision("--out", p, &exts, &named)?;
            p.to_path_buf()
        }
        None => default_output(&loaded.desc.name, "-preview", &exts, &inputs),
    };
    for e in exts {
        check_writable(&out.with_extension(e)).map_err(PreviewError::Out)?;
    }
    let (w, h, img) = render(&loaded)?;
    let mut set = OutputSet::new();
    set.stage(&out.with_extension("exr"), &encode_exr(w, h, &img)?)?;
    set.stage(&out.with_extension("png"), &encode_png(w, h, &img)?)?;
    set.commit()?;
    Ok(out)
}
