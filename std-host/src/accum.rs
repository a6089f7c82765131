//! Exact per-pixel sums of a render, and the accumulation file that carries them between
//! processes and machines (`docs/accumulation.md`).
//!
//! **Why fixed point.** An iteration's image is a function of (seed, iteration) alone, so a
//! render splits into ranges of iterations that any process can compute. Adding the ranges
//! back must give the bits of one render of all of them, in any grouping: a running `f64`
//! sum does not (`(a + b) + c` and `a + (b + c)` round differently). Each iteration's `f32`
//! pixel value is therefore converted to an integer number of 2⁻⁸⁰ units
//! ([`FIXED_POINT_BITS`]) and added in `i128`: integer addition is associative, so the sum of
//! parts is the sum of the whole, bit for bit. The conversion is exact for every |x| ≥ 2⁻⁵⁷
//! (an `f32` has 24 significant bits; smaller values are rounded to the nearest unit, an
//! absolute error below 10⁻²⁴) and a channel's sum holds up to 2⁴⁷ ≈ 1.4·10¹⁴. A value that
//! does not fit (NaN, ∞, a single iteration above 2⁴⁶) is clamped, counted in
//! [`Accumulation::clamped`] and reported; the canonical scenes never come near.
//!
//! The mean image is `f32(f64(sum) · 2⁻⁸⁰ · (1/n))`: the correctly rounded mean of the exact
//! sum (for one iteration, the iteration's own bits).
//!
//! **The file** (`NAME.accum`): an 8-byte magic, the format version and the length of a JSON
//! header (little-endian `u32`s), the header ([`AccumHeader`]: the settings fingerprint, the
//! iteration ranges, counts), the sums as little-endian `i128` (the even-iteration half, then
//! the odd one; row-major; RGB), and a SHA-256 of everything before it. Reads are bounded
//! and validated ([`read_accum`]): a truncated, foreign or corrupt file is an [`AccumError`]
//! naming the file, never a wrong image.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::render::{
    Method, RenderSettings, continuation_name, method_name, strategy_name, weights_name,
};
use crate::scene::Scene;

/// The sums count units of 2^-`FIXED_POINT_BITS`.
pub const FIXED_POINT_BITS: u32 = 80;

/// 2^80 as an `f64` (exact).
const SCALE: f64 = (1u128 << FIXED_POINT_BITS) as f64;

/// 2^-80 as an `f64` (exact).
const UNIT: f64 = 1.0 / SCALE;

/// The largest magnitude one iteration may add (2^126 units = 2^46): two of them never
/// overflow an `i128`.
const MAX_ADDEND: f64 = (1u128 << 126) as f64;

/// The first bytes of every accumulation file.
pub const MAGIC: [u8; 8] = *b"BDPMACC\n";

/// The format version this binary writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// The `format` field of the header.
pub const FORMAT_NAME: &str = "bdpm-accumulation";

/// The largest header read (JSON): 1 MiB.
pub const MAX_HEADER_BYTES: u32 = 1 << 20;

/// The most pixels an accumulation file may hold (as an EXR: 2^26).
pub const MAX_ACCUM_PIXELS: u64 = crate::image_io::MAX_EXR_PIXELS as u64;

/// Bytes per pixel of the sums: two halves × RGB × `i128`.
pub const BYTES_PER_ACCUM_PIXEL: u64 = 2 * 3 * 16;

/// The largest accumulation file read: its header, [`MAX_ACCUM_PIXELS`] pixels and the
/// checksum.
pub const MAX_ACCUM_FILE_BYTES: u64 =
    16 + MAX_HEADER_BYTES as u64 + MAX_ACCUM_PIXELS * BYTES_PER_ACCUM_PIXEL + 32;

/// A half-open range `[start, end)` of global iteration indices.
pub type IterRange = [u32; 2];

