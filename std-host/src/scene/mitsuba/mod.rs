//! Mitsuba 3 XML scenes: a documented subset of Mitsuba 3's scene format turned into the
//! same [`SceneDesc`] a TOML scene file produces, then built and validated by
//! [`Scene::from_desc`] like every other scene (one validation path; errors of that step
//! are mapped back to the XML element they came from).
//!
//! Why it is shaped so: the core renders a fixed set of BSDFs and lights, so the loader is a
//! translator with a closed list, not a plugin system. Everything it reads either maps
//! exactly, maps by a rule stated in `docs/mitsuba.md` (roughness → Phong exponent,
//! conductor → reflectance at normal incidence, tessellated disks and spheres), or is
//! refused with an error naming the file, line and element. With
//! [`LoadOptions::lenient`] a refusal becomes a [`Warning`] that names the substitute used,
//! and the caller keeps the list (the CLI prints it and writes it into the JSON summary).
//! Approximations that are part of the subset (the core's one-sided BSDFs under
//! `twosided`, a box pixel filter where Mitsuba defaults to a Gaussian) are listed in
//! [`Loaded::notes`].
//!
//! Layers: `tree` reads files (bounded), substitutes `$parameters`, applies `<default>`
//! and `<include>`; `build` maps plugins onto the description; [`values`] holds the
//! numeric rules; [`shapes`] the built-in shapes' meshes.

mod build;
pub mod shapes;
mod tree;
pub mod values;

use std::path::Path;
use std::sync::Arc;

use serde::Serialize;

use super::{Scene, SceneDesc, SceneError, SceneErrorKind};
use crate::input::InputError;

/// Where an element is: file and 1-based line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Loc {
    /// The file as given (or the label of an in-memory text).
    pub file: Arc<str>,
    /// 1-based line.
    pub line: u32,
}

impl std::fmt::Display for Loc {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}", self.file, self.line)
    }
}

