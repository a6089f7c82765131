//! Scenes: the built-in canonical scenes of `docs/scenes.md` and scene files (TOML through serde,
//! meshes inline or from Wavefront OBJ/MTL through `tobj`), validated into the flat arrays
//! the renderer traces — triangles, per-vertex shading normals, a material per triangle, the
//! emitting triangles — plus [`SceneFeatures`], computed once, which later passes use to
//! leave out what a scene does not need.
//!
//! Errors ([`SceneError`]) name the file, the line where it can be found, the field and what
//! was expected. A description exported with [`export_toml`] loads back to the same scene.

pub mod builtin;
pub mod desc;
pub mod meshfile;
pub mod mitsuba;
pub mod obj;

use std::path::{Path, PathBuf};

use crate::input::InputError;

use bdpm_core::bsdf::Bsdf;
use bdpm_core::camera::Camera;
use bdpm_core::geometry::{Aabb, Triangle};
use bdpm_core::light::Light;
use bdpm_core::scene::TransportFeatures;

pub use desc::{
    CameraDesc, LightDesc, MaterialDesc, MaterialKind, MeshDesc, RenderDesc, SceneDesc, SphereCap,
    SphereDesc,
};

/// A scene could not be loaded or is invalid: where (file, line, field) and what
/// ([`SceneErrorKind`]). Displayed as `FILE:LINE: FIELD: MESSAGE` (`FILE: FIELD: MESSAGE`
/// without a line; without `FIELD: ` when the field is empty, as for a Mitsuba XML error,
/// whose message names the element).
///
/// # Examples
/// ```
/// use bdpm_host::scene::{SceneErrorKind, SceneValue, parse_toml};
/// let text = "name = \"t\"\n[camera]\nposition = [0.0, 0.0, -2.0]\nforward = [0.0, 0.0, 1.0]\n\
///             up = [0.0, 1.0, 0.0]\nhfov_deg = 190.0\nwidth = 8\nheight = 8\n";
/// let desc = parse_toml(text, "t.toml").unwrap();
/// let e = bdpm_host::scene::Scene::from_desc(desc, "t.toml", Some(text), None).unwrap_err();
/// assert_eq!((e.line, e.field.as_str()), (Some(6), "camera.hfov_deg"));
/// assert!(matches!(
///     *e.message,
///     SceneErrorKind::Invalid { value: SceneValue::Number(v), .. } if v == 190.0
/// ));
/// assert_eq!(
///     e.to_string(),
///     "t.toml:6: camera.hfov_deg: expected degrees in (0, 180), got 190"
/// );
/// ```
#[derive(Debug, thiserror::Error)]
#[error("{file}{}: {}{message}", at_line(*.line), at_field(.field))]
pub struct SceneError {
    /// The file (or `builtin:NAME`).
    pub file: String,
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// The field path, e.g. `meshes[2].material`.
    pub field: String,
    /// What is wrong and what was expected (its `Display` is the message; boxed, so that
    /// a `Result` with a `SceneError` stays small).
    #[source]
    pub message: Box<SceneErrorKind>,
}

fn at_line(line: Option<usize>) -> String {
    line.map_or(String::new(), |l| format!(":{l}"))
}

fn at_field(field: &str) -> String {
    if field.is_empty() {
        String::new()
    } else {
        format!("{field}: ")
    }
}