/// The exact per-pixel sums of the iterations of some ranges, kept apart by the parity of
/// the global iteration index (the split-half estimate's two half-images).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Accumulation {
    width: u32,
    height: u32,
    /// Sorted, disjoint, non-empty ranges accumulated so far.
    ranges: Vec<IterRange>,
    /// The range a render adds to: starts at `next`.
    next: u32,
    halves: [Vec<[i128; 3]>; 2],
    clamped: u64,
}

/// `x` in units of 2^-80, and whether it had to be clamped.
fn to_fixed(x: f32) -> (i128, bool) {
    let v = f64::from(x) * SCALE;
    if v.is_nan() {
        (0, true)
    } else if v.abs() > MAX_ADDEND {
        (MAX_ADDEND.copysign(v) as i128, true)
    } else {
        (v.round_ties_even() as i128, false)
    }
}

/// Units of 2^-80 as an `f64` (rounded to nearest).
fn to_f64(v: i128) -> f64 {
    v as f64 * UNIT
}

/// Iterations with an even and an odd index in `r`.
fn parity_counts(r: IterRange) -> [u32; 2] {
    let n = r[1].saturating_sub(r[0]);
    let first_odd = r[0] % 2;
    let (a, b) = (n.div_ceil(2), n / 2);
    if first_odd == 0 { [a, b] } else { [b, a] }
}

impl Accumulation {
    /// Empty sums for a `width × height` image whose next iteration is `start`.
    pub fn new(width: u32, height: u32, start: u32) -> Self {
        let npix = width as usize * height as usize;
        Self {
            width,
            height,
            ranges: Vec::new(),
            next: start,
            halves: [vec![[0; 3]; npix], vec![[0; 3]; npix]],
            clamped: 0,
        }
    }

    /// Width.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The ranges of global iterations accumulated (sorted, disjoint).
    pub fn ranges(&self) -> &[IterRange] {
        &self.ranges
    }

    /// The global index of the next iteration [`Self::add_iteration`] expects.
    pub fn next(&self) -> u32 {
        self.next
    }

    /// Iterations accumulated.
    pub fn count(&self) -> u32 {
        self.ranges.iter().map(|r| r[1] - r[0]).sum()
    }

    /// Iterations with an even and with an odd global index.
    pub fn parity_counts(&self) -> [u32; 2] {
        self.ranges.iter().fold([0, 0], |acc, &r| {
            let c = parity_counts(r);
            [acc[0] + c[0], acc[1] + c[1]]
        })
    }

    /// Values clamped so far (not finite, or beyond the fixed-point range).
    pub fn clamped(&self) -> u64 {
        self.clamped
    }

    /// Adds iteration [`Self::next`]'s image (`width × height`, row-major), exactly.
    ///
    /// # Panics
    /// Never; an image of the wrong size adds its first `width × height` pixels (the driver
    /// always passes the right size).
    pub fn add_iteration(&mut self, image: &[[f32; 3]]) {
        let t = self.next;
        let half = &mut self.halves[(t % 2) as usize];
        let mut clamped = 0u64;
        for (h, p) in half.iter_mut().zip(image) {
            for c in 0..3 {
                let (q, clamp) = to_fixed(p[c]);
                let (s, over) = h[c].overflowing_add(q);
                h[c] = if over { h[c].saturating_add(q) } else { s };
                clamped += u64::from(clamp || over);
            }
        }
        self.clamped += clamped;
        match self.ranges.last_mut() {
            Some(r) if r[1] == t => r[1] = t + 1,
            _ => self.ranges.push([t, t + 1]),
        }
        self.next = t + 1;
    }

    /// Adds `other`'s sums and ranges (same size, disjoint ranges: checked by the caller,
    /// [`crate::cluster::merge_parts`]). Integer addition: any order gives the same bits.
    pub fn absorb(&mut self, other: &Self) {
        for (mine, theirs) in self.halves.iter_mut().zip(&other.halves) {
            for (a, b) in mine.iter_mut().zip(theirs) {
                for c in 0..3 {
                    let (s, over) = a[c].overflowing_add(b[c]);
                    a[c] = if over { a[c].saturating_add(b[c]) } else { s };
                    self.clamped += u64::from(over);
                }
            }
        }
        self.clamped += other.clamped;
        self.ranges.extend_from_slice(&other.ranges);
        self.ranges.sort_unstable();
        let mut merged: Vec<IterRange> = Vec::with_capacity(self.ranges.len());
        for r in self.ranges.drain(..) {
            match merged.last_mut() {
                Some(m) if m[1] == r[0] => m[1] = r[1],
                _ => merged.push(r),
            }
        }
        self.ranges = merged;
        self.next = self.ranges.last().map_or(self.next, |r| r[1]);
    }

