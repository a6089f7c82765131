//! `BvhView::new` on malformed node arrays: the right `Err`, always termination, and a
//! seeded fuzz loop whose accepted views trace exactly like brute force over the leaf slots
//! reachable from the root.

use std::sync::mpsc;
use std::time::Duration;

use bdpm_core::bvh::{BvhNode, BvhView, StackEntry};
use bdpm_core::geometry::{Aabb, Ray, RayPacket8, Triangle};
use bdpm_core::{BvhError, CapacityError};
use rand_core::RngCore;

use crate::support::*;

const UNIT: Aabb = Aabb {
    min: [0.0; 3],
    max: [1.0; 3],
};

fn tris(n: usize) -> Vec<Triangle> {
    bdpm_host::mesh::random_soup(n, 0.3, 77)
}

fn ids(n: usize) -> Vec<u32> {
    (0..n as u32).collect()
}

/// `BvhView::new` with the advertised scratch; returns `max_depth` or the error.
fn validate(nodes: &[BvhNode], tris: &[Triangle], ids: &[u32]) -> Result<u32, BvhError> {
    let mut scratch = vec![StackEntry::default(); BvhView::validation_scratch_len(nodes.len())];
    BvhView::new(nodes, tris, ids, &mut scratch).map(|v| v.max_depth())
}

/// Runs `f` on another thread and fails the test if it does not finish within `secs`.
fn terminates<T: Send + 'static>(secs: u64, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(Duration::from_secs(secs))
        .expect("BvhView::new did not terminate (or panicked)")
}

#[test]
fn empty_node_array() {
    let t = tris(2);
    assert_eq!(validate(&[], &t, &ids(2)), Err(BvhError::Empty));
    assert_eq!(validate(&[], &[], &[]), Err(BvhError::Empty));
}

#[test]
fn prim_id_length_mismatch() {
    let t = tris(2);
    let nodes = [BvhNode::leaf(UNIT, 0, 2)];
    assert_eq!(
        validate(&nodes, &t, &ids(1)),
        Err(BvhError::PrimIdLength {
            triangles: 2,
            prim_ids: 1
        })
    );
    assert_eq!(
        validate(&nodes, &t, &ids(3)),
        Err(BvhError::PrimIdLength {
            triangles: 2,
            prim_ids: 3
        })
    );
    assert_eq!(validate(&nodes, &t, &ids(2)), Ok(0));
}

#[test]
fn child_out_of_range() {
    let t = tris(2);
    let leaf = BvhNode::leaf(UNIT, 0, 1);
    let cases: Vec<(Vec<BvhNode>, u32, u32)> = vec![
        (vec![BvhNode::inner(UNIT, 1)], 0, 1),
        (vec![BvhNode::inner(UNIT, 0)], 0, 0),
        (vec![BvhNode::inner(UNIT, 2), leaf, leaf], 0, 2),
        (
            vec![BvhNode::inner(UNIT, u32::MAX), leaf, leaf],
            0,
            u32::MAX,
        ),
        (
            vec![BvhNode::inner(UNIT, u32::MAX - 1), leaf, leaf],
            0,
            u32::MAX - 1,
        ),
        // Deeper: node 2 points at children 4, 5 in a 5-node array.
        (
            vec![
                BvhNode::inner(UNIT, 1),
                leaf,
                BvhNode::inner(UNIT, 4),
                leaf,
                leaf,
            ],
            2,
            4,
        ),
    ];
    for (nodes, node, first_child) in cases {
        assert_eq!(
            validate(&nodes, &t, &ids(2)),
            Err(BvhError::ChildOutOfRange { node, first_child }),
            "{nodes:?}"
        );
    }
}

#[test]
fn leaf_out_of_range() {
    let t = tris(3);
    let cases: Vec<(u32, u32)> = vec![
        (0, 4),
        (3, 1),
        (2, 2),
        (u32::MAX, 1),
        (u32::MAX - 1, 5), // first + count overflows u32
        (1, u32::MAX),     // likewise
        (u32::MAX, u32::MAX),
    ];
    for (first, count) in cases {
        let root_leaf = [BvhNode::leaf(UNIT, first, count)];
        assert_eq!(
            validate(&root_leaf, &t, &ids(3)),
            Err(BvhError::LeafOutOfRange {
                node: 0,
                first,
                count
            }),
            "root leaf {first} {count}"
        );
        let nested = [
            BvhNode::inner(UNIT, 1),
            BvhNode::leaf(UNIT, 0, 3),
            BvhNode::leaf(UNIT, first, count),
        ];
        assert_eq!(
            validate(&nested, &t, &ids(3)),
            Err(BvhError::LeafOutOfRange {
                node: 2,
                first,
                count
            }),
            "nested leaf {first} {count}"
        );
    }
    // In range at the very end is fine.
    assert_eq!(validate(&[BvhNode::leaf(UNIT, 2, 1)], &t, &ids(3)), Ok(0));
    assert_eq!(validate(&[BvhNode::leaf(UNIT, 0, 3)], &t, &ids(3)), Ok(0));
}

