//! Output files written as one set: every file of a render is first written to its own
//! temporary (a fresh, randomly named sibling opened with create-new, so a planted symlink
//! or a concurrent render can never be written through), and only when all of them are
//! complete are they renamed over their targets, under an exclusive lock of the directory
//! so two renders committing to the same names never interleave. On any failure before the
//! renames the temporaries are removed and every old file is kept.
//!
//! Why a set and not one file at a time: the EXR, PNG, CSV and JSON of a render describe the
//! same image; replacing them one by one leaves a new image beside an old summary when a
//! later write fails. Temporaries carry the writer's process id (`.NAME.bdpmPID-XXXXXX.tmp`),
//! so those of a killed process (whose id no longer runs) are swept by the next write to the
//! same name.
//!
//! Default output names ([`default_output`]) stay in the current directory, are made from a
//! sanitised scene name and never collide with an input of the render.

use std::fs;
use std::io::Write;
use std::path::{Component, Path, PathBuf};

/// Why an output could not be checked, staged or committed; every variant names the path.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// The path has no file name (`..`, `/`).
    #[error("{}: not a file name", path.display())]
    NotAFileName {
        /// The path.
        path: PathBuf,
    },
    /// The target's directory does not exist.
    #[error("{}: the directory {} does not exist", target.display(), dir.display())]
    NoDirectory {
        /// The target.
        target: PathBuf,
        /// Its directory.
        dir: PathBuf,
    },
    /// The target's "directory" is something else.
    #[error("{}: {} is not a directory", target.display(), dir.display())]
    NotADirectory {
        /// The target.
        target: PathBuf,
        /// Its parent path.
        dir: PathBuf,
    },
    /// The target itself is a directory ([`check_writable`]).
    #[error("{}: is a directory", target.display())]
    TargetIsDirectory {
        /// The target.
        target: PathBuf,
    },
    /// The directory refuses a new file.
    #[error("{}: cannot write in {} ({source})", target.display(), dir.display())]
    NotWritable {
        /// The target.
        target: PathBuf,
        /// Its directory.
        dir: PathBuf,
        /// What the system reported.
        #[source]
        source: std::io::Error,
    },
    /// Writing the temporary or renaming it over the target failed.
    #[error("writing {}: {source}", target.display())]
    Write {
        /// The target.
        target: PathBuf,
        /// What the system reported.
        #[source]
        source: std::io::Error,
    },
    /// A staged target became a directory before the commit.
    #[error("writing {}: is a directory", target.display())]
    BecameDirectory {
        /// The target.
        target: PathBuf,
    },
    /// An explicit output would overwrite an input ([`refuse_collision`]).
    #[error(
        "{flag} {}: would overwrite {what} {} (choose another --out)",
        target.display(),
        input.display()
    )]
    WouldOverwrite {
        /// The flag that named the output.
        flag: String,
        /// The output.
        target: PathBuf,
        /// What the input is (`the scene file`, …).
        what: String,
        /// The output's sibling that is the input.
        input: PathBuf,
    },
}

/// Staged outputs, committed together by [`OutputSet::commit`].
#[derive(Debug, Default)]
pub struct OutputSet {
    staged: Vec<(tempfile::TempPath, PathBuf)>,
    stale: Vec<PathBuf>,
}

/// The directory a target lives in (`.` for a bare file name).
fn parent_of(target: &Path) -> PathBuf {
    match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

fn file_name_of(target: &Path) -> Result<String, OutputError> {
    target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| OutputError::NotAFileName {
            path: target.to_path_buf(),
        })
}

/// The prefix of every temporary of `name` (any process).
fn temp_prefix(name: &str) -> String {
    format!(".{name}.bdpm")
}

/// Removes temporaries of `target` left by processes that no longer run (Linux: `/proc`).
fn sweep_stale(dir: &Path, name: &str) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let prefix = temp_prefix(name);
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let file = e.file_name().to_string_lossy().into_owned();
        let Some(rest) = file.strip_prefix(&prefix) else {
            continue;
        };
        let Some((pid, _)) = rest.split_once('-') else {
            continue;
        };
        let Ok(pid) = pid.parse::<u32>() else {
            continue;
        };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            // A regular file only: never follow or remove anything else.
            if e.file_type().is_ok_and(|t| t.is_file()) {
                let _ = fs::remove_file(e.path());
            }
        }
    }
}

