//! The scene description: what a scene file holds (TOML through serde), and what the built-in
//! scenes are written as. A description is pure data; [`super::Scene::from_desc`] turns it into
//! triangles, materials and lights, validating every reference on the way.
//!
//! File format (every table and field; `deny_unknown_fields` everywhere, so a typo is an
//! error that names the field):
//!
//! ```toml
//! name = "my-scene"
//! [camera]                      # pinhole, horizontal field of view, box pixel filter
//! position = [0.0, -4.0, 0.2]
//! forward = [0.0, 1.0, 0.0]
//! up = [0.0, 0.0, 1.0]
//! hfov_deg = 45.0
//! width = 512
//! height = 512
//! [[materials]]                 # type = lambert | phong | mirror | glass | emitter
//! name = "floor"
//! type = "phong"
//! kd = [0.1, 0.1, 0.1]
//! ks = [0.7, 0.7, 0.7]
//! exponent = 90.0
//! [[meshes]]                    # inline vertices + triangles/quads, or obj = "file.obj"
//! material = "floor"
//! vertices = [[0,0,0], [1,0,0], [1,1,0], [0,1,0]]
//! quads = [[0, 1, 2, 3]]        # a b c d -> (a,b,c) (a,c,d)
//! [[spheres]]
//! center = [0.0, 0.0, 0.0]
//! radius = 0.5
//! material = "floor"
//! subdivisions = 6              # icosahedron subdivided n times, smooth shading normals
//! inside = false                # true: normals face the centre
//! lower_material = "floor"      # optional: triangles with centroid z < 0 (radii)
//! bands = [{ below = -0.3, material = "floor" }]  # optional latitude bands, first match wins
//! cap = { z = 0.95, material = "floor" }          # optional: centroid z > 0.95, before bands
//! [[lights]]                    # type = point | directional | environment
//! type = "point"
//! position = [0.0, -0.5, 1.0]
//! intensity = [5.57, 5.57, 5.57]
//! [render]
//! bdd = 1
//! radius = 0.01
//! photons = 100000
//! iterations = 16
//! ```
//!
//! Area lights are meshes whose material is an `emitter` (one-sided, black BSDF).

use serde::{Deserialize, Serialize};

/// A whole scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneDesc {
    /// Scene name.
    pub name: String,
    /// The camera.
    pub camera: CameraDesc,
    /// Named materials.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub materials: Vec<MaterialDesc>,
    /// Triangle meshes.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub meshes: Vec<MeshDesc>,
    /// Spheres (tessellated).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub spheres: Vec<SphereDesc>,
    /// Point, directional and environment lights.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub lights: Vec<LightDesc>,
    /// Render settings (defaults of `bdpm render`).
    #[serde(default)]
    pub render: RenderDesc,
}

/// A pinhole camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraDesc {
    /// Eye position.
    pub position: [f32; 3],
    /// Viewing direction.
    pub forward: [f32; 3],
    /// Approximate up direction.
    pub up: [f32; 3],
    /// Horizontal field of view, degrees.
    pub hfov_deg: f32,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
}

/// A named material.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "MaterialRepr", into = "MaterialRepr")]
pub struct MaterialDesc {
    /// Name meshes and spheres refer to.
    pub name: String,
    /// The BSDF.
    pub kind: MaterialKind,
}

/// The BSDFs of `docs/scenes.md`.
#[derive(Clone, Debug, PartialEq)]
pub enum MaterialKind {
    /// Lambertian, albedo `kd`.
    Lambert {
        /// Albedo.
        kd: [f32; 3],
    },
    /// SmallVCM's Phong: diffuse + cosⁿ lobe.
    Phong {
        /// Diffuse albedo.
        kd: [f32; 3],
        /// Glossy albedo.
        ks: [f32; 3],
        /// Lobe exponent n.
        exponent: f32,
    },
    /// Ideal mirror, reflectance 1.
    Mirror,
    /// Smooth dielectric, index `ior` inside, 1 outside.
    Glass {
        /// Index of refraction.
        ior: f32,
    },
    /// One-sided area emitter with a black BSDF, radiance `radiance`.
    Emitter {
        /// Emitted radiance, W·sr⁻¹·m⁻².
        radiance: [f32; 3],
    },
}