    /// The sum of a pixel's channel over both halves, as an `f64`.
    fn sum_at(&self, i: usize, c: usize) -> f64 {
        to_f64(self.halves[0][i][c].saturating_add(self.halves[1][i][c]))
    }

    /// Per-pixel sums over every iteration, as `f64`.
    pub fn sum_f64(&self) -> Vec<[f64; 3]> {
        (0..self.halves[0].len())
            .map(|i| [0, 1, 2].map(|c| self.sum_at(i, c)))
            .collect()
    }

    /// Per-pixel sums of the even- and the odd-indexed iterations, as `f64`.
    pub fn half_sums_f64(&self) -> [Vec<[f64; 3]>; 2] {
        self.halves
            .clone()
            .map(|h| h.iter().map(|p| p.map(to_f64)).collect())
    }

    /// The mean image: `f32(f64(sum) · 2⁻⁸⁰ · (1/n))` per channel (zero when empty). The
    /// same function of the same sums wherever they were added, so a merged image has the
    /// bits of the single render.
    pub fn mean_image(&self) -> Vec<[f32; 3]> {
        let inv = 1.0 / f64::from(self.count().max(1));
        (0..self.halves[0].len())
            .map(|i| [0, 1, 2].map(|c| (self.sum_at(i, c) * inv) as f32))
            .collect()
    }

    /// The split-half RMSE estimate of the mean image ([`crate::report`]): `None` unless
    /// both halves have an iteration.
    pub fn split_half_rmse(&self, window: Option<crate::report::Window>) -> Option<f64> {
        let [n_a, n_b] = self.parity_counts().map(f64::from);
        if n_a < 1.0 || n_b < 1.0 {
            return None;
        }
        let w = self.width;
        let win = window.unwrap_or(crate::report::Window {
            x0: 0,
            y0: 0,
            x1: w,
            y1: self.height,
        });
        let (mut sq, mut n) = (0.0f64, 0usize);
        for y in win.y0..win.y1 {
            for x in win.x0..win.x1 {
                let i = (y * w + x) as usize;
                let (Some(a), Some(b)) = (self.halves[0].get(i), self.halves[1].get(i)) else {
                    continue;
                };
                for c in 0..3 {
                    let d = to_f64(a[c]) / n_a - to_f64(b[c]) / n_b;
                    sq += d * d;
                    n += 1;
                }
            }
        }
        let mean_sq = sq / n.max(1) as f64;
        Some((mean_sq / ((n_a + n_b) * (1.0 / n_a + 1.0 / n_b))).sqrt())
    }
}

/// Everything that changes an image's bits, as the accumulation file records it: parts
/// whose fingerprints differ in any field are never added.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fingerprint {
    /// The crate version of the binary.
    pub bdpm_version: String,
    /// Target and SIMD features the binary was compiled for ([`build_target`]).
    pub target: String,
    /// The scene's name.
    pub scene: String,
    /// SHA-256 of the scene's content ([`scene_hash`]).
    pub scene_hash: String,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// `bdpm` or `pt`.
    pub method: String,
    /// BDD M.
    pub bdd: u32,
    /// Gather radius r_0.
    pub radius: f32,
    /// Radius reduction exponent.
    pub alpha: f32,
    /// Light paths per iteration.
    pub light_paths: u64,
    /// Samples per pixel per iteration.
    pub spp: u32,
    /// Seed of every stream.
    pub seed: u64,
    /// `nee` or `photons`.
    pub direct: String,
    /// BVH build preset.
    pub quality: String,
    /// The strategy as `--strategy` names it.
    pub strategy: String,
    /// Frozen-map light paths as given (0: default).
    pub frozen_paths: u64,
    /// Frozen-map radius as given (0: default).
    pub frozen_radius: f32,
    /// Seed of the pilot pass (`None`: the seed).
    pub frozen_seed: Option<u64>,
    /// `--continuation` as it reads back.
    pub continuation: String,
    /// `--weights`.
    pub weights: String,
}