/// A Mitsuba scene could not be loaded. Every variant but [`XmlError::Read`] names the
/// file and line (`FILE:LINE: ...`); [`XmlError::detail`] is the message without them.
///
/// # Examples
/// ```
/// use bdpm_host::scene::mitsuba::{LoadOptions, XmlError, load_str};
/// let text = "<scene version=\"3.0.0\">\n<shape type=\"sphere\">\n\
///             <bsdf type=\"principled\"/>\n</shape>\n</scene>\n";
/// let e = load_str(text, "scene.xml", None, &LoadOptions::default()).unwrap_err();
/// assert!(matches!(&e, XmlError::UnsupportedType { kind, .. } if kind == "principled"));
/// assert_eq!(e.loc().map(|l| l.line), Some(3));
/// assert!(e.to_string().starts_with("scene.xml:3: bsdf type 'principled' is not supported"));
/// // Through `Scene::load` the same text is a `SceneError` with the XML error as its kind.
/// let s = bdpm_host::scene::SceneError::from(e);
/// assert_eq!((s.file.as_str(), s.line), ("scene.xml", Some(3)));
/// assert!(s.to_string().starts_with("scene.xml:3: bsdf type 'principled'"));
/// ```
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum XmlError {
    /// The scene file cannot be read (missing, not a regular file, too large, not UTF-8).
    #[error(transparent)]
    Read(InputError),
    /// An `<include>`d file cannot be read.
    #[error("{loc}: <include>: {source}")]
    Include {
        /// The `<include>` element.
        loc: Loc,
        /// What the bounded reader said.
        #[source]
        source: InputError,
    },
    /// Not well-formed XML.
    #[error("{loc}: XML syntax error: {source}")]
    Syntax {
        /// Where.
        loc: Loc,
        /// What `roxmltree` reported.
        #[source]
        source: roxmltree::Error,
    },
    /// A plugin type outside the subset.
    #[error("{loc}: {element} type '{kind}' is not supported (supported: {supported})")]
    UnsupportedType {
        /// Where.
        loc: Loc,
        /// `bsdf`, `shape`, `emitter`, …
        element: String,
        /// The `type` attribute.
        kind: String,
        /// The types that are.
        supported: String,
    },
    /// An element, parameter or value outside the subset.
    #[error("{loc}: {message}")]
    Unsupported {
        /// Where.
        loc: Loc,
        /// What is not supported and why.
        message: String,
    },
    /// A malformed or out-of-range value, a missing attribute, an unknown reference.
    #[error("{loc}: {message}")]
    Invalid {
        /// Where.
        loc: Loc,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The description failed the scene validation of [`Scene::from_desc`].
    #[error("{loc}: {element}: {}: {}", source.field, source.message)]
    Validation {
        /// The element the failing description entry came from.
        loc: Loc,
        /// That element, e.g. `shape type 'ply'`.
        element: String,
        /// The validation error (its field names the description entry).
        #[source]
        source: Box<SceneError>,
    },
}

impl XmlError {
    /// The location of the error, when it has one.
    pub fn loc(&self) -> Option<&Loc> {
        match self {
            XmlError::Read(_) => None,
            XmlError::Include { loc, .. }
            | XmlError::Syntax { loc, .. }
            | XmlError::UnsupportedType { loc, .. }
            | XmlError::Unsupported { loc, .. }
            | XmlError::Invalid { loc, .. }
            | XmlError::Validation { loc, .. } => Some(loc),
        }
    }

    /// The message without the `FILE:LINE: ` of [`XmlError::loc`].
    pub fn detail(&self) -> String {
        let full = self.to_string();
        match self.loc() {
            Some(loc) => full
                .strip_prefix(&format!("{loc}: "))
                .map_or_else(|| full.clone(), str::to_string),
            None => full,
        }
    }
}

/// A [`SceneError`] with the file and line of the XML error, no field, and
/// [`SceneErrorKind::Xml`] (an unreadable file: field `file` and [`SceneErrorKind::Read`], as
/// for a TOML file). Its `Display` is the XML error's.
impl From<XmlError> for SceneError {
    fn from(e: XmlError) -> Self {
        match e {
            XmlError::Read(r) => SceneError {
                file: r.path().display().to_string(),
                line: None,
                field: "file".into(),
                message: Box::new(SceneErrorKind::Read(r)),
            },
            e => {
                let (file, line) = e.loc().map_or((String::new(), None), |l| {
                    (l.file.to_string(), Some(l.line as usize))
                });
                SceneError {
                    file,
                    line,
                    field: String::new(),
                    message: Box::new(SceneErrorKind::Xml(e)),
                }
            }
        }
    }
}

/// A `-D NAME=VALUE` argument that cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DefineError {
    /// No `=`.
    #[error("-D {0}: expected NAME=VALUE")]
    NoValue(String),
    /// An empty name, or one with other characters than letters, digits and underscores.
    #[error("-D {0}: the name must be letters, digits and underscores")]
    BadName(String),
}

/// Something outside the subset that `--lenient` replaced instead of refusing.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Warning {
    /// The file.
    pub file: String,
    /// 1-based line.
    pub line: u32,
    /// What is not supported.
    pub message: String,
    /// What was used instead.
    pub substitute: String,
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}:{}: {}; using {}",
            self.file, self.line, self.message, self.substitute
        )
    }
}

/// How to load a Mitsuba scene.
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// `-D name=value` parameters (they win over `<default>`).
    pub defines: Vec<(String, String)>,
    /// Replace what is outside the subset by a stated substitute and warn, instead of
    /// refusing.
    pub lenient: bool,
}

/// A loaded Mitsuba scene.
#[derive(Clone, Debug)]
pub struct Loaded {
    /// The built scene.
    pub scene: Scene,
    /// What `--lenient` replaced (empty without it).
    pub warnings: Vec<Warning>,
    /// Documented approximations of the subset that this scene uses.
    pub notes: Vec<String>,
}

