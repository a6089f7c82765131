//! A render split across processes and machines (`docs/accumulation.md`): which global
//! iterations a process renders (`--iterations A..B`, `--part K/N`, `--part auto` from a
//! Slurm array or a Kubernetes Indexed Job), and the exact merge of the accumulation files
//! the parts write ([`merge_parts`], [`write_merge`]).
//!
//! A part is a function of the settings and its iteration range only: the keyed streams make
//! every iteration depend on (seed, iteration index), the radius on the global index, and the
//! frozen map of the mixed strategies on the seed (or `frozen_seed`) alone, so every part
//! builds the same one. The sums are exact integers ([`crate::accum`]), so the merge of any
//! split has the bits of the single render.

use std::path::{Path, PathBuf};

use crate::accum::{
    AccumError, AccumFile, AccumHeader, Accumulation, IterRange, encode_accum, ranges_text,
};
use crate::image_io::RgbImage;
use crate::report::{Checkpoint, errors};

/// A range or part that does not parse or does not fit.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PartError {
    /// `--iterations` is neither `N` nor `A..B`.
    #[error("--iterations '{text}': expected N (iterations 0..N) or A..B (0 <= A < B)")]
    Iterations {
        /// The text given.
        text: String,
    },
    /// `--part` is neither `K/N` nor `auto`.
    #[error("--part '{text}': expected K/N (1 <= K <= N) or auto")]
    Part {
        /// The text given.
        text: String,
    },
    /// More parts than iterations.
    #[error(
        "--part {index}/{count}: {count} parts of iterations {}..{} would leave parts empty (at most {} parts)",
        whole[0], whole[1], whole[1] - whole[0]
    )]
    TooManyParts {
        /// K.
        index: u32,
        /// N.
        count: u32,
        /// The iterations split.
        whole: IterRange,
    },
    /// `--part auto` outside an array job.
    #[error(
        "--part auto: no array index in the environment (SLURM_ARRAY_TASK_ID of a Slurm array job, or JOB_COMPLETION_INDEX of a Kubernetes Indexed Job)"
    )]
    NoArrayIndex,
    /// An environment variable `--part auto` reads does not hold a usable number.
    #[error("--part auto: {var}='{value}': {what}")]
    Env {
        /// The variable.
        var: &'static str,
        /// Its value.
        value: String,
        /// What was expected.
        what: &'static str,
    },
    /// A Kubernetes index without a count.
    #[error(
        "--part auto: JOB_COMPLETION_INDEX is set but not the number of parts: give --part-count N or set BDPM_PART_COUNT (the Job's completions)"
    )]
    NoPartCount,
}

/// Parses `--iterations`: `N` is `0..N`, `A..B` the global iterations A to B − 1.
///
/// # Errors
/// [`PartError::Iterations`] naming the text.
pub fn parse_iterations(text: &str) -> Result<IterRange, PartError> {
    let bad = || PartError::Iterations { text: text.into() };
    let num = |t: &str| t.trim().parse::<u32>().map_err(|_| bad());
    let r = match text.split_once("..") {
        Some((a, b)) => [num(a)?, num(b)?],
        None => [0, num(text)?],
    };
    if r[0] >= r[1] {
        return Err(bad());
    }
    Ok(r)
}

/// Part K of N (1-based K).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Part {
    /// K, 1 to N.
    pub index: u32,
    /// N.
    pub count: u32,
}

impl Part {
    /// The K-th of N equal ranges of `whole` (lengths differ by at most one):
    /// `[A + ⌊L(K−1)/N⌋, A + ⌊LK/N⌋)` with L = B − A.
    ///
    /// # Errors
    /// [`PartError::TooManyParts`] when N > L (a part would be empty).
    pub fn range(self, whole: IterRange) -> Result<IterRange, PartError> {
        let len = u64::from(whole[1] - whole[0]);
        if u64::from(self.count) > len {
            return Err(PartError::TooManyParts {
                index: self.index,
                count: self.count,
                whole,
            });
        }
        let at = |k: u32| whole[0] + (len * u64::from(k) / u64::from(self.count)) as u32;
        Ok([at(self.index - 1), at(self.index)])
    }
}