/// What is wrong with a scene (the field it concerns is in [`SceneError`]).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SceneErrorKind {
    /// No built-in scene has this name.
    #[error("no built-in scene '{name}'; expected one of {}", builtin::NAMES.join(", "))]
    UnknownBuiltin {
        /// The name asked for.
        name: String,
    },
    /// Neither a built-in name nor an existing file.
    #[error("not a built-in scene ({}) and no such file", builtin::NAMES.join(", "))]
    NotFound,
    /// The scene file could not be read.
    #[error(transparent)]
    Read(InputError),
    /// TOML syntax or a value of the wrong type (toml's message, naming a duplicate key).
    #[error("{message}")]
    Toml {
        /// The message.
        message: String,
        /// toml's error.
        #[source]
        source: toml::de::Error,
    },
    /// An OBJ file could not be loaded.
    #[error(transparent)]
    Obj(obj::ObjError),
    /// A material of an OBJ's MTL file breaks the scene file's rules.
    #[error(transparent)]
    Mtl(Box<MtlError>),
    /// Two materials have the same name.
    #[error("duplicate material name '{name}'")]
    DuplicateMaterial {
        /// The name.
        name: String,
    },
    /// A material name that no material has.
    #[error("unknown material '{name}'; defined: {}", defined.join(", "))]
    UnknownMaterial {
        /// The name.
        name: String,
        /// The names defined.
        defined: Vec<String>,
    },
    /// A mesh with both `obj` and `ply`.
    #[error("give either `obj` or `ply`, not both")]
    ObjAndPly,
    /// A mesh with both a mesh file (`obj` or `ply`) and inline geometry.
    #[error(
        "give either a mesh file (`obj`, `ply`) or inline `vertices`/`triangles`/`quads`, not both"
    )]
    FileAndInline,
    /// A mesh with neither a mesh file nor inline geometry.
    #[error("empty mesh: expected `vertices` with `triangles` or `quads`, or `obj`, or `ply`")]
    EmptyMesh,
    /// A PLY mesh, or an inline mesh moved by `transform`/`flip_normals`/`shading_normals`,
    /// without `material`.
    #[error("missing: PLY meshes and placed inline meshes need a `material`")]
    MissingPlacedMaterial,
    /// A PLY mesh, or an OBJ or inline mesh placed by the new mesh fields, could not be
    /// loaded ([`meshfile::MeshFileError`]; a plain OBJ mesh's errors are [`Self::Obj`]).
    #[error(transparent)]
    MeshFile(meshfile::MeshFileError),
    /// A Mitsuba XML scene could not be loaded ([`Scene::load`] of an `.xml` file); the
    /// message is the loader's without its `FILE:LINE: ` prefix, which [`SceneError`]
    /// carries.
    #[error("{}", .0.detail())]
    Xml(mitsuba::XmlError),
    /// An inline mesh without `material`.
    #[error("missing: inline meshes need a `material`")]
    MissingMaterial,
    /// An OBJ mesh without `material` whose OBJ has no MTL materials.
    #[error("the OBJ has no MTL materials: give `material`")]
    NoMtlMaterials,
    /// An OBJ face without a material, and the mesh has no `material`.
    #[error("OBJ face {face} has no material: give `material`")]
    FaceWithoutMaterial {
        /// The face (triangle) index.
        face: usize,
    },
    /// A mesh file's (OBJ or PLY) triangle vertex beyond [`MAX_COORDINATE`].
    #[error("{}: triangle {triangle}: {}", path.display(), range_message(*vertex))]
    FileVertexOutOfRange {
        /// The mesh file.
        path: PathBuf,
        /// The triangle index.
        triangle: usize,
        /// The vertex.
        vertex: [f32; 3],
    },
    /// An inline vertex beyond [`MAX_COORDINATE`].
    #[error("vertex {vertex}: {}", range_message(*value))]
    VertexOutOfRange {
        /// The vertex index.
        vertex: usize,
        /// Its coordinates.
        value: [f32; 3],
    },
    /// A triangle or quad naming a vertex the mesh does not have.
    #[error("entry {entry}: vertex index {index} out of range (the mesh has {vertices} vertices)")]
    IndexOutOfRange {
        /// The triangle or quad.
        entry: usize,
        /// The vertex index.
        index: u32,
        /// The vertices of the mesh.
        vertices: u32,
    },
    /// More than [`MAX_SCENE_TRIANGLES`] triangles.
    #[error(
        "the scene would have {total} triangles ({from_meshes} from its meshes, {from_spheres} from {spheres} spheres), more than {MAX_SCENE_TRIANGLES}"
    )]
    TooManyTriangles {
        /// All triangles.
        total: u64,
        /// Those of the meshes.
        from_meshes: usize,
        /// Those of the spheres.
        from_spheres: u64,
        /// The spheres.
        spheres: usize,
    },
    /// Coordinates that are not finite or beyond [`MAX_COORDINATE`].
    #[error("{}", range_message(*value))]
    OutOfRange {
        /// The coordinates.
        value: [f32; 3],
    },
    /// A sphere radius beyond [`MAX_COORDINATE`] (or not finite).
    #[error("expected a radius > 0 and at most {MAX_COORDINATE:e}, got {value}")]
    RadiusOutOfRange {
        /// The radius.
        value: f32,
    },
    /// A value outside what the field accepts.
    #[error("expected {expected}, got {value}")]
    Invalid {
        /// What the field accepts.
        expected: &'static str,
        /// The value.
        value: SceneValue,
    },
    /// A direction that cannot be used (zero, or parallel to another).
    #[error("expected {expected}")]
    Degenerate {
        /// What the field accepts.
        expected: &'static str,
    },
    /// A `[render]` value outside what the matching flag accepts.
    #[error("{value}: expected {expected}")]
    InvalidSetting {
        /// The value.
        value: SceneValue,
        /// What the field accepts.
        expected: &'static str,
    },
    /// No mesh and no sphere.
    #[error("the scene has no geometry: expected at least one mesh or sphere")]
    NoGeometry,
    /// No light and no emitter.
    #[error(
        "the scene has no light: expected a point/directional/environment light or an emitter material"
    )]
    NoLight,
}

/// A material of an OBJ's MTL file that breaks the scene file's rules
/// ([`SceneErrorKind::Mtl`]).
#[derive(Debug, thiserror::Error)]
#[error("{}: MTL material '{material}': {key} {problem}", path.display())]
pub struct MtlError {
    /// The OBJ file.
    pub path: PathBuf,
    /// The MTL material (`FILE.obj:NAME`).
    pub material: String,
    /// Its offending value (`kd`, `ior`, …).
    pub key: String,
    /// What is wrong with it.
    #[source]
    pub problem: SceneErrorKind,
}

/// A value named by a [`SceneErrorKind`], as the file gave it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SceneValue {
    /// A number.
    Number(f32),
    /// A count (pixels, subdivisions, …).
    Count(u32),
    /// A vector or colour (shown as `[x, y, z]`).
    Vector([f32; 3]),
}

