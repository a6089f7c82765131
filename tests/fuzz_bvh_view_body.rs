//! Body of the `bvh_view` fuzz target, shared with the corpus replay test (so `cargo test`
//! on stable catches regressions without nightly). Decodes bytes into small binary and
//! 8-wide BVHs with arbitrary (often invalid) indices and boxes, validates them, and on the
//! views that validate checks traversal against brute force over the reachable triangles.

use bdpm_core::bvh::{
    BvhNode, BvhView, PacketStackEntry, StackEntry, TrianglePack8, WideBvhView, WideNode,
};
use bdpm_core::geometry::{Ray, RayPacket8, Triangle, WatertightRay, intersect_triangle1};

struct Bytes<'a> {
    data: &'a [u8],
    pos: usize,
}

impl Bytes<'_> {
    fn u8(&mut self) -> u8 {
        let b = self.data.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        b
    }
    /// A small coordinate, or a special value (NaN, ±∞, ±0, huge, denormal) for some codes.
    fn coord(&mut self) -> f32 {
        match self.u8() {
            250 => f32::NAN,
            251 => f32::INFINITY,
            252 => f32::NEG_INFINITY,
            253 => -0.0,
            254 => 1e30,
            255 => 1e-40,
            b => (b as i8) as f32 / 16.0,
        }
    }
    fn vec3(&mut self) -> [f32; 3] {
        [self.coord(), self.coord(), self.coord()]
    }
}

fn brute(ray: &Ray, tris: &[(u32, Triangle)]) -> Option<(f32, u32)> {
    let w = WatertightRay::new(ray);
    let mut best: Option<(f32, u32)> = None;
    for &(id, t) in tris {
        let tmax = best.map_or(ray.tmax, |b| b.0);
        if let Some((th, _, _)) = intersect_triangle1(&w, &t, ray.tmin, tmax) {
            best = Some((th, id));
        }
    }
    best
}

fn reachable_binary(nodes: &[BvhNode], i: usize, depth: u32, out: &mut Vec<usize>) {
    let n = nodes[i];
    if depth > 64 {
        return;
    }
    if n.prim_count != 0 {
        out.extend(n.first_index as usize..(n.first_index + n.prim_count) as usize);
    } else {
        reachable_binary(nodes, n.first_index as usize, depth + 1, out);
        reachable_binary(nodes, n.first_index as usize + 1, depth + 1, out);
    }
}

fn reachable_wide(
    nodes: &[WideNode],
    packs: &[TrianglePack8],
    i: usize,
    depth: u32,
    out: &mut Vec<(u32, Triangle)>,
) {
    if depth > 64 {
        return;
    }
    let n = nodes[i];
    for k in 0..n.child_count as usize {
        if n.pack_count[k] == 0 {
            reachable_wide(nodes, packs, n.child[k] as usize, depth + 1, out);
        } else {
            for p in &packs[n.child[k] as usize..n.child[k] as usize + n.pack_count[k] as usize] {
                for j in 0..8 {
                    if p.prim[j] != u32::MAX {
                        let tri = Triangle {
                            v0: [p.v0[0][j], p.v0[1][j], p.v0[2][j]],
                            v1: [p.v1[0][j], p.v1[1][j], p.v1[2][j]],
                            v2: [p.v2[0][j], p.v2[1][j], p.v2[2][j]],
                        };
                        out.push((p.prim[j], tri));
                    }
                }
            }
        }
    }
}

fn rays(b: &mut Bytes<'_>) -> Vec<Ray> {
    let count = 1 + (b.u8() % 16) as usize;
    (0..count)
        .map(|_| {
            let o = b.vec3();
            let d = b.vec3();
            let tmax = if b.u8().is_multiple_of(4) {
                b.coord().abs()
            } else {
                f32::INFINITY
            };
            Ray::segment(o, d, 0.0, tmax)
        })
        .collect()
}

fn same(
    a: Option<(f32, u32)>,
    h: bdpm_core::geometry::Hit,
    tris_by_id: &[(u32, Triangle)],
    ray: &Ray,
) -> bool {
    match a {
        None => !h.is_hit(),
        Some((t, id)) => {
            if !h.is_hit() || h.t.to_bits() != t.to_bits() {
                return false;
            }
            // A tie: the reported triangle must hit at the same t.
            id == h.prim
                || tris_by_id.iter().any(|&(i, tri)| {
                    i == h.prim
                        && intersect_triangle1(&WatertightRay::new(ray), &tri, ray.tmin, ray.tmax)
                            .is_some_and(|x| x.0.to_bits() == t.to_bits())
                })
        }
    }
}