/// Parses `--part K/N` or `--part auto`; `auto` reads the array index from `env` (the
/// process environment in the CLI):
/// * Slurm: `SLURM_ARRAY_TASK_ID`, with `SLURM_ARRAY_TASK_MIN` (default 0),
///   `SLURM_ARRAY_TASK_STEP` (default 1) and `SLURM_ARRAY_TASK_COUNT`: K = (ID − MIN)/STEP + 1
///   of N = COUNT (`--part-count` overrides the count);
/// * Kubernetes Indexed Job: K = `JOB_COMPLETION_INDEX` + 1, N from `part_count`
///   (`--part-count`) or `BDPM_PART_COUNT`.
///
/// # Errors
/// A [`PartError`] naming the text or the variable.
pub fn parse_part(
    text: &str,
    part_count: Option<u32>,
    env: impl Fn(&str) -> Option<String>,
) -> Result<Part, PartError> {
    let part = if text == "auto" {
        auto_part(part_count, &env)?
    } else {
        let bad = || PartError::Part { text: text.into() };
        let (k, n) = text.split_once('/').ok_or_else(bad)?;
        let index = k.trim().parse::<u32>().map_err(|_| bad())?;
        let count = n.trim().parse::<u32>().map_err(|_| bad())?;
        Part { index, count }
    };
    if part.index == 0 || part.index > part.count {
        return Err(PartError::Part { text: text.into() });
    }
    Ok(part)
}

fn auto_part(
    part_count: Option<u32>,
    env: &impl Fn(&str) -> Option<String>,
) -> Result<Part, PartError> {
    let number = |var: &'static str, what: &'static str| -> Result<Option<u32>, PartError> {
        match env(var) {
            None => Ok(None),
            Some(v) => v
                .trim()
                .parse::<u32>()
                .map(Some)
                .map_err(|_| PartError::Env {
                    var,
                    value: v.clone(),
                    what,
                }),
        }
    };
    if let Some(id) = number("SLURM_ARRAY_TASK_ID", "expected a task index")? {
        let min = number("SLURM_ARRAY_TASK_MIN", "expected the smallest task index")?.unwrap_or(0);
        let step = number("SLURM_ARRAY_TASK_STEP", "expected the index step")?.unwrap_or(1);
        let count = match part_count {
            Some(n) => n,
            None => number("SLURM_ARRAY_TASK_COUNT", "expected the number of tasks")?.ok_or(
                PartError::Env {
                    var: "SLURM_ARRAY_TASK_COUNT",
                    value: String::new(),
                    what: "not set (give --part-count N)",
                },
            )?,
        };
        if id < min || step == 0 || !(id - min).is_multiple_of(step) {
            return Err(PartError::Env {
                var: "SLURM_ARRAY_TASK_ID",
                value: id.to_string(),
                what: "not MIN + k·STEP of SLURM_ARRAY_TASK_MIN/STEP",
            });
        }
        return Ok(Part {
            index: (id - min) / step + 1,
            count,
        });
    }
    if let Some(i) = number("JOB_COMPLETION_INDEX", "expected the completion index")? {
        let count = match part_count {
            Some(n) => n,
            None => number("BDPM_PART_COUNT", "expected the number of parts")?
                .ok_or(PartError::NoPartCount)?,
        };
        return Ok(Part {
            index: i.saturating_add(1),
            count,
        });
    }
    Err(PartError::NoArrayIndex)
}

