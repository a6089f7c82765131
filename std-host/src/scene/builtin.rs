//! The canonical scenes of `docs/scenes.md`, as descriptions. Every number here is
//! copied from that file; spheres use [`SVCM_SPHERE_LEVELS`] subdivisions.

use super::desc::*;

/// Names of the built-in scenes, the default first.
pub const NAMES: [&str; 10] = [
    "svcm-point",
    "svcm-sun",
    "svcm-area",
    "svcm-env",
    "cornell",
    "cornell-glossy",
    "cornell-point",
    "furnace-sphere",
    "two-albedo-sphere",
    "three-zone-sphere",
];

fn lambert(name: &str, kd: [f32; 3]) -> MaterialDesc {
    MaterialDesc {
        name: name.into(),
        kind: MaterialKind::Lambert { kd },
    }
}

fn quad_mesh(material: &str, corners: &[[f32; 3]], quads: &[[u32; 4]]) -> MeshDesc {
    MeshDesc {
        material: Some(material.into()),
        vertices: corners.to_vec(),
        triangles: Vec::new(),
        quads: quads.to_vec(),
        ..MeshDesc::default()
    }
}

fn tri_mesh(material: &str, corners: &[[f32; 3]], tris: &[[u32; 3]]) -> MeshDesc {
    MeshDesc {
        material: Some(material.into()),
        vertices: corners.to_vec(),
        triangles: tris.to_vec(),
        quads: Vec::new(),
        ..MeshDesc::default()
    }
}

fn sphere(center: [f32; 3], radius: f32, material: &str) -> SphereDesc {
    SphereDesc {
        center,
        radius,
        material: material.into(),
        subdivisions: SVCM_SPHERE_LEVELS,
        inside: false,
        cap: None,
        lower_material: None,
        bands: Vec::new(),
    }
}

const SVCM_WHITE: f32 = 0.803922;

/// The light box's radiance in `svcm-area`, digit for digit from `docs/scenes.md`.
#[allow(clippy::excessive_precision)]
const LIGHT_BOX_RADIANCE: f32 = 25.03329895614464;

/// The SmallVCM box corners cb[0..7].
const CB: [[f32; 3]; 8] = [
    [-1.27029, 1.30455, -1.28002],
    [1.28975, 1.30455, -1.28002],
    [1.28975, 1.30455, 1.28002],
    [-1.27029, 1.30455, 1.28002],
    [-1.27029, -1.25549, -1.28002],
    [1.28975, -1.25549, -1.28002],
    [1.28975, -1.25549, 1.28002],
    [-1.27029, -1.25549, 1.28002],
];

/// The light box corners lb[0..7].
const LB: [[f32; 3]; 8] = [
    [-0.25, 0.25, 1.26002],
    [0.25, 0.25, 1.26002],
    [0.25, 0.25, 1.28002],
    [-0.25, 0.25, 1.28002],
    [-0.25, -0.25, 1.26002],
    [0.25, -0.25, 1.26002],
    [0.25, -0.25, 1.28002],
    [-0.25, -0.25, 1.28002],
];

#[derive(PartialEq)]
enum SvcmSpheres {
    MirrorAndGlass,
    LargeMirror,
}

