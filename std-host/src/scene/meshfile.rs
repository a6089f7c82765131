//! Mesh files and placed meshes: PLY (ASCII, binary little and big endian, through
//! `ply-rs-bw`), OBJ as an indexed mesh (through `tobj`), and inline meshes, each optionally
//! moved by an affine `transform`, turned around by `flip_normals` and shaded by a
//! [`ShadingNormals`] rule.
//!
//! Why it is shaped so: the scene description must say everything a Mitsuba shape says
//! (`to_world`, `flip_normals`, `face_normals`, smooth normals computed when a file has
//! none) so that the XML loader can produce a plain [`super::SceneDesc`] and go through the
//! one validation path of [`super::Scene::from_desc`]. A mesh with none of the new fields is
//! left to the original OBJ/MTL loader ([`super::obj`]), so existing scenes load bit for bit
//! as before. Every file goes through the bounded reader of [`crate::input`] and every value
//! is checked (finite positions, indices in range, polygons of at least three corners)
//! before it becomes a triangle.
//!
//! The conventions are Mitsuba 3's (`PackedMesh::set_transform`): positions by `M`, normals
//! by the inverse transpose of `M` and renormalised, the winding reversed when `det M < 0`
//! differs from `flip_normals`, and with `flip_normals` the shading normals negated. Missing
//! normals in `smooth` mode are the angle-weighted sums of the unit face normals at each
//! vertex (Thürmer and Wüthrich), as Mitsuba computes them.

use std::path::{Path, PathBuf};

use bdpm_core::geometry::Triangle;
use bdpm_core::vector::{cross, dot, sub};
use serde::{Deserialize, Serialize};

use super::desc::{MaterialDesc, MeshDesc};
use super::obj::{LoadedObj, ObjError, normalize};
use crate::input::InputError;

/// How a mesh gets its shading normals.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ShadingNormals {
    /// The file's vertex normals where it has them, else the face normal (the default, and
    /// what OBJ meshes always did).
    File,
    /// The face (geometric) normal everywhere: faceted shading (Mitsuba's `face_normals`).
    Face,
    /// The file's vertex normals, else angle-weighted vertex normals computed from the
    /// faces (Mitsuba's default for meshes without normals).
    Smooth,
}

/// A mesh file could not be read or is invalid.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MeshFileError {
    /// The bounded reader refused or failed.
    #[error(transparent)]
    Read(InputError),
    /// The OBJ/MTL loader of a plain OBJ mesh ([`super::obj`]) failed.
    #[error(transparent)]
    Obj(ObjError),
    /// `tobj` could not parse an OBJ mesh read as an indexed mesh.
    #[error("OBJ {}: {source}", path.display())]
    ObjParse {
        /// The file.
        path: PathBuf,
        /// `tobj`'s error.
        #[source]
        source: tobj::LoadError,
    },
    /// The PLY parser failed (syntax, truncated payload, bad types).
    #[error("PLY {}: {part}: {source}", path.display())]
    PlyParse {
        /// The file.
        path: PathBuf,
        /// What was being read: `header` or `element 'NAME'`.
        part: String,
        /// What `ply-rs-bw` reported.
        #[source]
        source: ply_rs_bw::parser::ParseError,
    },
    /// A PLY file that parses but is not a usable mesh.
    #[error("PLY {}: {problem}", path.display())]
    Ply {
        /// The file.
        path: PathBuf,
        /// What is missing or wrong.
        problem: PlyProblem,
    },
    /// A value of the mesh is invalid (index out of range, non-finite position, …).
    #[error("{what}: {problem}")]
    Invalid {
        /// The file, or `inline mesh`.
        what: String,
        /// What is wrong.
        problem: MeshProblem,
    },
    /// The transform is not an invertible affine matrix of finite numbers.
    #[error("transform: {0}")]
    Transform(TransformError),
}