impl std::fmt::Display for SceneValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Number(x) => write!(f, "{x}"),
            Self::Count(n) => write!(f, "{n}"),
            Self::Vector(v) => write!(f, "{v:?}"),
        }
    }
}

/// What a scene contains: the core's [`TransportFeatures`] of its BSDFs and lights (one
/// source for the passes and the summaries), computed once when the scene is built.
pub type SceneFeatures = TransportFeatures;

/// One line per thing present or left out, for `bdpm check` and the run summary.
pub fn features_summary(f: &SceneFeatures) -> Vec<String> {
    let line = |on: bool, yes: &str, no: &str| if on { yes } else { no }.to_string();
    vec![
        line(
            f.specular,
            "specular materials: caustic photons stored",
            "no specular materials: no caustic-photon storage, no specular continuations",
        ),
        line(f.glossy, "glossy (Phong) materials", "no glossy materials"),
        line(
            f.delta_lights,
            "delta lights: exact direct light by shadow rays",
            "no delta lights: no L0 shadow rays",
        ),
        line(
            f.triangle_lights,
            "area lights: emission sampling and NEE",
            "no area lights: no area-light NEE",
        ),
        line(
            f.has_environment(),
            "environment light",
            "no environment light: escaped rays add nothing",
        ),
    ]
}

/// A built scene: flat arrays in triangle order (not BVH order).
#[derive(Clone, Debug)]
pub struct Scene {
    /// The description it was built from (OBJ materials appended to `materials`).
    pub desc: SceneDesc,
    /// Where it came from (`builtin:NAME` or a path).
    pub source: String,
    /// Triangles.
    pub triangles: Vec<Triangle>,
    /// Per-vertex shading normals of each triangle (geometric normals for flat meshes).
    pub normals: Vec<[[f32; 3]; 3]>,
    /// Material index of each triangle (into `desc.materials`).
    pub material: Vec<u32>,
    /// Indices of the emitting triangles.
    pub emitters: Vec<u32>,
    /// What the scene contains.
    pub features: SceneFeatures,
}

impl Scene {
    /// Bounds of all triangles.
    pub fn bounds(&self) -> Aabb {
        crate::mesh::bounds(&self.triangles)
    }

    /// Centre and radius of the bounding sphere of the bounds (for lights at infinity).
    pub fn bounding_sphere(&self) -> ([f32; 3], f32) {
        let b = self.bounds();
        let c = [0, 1, 2].map(|a| 0.5 * (b.min[a] + b.max[a]));
        (c, 0.5 * b.diagonal())
    }

    /// The core lights: the point, directional and environment lights of the description,
    /// then one triangle light per emitting triangle (in triangle order).
    pub fn core_lights(&self) -> Vec<Light> {
        let (scene_center, scene_radius) = self.bounding_sphere();
        let mut out: Vec<Light> = self
            .desc
            .lights
            .iter()
            .map(|l| match *l {
                LightDesc::Point {
                    position,
                    intensity,
                } => Light::Point {
                    position,
                    intensity,
                },
                LightDesc::Directional {
                    direction,
                    irradiance,
                } => Light::Directional {
                    direction: normalize(direction),
                    irradiance,
                    scene_center,
                    scene_radius,
                },
                LightDesc::Environment { radiance } => Light::Environment {
                    radiance,
                    scene_center,
                    scene_radius,
                },
            })
            .collect();
        for &t in &self.emitters {
            let tri = self.triangles[t as usize];
            if let MaterialKind::Emitter { radiance } =
                self.desc.materials[self.material[t as usize] as usize].kind
            {
                out.push(Light::Triangle {
                    v0: tri.v0,
                    v1: tri.v1,
                    v2: tri.v2,
                    radiance,
                });
            }
        }
        out
    }

    /// The core BSDF of every material (an emitter's BSDF is black), indexed like
    /// `desc.materials`.
    pub fn core_bsdfs(&self) -> Vec<Bsdf> {
        self.desc
            .materials
            .iter()
            .map(|m| match m.kind {
                MaterialKind::Lambert { kd } => Bsdf::Lambert { kd },
                MaterialKind::Phong { kd, ks, exponent } => Bsdf::Phong {
                    kd,
                    ks,
                    n: exponent,
                },
                MaterialKind::Mirror => Bsdf::Mirror,
                MaterialKind::Glass { ior } => Bsdf::Dielectric { ior },
                MaterialKind::Emitter { .. } => Bsdf::Lambert { kd: [0.0; 3] },
            })
            .collect()
    }

    /// The core pinhole camera (validated at load, so `None` does not happen for a built
    /// scene).
    pub fn core_camera(&self) -> Option<Camera> {
        let c = &self.desc.camera;
        Camera::new(c.position, c.forward, c.up, c.hfov_deg, c.width, c.height)
    }
}

/// Area of a triangle.
pub fn triangle_area(t: &Triangle) -> f32 {
    let n = geometric_normal_unnormalized(t);
    0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
}