/// The names `--quality` takes.
const QUALITIES: [(crate::accel::BuildQuality, &str); 6] = {
    use crate::accel::BuildQuality as Q;
    [
        (Q::Fastest, "fastest"),
        (Q::VeryFast, "very-fast"),
        (Q::Fast, "fast"),
        (Q::Medium, "medium"),
        (Q::Slow, "slow"),
        (Q::VerySlow, "very-slow"),
    ]
};

/// The target and the SIMD features this binary was compiled for (images are bit-identical
/// only between builds of the same ISA).
pub fn build_target() -> String {
    crate::isa::compiled()
}

/// SHA-256 (hex) of what a scene renders: its description without the `[render]` defaults
/// (camera, materials, meshes, spheres, lights, as JSON) and the triangles, shading normals
/// and material indices actually built (so an edited OBJ changes it too).
pub fn scene_hash(scene: &Scene) -> String {
    let mut desc = scene.desc.clone();
    desc.render = Default::default();
    let mut h = Sha256::new();
    // Serialising plain data to JSON cannot fail; an empty string would still hash the
    // geometry below.
    h.update(serde_json::to_vec(&desc).unwrap_or_default());
    h.update(bytemuck::cast_slice::<_, u8>(&scene.triangles));
    h.update(bytemuck::cast_slice::<_, u8>(&scene.normals));
    h.update(bytemuck::cast_slice::<_, u8>(&scene.material));
    hex(&h.finalize())
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

impl Fingerprint {
    /// The fingerprint of rendering `scene` with `s`.
    pub fn new(scene: &Scene, s: &RenderSettings) -> Self {
        Self {
            bdpm_version: env!("CARGO_PKG_VERSION").into(),
            target: build_target(),
            scene: scene.desc.name.clone(),
            scene_hash: scene_hash(scene),
            width: scene.desc.camera.width,
            height: scene.desc.camera.height,
            method: method_name(s.method).into(),
            bdd: s.bdd,
            radius: s.radius,
            alpha: s.alpha,
            light_paths: s.light_paths,
            spp: s.samples_per_pixel,
            seed: s.seed,
            direct: match s.area_direct {
                bdpm_core::transport::AreaDirect::Nee => "nee".into(),
                bdpm_core::transport::AreaDirect::Photons => "photons".into(),
            },
            quality: QUALITIES
                .iter()
                .find(|(q, _)| *q == s.quality)
                .map_or("medium", |(_, n)| n)
                .into(),
            strategy: strategy_name(s.strategy),
            frozen_paths: s.frozen_paths,
            frozen_radius: s.frozen_radius,
            frozen_seed: s.frozen_seed,
            continuation: continuation_name(s.continuation),
            weights: weights_name(s.weights).into(),
        }
    }

    /// The fields that differ from `other`, as `field: mine vs theirs`.
    pub fn differences(&self, other: &Self) -> Vec<String> {
        let (Ok(serde_json::Value::Object(a)), Ok(serde_json::Value::Object(b))) =
            (serde_json::to_value(self), serde_json::to_value(other))
        else {
            return vec!["(unreadable fingerprint)".into()];
        };
        a.iter()
            .filter_map(|(k, v)| {
                let w = b.get(k).unwrap_or(&serde_json::Value::Null);
                (v != w).then(|| format!("{k}: {v} vs {w}"))
            })
            .collect()
    }

    /// The render settings it records (one thread, an iteration budget of `end`), for
    /// `--resume`.
    ///
    /// # Errors
    /// [`AccumError::Field`] naming the field whose value this binary does not know.
    pub fn settings(&self, path: &Path, end: u32) -> Result<RenderSettings, AccumError> {
        let field = |field: &'static str, value: &str| AccumError::Field {
            path: path.to_path_buf(),
            field,
            value: value.to_string(),
        };
        let method = match self.method.as_str() {
            "bdpm" => Method::Bdpm,
            "pt" => Method::PathTracer,
            m => return Err(field("method", m)),
        };
        let area_direct = match self.direct.as_str() {
            "nee" => bdpm_core::transport::AreaDirect::Nee,
            "photons" => bdpm_core::transport::AreaDirect::Photons,
            d => return Err(field("direct", d)),
        };
        let quality = QUALITIES
            .iter()
            .find(|(_, n)| *n == self.quality)
            .map(|(q, _)| *q)
            .ok_or_else(|| field("quality", &self.quality))?;
        let s = RenderSettings {
            method,
            bdd: self.bdd,
            radius: self.radius,
            alpha: self.alpha,
            light_paths: self.light_paths,
            samples_per_pixel: self.spp,
            iterations: Some(end),
            time: None,
            threads: 1,
            seed: self.seed,
            area_direct,
            quality,
            strategy: crate::render::parse_strategy(&self.strategy)
                .map_err(|_| field("strategy", &self.strategy))?,
            frozen_paths: self.frozen_paths,
            frozen_radius: self.frozen_radius,
            frozen_seed: self.frozen_seed,
            continuation: crate::render::parse_continuation(&self.continuation)
                .map_err(|_| field("continuation", &self.continuation))?,
            weights: crate::render::parse_weights(&self.weights)
                .map_err(|_| field("weights", &self.weights))?,
        };
        s.validate().map_err(|e| AccumError::Field {
            path: path.to_path_buf(),
            field: "settings",
            value: e.to_string(),
        })?;
        Ok(s)
    }
}