/// What makes a parsed PLY file unusable ([`MeshFileError::Ply`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlyProblem {
    /// The `vertex` element lacks one of `x`, `y`, `z`.
    #[error("the vertex element has no x, y and z")]
    NoCoordinates,
    /// No `vertex` element.
    #[error("no vertex element")]
    NoVertexElement,
    /// No `face` element.
    #[error("no face element (point clouds and triangle strips are not meshes)")]
    NoFaceElement,
    /// A face without a `vertex_indices` (or `vertex_index`) list.
    #[error("face {face} has no vertex_indices (or vertex_index) list")]
    NoIndexList {
        /// The face.
        face: usize,
    },
    /// A face whose index list is signed with a negative entry, or not integers.
    #[error("face {face}: the vertex indices are not non-negative integers")]
    BadIndexList {
        /// The face.
        face: usize,
    },
    /// A face with fewer than 3 corners.
    #[error("face {face} has {corners} corners; expected at least 3")]
    TooFewCorners {
        /// The face.
        face: usize,
        /// Its corners.
        corners: usize,
    },
    /// A face corner beyond the vertices.
    #[error("face {face}: vertex index {index} out of range (the file has {vertices} vertices)")]
    IndexOutOfRange {
        /// The face.
        face: usize,
        /// The index.
        index: u32,
        /// The vertices of the file.
        vertices: usize,
    },
}

/// What is wrong with a mesh's values ([`MeshFileError::Invalid`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MeshProblem {
    /// An inline triangle or quad names a vertex the mesh does not have.
    #[error(
        "{list} entry {entry}: vertex index {index} out of range (the mesh has {vertices} vertices)"
    )]
    EntryIndex {
        /// `triangles` or `quads`.
        list: &'static str,
        /// The entry.
        entry: usize,
        /// The index.
        index: u32,
        /// The vertices of the mesh.
        vertices: u32,
    },
    /// An OBJ face names a vertex its model does not have.
    #[error("model '{model}': face {face} vertex index {index} is outside its {vertices} vertices")]
    ModelIndex {
        /// The model.
        model: String,
        /// The face.
        face: usize,
        /// The index.
        index: u32,
        /// The model's vertices.
        vertices: usize,
    },
    /// A position that is not finite.
    #[error("vertex {vertex} is not finite ({value:?})")]
    NotFinite {
        /// The vertex.
        vertex: usize,
        /// Its position.
        value: [f32; 3],
    },
    /// A position that is not finite once transformed.
    #[error("vertex {vertex} is not finite after the transform ({value:?})")]
    NotFiniteTransformed {
        /// The vertex.
        vertex: usize,
        /// Its transformed position.
        value: [f32; 3],
    },
    /// Normals given, but not one per vertex.
    #[error("{normals} normals for {vertices} vertices")]
    NormalCount {
        /// The normals.
        normals: usize,
        /// The vertices.
        vertices: usize,
    },
    /// A triangle names a vertex the mesh does not have.
    #[error(
        "face {face} {corners:?}: vertex index out of range (the mesh has {vertices} vertices)"
    )]
    FaceIndex {
        /// The triangle.
        face: usize,
        /// Its corners.
        corners: [u32; 3],
        /// The vertices of the mesh.
        vertices: usize,
    },
    /// No triangles at all.
    #[error("no triangles")]
    NoTriangles,
}

/// Why a `transform` cannot place a mesh ([`MeshFileError::Transform`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TransformError {
    /// An entry that is not finite.
    #[error("expected finite entries, got {0:?}")]
    NotFinite(Box<[[f64; 4]; 4]>),
    /// A last row other than `[0, 0, 0, 1]`.
    #[error("the last row must be [0, 0, 0, 1] (an affine map), got {0:?}")]
    NotAffine([f64; 4]),
    /// A singular linear part.
    #[error("the linear part is singular (determinant {0:e})")]
    Singular(f64),
}

