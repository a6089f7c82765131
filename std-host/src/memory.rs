//! A memory estimate of a render, checked against a limit before anything large is
//! allocated (`--max-memory`; by default [`DEFAULT_FRACTION`] of the machine's physical
//! memory). A render that would not fit is refused with its estimate, part by part, and the
//! flag that raises the limit, instead of aborting in the allocator hours later.
//!
//! The estimate is a peak, not an average: per light-pass photon the driver holds the pass's
//! output, the split caustic/diffuse maps in bucket order and the grid blocks at once. The
//! photons per light path are measured by a probe of [`PROBE_PATHS`] paths in the pilot
//! domain (every kind stored: an upper bound of what a render stores).

use bdpm_core::photon::Photon;
use bdpm_core::rng::Domain;
use bdpm_core::transport::weight_cache::CacheSlot;
use bdpm_core::transport::{FrozenEntry, LightPathConfig};

use crate::render::{
    FROZEN_GROW_PATHS, FROZEN_MAX_FACTOR, Method, Prepared, RenderError, RenderSettings, Weights,
    trace_light_pass, weight_cache_slots,
};
use crate::scene::Scene;

/// The default limit as a fraction of physical memory.
pub const DEFAULT_FRACTION: f64 = 0.75;

/// The limit when physical memory cannot be read (not Linux): 8 GiB.
pub const FALLBACK_LIMIT: u64 = 8 << 30;

/// Light paths of the photons-per-path probe.
pub const PROBE_PATHS: u64 = 512;

/// Bytes per triangle held by the scene arrays, the core arrays and the BVH (with the
/// builder's temporaries).
pub const BYTES_PER_TRIANGLE: u64 = 320;

/// Bytes per pixel: the two exact halves (`i128` RGB each), the f32 iteration image and the
/// f32 mean.
pub const BYTES_PER_PIXEL: u64 = 2 * 3 * 16 + 12 + 12;

/// Peak bytes per photon of one light pass (pass output, split maps in bucket order, grid).
pub const BYTES_PER_PASS_PHOTON: u64 = 3 * std::mem::size_of::<Photon>() as u64 + 24;

/// Bytes per frozen photon (record, cache entry, grid).
pub const BYTES_PER_FROZEN_PHOTON: u64 =
    (std::mem::size_of::<Photon>() + std::mem::size_of::<FrozenEntry>()) as u64 + 24;

/// A size that does not parse, or a render over its memory limit.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MemoryError {
    /// Not a number with an optional unit.
    #[error("max-memory {text}: expected a size such as 512M or 8G")]
    NotASize {
        /// The text given.
        text: String,
        /// Why its number did not parse.
        #[source]
        source: std::num::ParseFloatError,
    },
    /// A unit other than B, K, M, G or T.
    #[error("max-memory {text}: unknown unit '{unit}' (K, M, G or T)")]
    UnknownUnit {
        /// The text given.
        text: String,
        /// Its unit (lower case).
        unit: String,
    },
    /// Less than one byte (or more than 2^63).
    #[error("max-memory {text}: expected a size of at least 1 byte")]
    OutOfRange {
        /// The text given.
        text: String,
    },
    /// The estimate exceeds the limit ([`Estimate::check`]).
    #[error(
        "the render needs about {} ({}), more than the memory limit {} ({limit_from}); raise it with --max-memory or lower what dominates",
        human(estimate.total()),
        estimate.parts_summary(),
        human(*limit)
    )]
    OverLimit {
        /// The estimate.
        estimate: Estimate,
        /// The limit in bytes.
        limit: u64,
        /// How the limit was chosen.
        limit_from: String,
    },
}

/// Physical memory in bytes (Linux `/proc/meminfo`), if known.
pub fn physical_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// The default limit and how it was chosen.
pub fn default_limit() -> (u64, String) {
    match physical_memory() {
        Some(m) => (
            (m as f64 * DEFAULT_FRACTION) as u64,
            format!(
                "{:.0} % of this machine's {}",
                DEFAULT_FRACTION * 100.0,
                human(m)
            ),
        ),
        None => (
            FALLBACK_LIMIT,
            "the default (physical memory unknown)".into(),
        ),
    }
}

/// `1234`, `512M`, `8G`, `1.5GiB`, … (binary units) in bytes.
///
/// # Errors
/// A [`MemoryError`] naming the text.
pub fn parse_size(text: &str) -> Result<u64, MemoryError> {
    let t = text.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let v: f64 = num.parse().map_err(|source| MemoryError::NotASize {
        text: text.into(),
        source,
    })?;
    let mult: u64 = match unit.trim().to_ascii_lowercase().as_str() {
        "" | "b" => 1,
        "k" | "kb" | "kib" => 1 << 10,
        "m" | "mb" | "mib" => 1 << 20,
        "g" | "gb" | "gib" => 1 << 30,
        "t" | "tb" | "tib" => 1 << 40,
        u => {
            return Err(MemoryError::UnknownUnit {
                text: text.into(),
                unit: u.into(),
            });
        }
    };
    let bytes = v * mult as f64;
    if !(bytes.is_finite() && bytes >= 1.0 && bytes < 2f64.powi(63)) {
        return Err(MemoryError::OutOfRange { text: text.into() });
    }
    Ok(bytes as u64)
}

/// `n` bytes in binary units.
pub fn human(n: u64) -> String {
    let n = n as f64;
    if n >= (1u64 << 30) as f64 {
        format!("{:.1} GiB", n / (1u64 << 30) as f64)
    } else if n >= (1u64 << 20) as f64 {
        format!("{:.1} MiB", n / (1u64 << 20) as f64)
    } else {
        format!("{:.0} KiB", n / 1024.0)
    }
}