fn geometric_normal_unnormalized(t: &Triangle) -> [f32; 3] {
    let e1 = [0, 1, 2].map(|a| t.v1[a] - t.v0[a]);
    let e2 = [0, 1, 2].map(|a| t.v2[a] - t.v0[a]);
    [
        e1[1] * e2[2] - e1[2] * e2[1],
        e1[2] * e2[0] - e1[0] * e2[2],
        e1[0] * e2[1] - e1[1] * e2[0],
    ]
}

/// `v/|v|`, `+z` for a zero or non-finite `v` (the core's [`normalize_or`]).
fn normalize(v: [f32; 3]) -> [f32; 3] {
    bdpm_core::vector::normalize_or(v, [0.0, 0.0, 1.0])
}

/// The 1-based line of the `index`-th `[[table]]` header (or of `[table]`), and of `key`
/// inside it when given. Used to point errors at the file.
fn locate(
    text: Option<&str>,
    table: &str,
    index: Option<usize>,
    key: Option<&str>,
) -> Option<usize> {
    let text = text?;
    let header = match index {
        Some(_) => format!("[[{table}]]"),
        None => format!("[{table}]"),
    };
    let mut seen = 0usize;
    let mut start = None;
    for (n, line) in text.lines().enumerate() {
        if line.trim() == header {
            if index.is_none_or(|i| i == seen) {
                start = Some(n);
                break;
            }
            seen += 1;
        }
    }
    let start = start?;
    let Some(key) = key else {
        return Some(start + 1);
    };
    for (n, line) in text.lines().enumerate().skip(start + 1) {
        let t = line.trim_start();
        if t.starts_with('[') {
            break;
        }
        if t.strip_prefix(key)
            .is_some_and(|r| r.trim_start().starts_with('='))
        {
            return Some(n + 1);
        }
    }
    Some(start + 1)
}

struct Ctx<'a> {
    file: &'a str,
    text: Option<&'a str>,
}

impl Ctx<'_> {
    fn err(
        &self,
        table: &str,
        index: Option<usize>,
        key: Option<&str>,
        message: SceneErrorKind,
    ) -> SceneError {
        let field = match (index, key) {
            (Some(i), Some(k)) => format!("{table}[{i}].{k}"),
            (Some(i), None) => format!("{table}[{i}]"),
            (None, Some(k)) => format!("{table}.{k}"),
            (None, None) => table.to_string(),
        };
        SceneError {
            file: self.file.to_string(),
            line: locate(self.text, table, index, key),
            field,
            message: Box::new(message),
        }
    }
}

/// [`SceneErrorKind::Invalid`].
fn invalid(expected: &'static str, value: SceneValue) -> SceneErrorKind {
    SceneErrorKind::Invalid { expected, value }
}

fn finite3(v: [f32; 3]) -> bool {
    v.iter().all(|c| c.is_finite())
}

/// The largest coordinate magnitude a scene may use. `f32` keeps 24 bits: ray offsets and
/// the gather radius are relative to the coordinates, but products such as squared
/// distances and areas leave `f32` range beyond this (measured: the Cornell box scaled to
/// coordinates 5.6e8 renders exactly as at 560, at 5.6e9 it is 42 % dark, at 5.6e10 black).
pub const MAX_COORDINATE: f32 = 1.0e8;

/// The most triangles a scene may have (spheres tessellated, OBJ meshes loaded), checked
/// before any sphere is tessellated: 2^25 ≈ 33.5 M, about 2.5 GiB of scene arrays and
/// 10 GiB with the BVH and its build (40 spheres at subdivision 8, 52 M triangles from a
/// 7 KB file, are refused).
pub const MAX_SCENE_TRIANGLES: u64 = 1 << 25;

fn in_range3(v: [f32; 3]) -> bool {
    v.iter().all(|c| c.is_finite() && c.abs() <= MAX_COORDINATE)
}

fn range_message(v: [f32; 3]) -> String {
    format!(
        "expected finite coordinates within ±{MAX_COORDINATE:e} (f32 precision; scale the scene down), got {v:?}"
    )
}

fn nonneg3(v: [f32; 3]) -> bool {
    v.iter().all(|c| c.is_finite() && *c >= 0.0)
}

impl Scene {
    /// The built-in scene `name`.
    ///
    /// # Errors
    /// An unknown name (the message lists the built-ins).
    pub fn builtin(name: &str) -> Result<Scene, SceneError> {
        let desc = builtin::builtin(name).ok_or_else(|| SceneError {
            file: format!("builtin:{name}"),
            line: None,
            field: "scene".into(),
            message: Box::new(SceneErrorKind::UnknownBuiltin { name: name.into() }),
        })?;
        Scene::from_desc(desc, &format!("builtin:{name}"), None, None)
    }

    /// A built-in name, or else a scene file.
    ///
    /// # Errors
    /// As [`Scene::builtin`] and [`Scene::load`].
    pub fn resolve(name_or_file: &str) -> Result<Scene, SceneError> {
        if builtin::NAMES.contains(&name_or_file) {
            return Scene::builtin(name_or_file);
        }
        let p = Path::new(name_or_file);
        if !p.exists() {
            return Err(SceneError {
                file: name_or_file.to_string(),
                line: None,
                field: "--scene".into(),
                message: Box::new(SceneErrorKind::NotFound),
            });
        }
        Scene::load(p)
    }