#[test]
fn nan_bounds_are_rejected_when_reachable() {
    let t = tris(2);
    let leaf = BvhNode::leaf(UNIT, 0, 1);
    let mut nan_leaf = leaf;
    nan_leaf.max[1] = f32::NAN;
    let mut nan_root = BvhNode::inner(UNIT, 1);
    nan_root.min[2] = f32::NAN;
    assert_eq!(
        validate(&[nan_root, leaf, leaf], &t, &ids(2)),
        Err(BvhError::NanBounds { node: 0 })
    );
    assert_eq!(
        validate(&[BvhNode::inner(UNIT, 1), leaf, nan_leaf], &t, &ids(2)),
        Err(BvhError::NanBounds { node: 2 })
    );
    // Unreachable NaN boxes are ignored; ±∞ bounds are not NaN and are accepted.
    let mut inf_leaf = leaf;
    inf_leaf.min = [f32::NEG_INFINITY; 3];
    inf_leaf.max = [f32::INFINITY; 3];
    assert_eq!(
        validate(
            &[BvhNode::inner(UNIT, 1), leaf, inf_leaf, nan_leaf],
            &t,
            &ids(2)
        ),
        Ok(1)
    );
}

#[test]
fn cycles_are_rejected_and_terminate() {
    let t = tris(2);
    let leaf = BvhNode::leaf(UNIT, 0, 1);
    let cases: Vec<Vec<BvhNode>> = vec![
        // Node 1 points back to node 0's children (1, 2): 1 → 1 → 1 …
        vec![BvhNode::inner(UNIT, 1), BvhNode::inner(UNIT, 1), leaf],
        // Node 2 points back to the root: 0 → (1, 2), 2 → (0, 1).
        vec![BvhNode::inner(UNIT, 1), leaf, BvhNode::inner(UNIT, 0)],
        // A longer loop: 0 → (1,2), 2 → (3,4), 4 → (1,2).
        vec![
            BvhNode::inner(UNIT, 1),
            leaf,
            BvhNode::inner(UNIT, 3),
            leaf,
            BvhNode::inner(UNIT, 1),
        ],
        // Every node inner, pointing at (1, 2).
        vec![BvhNode::inner(UNIT, 1); 3],
        // Root pointing at itself.
        vec![BvhNode::inner(UNIT, 0), leaf],
    ];
    for nodes in cases {
        let (tt, ii) = (t.clone(), ids(2));
        let n2 = nodes.clone();
        let res = terminates(10, move || validate(&n2, &tt, &ii));
        assert_eq!(res, Err(BvhError::Cycle), "{nodes:?}");
    }
}

