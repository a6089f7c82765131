//! OBJ meshes with their MTL materials, through `tobj`, read with the bounded reader of
//! [`crate::input`]: triangles (polygons fan-triangulated), per-vertex normals (the file's,
//! else the face's), and the MTL materials mapped onto scene materials ([`mtl_material`]).
//! Every value is checked here (finite vertices, indices in range); the materials are then
//! validated by the scene file's rules in [`super::Scene::from_desc`].

use std::path::{Path, PathBuf};

use bdpm_core::geometry::Triangle;
use bdpm_core::vector::normalize_or;

use super::{MaterialDesc, MaterialKind};

/// `v` made unit length, or `+z` when it has none (a degenerate face).
pub(super) fn normalize(v: [f32; 3]) -> [f32; 3] {
    normalize_or(v, [0.0, 0.0, 1.0])
}

/// Why an OBJ file could not be loaded; every variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ObjError {
    /// The bounded read refused or failed.
    #[error(transparent)]
    Read(#[from] crate::input::InputError),
    /// `tobj` could not parse it.
    #[error("{}: {source}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// `tobj`'s error.
        #[source]
        source: tobj::LoadError,
    },
    /// A face names a vertex its model does not have.
    #[error(
        "{}: model '{model}': face vertex index {index} is outside its {vertices} vertices",
        path.display()
    )]
    VertexIndex {
        /// The file.
        path: PathBuf,
        /// The model.
        model: String,
        /// The vertex index.
        index: u32,
        /// The model's vertices.
        vertices: usize,
    },
    /// A face has a vertex with a NaN or infinite coordinate.
    #[error(
        "{}: model '{model}': face {face} has a vertex that is not finite ({vertex:?})",
        path.display()
    )]
    NotFinite {
        /// The file.
        path: PathBuf,
        /// The model.
        model: String,
        /// The face (triangle) index in the model.
        face: usize,
        /// The vertex.
        vertex: [f32; 3],
    },
    /// A face names a normal its model does not have.
    #[error(
        "{}: model '{model}': normal index {index} is outside its {normals} normals",
        path.display()
    )]
    NormalIndex {
        /// The file.
        path: PathBuf,
        /// The model.
        model: String,
        /// The normal index.
        index: usize,
        /// The model's normals.
        normals: usize,
    },
    /// No triangle in the whole file.
    #[error("{}: no triangles", path.display())]
    NoTriangles {
        /// The file.
        path: PathBuf,
    },
}

/// An OBJ file's triangles with per-vertex normals and MTL materials.
#[derive(Clone, Debug, Default)]
pub struct LoadedObj {
    /// Triangles (polygons fan-triangulated by `tobj`).
    pub triangles: Vec<Triangle>,
    /// Per-vertex shading normals (the file's, else the geometric normal).
    pub normals: Vec<[[f32; 3]; 3]>,
    /// Index into `materials` per triangle, if the face has one.
    pub material: Vec<Option<u32>>,
    /// The MTL materials, mapped to scene materials (see [`mtl_material`]).
    pub materials: Vec<MaterialDesc>,
}

/// Maps an MTL material: illum 5/7 or dissolve < 1 → mirror or glass (glass when `Ni` > 1 or
/// dissolve < 1), a non-zero `Ks` with `Ns` → Phong, `Ke` → emitter, else Lambert(`Kd`).
pub fn mtl_material(prefix: &str, m: &tobj::Material) -> MaterialDesc {
    let kd = m.diffuse.unwrap_or([0.5; 3]);
    let ks = m.specular.unwrap_or([0.0; 3]);
    let ke: Option<[f32; 3]> = m.emissive.filter(|e| e.iter().any(|&c| c > 0.0));
    let illum = m.illumination_model.unwrap_or(2);
    let kind = if let Some(radiance) = ke {
        MaterialKind::Emitter { radiance }
    } else if illum == 5 || illum == 7 || m.dissolve.is_some_and(|d| d < 1.0) {
        match m.optical_density {
            Some(ior) if ior > 1.0 => MaterialKind::Glass { ior },
            _ if m.dissolve.is_some_and(|d| d < 1.0) => MaterialKind::Glass { ior: 1.5 },
            _ => MaterialKind::Mirror,
        }
    } else if ks.iter().any(|&c| c > 0.0) && m.shininess.is_some_and(|n| n > 0.0) {
        MaterialKind::Phong {
            kd,
            ks,
            exponent: m.shininess.unwrap_or(1.0),
        }
    } else {
        MaterialKind::Lambert { kd }
    };
    MaterialDesc {
        name: format!("{prefix}:{}", m.name),
        kind,
    }
}

fn face_normal(t: &Triangle) -> [f32; 3] {
    let e1 = [0, 1, 2].map(|a| t.v1[a] - t.v0[a]);
    let e2 = [0, 1, 2].map(|a| t.v2[a] - t.v0[a]);
    normalize([
        e1[1] * e2[2] - e1[2] * e2[1],
        e1[2] * e2[0] - e1[0] * e2[2],
        e1[0] * e2[1] - e1[1] * e2[0],
    ])
}