/// A memory estimate, part by part.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Estimate {
    /// What and how many bytes.
    pub parts: Vec<(String, u64)>,
}

impl Estimate {
    /// The sum of the parts.
    pub fn total(&self) -> u64 {
        self.parts
            .iter()
            .fold(0u64, |a, (_, b)| a.saturating_add(*b))
    }

    /// The parts as `what SIZE, what SIZE, …`.
    pub fn parts_summary(&self) -> String {
        let parts: Vec<String> = self
            .parts
            .iter()
            .map(|(w, b)| format!("{w} {}", human(*b)))
            .collect();
        parts.join(", ")
    }

    /// `Ok` when the total fits `limit`.
    ///
    /// # Errors
    /// [`MemoryError::OverLimit`]: the estimate, its parts, the limit and the flag that
    /// raises it.
    pub fn check(&self, limit: u64, limit_from: &str) -> Result<(), MemoryError> {
        if self.total() <= limit {
            return Ok(());
        }
        Err(MemoryError::OverLimit {
            estimate: self.clone(),
            limit,
            limit_from: limit_from.into(),
        })
    }
}

/// What a render of `scene` needs before its BVH is built: scene and BVH, accumulators.
pub fn scene_estimate(scene: &Scene) -> Estimate {
    let tris = scene.triangles.len() as u64;
    let cam = &scene.desc.camera;
    let npix = u64::from(cam.width) * u64::from(cam.height);
    Estimate {
        parts: vec![
            (
                format!("scene and BVH ({tris} triangles)"),
                tris.saturating_mul(BYTES_PER_TRIANGLE),
            ),
            (
                format!("accumulators ({}x{} pixels)", cam.width, cam.height),
                npix.saturating_mul(BYTES_PER_PIXEL),
            ),
        ],
    }
}

/// [`scene_estimate`] plus the photons of one light pass and of the frozen map, from a probe
/// of the photons stored per light path.
///
/// # Errors
/// The probe's error.
pub fn render_estimate(
    prepared: &Prepared<'_>,
    s: &RenderSettings,
) -> Result<Estimate, RenderError> {
    let mut e = scene_estimate(prepared.scene);
    if s.method != Method::Bdpm {
        return Ok(e);
    }
    let per_path = prepared.with_view(|sv| {
        trace_light_pass(
            sv,
            &LightPathConfig::ALL,
            s.seed,
            Domain::Pilot,
            u32::MAX,
            PROBE_PATHS,
            1,
        )
        .map(|(p, _, _)| p.len() as f64 / PROBE_PATHS as f64)
    })??;
    let photons = |paths: u64| (paths as f64 * per_path).ceil() as u64;
    let n = photons(s.light_paths);
    e.parts.push((
        format!(
            "light pass ({} paths × {per_path:.2} photons)",
            s.light_paths
        ),
        n.saturating_mul(BYTES_PER_PASS_PHOTON),
    ));
    // CAMIS reads no frozen map (the render builds an empty one); balance and the optimal
    // strategies do.
    if !matches!(
        s.strategy,
        bdpm_core::mis::Strategy::Fixed | bdpm_core::mis::Strategy::Camis
    ) {
        let frozen_paths = if s.frozen_paths == 0 && s.frozen_radius == 0.0 {
            // The default frozen map may grow to 16 N, at most 2^17 paths (or N).
            ((s.light_paths as f64 * FROZEN_MAX_FACTOR) as u64)
                .min(FROZEN_GROW_PATHS.max(s.light_paths))
        } else {
            s.frozen_paths_used()
        };
        let f = photons(frozen_paths);
        e.parts.push((
            format!("frozen map ({frozen_paths} paths)"),
            f.saturating_mul(BYTES_PER_FROZEN_PHOTON),
        ));
        // The per-iteration origin cache of the diffuse photons.
        e.parts.push((
            "origin cache".into(),
            n.saturating_mul(std::mem::size_of::<FrozenEntry>() as u64),
        ));
        // The weight memo of `--weights cached`, sized as the render sizes it.
        if s.weights == Weights::Cached && s.strategy.uses_frozen_map() {
            let cam = &prepared.scene.desc.camera;
            let slots = weight_cache_slots(f, u64::from(cam.width) * u64::from(cam.height));
            e.parts.push((
                format!("weight memo ({slots} slots)"),
                (slots as u64).saturating_mul(std::mem::size_of::<CacheSlot>() as u64),
            ));
        }
    }
    Ok(e)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_units() {
        assert_eq!(parse_size("512M").unwrap(), 512 << 20);
        assert_eq!(parse_size("8G").unwrap(), 8 << 30);
        assert_eq!(parse_size("1.5GiB").unwrap(), 3 << 29);
        assert_eq!(parse_size("1000").unwrap(), 1000);
        assert!(parse_size("-1G").is_err());
        assert!(parse_size("8X").is_err());
        assert!(parse_size("").is_err());
    }

    #[test]
    fn an_estimate_over_the_limit_names_its_parts() {
        let e = Estimate {
            parts: vec![("a".into(), 3 << 30), ("b".into(), 1 << 20)],
        };
        assert!(e.check(4 << 30, "test").is_ok());
        let msg = e.check(1 << 30, "test").unwrap_err().to_string();
        assert!(
            msg.contains("3.0 GiB") && msg.contains("--max-memory"),
            "{msg}"
        );
    }
}
