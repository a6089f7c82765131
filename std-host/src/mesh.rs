//! Built-in meshes: the traversal benchmarks' meshes (subdivided icosahedron,
//! random small-triangle soup), the triangles of the canonical scenes (defined once, in
//! [`crate::scene::builtin`]), and OBJ loading through `tobj`.

use std::path::Path;

use bdpm_core::geometry::{Aabb, Triangle};
use bdpm_core::vector::normalize_or;
use rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// `v/|v|` (the core's [`normalize_or`]; `+z` for a zero vector).
fn normalize(v: [f32; 3]) -> [f32; 3] {
    normalize_or(v, [0.0, 0.0, 1.0])
}

fn mid(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    // a + b is commutative bit for bit, so both triangles sharing an edge get the same
    // midpoint: the tessellation stays watertight without a vertex table.
    normalize([
        (a[0] + b[0]) * 0.5,
        (a[1] + b[1]) * 0.5,
        (a[2] + b[2]) * 0.5,
    ])
}

/// An icosahedron subdivided `levels` times onto the unit sphere (20·4^levels triangles,
/// outward winding), scaled by `radius` and moved to `center`. Levels 8 gives 1,310,720.
pub fn icosphere(levels: u32, radius: f32, center: [f32; 3]) -> Vec<Triangle> {
    let t = (1.0 + 5.0f32.sqrt()) / 2.0;
    let v: Vec<[f32; 3]> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|&p| normalize(p))
    .collect();
    let faces: [[usize; 3]; 20] = [
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let mut tris: Vec<[[f32; 3]; 3]> = faces.iter().map(|f| [v[f[0]], v[f[1]], v[f[2]]]).collect();
    for _ in 0..levels {
        let mut next = Vec::with_capacity(tris.len() * 4);
        for [a, b, c] in tris {
            let ab = mid(a, b);
            let bc = mid(b, c);
            let ca = mid(c, a);
            next.push([a, ab, ca]);
            next.push([b, bc, ab]);
            next.push([c, ca, bc]);
            next.push([ab, bc, ca]);
        }
        tris = next;
    }
    let place = |p: [f32; 3]| {
        [
            p[0] * radius + center[0],
            p[1] * radius + center[1],
            p[2] * radius + center[2],
        ]
    };
    tris.into_iter()
        .map(|[a, b, c]| Triangle {
            v0: place(a),
            v1: place(b),
            v2: place(c),
        })
        .collect()
}