/// The on-disk form of a material: one flat table, `type` plus the fields that type needs
/// (a flat struct, so unknown and misplaced fields are errors that name the field).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MaterialRepr {
    name: String,
    #[serde(rename = "type")]
    kind: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    kd: Option<[f32; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    ks: Option<[f32; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    exponent: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    ior: Option<f32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    radiance: Option<[f32; 3]>,
}

/// Why a material table does not make a material (serde turns it into toml's message).
#[derive(Debug, thiserror::Error)]
enum MaterialReprError {
    #[error("material '{name}' of type '{kind}' needs `{field}`")]
    Needs {
        name: String,
        kind: String,
        field: &'static str,
    },
    #[error("material '{name}' of type '{kind}' has no field `{field}`")]
    Extra {
        name: String,
        kind: String,
        field: &'static str,
    },
    #[error(
        "material '{name}': unknown type '{kind}', expected lambert, phong, mirror, glass or emitter"
    )]
    UnknownType { name: String, kind: String },
}

impl TryFrom<MaterialRepr> for MaterialDesc {
    type Error = MaterialReprError;
    fn try_from(r: MaterialRepr) -> Result<Self, MaterialReprError> {
        let name = r.name.clone();
        let needs = |field: &'static str| MaterialReprError::Needs {
            name: name.clone(),
            kind: r.kind.clone(),
            field,
        };
        let need = |v: Option<[f32; 3]>, field: &'static str| v.ok_or_else(|| needs(field));
        let extra = |allowed: &[&str]| -> Result<(), MaterialReprError> {
            let present = [
                ("kd", r.kd.is_some()),
                ("ks", r.ks.is_some()),
                ("exponent", r.exponent.is_some()),
                ("ior", r.ior.is_some()),
                ("radiance", r.radiance.is_some()),
            ];
            match present.iter().find(|(f, on)| *on && !allowed.contains(f)) {
                Some((f, _)) => Err(MaterialReprError::Extra {
                    name: name.clone(),
                    kind: r.kind.clone(),
                    field: f,
                }),
                None => Ok(()),
            }
        };
        let kind = match r.kind.as_str() {
            "lambert" => {
                extra(&["kd"])?;
                MaterialKind::Lambert {
                    kd: need(r.kd, "kd")?,
                }
            }
            "phong" => {
                extra(&["kd", "ks", "exponent"])?;
                MaterialKind::Phong {
                    kd: need(r.kd, "kd")?,
                    ks: need(r.ks, "ks")?,
                    exponent: r.exponent.ok_or_else(|| needs("exponent"))?,
                }
            }
            "mirror" => {
                extra(&[])?;
                MaterialKind::Mirror
            }
            "glass" => {
                extra(&["ior"])?;
                MaterialKind::Glass {
                    ior: r.ior.ok_or_else(|| needs("ior"))?,
                }
            }
            "emitter" => {
                extra(&["radiance"])?;
                MaterialKind::Emitter {
                    radiance: need(r.radiance, "radiance")?,
                }
            }
            other => {
                return Err(MaterialReprError::UnknownType {
                    name,
                    kind: other.into(),
                });
            }
        };
        Ok(MaterialDesc { name, kind })
    }
}

impl From<MaterialDesc> for MaterialRepr {
    fn from(m: MaterialDesc) -> Self {
        let mut r = MaterialRepr {
            name: m.name,
            kind: String::new(),
            kd: None,
            ks: None,
            exponent: None,
            ior: None,
            radiance: None,
        };
        match m.kind {
            MaterialKind::Lambert { kd } => {
                r.kind = "lambert".into();
                r.kd = Some(kd);
            }
            MaterialKind::Phong { kd, ks, exponent } => {
                r.kind = "phong".into();
                r.kd = Some(kd);
                r.ks = Some(ks);
                r.exponent = Some(exponent);
            }
            MaterialKind::Mirror => r.kind = "mirror".into(),
            MaterialKind::Glass { ior } => {
                r.kind = "glass".into();
                r.ior = Some(ior);
            }
            MaterialKind::Emitter { radiance } => {
                r.kind = "emitter".into();
                r.radiance = Some(radiance);
            }
        }
        r
    }
}