/// How the sums are laid out after the header.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataLayout {
    /// Always `i128-le`.
    pub encoding: String,
    /// Always [`FIXED_POINT_BITS`].
    pub fixed_point_bits: u32,
    /// Always `even,odd x rows x columns x rgb`.
    pub layout: String,
    /// Bytes of the sums: width × height × [`BYTES_PER_ACCUM_PIXEL`].
    pub bytes: u64,
}

const ENCODING: &str = "i128-le";
const LAYOUT: &str = "even,odd x rows x columns x rgb";

/// Which part of a larger render a file is (`--part K/N`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartOf {
    /// K, 1-based.
    pub index: u32,
    /// N.
    pub count: u32,
    /// The whole render's iterations, split into N equal ranges.
    pub whole: IterRange,
}

/// The JSON header of an accumulation file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AccumHeader {
    /// [`FORMAT_NAME`].
    pub format: String,
    /// [`FORMAT_VERSION`].
    pub version: u32,
    /// What was rendered.
    pub fingerprint: Fingerprint,
    /// Where the scene came from (`builtin:NAME` or the file's path), for `--resume`.
    pub scene_source: String,
    /// The global iterations in the sums (sorted, disjoint).
    pub ranges: Vec<IterRange>,
    /// The iterations this file was meant to hold (a part's range; a render's
    /// `0..iterations`); `None` for a render with a time budget only.
    pub target: Option<IterRange>,
    /// Which part of a split render it is, if any.
    pub part: Option<PartOf>,
    /// Light paths traced for the sums.
    pub light_paths: u64,
    /// Camera samples traced for the sums.
    pub camera_samples: u64,
    /// Values clamped into the fixed-point range.
    pub clamped: u64,
    /// Wall seconds spent rendering the sums (summed over sessions and parts).
    pub wall_seconds: f64,
    /// CPU seconds spent (summed likewise).
    pub cpu_seconds: f64,
    /// The last session stopped on a signal.
    pub interrupted: bool,
    /// A merge of an incomplete set (`--allow-gaps`): these ranges of the whole are missing.
    pub missing: Vec<IterRange>,
    /// How the sums follow.
    pub data: DataLayout,
}