/// A uniform random number in `[0, 1)` from 24 random bits.
pub fn unit_f32(rng: &mut impl RngCore) -> f32 {
    (rng.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// `count` random small triangles: centres uniform in the unit cube `[0, 1]³`, each vertex
/// within ±`half_size` of its centre per axis (the benchmark uses 10⁶ and 0.01).
pub fn random_soup(count: usize, half_size: f32, seed: u64) -> Vec<Triangle> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut r = || unit_f32(&mut rng);
    (0..count)
        .map(|_| {
            let c = [r(), r(), r()];
            let mut vert = || {
                [
                    c[0] + (r() * 2.0 - 1.0) * half_size,
                    c[1] + (r() * 2.0 - 1.0) * half_size,
                    c[2] + (r() * 2.0 - 1.0) * half_size,
                ]
            };
            Triangle {
                v0: vert(),
                v1: vert(),
                v2: vert(),
            }
        })
        .collect()
}

/// The classic Cornell box (measured data, millimetres, y up): the 32 triangles of the
/// built-in `cornell` scene, in the order of `docs/scenes.md` — floor, ceiling, back, green, red
/// walls, short block (5 quads), tall block (5 quads), area light.
pub fn cornell_box_classic() -> Vec<Triangle> {
    crate::scene::Scene::builtin("cornell")
        .map(|s| s.triangles)
        .unwrap_or_default()
}

/// Subdivision level of the SmallVCM spheres: an icosahedron subdivided 6 times (81,920
/// triangles per sphere). The chord error (max distance from the true sphere, at face centres)
/// is below 1.2·10⁻⁴ of the radius (`tests/scenes.rs` measures it).
pub const SVCM_SPHERE_LEVELS: u32 = 6;

/// The geometry of the built-in `svcm-point` scene: the SmallVCM box (open front, z up), then
/// the small mirror and small glass spheres.
pub fn svcm_point_geometry() -> Vec<Triangle> {
    crate::scene::Scene::builtin("svcm-point")
        .map(|s| s.triangles)
        .unwrap_or_default()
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
    pub materials: Vec<crate::scene::MaterialDesc>,
}

/// Maps an MTL material: illum 5/7 or dissolve < 1 → mirror or glass (glass when `Ni` > 1 or
/// dissolve < 1), a non-zero `Ks` with `Ns` → Phong, `Ke` → emitter, else Lambert(`Kd`).
pub fn mtl_material(prefix: &str, m: &tobj::Material) -> crate::scene::MaterialDesc {
    use crate::scene::{MaterialDesc, MaterialKind};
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

/// Loads an OBJ file with its MTL materials (a missing MTL file is not an error: faces then
/// have no material).
///
/// # Errors
/// A message naming the file and what `tobj` reported, a face index outside the vertex or
/// normal list, or a file without triangles.
pub fn load_obj_with_materials(path: &Path) -> Result<LoadedObj, String> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ..Default::default()
    };
    use crate::input::{MAX_MESH_FILE_BYTES, read_bounded};
    let bytes = read_bounded(path, MAX_MESH_FILE_BYTES, "OBJ")?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    // MTL files are read through the same bounded reader; a missing one is not an error
    // (faces then have no material), an unreadable or oversized one is reported by tobj's
    // caller as "no materials".
    let (models, mtl) = tobj::load_obj_buf(&mut bytes.as_slice(), &opts, |mtl_path| {
        let full = dir.join(mtl_path);
        let text = read_bounded(&full, MAX_MESH_FILE_BYTES, "MTL")
            .map_err(|_| tobj::LoadError::OpenFileFailed)?;
        tobj::load_mtl_buf(&mut text.as_slice())
    })
    .map_err(|e| format!("{}: {e}", path.display()))?;
    let prefix = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let materials: Vec<_> = mtl
        .unwrap_or_default()
        .iter()
        .map(|m| mtl_material(&prefix, m))
        .collect();
    let mut out = LoadedObj {
        materials,
        ..Default::default()
    };
    for m in &models {
        let p = &m.mesh.positions;
        let vert = |i: u32| -> Result<[f32; 3], String> {
            let k = i as usize * 3;
            p.get(k..k + 3).map(|s| [s[0], s[1], s[2]]).ok_or_else(|| {
                format!(
                    "{}: model '{}': face vertex index {i} is outside its {} vertices",
                    path.display(),
                    m.name,
                    p.len() / 3
                )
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
                return Err(format!(
                    "{}: model '{}': face {f} has a vertex that is not finite ({v:?})",
                    path.display(),
                    m.name
                ));
            }
            let n = if has_normals {
                let mut ns = [[0.0f32; 3]; 3];
                for (c, slot) in ns.iter_mut().enumerate() {
                    let k = m.mesh.normal_indices[f * 3 + c] as usize * 3;
                    let v = nrm.get(k..k + 3).ok_or_else(|| {
                        format!(
                            "{}: model '{}': normal index {} is outside its {} normals",
                            path.display(),
                            m.name,
                            k / 3,
                            nrm.len() / 3
                        )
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
        return Err(format!("{}: no triangles", path.display()));
    }
    Ok(out)
}

/// Loads every triangle of an OBJ file (all models, polygons triangulated by `tobj`).
///
/// # Errors
/// As [`load_obj_with_materials`].
pub fn load_obj(path: &Path) -> Result<Vec<Triangle>, String> {
    load_obj_with_materials(path).map(|o| o.triangles)
}

/// Bounds of a triangle list.
pub fn bounds(tris: &[Triangle]) -> Aabb {
    tris.iter().fold(Aabb::EMPTY, |b, t| {
        let tb = t.bounds();
        b.grow(tb.min).grow(tb.max)
    })
}