/// Why a set of parts cannot be merged; every variant names the files.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MergeError {
    /// No part given.
    #[error("merge: no parts given")]
    NoParts,
    /// A part could not be read.
    #[error(transparent)]
    Read(#[from] AccumError),
    /// A part was rendered from another scene or with other settings.
    #[error(
        "{}: rendered differently from {} ({differences}); parts of different renders are never added",
        file.display(), first.display()
    )]
    Mismatch {
        /// The part.
        file: PathBuf,
        /// The first part.
        first: PathBuf,
        /// `field: value vs value`, comma separated.
        differences: String,
    },
    /// Two parts hold some of the same iterations.
    #[error(
        "{} ({}) and {} ({}) overlap: iterations {} would be added twice",
        file.display(), ranges_text(&[*range]), other.display(), ranges_text(&[*other_range]),
        ranges_text(&[*common])
    )]
    Overlap {
        /// A part.
        file: PathBuf,
        /// Its range.
        range: IterRange,
        /// The other part.
        other: PathBuf,
        /// Its range.
        other_range: IterRange,
        /// The iterations in both.
        common: IterRange,
    },
    /// Two parts hold the same iterations (a file given twice, or a part rendered twice).
    #[error(
        "{} and {} both hold iterations {}: {}",
        other.display(), file.display(), ranges_text(&[*range]),
        if file == other { "the same file is given twice" } else { "the same part twice?" }
    )]
    Repeated {
        /// A part.
        file: PathBuf,
        /// The other.
        other: PathBuf,
        /// Their range.
        range: IterRange,
    },
    /// Iterations of the render are in no part.
    #[error(
        "missing iterations {} of {} (parts: {}); --allow-gaps merges the rest, marked incomplete",
        ranges_text(missing), ranges_text(&[*whole]), parts
    )]
    Missing {
        /// The missing ranges.
        missing: Vec<IterRange>,
        /// The whole render.
        whole: IterRange,
        /// The parts given, with their ranges.
        parts: String,
    },
}

/// A merged set of parts.
#[derive(Clone, Debug)]
pub struct Merged {
    /// The header of the merged accumulation (ranges, counts, missing).
    pub header: AccumHeader,
    /// The sums.
    pub sums: Accumulation,
    /// The whole render the parts belong to.
    pub whole: IterRange,
    /// Ranges of the whole in no part (empty for a complete set).
    pub missing: Vec<IterRange>,
}

/// Adds `parts` exactly, after checking that they are parts of one render: the same
/// fingerprint, no iteration in two parts; and that none of the whole is missing (from the
/// first to the last iteration of the parts' ranges, their targets and, for `--part`
/// files, the split range), unless `allow_gaps`.
///
/// # Errors
/// A [`MergeError`] naming the files.
pub fn merge_parts(parts: &[(PathBuf, AccumFile)], allow_gaps: bool) -> Result<Merged, MergeError> {
    let Some((first_path, first)) = parts.first() else {
        return Err(MergeError::NoParts);
    };
    for (path, f) in &parts[1..] {
        let d = f.header.fingerprint.differences(&first.header.fingerprint);
        if !d.is_empty() {
            return Err(MergeError::Mismatch {
                file: path.clone(),
                first: first_path.clone(),
                differences: d.join(", "),
            });
        }
    }
    // Every range of every part, sorted: neighbours must not overlap.
    let mut all: Vec<(IterRange, &PathBuf)> = parts
        .iter()
        .flat_map(|(p, f)| f.header.ranges.iter().map(move |r| (*r, p)))
        .collect();
    all.sort_by_key(|(r, _)| *r);
    for w in all.windows(2) {
        let ((a, pa), (b, pb)) = (w[0], w[1]);
        if a == b {
            return Err(MergeError::Repeated {
                file: pb.clone(),
                other: pa.clone(),
                range: a,
            });
        }
        if b[0] < a[1] {
            return Err(MergeError::Overlap {
                file: pb.clone(),
                range: b,
                other: pa.clone(),
                other_range: a,
                common: [b[0], a[1].min(b[1])],
            });
        }
    }
    // What the set should cover.
    let mut expected: Vec<IterRange> = Vec::new();
    for (_, f) in parts {
        let h = &f.header;
        expected.extend(h.part.map(|p| p.whole));
        expected.extend(h.target);
        expected.extend(h.ranges.iter().copied());
        expected.extend(h.missing.iter().copied());
    }
    let whole = [
        expected.iter().map(|r| r[0]).min().unwrap_or(0),
        expected.iter().map(|r| r[1]).max().unwrap_or(0),
    ];
    // Everything from the first to the last iteration any part names is expected: a gap
    // between parts is missing too.
    let covered = union(all.iter().map(|(r, _)| *r).collect());
    let missing = subtract(&[whole], &covered);
    if !missing.is_empty() && !allow_gaps {
        let parts = parts
            .iter()
            .map(|(p, f)| format!("{} {}", p.display(), ranges_text(&f.header.ranges)))
            .collect::<Vec<_>>()
            .join("; ");
        return Err(MergeError::Missing {
            missing,
            whole,
            parts,
        });
    }
    // Sorted by first iteration, so even a clamped (saturated) sum is reproducible.
    let mut order: Vec<&AccumFile> = parts.iter().map(|(_, f)| f).collect();
    order.sort_by_key(|f| f.header.ranges.first().copied());
    let fp = &first.header.fingerprint;
    let mut sums = Accumulation::new(fp.width, fp.height, whole[0]);
    let mut header = AccumHeader::new(fp.clone(), &first.header.scene_source, &sums);
    for f in order {
        sums.absorb(&f.sums);
        header.light_paths += f.header.light_paths;
        header.camera_samples += f.header.camera_samples;
        header.wall_seconds += f.header.wall_seconds;
        header.cpu_seconds += f.header.cpu_seconds;
    }
    header.target = Some(whole);
    header.missing = missing.clone();
    header.ranges = sums.ranges().to_vec();
    header.clamped = sums.clamped();
    Ok(Merged {
        header,
        sums,
        whole,
        missing,
    })
}