/// Two inner nodes sharing their children (a DAG, not a tree). Either `Cycle` or `Ok`, but it
/// must terminate — also for a long "ladder" whose path count grows like Fibonacci — and an
/// `Ok` view must trace like brute force.
#[test]
fn shared_children_terminate() {
    let t = tris(2);
    let b = bdpm_host::mesh::bounds(&t);
    let dag = vec![
        BvhNode::inner(b, 1),
        BvhNode::inner(b, 3),
        BvhNode::inner(b, 3),
        BvhNode::leaf(t[0].bounds(), 0, 1),
        BvhNode::leaf(t[1].bounds(), 1, 1),
    ];
    let mut padded = dag.clone();
    padded.extend([BvhNode::leaf(b, 0, 1); 4]);
    for nodes in [dag, padded] {
        let (tt, ii, nn) = (t.clone(), ids(2), nodes.clone());
        let res = terminates(10, move || validate(&nn, &tt, &ii));
        match res {
            Err(BvhError::Cycle) => {}
            Ok(depth) => {
                assert_eq!(depth, 2);
                let ii = ids(2);
                let mut s =
                    vec![StackEntry::default(); BvhView::validation_scratch_len(nodes.len())];
                let view = BvhView::new(&nodes, &t, &ii, &mut s).expect("ok above");
                let rays = bdpm_host::rays::incoherent_rays(b, 500, 78);
                trace_matches(&view, &t, &rays, "shared children");
            }
            Err(e) => panic!("unexpected {e:?}"),
        }
    }
    // Ladder: node i → (i+1, i+2), the last two are leaves. Paths from the root: Fibonacci.
    for n in [8usize, 30, 60, 200, 2000] {
        let mut nodes: Vec<BvhNode> = (0..n - 2)
            .map(|i| BvhNode::inner(b, i as u32 + 1))
            .collect();
        nodes.push(BvhNode::leaf(b, 0, 1));
        nodes.push(BvhNode::leaf(b, 1, 1));
        let (tt, ii) = (t.clone(), ids(2));
        let res = terminates(10, move || validate(&nodes, &tt, &ii));
        assert_eq!(res, Err(BvhError::Cycle), "ladder of {n}");
    }
}

#[test]
fn scratch_too_short_reports_exact_numbers() {
    let t = tris(8);
    let b = bdpm_host::mesh::bounds(&t);
    for n_leaves in 1..=8usize {
        // A comb of 2·n_leaves − 1 nodes: inner 2j → (2j+1 = leaf j, 2j+2 = the rest).
        let mut nodes = Vec::new();
        for j in 0..n_leaves - 1 {
            nodes.push(BvhNode::inner(b, 2 * j as u32 + 1));
            nodes.push(BvhNode::leaf(b, j as u32, 1));
        }
        nodes.push(BvhNode::leaf(b, n_leaves as u32 - 1, 1));
        let needed = BvhView::validation_scratch_len(nodes.len());
        assert_eq!(needed, nodes.len() / 2 + 1);
        for available in [0, needed / 2, needed - 1] {
            let mut s = vec![StackEntry::default(); available];
            let got = BvhView::new(&nodes, &t, &ids(8), &mut s).map(|v| v.max_depth());
            assert_eq!(
                got,
                Err(BvhError::Scratch(CapacityError { needed, available })),
                "{} nodes",
                nodes.len()
            );
        }
        let mut s = vec![StackEntry::default(); needed];
        let depth = BvhView::new(&nodes, &t, &ids(8), &mut s)
            .expect("exact scratch suffices")
            .max_depth();
        assert_eq!(depth, n_leaves as u32 - 1);
        let mut s = vec![StackEntry::default(); needed + 5];
        assert!(BvhView::new(&nodes, &t, &ids(8), &mut s).is_ok());
    }
}

/// Every traversal entry point of `view` against brute force over `ref_tris` (indexed by
/// prim id; unreachable slots are NaN triangles, which never hit).
fn trace_matches(view: &BvhView<'_>, ref_tris: &[Triangle], rays: &[Ray], what: &str) {
    let mut st = stack_for(view);
    let mut ps = packet_stack_for(view);
    for (i, ray) in rays.iter().enumerate() {
        let want = brute_closest(ref_tris, ray);
        let ctx = || format!("{what}: ray #{i}");
        check_hit(ref_tris, want, view.intersect1(ray, &mut st), ray, &ctx);
        check_occluded(want.is_some(), view.occluded1(ray, &mut st), ray, &ctx);
    }
    for chunk in rays.chunks(8) {
        let mut lanes = [chunk[0]; 8];
        lanes[..chunk.len()].copy_from_slice(chunk);
        let p = RayPacket8::from_rays(&lanes);
        let h = view.intersect8(&p, &mut ps, &mut st);
        let o = view.occluded8(&p, &mut ps, &mut st);
        for (i, ray) in lanes.iter().enumerate() {
            let want = brute_closest(ref_tris, ray);
            let ctx = || format!("{what}: packet lane {i}");
            check_hit(ref_tris, want, h.hit(i), ray, &ctx);
            check_occluded(want.is_some(), o & (1 << i) != 0, ray, &ctx);
        }
    }
}

/// The reference walk: preorder from the root like the core, counting every visit (a DAG
/// revisits shared nodes). `Err` when the walk is not a finite walk of at most `n` visits
/// over nodes with NaN-free boxes and in-range indices.
struct Walk {
    slots: Vec<bool>,
    max_depth: u32,
    visits: usize,
}