/// Checks, before any work, that `target` can be written: its directory exists, is a
/// directory and accepts a new file (a temporary is created and removed), and `target`
/// itself is not a directory.
///
/// # Errors
/// An [`OutputError`] naming the path and what is wrong.
pub fn check_writable(target: &Path) -> Result<(), OutputError> {
    let dir = parent_of(target);
    match fs::metadata(&dir) {
        Err(_) => {
            return Err(OutputError::NoDirectory {
                target: target.to_path_buf(),
                dir,
            });
        }
        Ok(m) if !m.is_dir() => {
            return Err(OutputError::NotADirectory {
                target: target.to_path_buf(),
                dir,
            });
        }
        Ok(_) => {}
    }
    if fs::metadata(target).is_ok_and(|m| m.is_dir()) {
        return Err(OutputError::TargetIsDirectory {
            target: target.to_path_buf(),
        });
    }
    let name = file_name_of(target)?;
    tempfile::Builder::new()
        .prefix(&format!("{}{}-", temp_prefix(&name), std::process::id()))
        .suffix(".tmp")
        .tempfile_in(&dir)
        .map(drop)
        .map_err(|source| OutputError::NotWritable {
            target: target.to_path_buf(),
            dir,
            source,
        })
}

impl OutputSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Writes `bytes` to a new temporary for `target`.
    ///
    /// # Errors
    /// An [`OutputError::Write`] naming `target`; the set's other temporaries are kept until
    /// it is dropped.
    pub fn stage(&mut self, target: &Path, bytes: &[u8]) -> Result<(), OutputError> {
        let dir = parent_of(target);
        let name = file_name_of(target)?;
        sweep_stale(&dir, &name);
        let fail = |source| OutputError::Write {
            target: target.to_path_buf(),
            source,
        };
        let mut tmp = tempfile::Builder::new()
            .prefix(&format!("{}{}-", temp_prefix(&name), std::process::id()))
            .suffix(".tmp")
            .tempfile_in(&dir)
            .map_err(fail)?;
        tmp.write_all(bytes).map_err(fail)?;
        tmp.as_file().sync_all().map_err(fail)?;
        self.staged
            .push((tmp.into_temp_path(), target.to_path_buf()));
        Ok(())
    }

    /// Removes `target` (a regular file only) when the set is committed, after the renames:
    /// a sibling of an earlier run that would no longer describe the new files.
    pub fn remove_on_commit(&mut self, target: &Path) {
        self.stale.push(target.to_path_buf());
    }

    /// The targets staged so far.
    pub fn targets(&self) -> impl Iterator<Item = &Path> {
        self.staged.iter().map(|(_, t)| t.as_path())
    }

    /// Renames every temporary over its target, holding an exclusive lock on each
    /// directory involved (taken in path order) so that two commits to the same names are
    /// serialised: the last one wins whole.
    ///
    /// # Errors
    /// An [`OutputError`] naming the target whose rename failed (temporaries not yet renamed
    /// are removed; renames in one directory fail only if the directory changes under us).
    pub fn commit(self) -> Result<(), OutputError> {
        // A target that became a directory would fail its rename half-way through the set.
        if let Some((_, t)) = self
            .staged
            .iter()
            .find(|(_, t)| fs::metadata(t).is_ok_and(|m| m.is_dir()))
        {
            return Err(OutputError::BecameDirectory { target: t.clone() });
        }
        let mut dirs: Vec<PathBuf> = self
            .staged
            .iter()
            .map(|(_, t)| parent_of(t))
            .chain(self.stale.iter().map(|t| parent_of(t)))
            .collect();
        dirs.sort();
        dirs.dedup();
        // Locks are advisory and best effort: a platform or filesystem without directory
        // locks still gets atomic per-file renames.
        let locks: Vec<fs::File> = dirs
            .iter()
            .filter_map(|d| fs::File::open(d).ok())
            .filter(|f| f.lock().is_ok())
            .collect();
        let mut result = Ok(());
        for (tmp, target) in self.staged {
            if result.is_err() {
                drop(tmp); // removes the temporary
                continue;
            }
            if let Err(e) = tmp.persist(&target) {
                result = Err(OutputError::Write {
                    source: e.error,
                    target,
                });
            }
        }
        if result.is_ok() {
            for target in &self.stale {
                // Only a regular file is removed (never a directory or through a symlink);
                // one already gone is fine.
                if fs::symlink_metadata(target).is_ok_and(|m| m.is_file())
                    && let Err(source) = fs::remove_file(target)
                    && source.kind() != std::io::ErrorKind::NotFound
                {
                    result = Err(OutputError::Write {
                        target: target.clone(),
                        source,
                    });
                    break;
                }
            }
        }
        drop(locks);
        result
    }
}

