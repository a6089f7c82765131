//! Image output: linear float RGB EXR (through `exr`) and an 8-bit sRGB PNG preview (through
//! `png`), encoded in memory and written through [`crate::output::OutputSet`] (a fresh
//! temporary, then a rename), so an interrupted or failed write never leaves a truncated
//! file in place of a good one. EXR input is bounded: the header is checked before the
//! pixels are decoded.

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use crate::input::InputError;
use crate::output::{OutputError, OutputSet};

/// An image file could not be read or written; every variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ImageError {
    /// The file to read does not exist.
    #[error("reading {}: no such file", path.display())]
    Missing {
        /// The file.
        path: PathBuf,
    },
    /// The bounded read refused or failed.
    #[error(transparent)]
    Read(#[from] InputError),
    /// The bytes are not an image [`read_exr_bytes`] reads.
    #[error("reading {}: {source}", path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// What is wrong with its bytes.
        #[source]
        source: ExrError,
    },
    /// The pixels could not be encoded.
    #[error("writing {}: {source}", path.display())]
    Encode {
        /// The file.
        path: PathBuf,
        /// What the encoder refused.
        #[source]
        source: EncodeError,
    },
    /// The file could not be written.
    #[error(transparent)]
    Write(#[from] OutputError),
}

/// Why [`read_exr_bytes`] refused bytes (without a file name: [`ImageError::Decode`] adds it).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExrError {
    /// The data ends early.
    #[error("the file is truncated")]
    Truncated(#[source] std::io::Error),
    /// `exr` could not read the data.
    #[error("cannot read it ({0})")]
    Unreadable(#[source] std::io::Error),
    /// A valid EXR using a feature `exr` does not read.
    #[error("unsupported EXR feature ({0})")]
    Unsupported(Cow<'static, str>),
    /// Not an EXR, corrupt, or without R, G and B channels.
    #[error("not a valid EXR or no RGB channels ({0})")]
    Invalid(Cow<'static, str>),
    /// Any other `exr` error.
    #[error(transparent)]
    Other(exr::error::Error),
    /// The header claims more than [`MAX_EXR_PIXELS`] pixels.
    #[error("the image is {width}x{height}, more than {MAX_EXR_PIXELS} pixels")]
    TooLarge {
        /// The claimed width.
        width: usize,
        /// The claimed height.
        height: usize,
    },
    /// The header claims more chunks than the data can hold.
    #[error("not a valid EXR (the header claims {chunks} chunks; the file has {bytes} bytes)")]
    TooManyChunks {
        /// The claimed chunk count.
        chunks: usize,
        /// The size of the data.
        bytes: usize,
    },
}

impl From<exr::error::Error> for ExrError {
    fn from(e: exr::error::Error) -> Self {
        match e {
            exr::error::Error::Io(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
                Self::Truncated(io)
            }
            exr::error::Error::Io(io) => Self::Unreadable(io),
            exr::error::Error::NotSupported(m) => Self::Unsupported(m),
            exr::error::Error::Invalid(m) => Self::Invalid(m),
            other => Self::Other(other),
        }
    }
}

/// Why pixels could not be encoded ([`encode_png`], [`encode_exr`]).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EncodeError {
    /// The pixel count is not width × height.
    #[error("{pixels} pixels for a {width}x{height} image")]
    PixelCount {
        /// The pixels given.
        pixels: usize,
        /// The width.
        width: u32,
        /// The height.
        height: u32,
    },
    /// The PNG encoder failed.
    #[error(transparent)]
    Png(#[from] png::EncodingError),
    /// The EXR encoder failed.
    #[error(transparent)]
    Exr(#[from] exr::error::Error),
}

/// Writes `bytes` to `path` alone as a one-file [`OutputSet`] (a fresh temporary opened
/// with create-new, then a rename).
///
/// # Errors
/// An [`OutputError`] naming the file.
pub fn atomic_write_bytes(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let mut set = OutputSet::new();
    set.stage(path, bytes)?;
    set.commit()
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
        return Err(ImageError::Missing {
            path: path.to_path_buf(),
        });
    }
    let bytes = crate::input::read_bounded(path, crate::input::MAX_EXR_FILE_BYTES, "reading")?;
    read_exr_bytes(&bytes).map_err(|source| ImageError::Decode {
        path: path.to_path_buf(),
        source,
    })
}

/// The largest image [`read_exr_bytes`] decodes (pixels): a header claiming more is refused
/// before anything is allocated.
pub const MAX_EXR_PIXELS: usize = 1 << 26;

/// [`read_exr`] from bytes in memory; the error says what is wrong (without a file name).
///
/// # Errors
/// An [`ExrError`]: truncated, corrupt or unsupported data, no R, G and B channels, or a
/// header of more than [`MAX_EXR_PIXELS`] pixels.
pub fn read_exr_bytes(bytes: &[u8]) -> Result<RgbImage, ExrError> {
    use exr::prelude::*;
    let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(bytes), false)?;
    for h in meta.headers.iter() {
        let (w, hh) = (h.layer_size.width(), h.layer_size.height());
        if w.saturating_mul(hh) > MAX_EXR_PIXELS {
            return Err(ExrError::TooLarge {
                width: w,
                height: hh,
            });
        }
        // Every chunk has an 8-byte entry in the offset table: a header claiming more chunks
        // than the file can hold is corrupt — refused before `exr` sizes its offset table
        // from the claim.
        if h.chunk_count > bytes.len() / 8 {
            return Err(ExrError::TooManyChunks {
                chunks: h.chunk_count,
                bytes: bytes.len(),
            });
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
        .from_buffered(std::io::Cursor::new(bytes))?;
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

fn check_len(w: u32, h: u32, rgb: &[[f32; 3]]) -> Result<(), EncodeError> {
    if rgb.len() == (w as usize) * (h as usize) {
        Ok(())
    } else {
        Err(EncodeError::PixelCount {
            pixels: rgb.len(),
            width: w,
            height: h,
        })
    }
}

/// `rgb` (row-major, `w*h` linear RGB triples) encoded as an 8-bit sRGB PNG.
///
/// # Errors
/// An [`EncodeError`]: a size mismatch or an encoder error.
pub fn encode_png(w: u32, h: u32, rgb: &[[f32; 3]]) -> Result<Vec<u8>, EncodeError> {
    check_len(w, h, rgb)?;
    let bytes: Vec<u8> = rgb.iter().flat_map(|p| p.map(srgb8)).collect();
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut wr = enc.write_header()?;
    wr.write_image_data(&bytes)?;
    wr.finish()?;
    Ok(out)
}

/// `rgb` encoded as a linear float RGB EXR (written sequentially: `exr`'s parallel
/// compression emits blocks in completion order, so the same pixels would give different
/// file bytes run to run).
///
/// # Errors
/// An [`EncodeError`]: a size mismatch or an encoder error.
pub fn encode_exr(w: u32, h: u32, rgb: &[[f32; 3]]) -> Result<Vec<u8>, EncodeError> {
    check_len(w, h, rgb)?;
    use exr::prelude::*;
    let channels = SpecificChannels::rgb(|pos: Vec2<usize>| {
        let p = rgb[pos.y() * w as usize + pos.x()];
        (p[0], p[1], p[2])
    });
    let image = Image::from_channels((w as usize, h as usize), channels);
    let mut out = std::io::Cursor::new(Vec::new());
    image.write().non_parallel().to_buffered(&mut out)?;
    Ok(out.into_inner())
}

/// Writes `rgb` as an sRGB PNG (alone; a render stages its files in one [`OutputSet`]).
///
/// # Errors
/// An [`ImageError`] naming the file.
pub fn write_png(path: &Path, w: u32, h: u32, rgb: &[[f32; 3]]) -> Result<(), ImageError> {
    let bytes = encode_png(w, h, rgb).map_err(|source| ImageError::Encode {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(atomic_write_bytes(path, &bytes)?)
}

/// Writes `rgb` as a linear float RGB EXR (alone).
///
/// # Errors
/// An [`ImageError`] naming the file.
pub fn write_exr(path: &Path, w: u32, h: u32, rgb: &[[f32; 3]]) -> Result<(), ImageError> {
    let bytes = encode_exr(w, h, rgb).map_err(|source| ImageError::Encode {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(atomic_write_bytes(path, &bytes)?)
}
