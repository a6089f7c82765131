//! Image output: linear float RGB EXR (through `exr`) and an 8-bit sRGB PNG preview (through
//! `png`). Every file is written to a temporary sibling and renamed over the target, so an
//! interrupted or failed write never leaves a truncated file in place of a good one.

use std::fs;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// An image write failed; the message names the file.
#[derive(Debug)]
pub struct ImageError(pub String);

impl std::fmt::Display for ImageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ImageError {}

fn temp_sibling(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

/// Writes through `write` into a temporary sibling of `path`, then renames it over `path`.
fn atomic_write(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), String>,
) -> Result<(), ImageError> {
    let tmp = temp_sibling(path);
    match write(&tmp).and_then(|()| fs::rename(&tmp, path).map_err(|e| e.to_string())) {
        Ok(()) => Ok(()),
        Err(e) => {
            let _ = fs::remove_file(&tmp);
            Err(ImageError(format!("writing {}: {e}", path.display())))
        }
    }
}

/// Writes `bytes` to `path` through a temporary sibling and a rename.
///
/// # Errors
/// An [`ImageError`] naming the file.
pub fn atomic_write_bytes(path: &Path, bytes: &[u8]) -> Result<(), ImageError> {
    atomic_write(path, |tmp| fs::write(tmp, bytes).map_err(|e| e.to_string()))
}

/// A linear RGB image read from an EXR file.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbImage {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Row-major linear RGB.
    pub pixels: Vec<[f32; 3]>,
}

/// Reads the first RGB(A) layer of an EXR file — half or float channels, any compression
/// the `exr` crate reads (alpha, if present, is ignored) — as linear RGB.
///
/// # Errors
/// An [`ImageError`] naming the file and saying what is wrong: missing, unreadable, not an
/// EXR, truncated or corrupt, or without R, G and B channels.
pub fn read_exr(path: &Path) -> Result<RgbImage, ImageError> {
    if !path.exists() {
        return Err(ImageError(format!(
            "reading {}: no such file",
            path.display()
        )));
    }
    let bytes = fs::read(path)
        .map_err(|e| ImageError(format!("reading {}: cannot read it ({e})", path.display())))?;
    read_exr_bytes(&bytes).map_err(|e| ImageError(format!("reading {}: {e}", path.display())))
}

/// The largest image [`read_exr_bytes`] decodes (pixels): a header claiming more is refused
/// before anything is allocated.
pub const MAX_EXR_PIXELS: usize = 1 << 26;

/// [`read_exr`] from bytes in memory; the error says what is wrong (without a file name).
///
/// # Errors
/// Truncated, corrupt or unsupported data, no R, G and B channels, or a header of more than
/// [`MAX_EXR_PIXELS`] pixels.
pub fn read_exr_bytes(bytes: &[u8]) -> Result<RgbImage, String> {
    use exr::prelude::*;
    let describe = |e: exr::error::Error| match &e {
        exr::error::Error::Io(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            "the file is truncated".to_string()
        }
        exr::error::Error::Io(io) => format!("cannot read it ({io})"),
        exr::error::Error::NotSupported(m) => format!("unsupported EXR feature ({m})"),
        exr::error::Error::Invalid(m) => format!("not a valid EXR or no RGB channels ({m})"),
        other => format!("{other}"),
    };
    let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(bytes), false)
        .map_err(describe)?;
    for h in meta.headers.iter() {
        let (w, hh) = (h.layer_size.width(), h.layer_size.height());
        if w.saturating_mul(hh) > MAX_EXR_PIXELS {
            return Err(format!(
                "the image is {w}x{hh}, more than {MAX_EXR_PIXELS} pixels"
            ));
        }
        // Every chunk has an 8-byte entry in the offset table: a header claiming more chunks
        // than the file can hold is corrupt — refused before `exr` sizes its offset table
        // from the claim.
        if h.chunk_count > bytes.len() / 8 {
            return Err(format!(
                "not a valid EXR (the header claims {} chunks; the file has {} bytes)",
                h.chunk_count,
                bytes.len()
            ));
        }
    }
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .rgba_channels(
            |resolution, _channels: &RgbaChannels| RgbImage {
                width: resolution.width() as u32,
                height: resolution.height() as u32,
                pixels: vec![[0.0; 3]; resolution.width() * resolution.height()],
            },
            |img: &mut RgbImage, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                let i = pos.y() * img.width as usize + pos.x();
                if let Some(p) = img.pixels.get_mut(i) {
                    *p = [r, g, b];
                }
            },
        )
        .first_valid_layer()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes))
        .map_err(describe)?;
    Ok(image.layer_data.channel_data.pixels)
}

/// Linear RGB to an sRGB-encoded byte (clamped).
pub fn srgb8(x: f32) -> u8 {
    let x = if x.is_finite() {
        x.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let s = if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

/// Writes `rgb` (row-major, `w*h` linear RGB triples) as an sRGB PNG.
///
/// # Errors
/// An [`ImageError`] naming the file.
pub fn write_png(path: &Path, w: u32, h: u32, rgb: &[[f32; 3]]) -> Result<(), ImageError> {
    if rgb.len() != (w as usize) * (h as usize) {
        return Err(ImageError(format!(
            "writing {}: {} pixels for a {w}x{h} image",
            path.display(),
            rgb.len()
        )));
    }
    let bytes: Vec<u8> = rgb.iter().flat_map(|p| p.map(srgb8)).collect();
    atomic_write(path, |tmp| {
        let file = fs::File::create(tmp).map_err(|e| e.to_string())?;
        let mut enc = png::Encoder::new(BufWriter::new(file), w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(|e| e.to_string())?;
        wr.write_image_data(&bytes).map_err(|e| e.to_string())?;
        wr.finish().map_err(|e| e.to_string())
    })
}

/// Writes `rgb` as a linear float RGB EXR.
///
/// # Errors
/// An [`ImageError`] naming the file.
pub fn write_exr(path: &Path, w: u32, h: u32, rgb: &[[f32; 3]]) -> Result<(), ImageError> {
    if rgb.len() != (w as usize) * (h as usize) {
        return Err(ImageError(format!(
            "writing {}: {} pixels for a {w}x{h} image",
            path.display(),
            rgb.len()
        )));
    }
    atomic_write(path, |tmp| {
        // exr picks the format from the extension, so the temporary keeps `.exr`.
        let tmp_exr = tmp.with_extension("exr");
        // Written sequentially: `exr`'s parallel compression emits blocks in completion
        // order, so the same pixels would give different file bytes run to run.
        use exr::prelude::*;
        let channels = SpecificChannels::rgb(|pos: Vec2<usize>| {
            let p = rgb[pos.y() * w as usize + pos.x()];
            (p[0], p[1], p[2])
        });
        let image = Image::from_channels((w as usize, h as usize), channels);
        let r = image
            .write()
            .non_parallel()
            .to_file(&tmp_exr)
            .map_err(|e| e.to_string())
            .and_then(|()| fs::rename(&tmp_exr, tmp).map_err(|e| e.to_string()));
        if r.is_err() {
            let _ = fs::remove_file(&tmp_exr);
        }
        r
    })
}