fn reference_walk(nodes: &[BvhNode], n_tris: usize) -> Result<Walk, String> {
    let mut w = Walk {
        slots: vec![false; n_tris],
        max_depth: 0,
        visits: 0,
    };
    fn go(nodes: &[BvhNode], i: usize, depth: u32, w: &mut Walk) -> Result<(), String> {
        w.visits += 1;
        if w.visits > nodes.len() {
            return Err("more visits than nodes".into());
        }
        w.max_depth = w.max_depth.max(depth);
        let n = &nodes[i];
        if n.min.iter().chain(n.max.iter()).any(|b| b.is_nan()) {
            return Err(format!("node {i} has a NaN bound"));
        }
        if n.prim_count != 0 {
            let (f, c) = (n.first_index as u64, n.prim_count as u64);
            if f + c > w.slots.len() as u64 {
                return Err(format!("leaf {i} out of range"));
            }
            for s in f..f + c {
                w.slots[s as usize] = true;
            }
            return Ok(());
        }
        if n.first_index as u64 + 1 >= nodes.len() as u64 {
            return Err(format!("node {i} children out of range"));
        }
        go(nodes, n.first_index as usize, depth + 1, w)?;
        go(nodes, n.first_index as usize + 1, depth + 1, w)
    }
    go(nodes, 0, 0, &mut w)?;
    Ok(w)
}

/// Conservative boxes for the reachable part (leaves: their triangles; inner: children).
fn refit(nodes: &mut [BvhNode], tris: &[Triangle], i: usize) -> Aabb {
    let n = nodes[i];
    let b = if n.prim_count != 0 {
        let (f, c) = (n.first_index as usize, n.prim_count as usize);
        tris[f..f + c].iter().fold(Aabb::EMPTY, |b, t| {
            let tb = t.bounds();
            b.grow(tb.min).grow(tb.max)
        })
    } else {
        let l = refit(nodes, tris, n.first_index as usize);
        let r = refit(nodes, tris, n.first_index as usize + 1);
        l.grow(r.min).grow(r.max)
    };
    nodes[i].min = b.min;
    nodes[i].max = b.max;
    b
}

fn random_index(r: &mut Rng, small: usize) -> u32 {
    match below(r, 20) {
        0 => u32::MAX,
        1 => u32::MAX - below(r, 8) as u32,
        2 => r.next_u32(),
        _ => below(r, small + 2) as u32,
    }
}

fn random_f32(r: &mut Rng) -> f32 {
    match below(r, 30) {
        0 => f32::from_bits(r.next_u32()),
        1 => f32::NAN,
        2 => f32::INFINITY,
        3 => f32::NEG_INFINITY,
        _ => range(r, -0.5, 1.5),
    }
}