impl AccumHeader {
    /// A header for `acc` rendered with `fingerprint` from `scene_source`.
    pub fn new(fingerprint: Fingerprint, scene_source: &str, acc: &Accumulation) -> Self {
        Self {
            format: FORMAT_NAME.into(),
            version: FORMAT_VERSION,
            fingerprint,
            scene_source: scene_source.into(),
            ranges: acc.ranges.clone(),
            target: None,
            part: None,
            light_paths: 0,
            camera_samples: 0,
            clamped: acc.clamped,
            wall_seconds: 0.0,
            cpu_seconds: 0.0,
            interrupted: false,
            missing: Vec::new(),
            data: DataLayout {
                encoding: ENCODING.into(),
                fixed_point_bits: FIXED_POINT_BITS,
                layout: LAYOUT.into(),
                bytes: u64::from(acc.width) * u64::from(acc.height) * BYTES_PER_ACCUM_PIXEL,
            },
        }
    }

    /// The iterations still to render to reach [`Self::target`] (none when complete or
    /// without a target).
    pub fn remaining(&self) -> Option<IterRange> {
        let t = self.target?;
        let next = self.ranges.last().map_or(t[0], |r| r[1]);
        (next < t[1]).then_some([next, t[1]])
    }
}

/// An accumulation file read back.
#[derive(Clone, Debug, PartialEq)]
pub struct AccumFile {
    /// Its header.
    pub header: AccumHeader,
    /// Its sums.
    pub sums: Accumulation,
}

/// Why an accumulation file could not be read or written; every variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AccumError {
    /// It could not be read (missing, not a file, too large).
    #[error(transparent)]
    Input(#[from] crate::input::InputError),
    /// It does not start with the magic bytes.
    #[error("{}: not a bdpm accumulation file ({what})", path.display())]
    Foreign {
        /// The file.
        path: PathBuf,
        /// What it looks like instead.
        what: &'static str,
    },
    /// A format version this binary does not read.
    #[error(
        "{}: accumulation format version {version}, this binary reads version {FORMAT_VERSION}",
        path.display()
    )]
    Version {
        /// The file.
        path: PathBuf,
        /// Its version.
        version: u32,
    },
    /// Shorter (or longer) than its header says.
    #[error("{}: truncated or padded: {actual} bytes, its header says {expected}", path.display())]
    Length {
        /// The file.
        path: PathBuf,
        /// Its length.
        actual: u64,
        /// The length its header implies.
        expected: u64,
    },
    /// Shorter than its own header.
    #[error(
        "{}: truncated: {actual} bytes, shorter than its {needed}-byte header and checksum",
        path.display()
    )]
    TruncatedHeader {
        /// The file.
        path: PathBuf,
        /// Its length.
        actual: u64,
        /// Bytes of the fixed part, the header and the checksum.
        needed: u64,
    },
    /// The header is not valid JSON of the format.
    #[error("{}: corrupt header: {source}", path.display())]
    Header {
        /// The file.
        path: PathBuf,
        /// serde_json's error.
        #[source]
        source: serde_json::Error,
    },
    /// A header field holds a value the format does not allow.
    #[error("{}: header field {field}: {value}", path.display())]
    Field {
        /// The file.
        path: PathBuf,
        /// The field.
        field: &'static str,
        /// The value and what is wrong with it.
        value: String,
    },
    /// The checksum does not match the content.
    #[error("{}: corrupt: its SHA-256 does not match its content", path.display())]
    Checksum {
        /// The file.
        path: PathBuf,
    },
}