    /// Loads a scene file: TOML, or Mitsuba XML (`.xml`, strict, no `-D` parameters; see
    /// [`mitsuba::load`] for the options).
    ///
    /// # Errors
    /// Unreadable file, TOML syntax or type errors (with line), and every validation error of
    /// [`Scene::from_desc`].
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        if mitsuba::is_xml(path) {
            return mitsuba::load(path, &mitsuba::LoadOptions::default())
                .map(|l| l.scene)
                .map_err(SceneError::from);
        }
        let file = path.display().to_string();
        let text =
            crate::input::read_text_bounded(path, crate::input::MAX_SCENE_FILE_BYTES, "scene file")
                .map_err(|e| SceneError {
                    file: file.clone(),
                    line: None,
                    field: "file".into(),
                    message: Box::new(SceneErrorKind::Read(e)),
                })?;
        let desc = parse_toml(&text, &file)?;
        let base = path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        Scene::from_desc(desc, &file, Some(&text), Some(&base))
    }

    /// Validates `desc` and builds the flat arrays. `file` and `text` are for error messages;
    /// `base` resolves OBJ paths.
    ///
    /// # Errors
    /// A [`SceneError`] naming the first invalid field.
    pub fn from_desc(
        mut desc: SceneDesc,
        file: &str,
        text: Option<&str>,
        base: Option<&Path>,
    ) -> Result<Scene, SceneError> {
        let cx = Ctx { file, text };
        validate_camera(&cx, &desc.camera)?;
        validate_render(&cx, &desc.render)?;
        for (i, m) in desc.materials.iter().enumerate() {
            validate_material(&cx, i, m)?;
            if desc.materials[..i].iter().any(|o| o.name == m.name) {
                return Err(cx.err(
                    "materials",
                    Some(i),
                    Some("name"),
                    SceneErrorKind::DuplicateMaterial {
                        name: m.name.clone(),
                    },
                ));
            }
        }
        let find =
            |cx: &Ctx, table: &str, i: usize, key: &str, name: &str, mats: &[MaterialDesc]| {
                mats.iter()
                    .position(|m| m.name == name)
                    .map(|k| k as u32)
                    .ok_or_else(|| {
                        cx.err(
                            table,
                            Some(i),
                            Some(key),
                            SceneErrorKind::UnknownMaterial {
                                name: name.into(),
                                defined: mats.iter().map(|m| m.name.clone()).collect(),
                            },
                        )
                    })
            };
        let mut triangles = Vec::new();
        let mut normals = Vec::new();
        let mut material = Vec::new();
        let meshes = desc.meshes.clone();
        for (i, m) in meshes.iter().enumerate() {
            let inline = !m.vertices.is_empty() || !m.triangles.is_empty() || !m.quads.is_empty();
            if m.obj.is_some() && m.ply.is_some() {
                return Err(cx.err("meshes", Some(i), Some("ply"), SceneErrorKind::ObjAndPly));
            }
            match (m.obj.as_ref().or(m.ply.as_ref()), inline) {
                (Some(_), true) => {
                    return Err(cx.err(
                        "meshes",
                        Some(i),
                        Some(meshfile::data_key(m)),
                        SceneErrorKind::FileAndInline,
                    ));
                }
                (None, false) => {
                    return Err(cx.err("meshes", Some(i), None, SceneErrorKind::EmptyMesh));
                }
                _ => {}
            }
            if m.obj.is_some() || meshfile::is_extended(m) {
                let key = meshfile::data_key(m);
                let (path, loaded) = meshfile::load_mesh(m, base).map_err(|e| {
                    let kind = match e {
                        meshfile::MeshFileError::Obj(e) => SceneErrorKind::Obj(e),
                        e => SceneErrorKind::MeshFile(e),
                    };
                    cx.err("meshes", Some(i), Some(key), kind)
                })?;
                // MTL values get the scene file's rules.
                let mtl_cx = Ctx { file, text: None };
                for (k, mm) in loaded.materials.iter().enumerate() {
                    validate_material(&mtl_cx, k, mm).map_err(|e| {
                        cx.err(
                            "meshes",
                            Some(i),
                            Some(key),
                            SceneErrorKind::Mtl(Box::new(MtlError {
                                path: path.clone(),
                                material: mm.name.clone(),
                                key: e.field.rsplit('.').next().unwrap_or("").into(),
                                problem: *e.message,
                            })),
                        )
                    })?;
                }
                let fixed = match &m.material {
                    Some(name) => Some(find(&cx, "meshes", i, "material", name, &desc.materials)?),
                    None => None,
                };
                let first_new = desc.materials.len() as u32;
                if fixed.is_none() {
                    if loaded.materials.is_empty() {
                        return Err(cx.err(
                            "meshes",
                            Some(i),
                            Some("material"),
                            if key == "obj" {
                                SceneErrorKind::NoMtlMaterials
                            } else {
                                SceneErrorKind::MissingPlacedMaterial
                            },
                        ));
                    }
                    for mm in &loaded.materials {
                        desc.materials.push(mm.clone());
                    }
                }
                if let Some((k, v)) = loaded.triangles.iter().enumerate().find_map(|(k, t)| {
                    [t.v0, t.v1, t.v2]
                        .into_iter()
                        .find(|v| !in_range3(*v))
                        .map(|v| (k, v))
                }) {
                    return Err(cx.err(
                        "meshes",
                        Some(i),
                        Some(key),
                        SceneErrorKind::FileVertexOutOfRange {
                            path: path.clone(),
                            triangle: k,
                            vertex: v,
                        },
                    ));
                }
                for (k, t) in loaded.triangles.iter().enumerate() {
                    let mat = match fixed {
                        Some(f) => f,
                        None => match loaded.material[k] {
                            Some(mi) => first_new + mi,
                            None => {
                                return Err(cx.err(
                                    "meshes",
                                    Some(i),
                                    Some("material"),
                                    SceneErrorKind::FaceWithoutMaterial { face: k },
                                ));
                            }
                        },
                    };
                    triangles.push(*t);
                    normals.push(loaded.normals[k]);
                    material.push(mat);
                }
                continue;
            }
            let Some(name) = &m.material else {
                return Err(cx.err(
                    "meshes",
                    Some(i),
                    Some("material"),
                    SceneErrorKind::MissingMaterial,
                ));
            };
            let mat = find(&cx, "meshes", i, "material", name, &desc.materials)?;
            if let Some(k) = m.vertices.iter().position(|v| !in_range3(*v)) {
                return Err(cx.err(
                    "meshes",
                    Some(i),
                    Some("vertices"),
                    SceneErrorKind::VertexOutOfRange {
                        vertex: k,
                        value: m.vertices[k],
                    },
                ));
            }
            let n = m.vertices.len() as u32;
            let mut add = |idx: [u32; 3], what: &str, k: usize| -> Result<(), SceneError> {
                if let Some(bad) = idx.iter().find(|&&x| x >= n) {
                    return Err(cx.err(
                        "meshes",
                        Some(i),
                        Some(what),
                        SceneErrorKind::IndexOutOfRange {
                            entry: k,
                            index: *bad,
                            vertices: n,
                        },
                    ));
                }
                let t = Triangle {
                    v0: m.vertices[idx[0] as usize],
                    v1: m.vertices[idx[1] as usize],
                    v2: m.vertices[idx[2] as usize],
                };
                let g = normalize(geometric_normal_unnormalized(&t));
                triangles.push(t);
                normals.push([g; 3]);
                material.push(mat);
                Ok(())
            };
            for (k, t) in m.triangles.iter().enumerate() {
                add(*t, "triangles", k)?;
            }
            for (k, q) in m.quads.iter().enumerate() {
                add([q[0], q[1], q[2]], "quads", k)?;
                add([q[0], q[2], q[3]], "quads", k)?;
            }
        }
        let sphere_triangles: u64 = desc
            .spheres
            .iter()
            .map(|s| 20u64 << (2 * s.subdivisions.min(16)))
            .sum();
        let total = sphere_triangles + triangles.len() as u64;
        if total > MAX_SCENE_TRIANGLES {
            return Err(cx.err(
                "spheres",
                None,
                Some("subdivisions"),
                SceneErrorKind::TooManyTriangles {
                    total,
                    from_meshes: triangles.len(),
                    from_spheres: sphere_triangles,
                    spheres: desc.spheres.len(),
                },
            ));
        }
        for (i, s) in desc.spheres.iter().enumerate() {
            if !in_range3(s.center) {
                return Err(cx.err(
                    "spheres",
                    Some(i),
                    Some("center"),
                    SceneErrorKind::OutOfRange { value: s.center },
                ));
            }
            if !(s.radius.is_finite() && s.radius <= MAX_COORDINATE) {
                return Err(cx.err(
                    "spheres",
                    Some(i),
                    Some("radius"),
                    SceneErrorKind::RadiusOutOfRange { value: s.radius },
                ));
            }
            if !(s.radius.is_finite() && s.radius > 0.0) {
                return Err(cx.err(
                    "spheres",
                    Some(i),
                    Some("radius"),
                    SceneErrorKind::Invalid {
                        expected: "a finite radius > 0",
                        value: SceneValue::Number(s.radius),
                    },
                ));
            }
            if s.subdivisions > 8 {
                return Err(cx.err(
                    "spheres",
                    Some(i),
                    Some("subdivisions"),
                    SceneErrorKind::Invalid {
                        expected: "0..=8 (20·4ⁿ triangles)",
                        value: SceneValue::Count(s.subdivisions),
                    },
                ));
            }
            let main = find(&cx, "spheres", i, "material", &s.material, &desc.materials)?;
            let lower = match &s.lower_material {
                Some(n) => Some(find(
                    &cx,
                    "spheres",
                    i,
                    "lower_material",
                    n,
                    &desc.materials,
                )?),
                None => None,
            };
            let mut bands = Vec::with_capacity(s.bands.len());
            for b in &s.bands {
                if !(b.below.is_finite() && (-1.0..=1.0).contains(&b.below)) {
                    return Err(cx.err(
                        "spheres",
                        Some(i),
                        Some("bands.below"),
                        SceneErrorKind::Invalid {
                            expected: "a height in -1..=1 (radii)",
                            value: SceneValue::Number(b.below),
                        },
                    ));
                }
                bands.push((
                    b.below,
                    find(
                        &cx,
                        "spheres",
                        i,
                        "bands.material",
                        &b.material,
                        &desc.materials,
                    )?,
                ));
            }
            let cap = match &s.cap {
                Some(c) => Some((
                    c.z,
                    find(&cx, "spheres", i, "cap", &c.material, &desc.materials)?,
                )),
                None => None,
            };
            for t in crate::mesh::icosphere(s.subdivisions, 1.0, [0.0; 3]) {
                let zc = (t.v0[2] + t.v1[2] + t.v2[2]) / 3.0;
                let band = bands.iter().find(|(below, _)| zc < *below).map(|b| b.1);
                let mat = match (cap, band, lower) {
                    (Some((cz, cm)), _, _) if zc > cz => cm,
                    (_, Some(bm), _) => bm,
                    (_, _, Some(lm)) if zc < 0.0 => lm,
                    _ => main,
                };
                let sign = if s.inside { -1.0 } else { 1.0 };
                let (a, b, c) = if s.inside {
                    (t.v0, t.v2, t.v1)
                } else {
                    (t.v0, t.v1, t.v2)
                };
                let place = |p: [f32; 3]| [0, 1, 2].map(|k| s.center[k] + s.radius * p[k]);
                triangles.push(Triangle {
                    v0: place(a),
                    v1: place(b),
                    v2: place(c),
                });
                normals.push([a, b, c].map(|p| normalize(p.map(|x| sign * x))));
                material.push(mat);
            }
        }
        for (i, l) in desc.lights.iter().enumerate() {
            validate_light(&cx, i, l)?;
        }
        let emitters: Vec<u32> = (0..material.len() as u32)
            .filter(|&t| {
                matches!(
                    desc.materials[material[t as usize] as usize].kind,
                    MaterialKind::Emitter { .. }
                )
            })
            .collect();
        if triangles.is_empty() {
            return Err(cx.err("meshes", None, None, SceneErrorKind::NoGeometry));
        }
        let mut scene = Scene {
            desc,
            source: file.to_string(),
            triangles,
            normals,
            material,
            emitters,
            features: SceneFeatures::default(),
        };
        scene.features = TransportFeatures::of(
            &scene.core_bsdfs(),
            &scene.material,
            scene.material.len(),
            &scene.core_lights(),
        );
        if !scene.features.delta_lights && !scene.features.area_lights {
            return Err(cx.err("lights", None, None, SceneErrorKind::NoLight));
        }
        Ok(scene)
    }
}