/// Parses the OBJ text `bytes` read from `path` with `opts`; with `with_mtl` its MTL files
/// are read through the same bounded reader (a missing one is not an error: faces then have
/// no material; an unreadable or oversized one is reported by tobj's caller as "no
/// materials") and mapped onto scene materials ([`mtl_material`]), without they are not
/// opened. The one OBJ parse of both the triangle loader here and the indexed loader of
/// [`super::meshfile`].
pub(super) fn parse_obj(
    path: &Path,
    bytes: &[u8],
    opts: &tobj::LoadOptions,
    with_mtl: bool,
) -> Result<(Vec<tobj::Model>, Vec<MaterialDesc>), tobj::LoadError> {
    use crate::input::{MAX_MESH_FILE_BYTES, read_bounded};
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let (models, mtl) = tobj::load_obj_buf(&mut &bytes[..], opts, |mtl_path| {
        if !with_mtl {
            return Ok((Vec::new(), Default::default()));
        }
        let text = read_bounded(&dir.join(mtl_path), MAX_MESH_FILE_BYTES, "MTL")
            .map_err(|_| tobj::LoadError::OpenFileFailed)?;
        tobj::load_mtl_buf(&mut text.as_slice())
    })?;
    if !with_mtl {
        return Ok((models, Vec::new()));
    }
    let prefix = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let materials = mtl
        .unwrap_or_default()
        .iter()
        .map(|m| mtl_material(&prefix, m))
        .collect();
    Ok((models, materials))
}

/// Loads an OBJ file with its MTL materials (a missing MTL file is not an error: faces then
/// have no material).
///
/// # Errors
/// An [`ObjError`] naming the file: unreadable, what `tobj` reported, a face index outside
/// the vertex or normal list, a vertex that is not finite, or a file without triangles.
pub fn load_obj_with_materials(path: &Path) -> Result<LoadedObj, ObjError> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ..Default::default()
    };
    use crate::input::{MAX_MESH_FILE_BYTES, read_bounded};
    let bytes = read_bounded(path, MAX_MESH_FILE_BYTES, "OBJ")?;
    let (models, materials) =
        parse_obj(path, &bytes, &opts, true).map_err(|source| ObjError::Parse {
            path: path.to_path_buf(),
            source,
        })?;
    let mut out = LoadedObj {
        materials,
        ..Default::default()
    };
    for m in &models {
        let p = &m.mesh.positions;
        let vert = |i: u32| -> Result<[f32; 3], ObjError> {
            let k = i as usize * 3;
            p.get(k..k + 3)
                .map(|s| [s[0], s[1], s[2]])
                .ok_or_else(|| ObjError::VertexIndex {
                    path: path.to_path_buf(),
                    model: m.name.clone(),
                    index: i,
                    vertices: p.len() / 3,
                })
        };
        let nrm = &m.mesh.normals;
        let has_normals = !nrm.is_empty() && m.mesh.normal_indices.len() == m.mesh.indices.len();
        let mat = m
            .mesh
            .material_id
            .and_then(|id| (id < out.materials.len()).then_some(id as u32));
        for (f, idx) in m.mesh.indices.chunks_exact(3).enumerate() {
            let t = Triangle {
                v0: vert(idx[0])?,
                v1: vert(idx[1])?,
                v2: vert(idx[2])?,
            };
            if let Some(v) = [t.v0, t.v1, t.v2]
                .iter()
                .find(|v| !v.iter().all(|c| c.is_finite()))
            {
                return Err(ObjError::NotFinite {
                    path: path.to_path_buf(),
                    model: m.name.clone(),
                    face: f,
                    vertex: *v,
                });
            }
            let n = if has_normals {
                let mut ns = [[0.0f32; 3]; 3];
                for (c, slot) in ns.iter_mut().enumerate() {
                    let k = m.mesh.normal_indices[f * 3 + c] as usize * 3;
                    let v = nrm.get(k..k + 3).ok_or_else(|| ObjError::NormalIndex {
                        path: path.to_path_buf(),
                        model: m.name.clone(),
                        index: k / 3,
                        normals: nrm.len() / 3,
                    })?;
                    *slot = normalize([v[0], v[1], v[2]]);
                }
                ns
            } else {
                [face_normal(&t); 3]
            };
            out.triangles.push(t);
            out.normals.push(n);
            out.material.push(mat);
        }
    }
    if out.triangles.is_empty() {
        return Err(ObjError::NoTriangles {
            path: path.to_path_buf(),
        });
    }
    Ok(out)
}

/// Loads every triangle of an OBJ file (all models, polygons triangulated by `tobj`).
///
/// # Errors
/// As [`load_obj_with_materials`].
pub fn load_obj(path: &Path) -> Result<Vec<Triangle>, ObjError> {
    load_obj_with_materials(path).map(|o| o.triangles)
}