fn svcm(
    name: &str,
    spheres: SvcmSpheres,
    light_box: Option<bool>,
    lights: Vec<LightDesc>,
) -> SceneDesc {
    let mut materials = vec![
        MaterialDesc {
            name: "floor".into(),
            kind: MaterialKind::Phong {
                kd: [0.1; 3],
                ks: [0.7; 3],
                exponent: 90.0,
            },
        },
        lambert("blue", [0.156863, 0.172549, 0.803922]),
        lambert("white", [SVCM_WHITE; 3]),
        lambert("green", [0.156863, 0.803922, 0.172549]),
        lambert("red", [0.803922, 0.152941, 0.152941]),
        MaterialDesc {
            name: "mirror".into(),
            kind: MaterialKind::Mirror,
        },
        MaterialDesc {
            name: "glass".into(),
            kind: MaterialKind::Glass { ior: 1.6 },
        },
    ];
    let mut meshes = vec![
        tri_mesh("floor", &CB, &[[0, 4, 5], [5, 1, 0]]),
        tri_mesh("blue", &CB, &[[0, 1, 2], [2, 3, 0]]),
        tri_mesh("white", &CB, &[[2, 6, 7], [7, 3, 2]]),
        tri_mesh("green", &CB, &[[3, 7, 4], [4, 0, 3]]),
        tri_mesh("red", &CB, &[[1, 5, 6], [6, 2, 1]]),
    ];
    if let Some(emitting) = light_box {
        meshes.push(tri_mesh(
            "white",
            &LB,
            &[
                [0, 2, 1],
                [2, 0, 3],
                [3, 4, 7],
                [4, 3, 0],
                [1, 6, 5],
                [6, 1, 2],
                [4, 5, 6],
                [6, 7, 4],
            ],
        ));
        let bottom = if emitting {
            materials.push(MaterialDesc {
                name: "light".into(),
                kind: MaterialKind::Emitter {
                    radiance: [LIGHT_BOX_RADIANCE; 3],
                },
            });
            "light"
        } else {
            "white"
        };
        meshes.push(tri_mesh(bottom, &LB, &[[0, 5, 4], [5, 0, 1]]));
    }
    let spheres = match spheres {
        SvcmSpheres::MirrorAndGlass => vec![
            sphere([-0.53885, 0.02453, -0.78002], 0.5, "mirror"),
            sphere([0.55831, 0.02453, -0.78002], 0.5, "glass"),
        ],
        SvcmSpheres::LargeMirror => vec![sphere([0.00973, 0.02453, -0.48002], 0.8, "mirror")],
    };
    SceneDesc {
        name: name.into(),
        camera: CameraDesc {
            position: [-0.0439815, -4.12529, 0.222539],
            forward: [0.00688625, 0.998505, -0.0542161],
            up: [3.73896e-4, 0.0542148, 0.998529],
            hfov_deg: 45.0,
            width: 512,
            height: 512,
        },
        materials,
        meshes,
        spheres,
        lights,
        render: RenderDesc {
            radius: 0.01,
            ..RenderDesc::default()
        },
    }
}

fn cornell(name: &str, glossy_tall: bool, point: bool) -> SceneDesc {
    let mut materials = vec![
        lambert("white", [0.725, 0.71, 0.68]),
        lambert("red", [0.63, 0.065, 0.05]),
        lambert("green", [0.14, 0.45, 0.091]),
    ];
    let q = |m: &str, c: [[f32; 3]; 4]| quad_mesh(m, &c, &[[0, 1, 2, 3]]);
    let mut meshes = vec![
        q(
            "white",
            [
                [552.8, 0.0, 0.0],
                [0.0, 0.0, 0.0],
                [0.0, 0.0, 559.2],
                [549.6, 0.0, 559.2],
            ],
        ),
        q(
            "white",
            [
                [556.0, 548.8, 0.0],
                [556.0, 548.8, 559.2],
                [0.0, 548.8, 559.2],
                [0.0, 548.8, 0.0],
            ],
        ),
        q(
            "white",
            [
                [549.6, 0.0, 559.2],
                [0.0, 0.0, 559.2],
                [0.0, 548.8, 559.2],
                [556.0, 548.8, 559.2],
            ],
        ),
        q(
            "green",
            [
                [0.0, 0.0, 559.2],
                [0.0, 0.0, 0.0],
                [0.0, 548.8, 0.0],
                [0.0, 548.8, 559.2],
            ],
        ),
        q(
            "red",
            [
                [552.8, 0.0, 0.0],
                [549.6, 0.0, 559.2],
                [556.0, 548.8, 559.2],
                [556.0, 548.8, 0.0],
            ],
        ),
    ];
    let short = [
        [
            [130.0, 165.0, 65.0],
            [82.0, 165.0, 225.0],
            [240.0, 165.0, 272.0],
            [290.0, 165.0, 114.0],
        ],
        [
            [290.0, 0.0, 114.0],
            [290.0, 165.0, 114.0],
            [240.0, 165.0, 272.0],
            [240.0, 0.0, 272.0],
        ],
        [
            [130.0, 0.0, 65.0],
            [130.0, 165.0, 65.0],
            [290.0, 165.0, 114.0],
            [290.0, 0.0, 114.0],
        ],
        [
            [82.0, 0.0, 225.0],
            [82.0, 165.0, 225.0],
            [130.0, 165.0, 65.0],
            [130.0, 0.0, 65.0],
        ],
        [
            [240.0, 0.0, 272.0],
            [240.0, 165.0, 272.0],
            [82.0, 165.0, 225.0],
            [82.0, 0.0, 225.0],
        ],
    ];
    meshes.extend(short.iter().map(|c| q("white", *c)));
    let tall = [
        [
            [423.0, 330.0, 247.0],
            [265.0, 330.0, 296.0],
            [314.0, 330.0, 456.0],
            [472.0, 330.0, 406.0],
        ],
        [
            [423.0, 0.0, 247.0],
            [423.0, 330.0, 247.0],
            [472.0, 330.0, 406.0],
            [472.0, 0.0, 406.0],
        ],
        [
            [472.0, 0.0, 406.0],
            [472.0, 330.0, 406.0],
            [314.0, 330.0, 456.0],
            [314.0, 0.0, 456.0],
        ],
        [
            [314.0, 0.0, 456.0],
            [314.0, 330.0, 456.0],
            [265.0, 330.0, 296.0],
            [265.0, 0.0, 296.0],
        ],
        [
            [265.0, 0.0, 296.0],
            [265.0, 330.0, 296.0],
            [423.0, 330.0, 247.0],
            [423.0, 0.0, 247.0],
        ],
    ];
    let tall_material = if glossy_tall {
        materials.push(MaterialDesc {
            name: "glossy".into(),
            kind: MaterialKind::Phong {
                kd: [0.1; 3],
                ks: [0.7; 3],
                exponent: 90.0,
            },
        });
        "glossy"
    } else {
        "white"
    };
    meshes.extend(tall.iter().map(|c| q(tall_material, *c)));
    let mut lights = Vec::new();
    if point {
        lights.push(LightDesc::Point {
            position: [278.0, 500.0, 279.6],
            intensity: [13650.0 * 17.0, 13650.0 * 12.0, 13650.0 * 4.0],
        });
    } else {
        materials.push(MaterialDesc {
            name: "light".into(),
            kind: MaterialKind::Emitter {
                radiance: [17.0, 12.0, 4.0],
            },
        });
        meshes.push(q(
            "light",
            [
                [343.0, 548.7, 227.0],
                [343.0, 548.7, 332.0],
                [213.0, 548.7, 332.0],
                [213.0, 548.7, 227.0],
            ],
        ));
    }
    SceneDesc {
        name: name.into(),
        camera: CameraDesc {
            position: [278.0, 273.0, -800.0],
            forward: [0.0, 0.0, 1.0],
            up: [0.0, 1.0, 0.0],
            hfov_deg: 39.3077,
            width: 512,
            height: 512,
        },
        materials,
        meshes,
        spheres: Vec::new(),
        lights,
        render: RenderDesc {
            radius: 2.0,
            ..RenderDesc::default()
        },
    }
}