/// An indexed triangle mesh as read from a file, before placement.
#[derive(Clone, Debug, Default)]
pub struct IndexedMesh {
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Vertex normals, one per position, when the file has them.
    pub normals: Option<Vec<[f32; 3]>>,
    /// Triangles (polygons fan-triangulated around their first corner).
    pub faces: Vec<[u32; 3]>,
    /// Material index (into `materials`) per triangle, for OBJ faces with an MTL material.
    pub face_material: Vec<Option<u32>>,
    /// MTL materials (OBJ only, and only when the mesh names no material).
    pub materials: Vec<MaterialDesc>,
}

/// True when `m` uses a field only this module handles (then [`load_mesh`] builds it).
pub fn is_extended(m: &MeshDesc) -> bool {
    m.ply.is_some() || m.transform.is_some() || m.shading_normals.is_some() || m.flip_normals
}

/// The field an error about `m`'s data belongs to: `ply`, `obj` or `vertices`.
pub fn data_key(m: &MeshDesc) -> &'static str {
    if m.ply.is_some() {
        "ply"
    } else if m.obj.is_some() {
        "obj"
    } else {
        "vertices"
    }
}

/// Loads the mesh `m` describes (its file resolved against `base`) as triangles with
/// per-vertex shading normals: the original OBJ/MTL loader for a plain OBJ mesh, else the
/// file or inline data placed and shaded as the new fields say. Returns the file path (for
/// messages) with the mesh.
///
/// # Errors
/// The file cannot be read or parsed, a value is invalid, or the transform is singular.
pub fn load_mesh(m: &MeshDesc, base: Option<&Path>) -> Result<(PathBuf, LoadedObj), MeshFileError> {
    let resolve = |f: &str| base.map_or_else(|| PathBuf::from(f), |b| b.join(f));
    if !is_extended(m)
        && let Some(obj) = &m.obj
    {
        let path = resolve(obj);
        let loaded = super::obj::load_obj_with_materials(&path).map_err(MeshFileError::Obj)?;
        return Ok((path, loaded));
    }
    let (path, mesh) = if let Some(ply) = &m.ply {
        let path = resolve(ply);
        let mesh = load_ply(&path)?;
        (path, mesh)
    } else if let Some(obj) = &m.obj {
        let path = resolve(obj);
        let mesh = load_obj_indexed(&path, m.material.is_none())?;
        (path, mesh)
    } else {
        (PathBuf::from("inline mesh"), inline_mesh(m)?)
    };
    let what = path.display().to_string();
    let transform = match &m.transform {
        Some(t) => Some(Affine::new(t)?),
        None => None,
    };
    let loaded = place(
        &mesh,
        transform.as_ref(),
        m.shading_normals.unwrap_or(ShadingNormals::File),
        m.flip_normals,
        &what,
    )?;
    Ok((path, loaded))
}

/// The inline vertices, triangles and quads of `m` as an indexed mesh.
fn inline_mesh(m: &MeshDesc) -> Result<IndexedMesh, MeshFileError> {
    let n = m.vertices.len() as u32;
    let mut faces = Vec::with_capacity(m.triangles.len() + 2 * m.quads.len());
    let check = |idx: &[u32], list: &'static str, k: usize| match idx.iter().find(|&&x| x >= n) {
        Some(&bad) => Err(MeshFileError::Invalid {
            what: "inline mesh".into(),
            problem: MeshProblem::EntryIndex {
                list,
                entry: k,
                index: bad,
                vertices: n,
            },
        }),
        None => Ok(()),
    };
    for (k, t) in m.triangles.iter().enumerate() {
        check(t, "triangles", k)?;
        faces.push(*t);
    }
    for (k, q) in m.quads.iter().enumerate() {
        check(q, "quads", k)?;
        faces.push([q[0], q[1], q[2]]);
        faces.push([q[0], q[2], q[3]]);
    }
    Ok(IndexedMesh {
        positions: m.vertices.clone(),
        normals: None,
        face_material: vec![None; faces.len()],
        faces,
        materials: Vec::new(),
    })
}