/// 20,000 small random node arrays (random indices, counts, boxes, spare fields, some
/// mismatched `prim_ids` and short scratch). `new` must never panic or hang, every `Err`
/// must be justified by the reference walk and every `Ok` confirmed by it (same
/// `max_depth`); an accepted view, traced with its random boxes, never panics and only
/// reports genuine hits of reachable slots no nearer than brute force; with its reachable
/// boxes refitted it equals brute force over the reachable slots.
#[test]
fn fuzz_random_node_arrays() {
    let pool = bdpm_host::mesh::random_soup(8, 0.35, 79);
    let nan_tri = Triangle {
        v0: [f32::NAN; 3],
        v1: [f32::NAN; 3],
        v2: [f32::NAN; 3],
    };
    let mut r = rng(80);
    let (mut oks, mut errs) = (0usize, 0usize);
    for it in 0..20_000 {
        let n_nodes = 1 + below(&mut r, 12);
        let n_tris = below(&mut r, 7);
        let tris: Vec<Triangle> = (0..n_tris)
            .map(|_| pool[below(&mut r, pool.len())])
            .collect();
        let mut nodes = Vec::with_capacity(n_nodes);
        for _ in 0..n_nodes {
            let mut n = BvhNode::default();
            n.prim_count = match below(&mut r, 10) {
                0..=4 => 0,
                5..=8 => 1 + below(&mut r, 3) as u32,
                _ => random_index(&mut r, 4),
            };
            n.first_index = random_index(&mut r, if n.prim_count == 0 { n_nodes } else { n_tris });
            for a in 0..3 {
                let (x, y) = (random_f32(&mut r), random_f32(&mut r));
                n.min[a] = x.min(y);
                n.max[a] = x.max(y);
            }
            n.pad0 = r.next_u32();
            n.pad1 = r.next_u32();
            n.meta1 = r.next_u32();
            n.meta2 = r.next_u32();
            nodes.push(n);
        }
        let ids: Vec<u32> = if chance(&mut r, 0.05) {
            (0..below(&mut r, 8) as u32).collect()
        } else {
            (0..n_tris as u32).collect()
        };
        let needed = BvhView::validation_scratch_len(n_nodes);
        let scratch_len = if chance(&mut r, 0.05) {
            below(&mut r, needed + 1)
        } else {
            needed
        };
        let mut scratch = vec![StackEntry::default(); scratch_len];
        let res = BvhView::new(&nodes, &tris, &ids, &mut scratch);
        let reference = reference_walk(&nodes, n_tris);
        let ctx = || {
            format!(
                "iteration {it}: nodes {nodes:?}, {n_tris} tris, {} ids, scratch {scratch_len}",
                ids.len()
            )
        };
        let view = match res {
            Err(BvhError::PrimIdLength {
                triangles,
                prim_ids,
            }) => {
                assert_eq!((triangles, prim_ids), (n_tris, ids.len()), "{}", ctx());
                assert_ne!(ids.len(), n_tris, "{}", ctx());
                errs += 1;
                continue;
            }
            Err(BvhError::Scratch(CapacityError {
                needed: nd,
                available,
            })) => {
                assert_eq!((nd, available), (needed, scratch_len), "{}", ctx());
                assert!(scratch_len < needed, "{}", ctx());
                errs += 1;
                continue;
            }
            Err(e) => {
                assert_eq!(ids.len(), n_tris, "{}: {e:?} before PrimIdLength", ctx());
                assert!(scratch_len >= needed, "{}: {e:?} before Scratch", ctx());
                assert!(
                    reference.is_err(),
                    "{}: core rejected ({e:?}) a valid array",
                    ctx()
                );
                match e {
                    BvhError::ChildOutOfRange { node, first_child } => {
                        let n = &nodes[node as usize];
                        assert!(
                            n.prim_count == 0 && n.first_index == first_child,
                            "{}: {e:?}",
                            ctx()
                        );
                        assert!(first_child as usize + 1 >= n_nodes, "{}: {e:?}", ctx());
                    }
                    BvhError::LeafOutOfRange { node, first, count } => {
                        let n = &nodes[node as usize];
                        assert!(
                            n.prim_count == count && n.first_index == first,
                            "{}: {e:?}",
                            ctx()
                        );
                        assert!(
                            first as u64 + count as u64 > n_tris as u64,
                            "{}: {e:?}",
                            ctx()
                        );
                    }
                    BvhError::NanBounds { node } => {
                        let n = &nodes[node as usize];
                        assert!(
                            n.min.iter().chain(n.max.iter()).any(|b| b.is_nan()),
                            "{}: {e:?}",
                            ctx()
                        );
                    }
                    BvhError::Cycle => {}
                    other => panic!("{}: unexpected {other:?}", ctx()),
                }
                errs += 1;
                continue;
            }
            Ok(v) => v,
        };
        oks += 1;
        assert_eq!(ids.len(), n_tris, "{}", ctx());
        assert!(scratch_len >= needed, "{}", ctx());
        let walk =
            reference.unwrap_or_else(|e| panic!("{}: core accepted, reference says {e}", ctx()));
        assert_eq!(view.max_depth(), walk.max_depth, "{}", ctx());
        let ref_tris: Vec<Triangle> = (0..n_tris)
            .map(|s| if walk.slots[s] { tris[s] } else { nan_tri })
            .collect();
        let rays: Vec<Ray> = (0..4)
            .map(|_| Ray::new(point_in(&mut r, &expand(UNIT, 0.3)), unit_dir(&mut r)))
            .collect();
        // Random boxes: no panic; any hit is genuine, reachable and not nearer than brute force.
        {
            let mut st = stack_for(&view);
            let mut ps = packet_stack_for(&view);
            for ray in &rays {
                let h = view.intersect1(ray, &mut st);
                let _ = view.occluded1(ray, &mut st);
                if h.is_hit() {
                    let s = h.prim as usize;
                    assert!(
                        s < n_tris && walk.slots[s],
                        "{}: hit unreachable slot {s}",
                        ctx()
                    );
                    assert_eq!(
                        tri_hit(&tris[s], ray).map(|x| x.0.to_bits()),
                        Some(h.t.to_bits()),
                        "{}",
                        ctx()
                    );
                    let want = brute_closest(&ref_tris, ray).expect("a hit exists");
                    assert!(want.t <= h.t, "{}: nearer than brute force", ctx());
                }
            }
            let mut lanes = [rays[0]; 8];
            lanes[..4].copy_from_slice(&rays);
            let p = RayPacket8::from_rays(&lanes);
            let _ = view.intersect8(&p, &mut ps, &mut st);
            let _ = view.occluded8(&p, &mut ps, &mut st);
        }
        // Refitted boxes: exact agreement with brute force over the reachable slots.
        let mut fitted = nodes.clone();
        refit(&mut fitted, &tris, 0);
        let mut scratch = vec![StackEntry::default(); needed];
        let view = BvhView::new(&fitted, &tris, &ids, &mut scratch)
            .unwrap_or_else(|e| panic!("{}: refit rejected: {e:?}", ctx()));
        trace_matches(&view, &ref_tris, &rays, &ctx());
    }
    eprintln!("fuzz: {oks} accepted, {errs} rejected");
    // The generator must exercise both outcomes substantially.
    assert!(oks > 1000 && errs > 1000, "oks {oks}, errs {errs}");
}