/// Albedo of the furnace sphere (`docs/method.md` §7.2 uses a = 0.5).
pub const FURNACE_ALBEDO: f32 = 0.5;
/// Cap triangles (centroid z above this, in radii) emit in the validation spheres; the
/// camera at the centre looks down with a 90° field of view and never sees them.
pub const CAP_Z: f32 = 0.95;

fn validation_sphere(name: &str, top: f32, bottom: f32) -> SceneDesc {
    let mut materials = vec![lambert("wall", [top; 3])];
    let lower_material = if bottom != top {
        materials.push(lambert("lower", [bottom; 3]));
        Some("lower".into())
    } else {
        None
    };
    // The cap emits a total flux of 1 W (`docs/method.md` §7.2): L = 1/(π·A_cap) over the cap
    // triangles of the level-5 tessellation used below.
    let cap_area: f64 = crate::mesh::icosphere(5, 1.0, [0.0; 3])
        .iter()
        .filter(|t| (t.v0[2] + t.v1[2] + t.v2[2]) / 3.0 > CAP_Z)
        .map(|t| super::triangle_area(t) as f64)
        .sum();
    materials.push(MaterialDesc {
        name: "cap".into(),
        kind: MaterialKind::Emitter {
            radiance: [(1.0 / (std::f64::consts::PI * cap_area)) as f32; 3],
        },
    });
    SceneDesc {
        name: name.into(),
        camera: CameraDesc {
            position: [0.0; 3],
            forward: [0.0, 0.0, -1.0],
            up: [0.0, 1.0, 0.0],
            hfov_deg: 90.0,
            width: 64,
            height: 64,
        },
        materials,
        meshes: Vec::new(),
        spheres: vec![SphereDesc {
            center: [0.0; 3],
            radius: 1.0,
            material: "wall".into(),
            subdivisions: 5,
            inside: true,
            cap: Some(SphereCap {
                z: CAP_Z,
                material: "cap".into(),
            }),
            lower_material,
            bands: Vec::new(),
        }],
        lights: Vec::new(),
        render: RenderDesc {
            bdd: 1,
            radius: 0.2,
            ..RenderDesc::default()
        },
    }
}

/// Albedos of the three-zone sphere, top (z > 1/3) to bottom (z < −1/3).
pub const THREE_ZONE_ALBEDOS: [f32; 3] = [0.9, 0.5, 0.2];