/// The bytes of an accumulation file of `header` and `sums` (`header.ranges`, `clamped` and
/// `data` are taken from `sums`).
pub fn encode_accum(header: &AccumHeader, sums: &Accumulation) -> Vec<u8> {
    let mut header = header.clone();
    header.ranges = sums.ranges.clone();
    header.clamped = sums.clamped;
    header.data.bytes = u64::from(sums.width) * u64::from(sums.height) * BYTES_PER_ACCUM_PIXEL;
    // The header is plain data: serialising it cannot fail.
    let json = serde_json::to_vec_pretty(&header).unwrap_or_default();
    let data_len = sums.halves[0].len() * 2 * 3 * 16;
    let mut out = Vec::with_capacity(16 + json.len() + data_len + 32);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(&json);
    for half in &sums.halves {
        for p in half {
            for c in p {
                out.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
    let digest = Sha256::digest(&out);
    out.extend_from_slice(&digest);
    out
}

/// Reads and validates an accumulation file (bounded: [`MAX_ACCUM_FILE_BYTES`]).
///
/// # Errors
/// An [`AccumError`] naming the file: unreadable, foreign, another version, truncated,
/// a corrupt header or checksum, or a header field out of range.
pub fn read_accum(path: &Path) -> Result<AccumFile, AccumError> {
    let bytes = crate::input::read_bounded(path, MAX_ACCUM_FILE_BYTES, "accumulation file")?;
    decode_accum(path, &bytes)
}

/// [`read_accum`] on bytes already read; `path` names them in errors.
///
/// # Errors
/// As [`read_accum`].
pub fn decode_accum(path: &Path, bytes: &[u8]) -> Result<AccumFile, AccumError> {
    let p = || path.to_path_buf();
    if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
        let what = if bytes.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
            "an EXR image"
        } else if bytes.starts_with(b"\x89PNG") {
            "a PNG image"
        } else if bytes.len() < MAGIC.len() && MAGIC.starts_with(bytes) {
            "truncated before its magic bytes"
        } else {
            "wrong magic bytes"
        };
        return Err(AccumError::Foreign { path: p(), what });
    }
    let word = |at: usize| -> Option<u32> {
        let b = bytes.get(at..at + 4)?;
        Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    let short = |expected: u64| AccumError::Length {
        path: p(),
        actual: bytes.len() as u64,
        expected,
    };
    let version = word(8).ok_or_else(|| short(16))?;
    if version != FORMAT_VERSION {
        return Err(AccumError::Version { path: p(), version });
    }
    let hlen = word(12).ok_or_else(|| short(16))?;
    if hlen > MAX_HEADER_BYTES {
        return Err(AccumError::Field {
            path: p(),
            field: "header length",
            value: format!("{hlen} bytes, more than {MAX_HEADER_BYTES}"),
        });
    }
    let hend = 16 + hlen as usize;
    let json = bytes
        .get(16..hend)
        .ok_or_else(|| AccumError::TruncatedHeader {
            path: p(),
            actual: bytes.len() as u64,
            needed: hend as u64 + 32,
        })?;
    let header: AccumHeader =
        serde_json::from_slice(json).map_err(|source| AccumError::Header { path: p(), source })?;
    validate_header(path, &header)?;
    let fp = &header.fingerprint;
    let npix = u64::from(fp.width) * u64::from(fp.height);
    let expected = hend as u64 + npix * BYTES_PER_ACCUM_PIXEL + 32;
    if bytes.len() as u64 != expected {
        return Err(short(expected));
    }
    let body = bytes.len() - 32;
    if Sha256::digest(&bytes[..body])[..] != bytes[body..] {
        return Err(AccumError::Checksum { path: p() });
    }
    let mut sums = Accumulation::new(fp.width, fp.height, 0);
    let mut at = hend;
    for half in &mut sums.halves {
        for px in half.iter_mut() {
            for c in px.iter_mut() {
                let mut b = [0u8; 16];
                b.copy_from_slice(&bytes[at..at + 16]);
                *c = i128::from_le_bytes(b);
                at += 16;
            }
        }
    }
    sums.ranges = header.ranges.clone();
    sums.next = header
        .ranges
        .last()
        .map_or_else(|| header.target.map_or(0, |t| t[0]), |r| r[1]);
    sums.clamped = header.clamped;
    Ok(AccumFile { header, sums })
}

fn validate_header(path: &Path, h: &AccumHeader) -> Result<(), AccumError> {
    let bad = |field: &'static str, value: String| AccumError::Field {
        path: path.to_path_buf(),
        field,
        value,
    };
    if h.format != FORMAT_NAME {
        return Err(bad(
            "format",
            format!("'{}', expected '{FORMAT_NAME}'", h.format),
        ));
    }
    if h.version != FORMAT_VERSION {
        return Err(bad("version", h.version.to_string()));
    }
    let fp = &h.fingerprint;
    let npix = u64::from(fp.width) * u64::from(fp.height);
    if npix == 0 || npix > MAX_ACCUM_PIXELS {
        return Err(bad(
            "fingerprint.width/height",
            format!(
                "{}x{}: expected 1 to {MAX_ACCUM_PIXELS} pixels",
                fp.width, fp.height
            ),
        ));
    }
    let d = &h.data;
    if d.encoding != ENCODING || d.fixed_point_bits != FIXED_POINT_BITS || d.layout != LAYOUT {
        return Err(bad(
            "data",
            format!(
                "{} / {} bits / {}: this binary reads {ENCODING} / {FIXED_POINT_BITS} bits / {LAYOUT}",
                d.encoding, d.fixed_point_bits, d.layout
            ),
        ));
    }
    if d.bytes != npix * BYTES_PER_ACCUM_PIXEL {
        return Err(bad(
            "data.bytes",
            format!("{}, expected {}", d.bytes, npix * BYTES_PER_ACCUM_PIXEL),
        ));
    }
    let mut prev_end = 0u32;
    for (i, r) in h.ranges.iter().enumerate() {
        if r[0] >= r[1] || (i > 0 && r[0] <= prev_end) {
            return Err(bad(
                "ranges",
                format!(
                    "{:?}: expected sorted, disjoint, non-empty ranges",
                    h.ranges
                ),
            ));
        }
        prev_end = r[1];
    }
    for (field, r) in [
        ("target", h.target),
        ("part.whole", h.part.map(|p| p.whole)),
    ] {
        if let Some(r) = r
            && r[0] > r[1]
        {
            return Err(bad(field, format!("{r:?}: start after end")));
        }
    }
    if let Some(p) = h.part
        && (p.count == 0 || p.index == 0 || p.index > p.count)
    {
        return Err(bad(
            "part",
            format!("{}/{}: expected 1 <= K <= N", p.index, p.count),
        ));
    }
    if !(h.wall_seconds.is_finite() && h.cpu_seconds.is_finite()) {
        return Err(bad("wall_seconds/cpu_seconds", "not finite".into()));
    }
    Ok(())
}

/// Formats ranges as `A..B, C..D`.
pub fn ranges_text(ranges: &[IterRange]) -> String {
    ranges
        .iter()
        .map(|r| format!("{}..{}", r[0], r[1]))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_point_is_exact_and_associative() {
        let vals = [1.0f32, 1e-7, 3.5e6, 0.1, 7.0e-12, 2.0f32.powi(-57), 123.456];
        for &v in &vals {
            let (q, c) = to_fixed(v);
            assert!(!c);
            assert_eq!((to_f64(q)) as f32, v);
        }
        let mut a = Accumulation::new(1, 1, 0);
        for &v in &vals {
            a.add_iteration(&[[v, -v, 0.0]]);
        }
        let mut b = Accumulation::new(1, 1, 0);
        b.add_iteration(&[[vals[0], -vals[0], 0.0]]);
        b.add_iteration(&[[vals[1], -vals[1], 0.0]]);
        let mut c = Accumulation::new(1, 1, 2);
        for &v in &vals[2..] {
            c.add_iteration(&[[v, -v, 0.0]]);
        }
        c.absorb(&b);
        assert_eq!(a, c);
        assert_eq!(a.parity_counts(), [4, 3]);
        assert_eq!(parity_counts([3, 6]), [1, 2]);
    }

    #[test]
    fn non_finite_values_are_clamped_and_counted() {
        let mut a = Accumulation::new(1, 1, 0);
        a.add_iteration(&[[f32::NAN, f32::INFINITY, 1.0]]);
        assert_eq!(a.clamped(), 2);
        assert_eq!(a.mean_image()[0][2], 1.0);
    }
}