/// True for a path that names a Mitsuba scene (`.xml`, any case).
pub fn is_xml(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("xml"))
}

/// Parses a `-D` argument `name=value`.
///
/// # Errors
/// No `=`, or an empty or non-identifier name.
pub fn parse_define(text: &str) -> Result<(String, String), DefineError> {
    let Some((name, value)) = text.split_once('=') else {
        return Err(DefineError::NoValue(text.into()));
    };
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(DefineError::BadName(text.into()));
    }
    Ok((name.to_string(), value.to_string()))
}

/// Loads a Mitsuba scene file.
///
/// # Errors
/// Every [`XmlError`]: unreadable file, XML syntax, anything outside the subset (unless
/// lenient), invalid values, and the scene validation.
pub fn load(path: &Path, opts: &LoadOptions) -> Result<Loaded, XmlError> {
    let file = path.display().to_string();
    let text =
        crate::input::read_text_bounded(path, crate::input::MAX_SCENE_FILE_BYTES, "scene file")
            .map_err(XmlError::Read)?;
    let dir = path.parent().unwrap_or(Path::new(""));
    load_str(&text, &file, Some(dir), opts)
}

/// Loads a Mitsuba scene from text. `label` names it in messages; `dir` resolves includes
/// and mesh files (`None`: a scene that needs files is refused).
///
/// # Errors
/// As [`load`].
pub fn load_str(
    text: &str,
    label: &str,
    dir: Option<&Path>,
    opts: &LoadOptions,
) -> Result<Loaded, XmlError> {
    let described = describe_str(text, label, dir, opts)?;
    described.build(label, dir)
}

/// A Mitsuba scene translated into a description, not yet built.
#[derive(Clone, Debug)]
pub struct Described {
    /// The description.
    pub desc: SceneDesc,
    /// What `--lenient` replaced.
    pub warnings: Vec<Warning>,
    /// Documented approximations in use.
    pub notes: Vec<String>,
    origins: build::Origins,
}

impl Described {
    /// Builds and validates the description ([`Scene::from_desc`]); validation errors name
    /// the XML element. The gather radius is set to [`RADIUS_OF_DIAGONAL`] of the scene's
    /// bounding-box diagonal (Mitsuba scenes have no photon radius).
    ///
    /// # Errors
    /// [`XmlError::Validation`].
    pub fn build(self, label: &str, dir: Option<&Path>) -> Result<Loaded, XmlError> {
        let Described {
            desc,
            warnings,
            notes,
            origins,
        } = self;
        let mut scene = Scene::from_desc(desc, label, None, dir).map_err(|e| origins.map(e))?;
        let d = scene.bounds().diagonal();
        if d.is_finite() && d > 0.0 {
            scene.desc.render.radius = RADIUS_OF_DIAGONAL * d;
        }
        Ok(Loaded {
            scene,
            warnings,
            notes,
        })
    }
}

/// The gather radius of a Mitsuba scene, as a fraction of its bounding-box diagonal (about
/// the built-in scenes' choice: 1.9 mm in the Cornell box, 0.009 in the SmallVCM box).
pub const RADIUS_OF_DIAGONAL: f32 = 0.002;

/// Translates a Mitsuba scene text into a description without building it.
///
/// # Errors
/// As [`load`], except the scene validation.
pub fn describe_str(
    text: &str,
    label: &str,
    dir: Option<&Path>,
    opts: &LoadOptions,
) -> Result<Described, XmlError> {
    let mut ex = tree::Expander::new(&opts.defines);
    let root = ex.expand_main(text, label, dir)?;
    let name = Path::new(label).file_stem().map_or_else(
        || "mitsuba".to_string(),
        |s| s.to_string_lossy().into_owned(),
    );
    build::describe(&root, &name, opts.lenient)
}