/// An affine map in `f64`: the 3×4 part of a row-major 4×4 matrix and the inverse transpose
/// of its linear part.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Affine {
    /// Rows of the 3×4 matrix.
    pub m: [[f64; 4]; 3],
    /// Inverse transpose of the linear 3×3 part (for normals).
    pub normal: [[f64; 3]; 3],
    /// Determinant of the linear part.
    pub det: f64,
}

impl Affine {
    /// Checks and wraps a row-major 4×4 matrix.
    ///
    /// # Errors
    /// Non-finite entries, a last row other than `[0, 0, 0, 1]` (a projective map), or a
    /// singular linear part.
    pub fn new(t: &[[f64; 4]; 4]) -> Result<Self, MeshFileError> {
        if t.iter().flatten().any(|x| !x.is_finite()) {
            return Err(MeshFileError::Transform(TransformError::NotFinite(
                Box::new(*t),
            )));
        }
        if t[3] != [0.0, 0.0, 0.0, 1.0] {
            return Err(MeshFileError::Transform(TransformError::NotAffine(t[3])));
        }
        let a = |r: usize, c: usize| t[r][c];
        let cof = [
            [
                a(1, 1) * a(2, 2) - a(1, 2) * a(2, 1),
                a(1, 2) * a(2, 0) - a(1, 0) * a(2, 2),
                a(1, 0) * a(2, 1) - a(1, 1) * a(2, 0),
            ],
            [
                a(0, 2) * a(2, 1) - a(0, 1) * a(2, 2),
                a(0, 0) * a(2, 2) - a(0, 2) * a(2, 0),
                a(0, 1) * a(2, 0) - a(0, 0) * a(2, 1),
            ],
            [
                a(0, 1) * a(1, 2) - a(0, 2) * a(1, 1),
                a(0, 2) * a(1, 0) - a(0, 0) * a(1, 2),
                a(0, 0) * a(1, 1) - a(0, 1) * a(1, 0),
            ],
        ];
        let det = a(0, 0) * cof[0][0] + a(0, 1) * cof[0][1] + a(0, 2) * cof[0][2];
        let scale = t[..3]
            .iter()
            .flat_map(|r| r[..3].iter())
            .fold(0.0f64, |s, x| s.max(x.abs()));
        if !(det.is_finite() && det.abs() > 1e-12 * scale.powi(3) && scale > 0.0) {
            return Err(MeshFileError::Transform(TransformError::Singular(det)));
        }
        // The inverse transpose is the cofactor matrix over the determinant.
        let normal = cof.map(|r| r.map(|x| x / det));
        Ok(Self {
            m: [t[0], t[1], t[2]],
            normal,
            det,
        })
    }

    /// `M·(p, 1)`.
    pub fn point(&self, p: [f32; 3]) -> [f64; 3] {
        let p = p.map(f64::from);
        self.m
            .map(|r| r[0] * p[0] + r[1] * p[1] + r[2] * p[2] + r[3])
    }

    /// The inverse transpose applied to `n` (not normalised).
    pub fn normal(&self, n: [f32; 3]) -> [f64; 3] {
        let n = n.map(f64::from);
        self.normal.map(|r| r[0] * n[0] + r[1] * n[1] + r[2] * n[2])
    }
}

