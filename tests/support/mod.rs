//! Shared helpers: seeded RNG, scenes, ray generators and the brute-force reference.
//!
//! The reference is a loop over every triangle with the core's own
//! `intersect_triangle1`, keeping the smallest `t` (strict `<`, so the first triangle wins a
//! tie). Because the BVH calls the very same function, its `t` must equal the reference
//! **bit for bit** (tolerance: none, no exceptions). Its `prim` may differ only on an exact
//! tie, which is checked by re-running the triangle function on the BVH's `prim` and
//! demanding the same `(t, u, v)` bits.

#![allow(dead_code)]

use bdpm_core::bvh::{BvhView, PacketStackEntry, StackEntry, WideBvhView};
use bdpm_core::geometry::{
    Aabb, Hit, HitPacket8, INVALID_INDEX, Ray, RayPacket8, Triangle, WatertightRay,
    intersect_triangle1,
};
use bdpm_host::accel::{BuildQuality, Bvh, WideBvh};
use rand_core::{RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

pub type Rng = Xoshiro256PlusPlus;

pub const ALL_PRESETS: [BuildQuality; 6] = [
    BuildQuality::Fastest,
    BuildQuality::VeryFast,
    BuildQuality::Fast,
    BuildQuality::Medium,
    BuildQuality::Slow,
    BuildQuality::VerySlow,
];

pub const PACKET_PRESETS: [BuildQuality; 3] = [
    BuildQuality::Fastest,
    BuildQuality::Medium,
    BuildQuality::Slow,
];

pub fn rng(seed: u64) -> Rng {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

/// Uniform in `[0, 1)`.
pub fn uf(r: &mut Rng) -> f32 {
    (r.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
}

pub fn range(r: &mut Rng, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * uf(r)
}

pub fn below(r: &mut Rng, n: usize) -> usize {
    (r.next_u64() % n as u64) as usize
}

pub fn chance(r: &mut Rng, p: f32) -> bool {
    uf(r) < p
}

pub use bdpm_core::vector::{add, cross, dot, scale, sub};

/// `v/|v|` (the core's `normalize_fast` arithmetic, `+z` for a zero vector).
pub fn normalize(v: [f32; 3]) -> [f32; 3] {
    bdpm_core::vector::normalize_fast(v).unwrap_or([0.0, 0.0, 1.0])
}

/// Uniform on the unit sphere.
pub fn unit_dir(r: &mut Rng) -> [f32; 3] {
    let z = 1.0 - 2.0 * uf(r);
    let s = (1.0 - z * z).max(0.0).sqrt();
    let phi = std::f32::consts::TAU * uf(r);
    [s * phi.cos(), s * phi.sin(), z]
}

pub fn point_in(r: &mut Rng, b: &Aabb) -> [f32; 3] {
    [0, 1, 2].map(|a| range(r, b.min[a], b.max[a]))
}

/// `b` grown by `f` times its extent on each side.
pub fn expand(b: Aabb, f: f32) -> Aabb {
    let mut out = b;
    for a in 0..3 {
        let e = (b.max[a] - b.min[a]) * f;
        out.min[a] -= e;
        out.max[a] += e;
    }
    out
}

/// A uniformly random point of the triangle.
pub fn point_on(r: &mut Rng, t: &Triangle) -> [f32; 3] {
    let (mut a, mut b) = (uf(r), uf(r));
    if a + b > 1.0 {
        a = 1.0 - a;
        b = 1.0 - b;
    }
    add(
        t.v0,
        add(scale(sub(t.v1, t.v0), a), scale(sub(t.v2, t.v0), b)),
    )
}

pub const AXES: [[f32; 3]; 6] = [
    [1.0, 0.0, 0.0],
    [-1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, -1.0],
];

/// The traversal entry points shared by the binary [`BvhView`] and the 8-wide
/// [`WideBvhView`], so every comparison runs on both.
pub trait Tracer {
    fn stack_len(&self) -> usize;
    fn intersect1(&self, ray: &Ray, stack: &mut [StackEntry]) -> Hit;
    fn occluded1(&self, ray: &Ray, stack: &mut [StackEntry]) -> bool;
    fn intersect8(
        &self,
        p: &RayPacket8,
        ps: &mut [PacketStackEntry],
        st: &mut [StackEntry],
    ) -> HitPacket8;
    fn occluded8(&self, p: &RayPacket8, ps: &mut [PacketStackEntry], st: &mut [StackEntry]) -> u8;
    /// The 16-ray kernels, where the view has them (the 8-wide one).
    fn intersect16(
        &self,
        _p: &[RayPacket8; 2],
        _ps: &mut [PacketStackEntry],
        _st: &mut [StackEntry],
    ) -> Option<[HitPacket8; 2]> {
        None
    }
    fn occluded16(
        &self,
        _p: &[RayPacket8; 2],
        _ps: &mut [PacketStackEntry],
        _st: &mut [StackEntry],
    ) -> Option<u16> {
        None
    }
}

macro_rules! impl_tracer {
    ($t:ty $(, $extra:item)*) => {
        impl Tracer for $t {
            fn stack_len(&self) -> usize {
                <$t>::stack_len(self)
            }
            fn intersect1(&self, ray: &Ray, stack: &mut [StackEntry]) -> Hit {
                <$t>::intersect1(self, ray, stack)
            }
            fn occluded1(&self, ray: &Ray, stack: &mut [StackEntry]) -> bool {
                <$t>::occluded1(self, ray, stack)
            }
            fn intersect8(
                &self,
                p: &RayPacket8,
                ps: &mut [PacketStackEntry],
                st: &mut [StackEntry],
            ) -> HitPacket8 {
                <$t>::intersect8(self, p, ps, st)
            }
            fn occluded8(
                &self,
                p: &RayPacket8,
                ps: &mut [PacketStackEntry],
                st: &mut [StackEntry],
            ) -> u8 {
                <$t>::occluded8(self, p, ps, st)
            }
            $($extra)*
        }
    };
}
impl_tracer!(BvhView<'_>);
impl_tracer!(
    WideBvhView<'_>,
    fn intersect16(
        &self,
        p: &[RayPacket8; 2],
        ps: &mut [PacketStackEntry],
        st: &mut [StackEntry],
    ) -> Option<[HitPacket8; 2]> {
        Some(WideBvhView::intersect16(self, p, ps, st))
    },
    fn occluded16(
        &self,
        p: &[RayPacket8; 2],
        ps: &mut [PacketStackEntry],
        st: &mut [StackEntry],
    ) -> Option<u16> {
        Some(WideBvhView::occluded16(self, p, ps, st))
    }
);

/// A test scene: the triangles in the caller's order, BVHs over them and their 8-wide
/// collapses.
pub struct Scene {
    pub name: &'static str,
    pub tris: Vec<Triangle>,
    pub bvhs: Vec<(BuildQuality, Bvh)>,
    pub wides: Vec<(BuildQuality, WideBvh)>,
}

impl Scene {
    pub fn new(name: &'static str, tris: Vec<Triangle>, presets: &[BuildQuality]) -> Self {
        let bvhs: Vec<_> = presets
            .iter()
            .map(|&q| {
                let b = Bvh::build(&tris, q).unwrap_or_else(|e| panic!("{name}: build {q:?}: {e}"));
                (q, b)
            })
            .collect();
        let wides = bvhs
            .iter()
            .map(|(q, b)| {
                let w = WideBvh::from_bvh2(b).unwrap_or_else(|e| panic!("{name}: wide {q:?}: {e}"));
                (*q, w)
            })
            .collect();
        Self {
            name,
            tris,
            bvhs,
            wides,
        }
    }

    pub fn bounds(&self) -> Aabb {
        bdpm_host::mesh::bounds(&self.tris)
    }

    /// Every view: `"{preset:?}"` (binary) and `"{preset:?}/wide"` (8-wide).
    pub fn tracers(&self) -> Vec<(String, Box<dyn Tracer + '_>)> {
        let mut out: Vec<(String, Box<dyn Tracer + '_>)> = Vec::new();
        for (q, b) in &self.bvhs {
            out.push((format!("{q:?}"), Box::new(b.view().expect("valid BVH"))));
        }
        for (q, w) in &self.wides {
            out.push((
                format!("{q:?}/wide"),
                Box::new(w.view().expect("valid wide BVH")),
            ));
        }
        out
    }
}

pub fn stack_for<T: Tracer + ?Sized>(view: &T) -> Vec<StackEntry> {
    vec![StackEntry::default(); view.stack_len()]
}

pub fn packet_stack_for<T: Tracer + ?Sized>(view: &T) -> Vec<PacketStackEntry> {
    vec![PacketStackEntry::default(); view.stack_len()]
}

/// A reference hit: `(t, u, v)` and the index of the triangle in the list searched.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefHit {
    pub t: f32,
    pub u: f32,
    pub v: f32,
    pub prim: u32,
}

/// Brute force closest hit over `(id, triangle)` pairs: smallest `t`, strict `<`.
pub fn brute_closest_in<'a>(
    tris: impl IntoIterator<Item = (u32, &'a Triangle)>,
    ray: &Ray,
) -> Option<RefHit> {
    let wt = WatertightRay::new(ray);
    let mut best: Option<RefHit> = None;
    for (id, tri) in tris {
        if let Some((t, u, v)) = intersect_triangle1(&wt, tri, ray.tmin, ray.tmax)
            && best.is_none_or(|b| t < b.t)
        {
            best = Some(RefHit { t, u, v, prim: id });
        }
    }
    best
}

pub fn brute_closest(tris: &[Triangle], ray: &Ray) -> Option<RefHit> {
    brute_closest_in(tris.iter().enumerate().map(|(i, t)| (i as u32, t)), ray)
}

/// Brute force "anything in `(tmin, tmax)`".
pub fn brute_any_in<'a>(tris: impl IntoIterator<Item = &'a Triangle>, ray: &Ray) -> bool {
    let wt = WatertightRay::new(ray);
    tris.into_iter()
        .any(|t| intersect_triangle1(&wt, t, ray.tmin, ray.tmax).is_some())
}

pub fn brute_any(tris: &[Triangle], ray: &Ray) -> bool {
    brute_any_in(tris, ray)
}

/// The triangle function on one triangle with the ray's own interval.
pub fn tri_hit(tri: &Triangle, ray: &Ray) -> Option<(f32, f32, f32)> {
    intersect_triangle1(&WatertightRay::new(ray), tri, ray.tmin, ray.tmax)
}

fn bits3(x: (f32, f32, f32)) -> (u32, u32, u32) {
    (x.0.to_bits(), x.1.to_bits(), x.2.to_bits())
}

/// Asserts that `got` (a BVH result) equals the brute-force result `want` over `tris`
/// (indexed by prim id):
/// * miss ⇔ miss, and a miss is exactly `Hit::NONE`;
/// * `t` bit-equal (tolerance 0);
/// * `prim` equal, or an exact tie: the triangle `got.prim` hits this ray at the same `t`;
/// * in every case `(t, u, v)` of `got` are the triangle function's bits for `got.prim`, so
///   `u, v` are bit-equal to the reference whenever `prim` is equal.
#[track_caller]
pub fn check_hit(
    tris: &[Triangle],
    want: Option<RefHit>,
    got: Hit,
    ray: &Ray,
    ctx: &dyn Fn() -> String,
) {
    let Some(w) = want else {
        assert!(
            got == Hit::NONE,
            "{}: expected a miss, BVH hit {got:?}\n  ray = {ray:?}",
            ctx()
        );
        return;
    };
    assert!(
        got.prim != INVALID_INDEX,
        "{}: BVH missed, brute force hit {w:?}\n  ray = {ray:?}",
        ctx()
    );
    let Some(tri) = tris.get(got.prim as usize) else {
        panic!(
            "{}: BVH reported unknown prim {}\n  ray = {ray:?}",
            ctx(),
            got.prim
        );
    };
    let again = tri_hit(tri, ray);
    assert_eq!(
        again.map(bits3),
        Some(bits3((got.t, got.u, got.v))),
        "{}: BVH hit {got:?} is not what the triangle function gives for its prim (brute force {w:?})\n  ray = {ray:?}",
        ctx()
    );
    assert!(
        got.t.to_bits() == w.t.to_bits(),
        "{}: t differs: BVH {got:?} vs brute force {w:?}\n  ray = {ray:?}",
        ctx()
    );
    if got.prim == w.prim {
        assert_eq!(
            (got.u.to_bits(), got.v.to_bits()),
            (w.u.to_bits(), w.v.to_bits()),
            "{}: same prim, different u,v\n  ray = {ray:?}",
            ctx()
        );
    }
}

/// `occluded1` (or a lane of `occluded8`) against the reference "any hit in (tmin, tmax)",
/// exactly.
#[track_caller]
pub fn check_occluded(want: bool, got: bool, ray: &Ray, ctx: &dyn Fn() -> String) {
    if got == want {
        return;
    }
    panic!(
        "{}: occluded = {got}, brute force = {want}\n  ray = {ray:?}",
        ctx()
    );
}

/// Checks `intersect1` and `occluded1` of every BVH of `scene` against brute force for each
/// ray, bit for bit; returns (rays, hits) for sanity checks on the ray set.
pub fn check_rays_all_bvhs(scene: &Scene, rays: &[Ray], set: &str) -> (usize, usize) {
    let views = scene.tracers();
    let mut stacks: Vec<_> = views.iter().map(|(_, v)| stack_for(v.as_ref())).collect();
    let mut hits = 0;
    for (i, ray) in rays.iter().enumerate() {
        let want = brute_closest(&scene.tris, ray);
        let want_any = brute_any(&scene.tris, ray);
        assert_eq!(
            want.is_some(),
            want_any,
            "reference closest/any disagree on {ray:?}"
        );
        hits += usize::from(want.is_some());
        for ((q, view), stack) in views.iter().zip(stacks.iter_mut()) {
            let ctx = || format!("{} / {set} #{i} / {q} intersect1", scene.name);
            let got = view.intersect1(ray, stack);
            check_hit(&scene.tris, want, got, ray, &ctx);
            let occ = view.occluded1(ray, stack);
            let ctx = || format!("{} / {set} #{i} / {q} occluded1", scene.name);
            check_occluded(want_any, occ, ray, &ctx);
        }
    }
    (rays.len(), hits)
}

/// An edge as its two end points.
pub type Edge = ([f32; 3], [f32; 3]);

/// Distinct vertices and edges (as vertex pairs) of a triangle list, compared by bits.
pub fn vertices_and_edges(tris: &[Triangle]) -> (Vec<[f32; 3]>, Vec<Edge>) {
    use std::collections::BTreeSet;
    let key = |p: [f32; 3]| p.map(f32::to_bits);
    let mut vs = BTreeSet::new();
    let mut es = BTreeSet::new();
    for t in tris {
        let v = [t.v0, t.v1, t.v2];
        for i in 0..3 {
            vs.insert(key(v[i]));
            let (a, b) = (key(v[i]), key(v[(i + 1) % 3]));
            es.insert(if a < b { (a, b) } else { (b, a) });
        }
    }
    let un = |k: [u32; 3]| k.map(f32::from_bits);
    (
        vs.into_iter().map(un).collect(),
        es.into_iter().map(|(a, b)| (un(a), un(b))).collect(),
    )
}

/// Rays that must never hit: NaN/±∞ in origin or direction, zero direction (both signs, and
/// all-denormal components, which count as zero), `tmin > tmax`, NaN `tmin`/`tmax`, and the
/// empty open interval `tmin == tmax`.
pub fn bad_rays() -> Vec<Ray> {
    let o = [0.25, 0.5, -3.0];
    let d = [0.01, -0.02, 1.0];
    let mut out = Vec::new();
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        for a in 0..3 {
            let mut oo = o;
            oo[a] = bad;
            out.push(Ray::new(oo, d));
            let mut dd = d;
            dd[a] = bad;
            out.push(Ray::new(o, dd));
        }
        out.push(Ray::new([bad; 3], d));
        out.push(Ray::new(o, [bad; 3]));
    }
    out.push(Ray::new(o, [0.0, 0.0, 0.0]));
    out.push(Ray::new(o, [-0.0, -0.0, -0.0]));
    out.push(Ray::new(o, [0.0, -0.0, 0.0]));
    out.push(Ray::new(o, [1e-39, -1e-40, 1e-45]));
    out.push(Ray::segment(o, d, 5.0, 1.0));
    out.push(Ray::segment(o, d, f32::INFINITY, 1.0));
    out.push(Ray::segment(o, d, 0.0, f32::NEG_INFINITY));
    out.push(Ray::segment(o, d, f32::NAN, f32::INFINITY));
    out.push(Ray::segment(o, d, 0.0, f32::NAN));
    out.push(Ray::segment(o, d, f32::NAN, f32::NAN));
    // Valid by `is_valid` but an empty open interval: still never a hit.
    out.push(Ray::segment(o, d, 3.0, 3.0));
    out.push(Ray::segment(o, d, f32::INFINITY, f32::INFINITY));
    out
}

/// The built-in scene `name` at `side`×`side` pixels.
pub fn small_builtin(name: &str, side: u32) -> bdpm_host::scene::Scene {
    let mut s = bdpm_host::scene::Scene::builtin(name).unwrap();
    s.desc.camera.width = side;
    s.desc.camera.height = side;
    s
}

/// Runs `f` with the scene view and a `Mixing` over a frozen map of `settings`.
pub fn with_mixing<R>(
    prepared: &bdpm_host::render::Prepared<'_>,
    settings: &bdpm_host::render::RenderSettings,
    store: &mut bdpm_host::render::FrozenStore,
    f: impl FnOnce(&bdpm_core::scene::SceneView<'_>, &bdpm_core::transport::Mixing<'_>) -> R,
) -> R {
    with_mixing_opts(
        prepared,
        settings,
        store,
        bdpm_core::transport::mixed::Continuation::Always,
        None,
        f,
    )
}

/// [`with_mixing`] with a continuation rule and, when `memo` is given, the cheap-weights
/// memo over those slots (cells of the host's `WEIGHT_CACHE_CELL_FACTOR` · r′).
pub fn with_mixing_opts<R>(
    prepared: &bdpm_host::render::Prepared<'_>,
    settings: &bdpm_host::render::RenderSettings,
    store: &mut bdpm_host::render::FrozenStore,
    continuation: bdpm_core::transport::mixed::Continuation,
    memo: Option<&[bdpm_core::transport::weight_cache::CacheSlot]>,
    f: impl FnOnce(&bdpm_core::scene::SceneView<'_>, &bdpm_core::transport::Mixing<'_>) -> R,
) -> R {
    let radius = store.radius;
    let paths = store.paths;
    let (grid, cache) = store.map().unwrap();
    prepared
        .with_view(|sv| {
            let mx = bdpm_core::transport::Mixing {
                strategy: settings.strategy,
                frozen: bdpm_core::transport::FrozenMap {
                    grid: &grid,
                    cache,
                    radius,
                    light_paths: paths,
                    e0: sv.emission.total(),
                    area_direct: settings.area_direct,
                },
                nu: bdpm_core::transport::mixed::density_ratio(
                    settings.light_paths,
                    settings.radius,
                    paths,
                    radius,
                ),
                origin_memo: None,
                continuation,
                cache: memo.and_then(|slots| {
                    bdpm_core::transport::weight_cache::WeightCache::new(
                        slots,
                        bdpm_host::render::WEIGHT_CACHE_CELL_FACTOR * radius,
                    )
                }),
            };
            f(sv, &mx)
        })
        .unwrap()
}

/// FNV-1a over an image's f32 bits: the golden pins and the bit-for-bit image comparisons.
pub fn image_hash(img: &[[f32; 3]]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for p in img {
        for c in p {
            for b in c.to_bits().to_le_bytes() {
                h ^= u64::from(b);
                h = h.wrapping_mul(0x0000_0100_0000_01b3);
            }
        }
    }
    h
}