fn validate_camera(cx: &Ctx, c: &CameraDesc) -> Result<(), SceneError> {
    for (key, v) in [
        ("position", c.position),
        ("forward", c.forward),
        ("up", c.up),
    ] {
        if !finite3(v) {
            return Err(cx.err(
                "camera",
                None,
                Some(key),
                SceneErrorKind::Invalid {
                    expected: "finite coordinates",
                    value: SceneValue::Vector(v),
                },
            ));
        }
    }
    if !in_range3(c.position) {
        return Err(cx.err(
            "camera",
            None,
            Some("position"),
            SceneErrorKind::OutOfRange { value: c.position },
        ));
    }
    // Directions are normalised in f64 first, so a long but valid `forward` (or `up`) is
    // not mistaken for a degenerate pair by an overflowing cross product.
    let unit = |v: [f32; 3]| {
        let d = v.map(f64::from);
        let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        (l > 0.0 && l.is_finite()).then(|| d.map(|x| x / l))
    };
    let Some(f) = unit(c.forward) else {
        return Err(cx.err(
            "camera",
            None,
            Some("forward"),
            SceneErrorKind::Degenerate {
                expected: "a non-zero direction",
            },
        ));
    };
    let Some(u) = unit(c.up) else {
        return Err(cx.err(
            "camera",
            None,
            Some("up"),
            SceneErrorKind::Degenerate {
                expected: "a non-zero direction",
            },
        ));
    };
    let cr = [
        f[1] * u[2] - f[2] * u[1],
        f[2] * u[0] - f[0] * u[2],
        f[0] * u[1] - f[1] * u[0],
    ];
    let lc = (cr.iter().map(|x| x * x).sum::<f64>()).sqrt();
    if lc <= 1e-6 {
        return Err(cx.err(
            "camera",
            None,
            Some("up"),
            SceneErrorKind::Degenerate {
                expected: "a direction not parallel to `forward`",
            },
        ));
    }
    if !(c.hfov_deg > 0.0 && c.hfov_deg < 180.0) {
        return Err(cx.err(
            "camera",
            None,
            Some("hfov_deg"),
            SceneErrorKind::Invalid {
                expected: "degrees in (0, 180)",
                value: SceneValue::Number(c.hfov_deg),
            },
        ));
    }
    for (key, v) in [("width", c.width), ("height", c.height)] {
        if !(1..=16384).contains(&v) {
            return Err(cx.err(
                "camera",
                None,
                Some(key),
                SceneErrorKind::Invalid {
                    expected: "1..=16384 pixels",
                    value: SceneValue::Count(v),
                },
            ));
        }
    }
    Ok(())
}