/// The three-zone validation sphere (docs/validation.md): the inside of a unit sphere (level-5
/// icosphere, inward normals) in three latitude bands of equal area — albedo 0.9 above
/// z = 1/3, 0.5 between, 0.2 below z = −1/3 — lit by a point light of total flux 1 W at
/// the centre, where the pinhole camera also sits, looking down (90°: every pixel sees the
/// 0.2 band). The direct light is exact (L0) and uniform, E₀ = 1/(4π); every bounce stays
/// uniform, so the total irradiance is E = E₀/(1 − ā), ā = 8/15, the radiance leaving band
/// k is a_k E/π, and the optimal weights of the mixture have the closed form of the
/// two-albedo sphere with three regions and λ_k = a_k ā/π. Unlike the cap-lit spheres
/// nothing in it emits, so no region is dark. It is the stiff case of the weight solver: at
/// high photon density the whole lobe is lit and 1 − 𝔅 is small.
fn three_zone_sphere(name: &str) -> SceneDesc {
    let [top, mid, bottom] = THREE_ZONE_ALBEDOS;
    let mut d = validation_sphere(name, top, top);
    d.materials = vec![
        lambert("top", [top; 3]),
        lambert("middle", [mid; 3]),
        lambert("bottom", [bottom; 3]),
    ];
    let sphere = &mut d.spheres[0];
    sphere.material = "top".into();
    sphere.cap = None;
    sphere.bands = vec![
        SphereBand {
            below: -1.0 / 3.0,
            material: "bottom".into(),
        },
        SphereBand {
            below: 1.0 / 3.0,
            material: "middle".into(),
        },
    ];
    d.lights = vec![LightDesc::Point {
        position: [0.0; 3],
        intensity: [(0.25 / std::f64::consts::PI) as f32; 3],
    }];
    // n̄ = N·πr²·E = 20 photons per gather disc at r = 0.2 (N = 933).
    d.render.photons = 933;
    d
}

/// The built-in scene `name`, or `None`.
pub fn builtin(name: &str) -> Option<SceneDesc> {
    let s = 1.0f32 / (1.0f32 + 1.5 * 1.5 + 1.0).sqrt();
    Some(match name {
        "svcm-point" => svcm(
            name,
            SvcmSpheres::MirrorAndGlass,
            None,
            vec![LightDesc::Point {
                position: [0.0, -0.5, 1.0],
                intensity: [70.0 / (4.0 * std::f32::consts::PI); 3],
            }],
        ),
        "svcm-sun" => svcm(
            name,
            SvcmSpheres::MirrorAndGlass,
            Some(false),
            vec![LightDesc::Directional {
                direction: [-s, 1.5 * s, -s],
                irradiance: [10.0, 4.0, 0.0],
            }],
        ),
        "svcm-area" => svcm(name, SvcmSpheres::LargeMirror, Some(true), Vec::new()),
        "svcm-env" => svcm(
            name,
            SvcmSpheres::MirrorAndGlass,
            Some(false),
            vec![LightDesc::Environment {
                radiance: [135.0 / 255.0, 206.0 / 255.0, 250.0 / 255.0],
            }],
        ),
        "cornell" => cornell(name, false, false),
        "cornell-glossy" => cornell(name, true, false),
        "cornell-point" => cornell(name, false, true),
        "furnace-sphere" => validation_sphere(name, FURNACE_ALBEDO, FURNACE_ALBEDO),
        "two-albedo-sphere" => validation_sphere(name, 0.9, 0.1),
        "three-zone-sphere" => three_zone_sphere(name),
        _ => return None,
    })
}

/// The classic Cornell box (measured data, millimetres, y up): the 32 triangles of the
/// built-in `cornell` scene, in the order of `docs/scenes.md` — floor, ceiling, back, green, red
/// walls, short block (5 quads), tall block (5 quads), area light.
pub fn cornell_box_classic() -> Vec<bdpm_core::geometry::Triangle> {
    super::Scene::builtin("cornell")
        .map(|s| s.triangles)
        .unwrap_or_default()
}

/// Subdivision level of the SmallVCM spheres: an icosahedron subdivided 6 times (81,920
/// triangles per sphere). The chord error (max distance from the true sphere, at face centres)
/// is below 1.2·10⁻⁴ of the radius (`tests/scenes.rs` measures it).
pub const SVCM_SPHERE_LEVELS: u32 = 6;

/// The geometry of the built-in `svcm-point` scene: the SmallVCM box (open front, z up), then
/// the small mirror and small glass spheres.
pub fn svcm_point_geometry() -> Vec<bdpm_core::geometry::Triangle> {
    super::Scene::builtin("svcm-point")
        .map(|s| s.triangles)
        .unwrap_or_default()
}
