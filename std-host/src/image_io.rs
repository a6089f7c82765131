//! Image output: linear float RGB EXR (through `exr`) and an 8-bit sRGB PNG preview (through
//! `png`), encoded in memory and written through [`crate::output::OutputSet`] (a fresh
//! temporary, then a rename), so an interrupted or failed write never leaves a truncated
//! file in place of a good one. EXR input is bounded: the header is checked before the
//! pixels are decoded.

use std::path::Path;

use crate::output::OutputSet;

/// An image write failed; the message names the file.
#[derive(Debug)]
pub struct ImageError(pub String);

impl std::fmt::Display for ImageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ImageError {}

/// Writes `bytes` to `path` alone as a one-file [`OutputSet`] (a fresh temporary opened
/// with create-new, then a rename).
///
/// # Errors
/// An [`ImageError`] naming the file.
pub fn atomic_write_bytes(path: &Path, bytes: &[u8]) -> Result<(), ImageError> {
    let mut set = OutputSet::new();
    set.stage(path, bytes).map_err(ImageError)?;
    set.commit().map_err(ImageError)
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
    let bytes = crate::input::read_bounded(path, crate::input::MAX_EXR_FILE_BYTES, "reading")
        .map_err(ImageError)?;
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

fn check_len(w: u32, h: u32, rgb: &[[f32; 3]]) -> Result<(), String> {
    if rgb.len() == (w as usize) * (h as usize) {
        Ok(())
    } else {
        Err(format!("{} pixels for a {w}x{h} image", rgb.len()))
    }
}

/// `rgb` (row-major, `w*h` linear RGB triples) encoded as an 8-bit sRGB PNG.
///
/// # Errors
/// A size mismatch or an encoder error.
pub fn encode_png(w: u32, h: u32, rgb: &[[f32; 3]]) -> Result<Vec<u8>, String> {
    check_len(w, h, rgb)?;
    let bytes: Vec<u8> = rgb.iter().flat_map(|p| p.map(srgb8)).collect();
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut wr = enc.write_header().map_err(|e| e.to_string())?;
    wr.write_image_data(&bytes).map_err(|e| e.to_string())?;
    wr.finish().map_err(|e| e.to_string())?;
    Ok(out)
}

/// `rgb` encoded as a linear float RGB EXR (written sequentially: `exr`'s parallel
/// compression emits blocks in completion order, so the same pixels would give different
/// file bytes run to run).
///
/// # Errors
/// A size mismatch or an encoder error.
pub fn encode_exr(w: u32, h: u32, rgb: &[[f32; 3]]) -> Result<Vec<u8>, String> {
    check_len(w, h, rgb)?;
    use exr::prelude::*;
    let channels = SpecificChannels::rgb(|pos: Vec2<usize>| {
        let p = rgb[pos.y() * w as usize + pos.x()];
        (p[0], p[1], p[2])
    });
    let image = Image::from_channels((w as usize, h as usize), channels);
    let mut out = std::io::Cursor::new(Vec::new());
    image
        .write()
        .non_parallel()
        .to_buffered(&mut out)
        .map_err(|e| e.to_string())?;
    Ok(out.into_inner())
}

/// Writes `rgb` as an sRGB PNG (alone; a render stages its files in one [`OutputSet`]).
///
/// # Errors
/// An [`ImageError`] naming the file.
pub fn write_png(path: &Path, w: u32, h: u32, rgb: &[[f32; 3]]) -> Result<(), ImageError> {
    let bytes = encode_png(w, h, rgb)
        .map_err(|e| ImageError(format!("writing {}: {e}", path.display())))?;
    atomic_write_bytes(path, &bytes)
}

/// Writes `rgb` as a linear float RGB EXR (alone).
///
/// # Errors
/// An [`ImageError`] naming the file.
pub fn write_exr(path: &Path, w: u32, h: u32, rgb: &[[f32; 3]]) -> Result<(), ImageError> {
    let bytes = encode_exr(w, h, rgb)
        .map_err(|e| ImageError(format!("writing {}: {e}", path.display())))?;
    atomic_write_bytes(path, &bytes)
}