/// Runs every property on `data`; panics (a fuzz finding) when one fails.
pub fn check(data: &[u8]) {
    let mut b = Bytes { data, pos: 0 };
    // --- binary ---
    let n = (b.u8() % 16) as usize;
    let m = (b.u8() % 16) as usize;
    let nodes: Vec<BvhNode> = (0..n)
        .map(|_| {
            let lo = b.vec3();
            let hi = b.vec3();
            let kind = b.u8();
            let idx = b.u8() as u32 % (m.max(n) as u32 + 3);
            let count = if kind.is_multiple_of(2) {
                0
            } else {
                1 + (b.u8() % 4) as u32
            };
            let mut node = BvhNode::inner(bdpm_core::geometry::Aabb { min: lo, max: hi }, idx);
            node.prim_count = count;
            if kind == 255 {
                node.first_index = u32::MAX;
            }
            node
        })
        .collect();
    let tris: Vec<Triangle> = (0..m)
        .map(|_| Triangle {
            v0: b.vec3(),
            v1: b.vec3(),
            v2: b.vec3(),
        })
        .collect();
    let ids: Vec<u32> = (0..m as u32).collect();
    let mut scratch = vec![StackEntry::default(); BvhView::validation_scratch_len(n)];
    let rs = rays(&mut b);
    let refit = b.u8().is_multiple_of(2);
    let mut nodes = nodes;
    if refit && BvhView::new(&nodes, &tris, &ids, &mut scratch).is_ok() {
        // Make the boxes consistent (each contains its subtree) so the brute-force
        // comparisons below apply.
        refit_binary(&mut nodes, &tris, 0, 0);
    }
    if let Ok(view) = BvhView::new(&nodes, &tris, &ids, &mut scratch) {
        let mut slots = Vec::new();
        reachable_binary(&nodes, 0, 0, &mut slots);
        let reach: Vec<(u32, Triangle)> = slots.iter().map(|&s| (s as u32, tris[s])).collect();
        let mut stack = vec![StackEntry::default(); view.stack_len()];
        let mut pstack = vec![PacketStackEntry::default(); view.stack_len()];
        // Boxes are arbitrary here, so traversal may legitimately cull triangles outside
        // their boxes; compare with brute force only when every box contains its subtree.
        let boxes_ok = boxes_contain(&nodes, &tris, 0, 0);
        for r in &rs {
            let h = view.intersect1(r, &mut stack);
            let occ = view.occluded1(r, &mut stack);
            assert_eq!(occ, h.is_hit(), "occluded1 disagrees with intersect1");
            if boxes_ok {
                if !same(brute(r, &reach), h, &reach, r) && std::env::var("BDPM_FUZZ_DEBUG").is_ok()
                {
                    eprintln!(
                        "nodes {nodes:?}\ntris {tris:?}\nray {r:?}\nbvh {h:?} brute {:?}",
                        brute(r, &reach)
                    );
                }
                assert!(
                    same(brute(r, &reach), h, &reach, r),
                    "binary BVH differs from brute force"
                );
            }
        }
        let mut p = RayPacket8::zeroed();
        for (i, r) in rs.iter().take(8).enumerate() {
            p.set(i, r);
        }
        let h8 = view.intersect8(&p, &mut pstack, &mut stack);
        let o8 = view.occluded8(&p, &mut pstack, &mut stack);
        for (i, r) in rs.iter().take(8).enumerate() {
            let h1 = view.intersect1(r, &mut stack);
            // With boxes that do not contain their triangles, which of two hits is found
            // depends on the visiting order, so lane t is compared only on consistent boxes.
            if boxes_ok
                && h8.hit(i).t.to_bits() != h1.t.to_bits()
                && std::env::var("BDPM_FUZZ_DEBUG").is_ok()
            {
                eprintln!(
                    "nodes {nodes:?}\ntris {tris:?}\nray {r:?}\nh8 {:?} h1 {h1:?}",
                    h8.hit(i)
                );
            }
            if boxes_ok {
                assert_eq!(
                    h8.hit(i).t.to_bits(),
                    h1.t.to_bits(),
                    "packet lane t differs"
                );
            }
            assert_eq!(
                o8 & (1 << i) != 0,
                view.occluded1(r, &mut stack),
                "packet occlusion differs"
            );
        }
    }
    // --- wide ---
    let wn = (b.u8() % 6) as usize;
    let np = (b.u8() % 6) as usize;
    let wnodes: Vec<WideNode> = (0..wn)
        .map(|_| {
            let mut node = WideNode::EMPTY;
            node.child_count = (b.u8() % 10) as u32;
            for k in 0..8 {
                let lo = b.vec3();
                let hi = b.vec3();
                for a in 0..3 {
                    node.min[a][k] = lo[a];
                    node.max[a][k] = hi[a];
                }
                node.child[k] = (b.u8() % 8) as u32;
                node.pack_count[k] = (b.u8() % 3) as u16;
            }
            node
        })
        .collect();
    let packs: Vec<TrianglePack8> = (0..np)
        .map(|_| {
            let mut p = TrianglePack8::EMPTY;
            for j in 0..8 {
                let s = b.u8();
                if s.is_multiple_of(3) {
                    continue;
                }
                p.prim[j] = (s % 40) as u32;
                let (v0, v1, v2) = (b.vec3(), b.vec3(), b.vec3());
                for a in 0..3 {
                    p.v0[a][j] = v0[a];
                    p.v1[a][j] = v1[a];
                    p.v2[a][j] = v2[a];
                }
            }
            p
        })
        .collect();
    let mut wscratch = vec![StackEntry::default(); WideBvhView::validation_scratch_len(wn)];
    let mut wnodes = wnodes;
    if b.u8().is_multiple_of(2) && WideBvhView::new(&wnodes, &packs, &mut wscratch).is_ok() {
        refit_wide(&mut wnodes, &packs, 0, 0);
    }
    if let Ok(view) = WideBvhView::new(&wnodes, &packs, &mut wscratch) {
        let mut reach = Vec::new();
        reachable_wide(&wnodes, &packs, 0, 0, &mut reach);
        let mut stack = vec![StackEntry::default(); view.stack_len()];
        let mut pstack = vec![PacketStackEntry::default(); view.stack_len()];
        let boxes_ok = wide_boxes_contain(&wnodes, &packs, 0, 0);
        let mut p = RayPacket8::zeroed();
        for (i, r) in rs.iter().take(8).enumerate() {
            p.set(i, r);
        }
        let h8 = view.intersect8(&p, &mut pstack, &mut stack);
        let o8 = view.occluded8(&p, &mut pstack, &mut stack);
        for (i, r) in rs.iter().enumerate() {
            let h = view.intersect1(r, &mut stack);
            let occ = view.occluded1(r, &mut stack);
            assert_eq!(occ, h.is_hit(), "wide occluded1 disagrees with intersect1");
            if boxes_ok {
                if !same(brute(r, &reach), h, &reach, r) && std::env::var("BDPM_FUZZ_DEBUG").is_ok()
                {
                    eprintln!(
                        "ray {r:?}\nbrute {:?}\nwide {h:?}\nreach {reach:?}\nwnodes {wnodes:?}\npacks {packs:?}",
                        brute(r, &reach)
                    );
                }
                assert!(
                    same(brute(r, &reach), h, &reach, r),
                    "wide BVH differs from brute force"
                );
            }
            if i < 8 {
                if boxes_ok
                    && h8.hit(i).t.to_bits() != h.t.to_bits()
                    && std::env::var("BDPM_FUZZ_DEBUG").is_ok()
                {
                    eprintln!(
                        "wnodes {wnodes:?}\npacks {packs:?}\nlane {i} ray {r:?}\nh8 {:?} h1 {h:?}\npacket {p:?}",
                        h8.hit(i)
                    );
                }
                if boxes_ok {
                    assert_eq!(
                        h8.hit(i).t.to_bits(),
                        h.t.to_bits(),
                        "wide packet lane t differs"
                    );
                }
                // Like the hit distance above: on a hierarchy whose boxes do not bound their
                // triangles (accepted by `WideBvhView::new`, which checks structure, not
                // containment) a coherent packet's interval traversal can test a triangle a
                // lone ray's traversal culls with the box, so only bounded hierarchies must
                // agree (a fuzz input: `corpus/bvh_view/crash-wide-packet-occlusion`).
                if boxes_ok {
                    assert_eq!(o8 & (1 << i) != 0, occ, "wide packet occlusion differs");
                }
            }
        }
    }
}