/// Sorted, coalesced union of ranges.
fn union(mut v: Vec<IterRange>) -> Vec<IterRange> {
    v.retain(|r| r[0] < r[1]);
    v.sort_unstable();
    let mut out: Vec<IterRange> = Vec::new();
    for r in v {
        match out.last_mut() {
            Some(m) if r[0] <= m[1] => m[1] = m[1].max(r[1]),
            _ => out.push(r),
        }
    }
    out
}

/// `a` minus `b` (both sorted and coalesced).
fn subtract(a: &[IterRange], b: &[IterRange]) -> Vec<IterRange> {
    let mut out = Vec::new();
    for &r in a {
        let mut start = r[0];
        for &c in b {
            if c[1] <= start || c[0] >= r[1] {
                continue;
            }
            if c[0] > start {
                out.push([start, c[0]]);
            }
            start = start.max(c[1]);
        }
        if start < r[1] {
            out.push([start, r[1]]);
        }
    }
    out
}

/// Reads every part (each error names its file).
///
/// # Errors
/// The first part's [`AccumError`].
pub fn read_parts(paths: &[PathBuf]) -> Result<Vec<(PathBuf, AccumFile)>, MergeError> {
    paths
        .iter()
        .map(|p| Ok((p.clone(), crate::accum::read_accum(p)?)))
        .collect()
}

/// What [`write_merge`] wrote.
#[derive(Clone, Debug)]
pub struct MergeWritten {
    /// The files: image, preview, checkpoints, summary.
    pub files: crate::session::Written,
    /// The merged accumulation file.
    pub accum: PathBuf,
    /// The checkpoint row of the merged image.
    pub row: Checkpoint,
}

