//! Photons and the hashed grid that finds them.
//!
//! [`Photon`] holds what the estimators and the MIS weights of `docs/method.md` §6 need of a stored
//! light-path vertex: where it landed, the normal there, the propagation direction and
//! origin of its last segment (the "third vertex" y of the weights), its power, its kind and
//! how many scatterings came before it, and the triangle of its origin vertex and its light
//! path (for the BDF at y and for leave-one-out sums, `docs/method.md` (weight pseudo-code)). The
//! origin is recorded as its triangle, which gives the material and shading normal at y.
//! [`HashGrid`] is the radius-query structure over a photon slice (SmallVCM's hash grid,
//! with exactly-once bucket visits).

mod grid;

pub use grid::{
    GridBlock, GridBuffers, GridError, GridRequirements, HashGrid, KindMask, MAX_PHOTONS,
    QueryFilter,
};

/// How a photon reached its position (`docs/method.md` §6).
///
/// # Examples
/// ```
/// use bdpm_core::photon::PhotonKind;
/// assert_eq!(PhotonKind::from_u8(PhotonKind::Caustic as u8), PhotonKind::Caustic);
/// assert_eq!(PhotonKind::from_u8(200), PhotonKind::Diffuse); // unknown bytes never panic
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum PhotonKind {
    /// No scattering yet: straight from the light.
    Direct = 0,
    /// Only specular scatterings so far.
    Caustic = 1,
    /// At least one non-specular scattering.
    Diffuse = 2,
}

impl PhotonKind {
    /// From the stored byte; unknown values read as `Diffuse`.
    #[inline]
    pub fn from_u8(v: u8) -> Self {
        match v {
            0 => PhotonKind::Direct,
            1 => PhotonKind::Caustic,
            _ => PhotonKind::Diffuse,
        }
    }
}

/// No origin triangle: the last segment started on a light (or on the emission disc of a
/// light at infinity).
pub const NO_PRIM: u32 = u32::MAX;

/// A stored photon: 72 bytes, `Pod`. Byte layout (little endian):
///
/// | bytes | field |
/// |---|---|
/// | 0..12 | `position` x (hit point) |
/// | 12..24 | `normal` — geometric normal at x |
/// | 24..36 | `direction` — unit propagation direction of the last segment, unit(x − y) |
/// | 36..48 | `power` — RGB, W (per-path convention) |
/// | 48..60 | `origin` y — start of the last segment (previous vertex, or the light point) |
/// | 60..64 | `path` — light-path index within its pass |
/// | 64..68 | `origin_prim` — the triangle y lies on, or [`NO_PRIM`] |
/// | 68 | `kind` ([`PhotonKind`]) |
/// | 69 | `bounces` — non-specular scatterings before x (diffuse depth) |
/// | 70..72 | `flags` — bit 0: the origin is specular; bit 1: emitted by a delta light |
///
/// # Examples
/// ```
/// use bdpm_core::photon::{Photon, PhotonKind};
/// let p = Photon::new([0.0; 3], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0; 3], [0.0, 0.0, 1.0], PhotonKind::Direct);
/// assert_eq!(p.kind(), PhotonKind::Direct);
/// assert_eq!(core::mem::size_of::<Photon>(), 72);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct Photon {
    /// Hit position x.
    pub position: [f32; 3],
    /// Geometric normal at x.
    pub normal: [f32; 3],
    /// Unit propagation direction of the last segment.
    pub direction: [f32; 3],
    /// RGB power.
    pub power: [f32; 3],
    /// Origin y of the last segment.
    pub origin: [f32; 3],
    /// Light-path index.
    pub path: u32,
    /// The triangle the origin y lies on (its material and shading normal are the BSDF at y
    /// that the MIS weights evaluate), or [`NO_PRIM`].
    pub origin_prim: u32,
    /// [`PhotonKind`] as a byte.
    pub kind: u8,
    /// Non-specular scatterings before x (the light path's diffuse depth; specular ones are
    /// not counted, see `transport::MAX_LIGHT_BOUNCES`).
    pub bounces: u8,
    /// Bit 0 ([`FLAG_SPECULAR_ORIGIN`]): the origin vertex is specular; bit 1
    /// ([`FLAG_DELTA_LIGHT`]): emitted by a delta light.
    pub flags: u16,
}

const _: () = assert!(core::mem::size_of::<Photon>() == 72);

/// `flags` bit: the photon's origin vertex is specular (Rule S, `docs/method.md` rule 5).
pub const FLAG_SPECULAR_ORIGIN: u16 = 1;

/// `flags` bit: the photon's light path started on a delta light (point or directional), whose
/// DIRECT photons are never gathered (shadow-ray L0 owns that light, `docs/method.md` rule 2).
pub const FLAG_DELTA_LIGHT: u16 = 2;

impl Photon {
    /// A photon with path 0, no origin triangle, 0 bounces and no flags.
    #[inline]
    pub fn new(
        position: [f32; 3],
        normal: [f32; 3],
        direction: [f32; 3],
        power: [f32; 3],
        origin: [f32; 3],
        kind: PhotonKind,
    ) -> Self {
        Self {
            position,
            normal,
            direction,
            power,
            origin,
            path: 0,
            origin_prim: NO_PRIM,
            kind: kind as u8,
            bounces: 0,
            flags: 0,
        }
    }

    /// Its kind.
    #[inline]
    pub fn kind(&self) -> PhotonKind {
        PhotonKind::from_u8(self.kind)
    }

    /// True when every position component is finite (the grid stores only these).
    #[inline]
    pub fn has_finite_position(&self) -> bool {
        self.position.iter().all(|c| c.is_finite())
    }
}