fn contains(lo: [f32; 3], hi: [f32; 3], p: [f32; 3]) -> bool {
    (0..3).all(|a| lo[a] <= p[a] && p[a] <= hi[a])
}

fn boxes_contain(nodes: &[BvhNode], tris: &[Triangle], i: usize, depth: u32) -> bool {
    if depth > 64 {
        return false;
    }
    let n = nodes[i];
    let mut pts = Vec::new();
    let mut slots = Vec::new();
    reachable_binary(nodes, i, depth, &mut slots);
    for s in slots {
        pts.extend([tris[s].v0, tris[s].v1, tris[s].v2]);
    }
    if !pts.iter().all(|&p| contains(n.min, n.max, p)) {
        return false;
    }
    n.prim_count != 0
        || (boxes_contain(nodes, tris, n.first_index as usize, depth + 1)
            && boxes_contain(nodes, tris, n.first_index as usize + 1, depth + 1))
}

fn wide_boxes_contain(nodes: &[WideNode], packs: &[TrianglePack8], i: usize, depth: u32) -> bool {
    if depth > 64 {
        return false;
    }
    let n = nodes[i];
    (0..n.child_count as usize).all(|k| {
        let lo = [n.min[0][k], n.min[1][k], n.min[2][k]];
        let hi = [n.max[0][k], n.max[1][k], n.max[2][k]];
        let mut reach = Vec::new();
        if n.pack_count[k] == 0 {
            reachable_wide(nodes, packs, n.child[k] as usize, depth + 1, &mut reach);
        } else {
            let mut one = WideNode::EMPTY;
            one.child_count = 1;
            one.child[0] = n.child[k];
            one.pack_count[0] = n.pack_count[k];
            reachable_wide(&[one], packs, 0, 0, &mut reach);
        }
        reach
            .iter()
            .all(|(_, t)| [t.v0, t.v1, t.v2].iter().all(|&p| contains(lo, hi, p)))
            && (n.pack_count[k] != 0
                || wide_boxes_contain(nodes, packs, n.child[k] as usize, depth + 1))
    })
}