/// The `[render]` table gets the rules of the matching command-line flags
/// (`render::RenderSettings::validate`), reported as fields of the file.
fn validate_render(cx: &Ctx, r: &RenderDesc) -> Result<(), SceneError> {
    let bad = |key: &str, value: SceneValue, expected: &'static str| {
        Err(cx.err(
            "render",
            None,
            Some(key),
            SceneErrorKind::InvalidSetting { value, expected },
        ))
    };
    if !(1..=16).contains(&r.bdd) {
        return bad("bdd", SceneValue::Count(r.bdd), "1 to 16");
    }
    if !(r.radius.is_finite() && r.radius > 0.0) {
        return bad("radius", SceneValue::Number(r.radius), "a finite value > 0");
    }
    if r.photons == 0 || u64::from(r.photons) > 1 << 30 {
        return bad(
            "photons",
            SceneValue::Count(r.photons),
            "1 to 2^30 light paths per iteration",
        );
    }
    if r.iterations == 0 {
        return bad("iterations", SceneValue::Count(0), "at least 1");
    }
    Ok(())
}

fn validate_material(cx: &Ctx, i: usize, m: &MaterialDesc) -> Result<(), SceneError> {
    let bad =
        |key: &str, message: SceneErrorKind| Err(cx.err("materials", Some(i), Some(key), message));
    match &m.kind {
        MaterialKind::Lambert { kd } => {
            if !nonneg3(*kd) {
                return bad("kd", invalid("finite values >= 0", SceneValue::Vector(*kd)));
            }
        }
        MaterialKind::Phong { kd, ks, exponent } => {
            if !nonneg3(*kd) {
                return bad("kd", invalid("finite values >= 0", SceneValue::Vector(*kd)));
            }
            if !nonneg3(*ks) {
                return bad("ks", invalid("finite values >= 0", SceneValue::Vector(*ks)));
            }
            if !(exponent.is_finite() && *exponent >= 0.0 && *exponent <= 1e6) {
                return bad(
                    "exponent",
                    invalid("0..=1e6", SceneValue::Number(*exponent)),
                );
            }
        }
        MaterialKind::Mirror => {}
        MaterialKind::Glass { ior } => {
            if !(ior.is_finite() && *ior > 0.0) {
                return bad(
                    "ior",
                    invalid("a finite index > 0", SceneValue::Number(*ior)),
                );
            }
        }
        MaterialKind::Emitter { radiance } => {
            if !nonneg3(*radiance) {
                return bad(
                    "radiance",
                    invalid("finite values >= 0", SceneValue::Vector(*radiance)),
                );
            }
        }
    }
    Ok(())
}