/// Writes a merged render beside `out` as one set: the image (`.exr`), its preview
/// (`.png`), one checkpoint row (`.csv`: split-half error, and the error against
/// `reference` when given), a summary (`.json`) and the merged sums (`.accum`). An
/// incomplete merge is marked in the CSV and the JSON.
///
/// # Errors
/// A [`crate::session::WriteError`] naming the file; the old files are then kept.
pub fn write_merge(
    out: &Path,
    merged: &Merged,
    sources: &[PathBuf],
    reference: Option<(&Path, &RgbImage)>,
) -> Result<MergeWritten, crate::session::WriteError> {
    let sums = &merged.sums;
    let image = sums.mean_image();
    let h = &merged.header;
    let row = Checkpoint {
        run: "merge".into(),
        iterations: sums.count(),
        wall_seconds: h.wall_seconds,
        cpu_seconds: h.cpu_seconds,
        light_paths: h.light_paths,
        camera_samples: h.camera_samples,
        reference: reference.map(|(_, r)| errors(&image, &r.pixels, sums.width(), None)),
        window: None,
        split_half_rmse: sums.split_half_rmse(None),
    };
    let fp = &h.fingerprint;
    let mut comments = vec![
        format!(
            "merge of {} parts: scene {} ({}x{}), method {}, BDD {}, strategy {}, r {} alpha {}, {} light paths/iteration, {} spp, seed {}",
            sources.len(),
            fp.scene,
            fp.width,
            fp.height,
            fp.method,
            fp.bdd,
            fp.strategy,
            fp.radius,
            fp.alpha,
            fp.light_paths,
            fp.spp,
            fp.seed
        ),
        format!(
            "iterations {} of {}; wall and CPU seconds are the parts' sums",
            ranges_text(sums.ranges()),
            ranges_text(&[merged.whole])
        ),
        match reference {
            Some((p, _)) => format!("reference {}", p.display()),
            None => "no reference: errors are split-half estimates (noise only, no bias)".into(),
        },
    ];
    if !merged.missing.is_empty() {
        comments.push(format!(
            "INCOMPLETE: iterations {} are missing (merged with --allow-gaps)",
            ranges_text(&merged.missing)
        ));
    }
    if sums.clamped() > 0 {
        comments.push(format!(
            "{} pixel values were clamped into the fixed-point range",
            sums.clamped()
        ));
    }
    let output = crate::render::RenderOutput {
        width: sums.width(),
        height: sums.height(),
        image,
        stats: crate::render::RenderStats {
            iterations: sums.count(),
            camera_samples: h.camera_samples,
            ..Default::default()
        },
        accum: sums.clone(),
    };
    let summary = serde_json::json!({
        "merged_from": sources.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "fingerprint": fp,
        "iterations": sums.count(),
        "ranges": sums.ranges(),
        "whole": merged.whole,
        "incomplete": !merged.missing.is_empty(),
        "missing": merged.missing,
        "light_paths": h.light_paths,
        "camera_samples": h.camera_samples,
        "clamped": sums.clamped(),
        "reference": reference.map(|(p, _)| p.display().to_string()),
    });
    let accum_path = out.with_extension("accum");
    let files = crate::session::write_outputs_with(
        out,
        &output,
        std::slice::from_ref(&row),
        &comments,
        summary,
        crate::session::AccumOutput::Write(encode_accum(h, sums)),
    )?;
    Ok(MergeWritten {
        files,
        accum: accum_path,
        row,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_tile_the_range() {
        for (whole, n) in [([0, 10], 3), ([5, 6], 1), ([3, 100], 7)] {
            let mut next = whole[0];
            for k in 1..=n {
                let r = Part { index: k, count: n }.range(whole).unwrap();
                assert_eq!(r[0], next);
                assert!(r[1] > r[0]);
                next = r[1];
            }
            assert_eq!(next, whole[1]);
        }
        assert!(Part { index: 1, count: 4 }.range([0, 3]).is_err());
    }

    #[test]
    fn iterations_and_parts_parse() {
        assert_eq!(parse_iterations("16").unwrap(), [0, 16]);
        assert_eq!(parse_iterations("4..9").unwrap(), [4, 9]);
        for bad in ["0", "5..5", "9..4", "a..b", "", "-1..3"] {
            assert!(parse_iterations(bad).is_err(), "{bad}");
        }
        let none = |_: &str| None;
        assert_eq!(
            parse_part("2/3", None, none).unwrap(),
            Part { index: 2, count: 3 }
        );
        for bad in ["0/3", "4/3", "x", "1/0"] {
            assert!(parse_part(bad, None, none).is_err(), "{bad}");
        }
        let slurm = |v: &str| match v {
            "SLURM_ARRAY_TASK_ID" => Some("5".into()),
            "SLURM_ARRAY_TASK_MIN" => Some("1".into()),
            "SLURM_ARRAY_TASK_STEP" => Some("2".into()),
            "SLURM_ARRAY_TASK_COUNT" => Some("4".into()),
            _ => None,
        };
        assert_eq!(
            parse_part("auto", None, slurm).unwrap(),
            Part { index: 3, count: 4 }
        );
        let k8s = |v: &str| (v == "JOB_COMPLETION_INDEX").then(|| "0".to_string());
        assert!(matches!(
            parse_part("auto", None, k8s),
            Err(PartError::NoPartCount)
        ));
        assert_eq!(
            parse_part("auto", Some(3), k8s).unwrap(),
            Part { index: 1, count: 3 }
        );
        assert!(matches!(
            parse_part("auto", None, none),
            Err(PartError::NoArrayIndex)
        ));
    }

    #[test]
    fn gaps_are_found() {
        assert_eq!(
            subtract(&[[0, 10]], &[[0, 3], [5, 7]]),
            vec![[3, 5], [7, 10]]
        );
        assert_eq!(union(vec![[5, 7], [0, 3], [3, 4]]), vec![[0, 4], [5, 7]]);
    }
}