impl MaterialKind {
    /// True for mirror and glass.
    pub fn is_specular(&self) -> bool {
        matches!(self, MaterialKind::Mirror | MaterialKind::Glass { .. })
    }
}

/// A triangle mesh: inline data, an OBJ file or a PLY file; optionally placed by an affine
/// `transform` and with a shading-normal rule ([`super::meshfile`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshDesc {
    /// Material name; for OBJ meshes optional (then the MTL materials are used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub material: Option<String>,
    /// Inline vertex positions.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub vertices: Vec<[f32; 3]>,
    /// Inline triangles (vertex indices).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub triangles: Vec<[u32; 3]>,
    /// Inline quads `a b c d` → `(a,b,c)`, `(a,c,d)`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub quads: Vec<[u32; 4]>,
    /// An OBJ file (relative to the scene file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obj: Option<String>,
    /// A PLY file (ASCII or binary, relative to the scene file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ply: Option<String>,
    /// Affine object-to-world matrix, row-major 4×4 with last row `[0, 0, 0, 1]`: points
    /// `p' = M·(p, 1)`, normals by the inverse transpose.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub transform: Option<[[f64; 4]; 4]>,
    /// Shading normals: `file` (the file's, else the face's; the default), `face` or `smooth`
    /// (the file's, else angle-weighted vertex normals).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shading_normals: Option<super::meshfile::ShadingNormals>,
    /// Turn the mesh around: reversed winding and negated shading normals.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub flip_normals: bool,
}

/// A tessellated sphere with smooth shading normals.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereDesc {
    /// Centre.
    pub center: [f32; 3],
    /// Radius.
    pub radius: f32,
    /// Material name.
    pub material: String,
    /// Icosahedron subdivisions (20·4ⁿ triangles).
    #[serde(default = "default_subdivisions")]
    pub subdivisions: u32,
    /// Normals face the centre (the inside of a closed room).
    #[serde(default)]
    pub inside: bool,
    /// Optional material for triangles whose centroid has z above `cap_z` (relative to the
    /// centre, in radii): the emitting cap of the validation spheres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cap: Option<SphereCap>,
    /// Optional material for triangles whose centroid lies below the centre (z < 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lower_material: Option<String>,
    /// Optional latitude bands: a triangle whose centroid has z below a band's `below` (in
    /// radii, relative to the centre) takes the band's material; the first such band in
    /// order wins, and the cap comes before every band. `lower_material` is the band
    /// `below = 0` after these.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bands: Vec<SphereBand>,
}

/// A latitude band of a sphere with its own material ([`SphereDesc::bands`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereBand {
    /// Triangles with centroid z < `below` (in radii, relative to the centre), in `-1..=1`.
    pub below: f32,
    /// Material name.
    pub material: String,
}

/// The cap of a sphere with its own material.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereCap {
    /// Triangles with centroid z > `z` (in radii, relative to the centre) use `material`.
    pub z: f32,
    /// Material name.
    pub material: String,
}

fn default_subdivisions() -> u32 {
    super::builtin::SVCM_SPHERE_LEVELS
}

/// A light that is not an emitting mesh.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum LightDesc {
    /// Point light, intensity in W/sr.
    Point {
        /// Position.
        position: [f32; 3],
        /// Intensity, W/sr.
        intensity: [f32; 3],
    },
    /// Directional light, irradiance in W/m² on a surface facing it.
    Directional {
        /// Direction the light travels in.
        direction: [f32; 3],
        /// Irradiance, W/m².
        irradiance: [f32; 3],
    },
    /// Constant environment radiance.
    Environment {
        /// Radiance, W·sr⁻¹·m⁻².
        radiance: [f32; 3],
    },
}

/// Render settings a scene suggests (command-line flags override them).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderDesc {
    /// Backward diffuse depth M.
    pub bdd: u32,
    /// Gather radius (scene units).
    pub radius: f32,
    /// Light paths per iteration.
    pub photons: u32,
    /// Iterations.
    pub iterations: u32,
}

impl Default for RenderDesc {
    fn default() -> Self {
        Self {
            bdd: 1,
            radius: 0.01,
            photons: 100_000,
            iterations: 16,
        }
    }
}