fn validate_light(cx: &Ctx, i: usize, l: &LightDesc) -> Result<(), SceneError> {
    let bad =
        |key: &str, message: SceneErrorKind| Err(cx.err("lights", Some(i), Some(key), message));
    match l {
        LightDesc::Point {
            position,
            intensity,
        } => {
            if !in_range3(*position) {
                return bad("position", SceneErrorKind::OutOfRange { value: *position });
            }
            if !nonneg3(*intensity) {
                return bad(
                    "intensity",
                    invalid("finite values >= 0 (W/sr)", SceneValue::Vector(*intensity)),
                );
            }
        }
        LightDesc::Directional {
            direction,
            irradiance,
        } => {
            if !finite3(*direction) || direction.iter().all(|&x| x == 0.0) {
                return bad(
                    "direction",
                    invalid(
                        "a finite non-zero direction",
                        SceneValue::Vector(*direction),
                    ),
                );
            }
            if !nonneg3(*irradiance) {
                return bad(
                    "irradiance",
                    invalid("finite values >= 0 (W/m²)", SceneValue::Vector(*irradiance)),
                );
            }
        }
        LightDesc::Environment { radiance } => {
            if !nonneg3(*radiance) {
                return bad(
                    "radiance",
                    invalid("finite values >= 0", SceneValue::Vector(*radiance)),
                );
            }
        }
    }
    Ok(())
}

/// Parses scene TOML; syntax and type errors keep toml's line and column.
///
/// # Errors
/// A [`SceneError`] with the line of the problem.
pub fn parse_toml(text: &str, file: &str) -> Result<SceneDesc, SceneError> {
    toml::from_str::<SceneDesc>(text).map_err(|e| {
        let line = e
            .span()
            .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
        let mut message = e.message().trim().to_string();
        // toml names the position, not the key, of a duplicate: name the key too.
        if message.contains("duplicate key")
            && let Some(key) = e.span().and_then(|s| text.get(s)).map(str::trim)
            && !key.is_empty()
            && !message.contains(key)
        {
            message = format!("{message} `{}`", key.trim_matches(['[', ']']));
        }
        SceneError {
            file: file.to_string(),
            line,
            field: "toml".into(),
            message: Box::new(SceneErrorKind::Toml { message, source: e }),
        }
    })
}

/// The description as TOML (what `bdpm scenes --export NAME` prints).
///
/// # Errors
/// toml's serialisation error (not expected for valid descriptions).
pub fn export_toml(desc: &SceneDesc) -> Result<String, toml::ser::Error> {
    toml::to_string(desc)
}