fn grow(b: &mut ([f32; 3], [f32; 3]), p: [f32; 3]) {
    for (a, &c) in p.iter().enumerate() {
        b.0[a] = b.0[a].min(c);
        b.1[a] = b.1[a].max(c);
    }
}

fn refit_binary(
    nodes: &mut [BvhNode],
    tris: &[Triangle],
    i: usize,
    depth: u32,
) -> ([f32; 3], [f32; 3]) {
    let mut bx = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    if depth > 64 {
        return bx;
    }
    let n = nodes[i];
    if n.prim_count != 0 {
        for t in &tris[n.first_index as usize..(n.first_index + n.prim_count) as usize] {
            for p in [t.v0, t.v1, t.v2] {
                grow(&mut bx, p);
            }
        }
    } else {
        let l = refit_binary(nodes, tris, n.first_index as usize, depth + 1);
        let r = refit_binary(nodes, tris, n.first_index as usize + 1, depth + 1);
        grow(&mut bx, l.0);
        grow(&mut bx, l.1);
        grow(&mut bx, r.0);
        grow(&mut bx, r.1);
    }
    nodes[i].min = bx.0;
    nodes[i].max = bx.1;
    bx
}

fn refit_wide(
    nodes: &mut [WideNode],
    packs: &[TrianglePack8],
    i: usize,
    depth: u32,
) -> ([f32; 3], [f32; 3]) {
    let mut all = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    if depth > 64 {
        return all;
    }
    let n = nodes[i];
    for k in 0..n.child_count as usize {
        let mut bx = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        if n.pack_count[k] == 0 {
            let c = refit_wide(nodes, packs, n.child[k] as usize, depth + 1);
            grow(&mut bx, c.0);
            grow(&mut bx, c.1);
        } else {
            for p in &packs[n.child[k] as usize..n.child[k] as usize + n.pack_count[k] as usize] {
                for j in 0..8 {
                    if p.prim[j] != u32::MAX {
                        for v in [p.v0, p.v1, p.v2] {
                            grow(&mut bx, [v[0][j], v[1][j], v[2][j]]);
                        }
                    }
                }
            }
        }
        for a in 0..3 {
            nodes[i].min[a][k] = bx.0[a];
            nodes[i].max[a][k] = bx.1[a];
        }
        grow(&mut all, bx.0);
        grow(&mut all, bx.1);
    }
    all
}