/// The 8-wide view refuses a used pack lane holding an exactly degenerate triangle (never
/// hit, so its triangle test does not check), names the pack and lane, and accepts the same
/// lane once marked empty; the host's collapse leaves such triangles out.
#[test]
fn degenerate_pack_lane_is_rejected() {
    use bdpm_core::bvh::{TrianglePack8, WideBvhView, WideNode};
    use bdpm_host::accel::{BuildQuality, Bvh, WideBvh};
    let good = Triangle {
        v0: [0.0, 0.0, 1.0],
        v1: [1.0, 0.0, 1.0],
        v2: [0.0, 1.0, 1.0],
    };
    let collinear = Triangle {
        v0: [0.0, 0.0, 2.0],
        v1: [1.0, 1.0, 2.0],
        v2: [2.0, 2.0, 2.0],
    };
    let mut packs = [TrianglePack8::EMPTY; 2];
    for (k, (tri, prim)) in [(good, 0), (collinear, 1)].into_iter().enumerate() {
        let lane = 3 * k;
        for a in 0..3 {
            packs[k].v0[a][lane] = tri.v0[a];
            packs[k].v1[a][lane] = tri.v1[a];
            packs[k].v2[a][lane] = tri.v2[a];
        }
        packs[k].prim[lane] = prim;
    }
    let mut root = WideNode::EMPTY;
    (root.child_count, root.child[0], root.pack_count[0]) = (1, 0, 2);
    for a in 0..3 {
        root.min[a][0] = 0.0;
        root.max[a][0] = 2.0;
    }
    let mut scratch = vec![StackEntry::default(); WideBvhView::validation_scratch_len(1)];
    let err = WideBvhView::new(&[root], &packs, &mut scratch).unwrap_err();
    assert_eq!(err, BvhError::DegeneratePackLane { pack: 1, lane: 3 });
    assert!(err.to_string().contains("pack 1 lane 3"), "{err}");
    packs[1].prim[3] = u32::MAX;
    assert!(WideBvhView::new(&[root], &packs, &mut scratch).is_ok());
    // The collapse drops degenerate triangles, also a leaf made only of them.
    let bvh = Bvh::build(&[good, collinear, collinear], BuildQuality::Medium).unwrap();
    let wide = WideBvh::from_bvh2(&bvh).unwrap();
    let kept: Vec<u32> = wide
        .packs
        .iter()
        .flat_map(|p| p.prim)
        .filter(|&p| p != u32::MAX)
        .collect();
    assert_eq!(kept, vec![0]);
    let only = Bvh::build(&[collinear], BuildQuality::Medium).unwrap();
    let wide = WideBvh::from_bvh2(&only).unwrap();
    let view = wide.view().unwrap();
    let mut stack = vec![StackEntry::default(); view.stack_len()];
    let ray = Ray::new([1.0, 1.0, 0.0], [0.0, 0.0, 1.0]);
    assert!(!view.intersect1(&ray, &mut stack).is_hit());
}