fn normalize64(v: [f64; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if l > 0.0 && l.is_finite() {
        v.map(|x| (x / l) as f32)
    } else {
        [0.0, 0.0, 1.0]
    }
}

/// Angle-weighted vertex normals: each corner adds its face's unit normal times the
/// corner's interior angle; a vertex that gets nothing keeps `+z`.
pub fn smooth_normals(positions: &[[f32; 3]], faces: &[[u32; 3]]) -> Vec<[f32; 3]> {
    let mut acc = vec![[0.0f64; 3]; positions.len()];
    for f in faces {
        let p = f.map(|i| positions[i as usize]);
        let n = cross(sub(p[1], p[0]), sub(p[2], p[0]));
        let len = dot(n, n).sqrt();
        if !(len > 0.0 && len.is_finite()) {
            continue;
        }
        let n = n.map(|x| x / len);
        for k in 0..3 {
            let e1 = normalize(sub(p[(k + 1) % 3], p[k]));
            let e2 = normalize(sub(p[(k + 2) % 3], p[k]));
            let angle = f64::from(dot(e1, e2).clamp(-1.0, 1.0)).acos();
            let a = &mut acc[f[k] as usize];
            for c in 0..3 {
                a[c] += angle * f64::from(n[c]);
            }
        }
    }
    acc.into_iter().map(normalize64).collect()
}

/// Places an indexed mesh: transform, winding, shading normals. Checks every position.
fn place(
    mesh: &IndexedMesh,
    t: Option<&Affine>,
    shading: ShadingNormals,
    flip: bool,
    what: &str,
) -> Result<LoadedObj, MeshFileError> {
    let invalid = |problem: MeshProblem| MeshFileError::Invalid {
        what: what.to_string(),
        problem,
    };
    if let Some(k) = mesh
        .positions
        .iter()
        .position(|p| !p.iter().all(|c| c.is_finite()))
    {
        return Err(invalid(MeshProblem::NotFinite {
            vertex: k,
            value: mesh.positions[k],
        }));
    }
    if let Some(n) = &mesh.normals
        && n.len() != mesh.positions.len()
    {
        return Err(invalid(MeshProblem::NormalCount {
            normals: n.len(),
            vertices: mesh.positions.len(),
        }));
    }
    let nv = mesh.positions.len();
    if let Some((k, f)) = mesh
        .faces
        .iter()
        .enumerate()
        .find(|(_, f)| f.iter().any(|&i| i as usize >= nv))
    {
        return Err(invalid(MeshProblem::FaceIndex {
            face: k,
            corners: *f,
            vertices: nv,
        }));
    }
    if mesh.faces.is_empty() {
        return Err(invalid(MeshProblem::NoTriangles));
    }
    let positions: Vec<[f32; 3]> = match t {
        Some(t) => mesh
            .positions
            .iter()
            .map(|&p| t.point(p).map(|x| x as f32))
            .collect(),
        None => mesh.positions.clone(),
    };
    if let Some(k) = positions
        .iter()
        .position(|p| !p.iter().all(|c| c.is_finite()))
    {
        return Err(invalid(MeshProblem::NotFiniteTransformed {
            vertex: k,
            value: positions[k],
        }));
    }
    // Normals in object space (the file's, or computed), then mapped like Mitsuba's.
    let vertex_normals: Option<Vec<[f32; 3]>> = match shading {
        ShadingNormals::Face => None,
        ShadingNormals::File => mesh.normals.clone(),
        ShadingNormals::Smooth => Some(
            mesh.normals
                .clone()
                .unwrap_or_else(|| smooth_normals(&mesh.positions, &mesh.faces)),
        ),
    };
    let sign = if flip { -1.0 } else { 1.0 };
    let vertex_normals = vertex_normals.map(|ns| {
        ns.into_iter()
            .map(|n| {
                let w = match t {
                    Some(t) => normalize64(t.normal(n)),
                    None => normalize(n),
                };
                w.map(|x| sign * x)
            })
            .collect::<Vec<_>>()
    });
    let reverse = t.is_some_and(|t| t.det < 0.0) != flip;
    let mut out = LoadedObj {
        materials: mesh.materials.clone(),
        ..LoadedObj::default()
    };
    out.triangles.reserve(mesh.faces.len());
    out.normals.reserve(mesh.faces.len());
    for (k, f) in mesh.faces.iter().enumerate() {
        let f = if reverse { [f[0], f[2], f[1]] } else { *f };
        let tri = Triangle {
            v0: positions[f[0] as usize],
            v1: positions[f[1] as usize],
            v2: positions[f[2] as usize],
        };
        let n = match &vertex_normals {
            Some(ns) => f.map(|i| ns[i as usize]),
            None => [normalize(cross(sub(tri.v1, tri.v0), sub(tri.v2, tri.v0))); 3],
        };
        out.triangles.push(tri);
        out.normals.push(n);
        out.material
            .push(mesh.face_material.get(k).copied().flatten());
    }
    Ok(out)
}

/// Loads an OBJ file as an indexed mesh: corners with the same position, texture and
/// normal indices share a vertex (as in Mitsuba), polygons are fan-triangulated, points and
/// lines are dropped. With `with_mtl` the MTL materials are read (bounded) and mapped as in
/// [`super::obj::mtl_material`]; without, the MTL file is not opened.
///
/// # Errors
/// An unreadable file, what `tobj` reports, or indices out of range.
pub fn load_obj_indexed(path: &Path, with_mtl: bool) -> Result<IndexedMesh, MeshFileError> {
    use crate::input::{MAX_MESH_FILE_BYTES, read_bounded};
    let bytes = read_bounded(path, MAX_MESH_FILE_BYTES, "OBJ").map_err(MeshFileError::Read)?;
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, materials) =
        super::obj::parse_obj(path, &bytes, &opts, with_mtl).map_err(|source| {
            MeshFileError::ObjParse {
                path: path.to_path_buf(),
                source,
            }
        })?;
    let mut out = IndexedMesh {
        materials,
        ..IndexedMesh::default()
    };
    // Normals count only when every model has one per vertex (a model without them would
    // otherwise get an arbitrary one); else the mode's rule computes them.
    let any_normals = !models.is_empty()
        && models
            .iter()
            .all(|m| !m.mesh.normals.is_empty() && m.mesh.normals.len() == m.mesh.positions.len());
    let mut normals = Vec::new();
    for m in &models {
        let base = out.positions.len() as u32;
        let p = &m.mesh.positions;
        let count = p.len() / 3;
        out.positions
            .extend(p.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        if any_normals {
            let n = &m.mesh.normals;
            normals.extend(n.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        }
        let mat = m
            .mesh
            .material_id
            .and_then(|id| (id < out.materials.len()).then_some(id as u32));
        for (f, idx) in m.mesh.indices.chunks_exact(3).enumerate() {
            if let Some(bad) = idx.iter().find(|&&i| i as usize >= count) {
                return Err(MeshFileError::Invalid {
                    what: path.display().to_string(),
                    problem: MeshProblem::ModelIndex {
                        model: m.name.clone(),
                        face: f,
                        index: *bad,
                        vertices: count,
                    },
                });
            }
            out.faces
                .push([base + idx[0], base + idx[1], base + idx[2]]);
            out.face_material.push(mat);
        }
    }
    if any_normals {
        out.normals = Some(normals);
    }
    Ok(out)
}

/// One PLY vertex: position and, when the file has `nx ny nz`, normal.
#[derive(Clone, Copy, Default)]
struct PlyVertex {
    p: [f32; 3],
    n: [f32; 3],
    has: u8,
}

impl ply_rs_bw::ply::PropertyAccess for PlyVertex {
    fn new() -> Self {
        Self::default()
    }
    fn set_property(
        &mut self,
        key: &str,
        property: ply_rs_bw::ply::Property,
    ) -> ply_rs_bw::ply::PropertyAccessResult {
        use ply_rs_bw::ply::PropertyAccessResult as R;
        let (slot, bit) = match key {
            "x" => (&mut self.p[0], 1),
            "y" => (&mut self.p[1], 2),
            "z" => (&mut self.p[2], 4),
            "nx" => (&mut self.n[0], 8),
            "ny" => (&mut self.n[1], 16),
            "nz" => (&mut self.n[2], 32),
            _ => return R::Ignored,
        };
        match property.to_f32_lossy() {
            Some(v) => {
                *slot = v;
                self.has |= bit;
                R::Set
            }
            None => R::UnsupportedType,
        }
    }
}

/// One PLY face: its corner indices (`vertex_indices` or `vertex_index`).
#[derive(Clone, Default)]
struct PlyFace {
    corners: Vec<u32>,
    bad: bool,
    has: bool,
}

impl ply_rs_bw::ply::PropertyAccess for PlyFace {
    fn new() -> Self {
        Self::default()
    }
    fn set_property(
        &mut self,
        key: &str,
        property: ply_rs_bw::ply::Property,
    ) -> ply_rs_bw::ply::PropertyAccessResult {
        use ply_rs_bw::ply::PropertyAccessResult as R;
        if key != "vertex_indices" && key != "vertex_index" {
            return R::Ignored;
        }
        self.has = true;
        match property.to_u32_list() {
            Some(v) => {
                self.corners = v;
                R::Set
            }
            None => {
                // Negative indices (a signed list) or a float list.
                self.bad = true;
                R::Set
            }
        }
    }
}

/// Loads a PLY file (ASCII, binary little or big endian): the `vertex` element's `x y z`
/// (any scalar type) and, when all three are present, `nx ny nz`; the `face` element's
/// `vertex_indices` (or `vertex_index`) lists of any integer type, polygons of any size
/// fan-triangulated around their first corner. Other elements and properties are skipped.
///
/// # Errors
/// An unreadable file, what the parser reports (with its line for ASCII files), a missing
/// `vertex` or `face` element or coordinate, a face with fewer than 3 corners or a negative
/// or out-of-range index.
pub fn load_ply(path: &Path) -> Result<IndexedMesh, MeshFileError> {
    use crate::input::{MAX_MESH_FILE_BYTES, read_bounded};
    use ply_rs_bw::parser::{Parser, Reader};
    let bytes = read_bounded(path, MAX_MESH_FILE_BYTES, "PLY").map_err(MeshFileError::Read)?;
    let err = |problem: PlyProblem| MeshFileError::Ply {
        path: path.to_path_buf(),
        problem,
    };
    let parse = |part: String| {
        move |source| MeshFileError::PlyParse {
            path: path.to_path_buf(),
            part,
            source,
        }
    };
    let mut reader = Reader::new(std::io::BufReader::new(bytes.as_slice()));
    let vparser = Parser::<PlyVertex>::new();
    let fparser = Parser::<PlyFace>::new();
    let header = vparser
        .read_header(&mut reader)
        .map_err(parse("header".into()))?;
    let mut vertices: Option<Vec<PlyVertex>> = None;
    let mut faces: Option<Vec<PlyFace>> = None;
    let mut vertex_props = (false, false);
    for (name, element) in &header.elements {
        match name.as_str() {
            "vertex" => {
                let has = |k: &str| element.properties.contains_key(k);
                if !(has("x") && has("y") && has("z")) {
                    return Err(err(PlyProblem::NoCoordinates));
                }
                vertex_props = (true, has("nx") && has("ny") && has("nz"));
                vertices = Some(
                    vparser
                        .read_payload_for_element(&mut reader, element, &header)
                        .map_err(parse("element 'vertex'".into()))?,
                );
            }
            "face" => {
                faces = Some(
                    fparser
                        .read_payload_for_element(&mut reader, element, &header)
                        .map_err(parse("element 'face'".into()))?,
                );
            }
            _ => {
                // Skipped, but read through: later elements follow it in the payload.
                let _: Vec<PlyFace> = fparser
                    .read_payload_for_element(&mut reader, element, &header)
                    .map_err(parse(format!("element '{name}'")))?;
            }
        }
    }
    let (Some(vertices), true) = (vertices, vertex_props.0) else {
        return Err(err(PlyProblem::NoVertexElement));
    };
    let Some(faces) = faces else {
        return Err(err(PlyProblem::NoFaceElement));
    };
    let mut out = IndexedMesh {
        positions: vertices.iter().map(|v| v.p).collect(),
        normals: vertex_props
            .1
            .then(|| vertices.iter().map(|v| v.n).collect()),
        ..IndexedMesh::default()
    };
    let nv = vertices.len();
    for (k, f) in faces.iter().enumerate() {
        if !f.has {
            return Err(err(PlyProblem::NoIndexList { face: k }));
        }
        if f.bad {
            return Err(err(PlyProblem::BadIndexList { face: k }));
        }
        if f.corners.len() < 3 {
            return Err(err(PlyProblem::TooFewCorners {
                face: k,
                corners: f.corners.len(),
            }));
        }
        if let Some(bad) = f.corners.iter().find(|&&i| i as usize >= nv) {
            return Err(err(PlyProblem::IndexOutOfRange {
                face: k,
                index: *bad,
                vertices: nv,
            }));
        }
        for i in 1..f.corners.len() - 1 {
            out.faces
                .push([f.corners[0], f.corners[i], f.corners[i + 1]]);
        }
    }
    out.face_material = vec![None; out.faces.len()];
    Ok(out)
}

/// Writes an indexed mesh as PLY (`ascii`, `binary_little_endian` or
/// `binary_big_endian`), positions as `float`, normals when given, faces as `uchar`/`int`
/// lists. Used by the tests and by anyone who wants a PLY from a scene's geometry.
///
/// # Errors
/// An unknown format name, or an I/O error of `out`.
pub fn write_ply(
    out: &mut impl std::io::Write,
    format: &str,
    positions: &[[f32; 3]],
    normals: Option<&[[f32; 3]]>,
    polygons: &[Vec<u32>],
) -> std::io::Result<()> {
    let bad = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, m);
    if !matches!(
        format,
        "ascii" | "binary_little_endian" | "binary_big_endian"
    ) {
        return Err(bad(format!("unknown PLY format '{format}'")));
    }
    if normals.is_some_and(|n| n.len() != positions.len()) {
        return Err(bad("one normal per position expected".into()));
    }
    let mut head = format!(
        "ply\nformat {format} 1.0\ncomment written by bdpm\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n",
        positions.len()
    );
    if normals.is_some() {
        head.push_str("property float nx\nproperty float ny\nproperty float nz\n");
    }
    head.push_str(&format!(
        "element face {}\nproperty list uchar int vertex_indices\nend_header\n",
        polygons.len()
    ));
    out.write_all(head.as_bytes())?;
    let big = format == "binary_big_endian";
    let f32b = |x: f32| {
        if big {
            x.to_be_bytes()
        } else {
            x.to_le_bytes()
        }
    };
    for (k, p) in positions.iter().enumerate() {
        let mut vals: Vec<f32> = p.to_vec();
        if let Some(n) = normals {
            vals.extend_from_slice(&n[k]);
        }
        if format == "ascii" {
            let line: Vec<String> = vals.iter().map(|v| format!("{v:?}")).collect();
            writeln!(out, "{}", line.join(" "))?;
        } else {
            for v in vals {
                out.write_all(&f32b(v))?;
            }
        }
    }
    for poly in polygons {
        let count =
            u8::try_from(poly.len()).map_err(|_| bad("polygon of more than 255 corners".into()))?;
        if format == "ascii" {
            let line: Vec<String> = poly.iter().map(u32::to_string).collect();
            writeln!(out, "{count} {}", line.join(" "))?;
        } else {
            out.write_all(&[count])?;
            for &i in poly {
                let i = i as i32;
                out.write_all(&if big {
                    i.to_be_bytes()
                } else {
                    i.to_le_bytes()
                })?;
            }
        }
    }
    Ok(())
}