/// Keeps the characters of a scene name that are safe in a file name (letters, digits,
/// `-`, `_`, `.`), replaces the others by `_` and strips leading dots: a name such as
/// `../victim` becomes `.._victim` → `_victim`, never a path.
pub fn sanitize_stem(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    let s = s.trim_start_matches('.').to_string();
    if s.is_empty() { "render".into() } else { s }
}

/// An absolute, normalised form of `p` for comparing paths (the file need not exist; its
/// directory is canonicalised when it does).
fn comparable(p: &Path) -> PathBuf {
    if let Ok(c) = fs::canonicalize(p) {
        return c;
    }
    let dir = parent_of(p);
    let dir = fs::canonicalize(&dir).unwrap_or(dir);
    match p.file_name() {
        Some(n) => dir.join(n),
        None => dir,
    }
}

/// `target`'s files with `extensions` (`a.exr` → `a.exr`, `a.png`, …).
pub fn siblings(target: &Path, extensions: &[&str]) -> Vec<PathBuf> {
    extensions
        .iter()
        .map(|e| target.with_extension(e))
        .collect()
}

/// The first of `extensions`' siblings of `target` that is one of `inputs`.
pub fn collision(target: &Path, extensions: &[&str], inputs: &[&Path]) -> Option<PathBuf> {
    let inputs: Vec<PathBuf> = inputs.iter().map(|p| comparable(p)).collect();
    siblings(target, extensions)
        .into_iter()
        .find(|s| inputs.contains(&comparable(s)))
}

/// The default output of a render: `STEM{suffix}.{first extension}` in the current
/// directory, `STEM` the [`sanitize_stem`] of `name`; when any of its `extensions` siblings
/// is one of `inputs`, `-2`, `-3`, … is appended until none is.
pub fn default_output(name: &str, suffix: &str, extensions: &[&str], inputs: &[&Path]) -> PathBuf {
    let stem = format!("{}{suffix}", sanitize_stem(name));
    let ext = extensions.first().copied().unwrap_or("exr");
    let mut k = 1u32;
    loop {
        let candidate = if k == 1 {
            PathBuf::from(format!("{stem}.{ext}"))
        } else {
            PathBuf::from(format!("{stem}-{k}.{ext}"))
        };
        debug_assert!(
            candidate
                .components()
                .all(|c| matches!(c, Component::Normal(_)))
        );
        if collision(&candidate, extensions, inputs).is_none() {
            return candidate;
        }
        k += 1;
    }
}

/// An explicit output that would overwrite an input is refused.
///
/// # Errors
/// An [`OutputError::WouldOverwrite`] naming the output and the input.
pub fn refuse_collision(
    flag: &str,
    target: &Path,
    extensions: &[&str],
    inputs: &[(&str, &Path)],
) -> Result<(), OutputError> {
    for (what, input) in inputs {
        if let Some(hit) = collision(target, extensions, &[input]) {
            return Err(OutputError::WouldOverwrite {
                flag: flag.into(),
                target: target.to_path_buf(),
                what: (*what).into(),
                input: hit,
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_sanitised_and_stay_here() {
        assert_eq!(sanitize_stem("../victim"), "_victim");
        assert_eq!(sanitize_stem("/etc/passwd"), "_etc_passwd");
        assert_eq!(sanitize_stem("cornell"), "cornell");
        assert_eq!(sanitize_stem("..."), "render");
        let p = default_output("../x", "", &["exr"], &[]);
        assert_eq!(p, PathBuf::from("_x.exr"));
    }

    #[test]
    fn a_set_replaces_all_files_or_none() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.exr"), dir.path().join("a.png"));
        fs::write(&a, b"old a").unwrap();
        fs::write(&b, b"old b").unwrap();
        // A failing second stage: the first temporary is removed with the set.
        let mut set = OutputSet::new();
        set.stage(&a, b"new a").unwrap();
        assert!(
            set.stage(&dir.path().join("no/such/dir/a.csv"), b"x")
                .is_err()
        );
        drop(set);
        assert_eq!(fs::read(&a).unwrap(), b"old a");
        let left: Vec<_> = fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(left.len(), 2, "temporaries left behind");
        let mut set = OutputSet::new();
        set.stage(&a, b"new a").unwrap();
        set.stage(&b, b"new b").unwrap();
        set.commit().unwrap();
        assert_eq!(fs::read(&a).unwrap(), b"new a");
        assert_eq!(fs::read(&b).unwrap(), b"new b");
    }
}
