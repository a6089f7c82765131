//! Scratch and output buffers lent to the core may hold anything: every kernel ignores their
//! previous contents. Each check runs a kernel twice — once on zeroed buffers,
//! once on buffers filled with garbage (NaN, ∞, huge indices) — and compares the outputs bit
//! for bit.

use bdpm_core::bvh::{PacketStackEntry, StackEntry};
use bdpm_core::geometry::{Ray, RayPacket8};
use bdpm_core::mis::{BallTerm, box_root_breakpoints};
use bdpm_core::photon::{GridBlock, GridBuffers, HashGrid, Photon, PhotonKind, QueryFilter};
use bdpm_host::accel::{BuildQuality, Bvh, WideBvh};
use bdpm_host::mesh::random_soup;

fn garbage_stack(n: usize) -> Vec<StackEntry> {
    (0..n)
        .map(|i| StackEntry {
            node: u32::MAX - i as u32,
            t: f32::NAN,
        })
        .collect()
}

#[test]
fn traversal_ignores_stack_contents() {
    let tris = random_soup(2000, 0.01, 11);
    let bvh = Bvh::build(&tris, BuildQuality::Medium).unwrap();
    let wide = WideBvh::from_bvh2(&bvh).unwrap();
    let view = wide.view().unwrap();
    let n = view.stack_len();
    let rays: Vec<Ray> = (0..64)
        .map(|i| {
            let t = i as f32 * 0.37;
            Ray::new(
                [0.5 + t.sin(), 0.5 + t.cos(), -2.0],
                [0.1 * t.cos(), 0.1 * t.sin(), 1.0],
            )
        })
        .collect();
    let (mut clean, mut dirty) = (vec![StackEntry::default(); n], garbage_stack(n));
    for r in &rays {
        assert_eq!(
            view.intersect1(r, &mut clean),
            view.intersect1(r, &mut dirty)
        );
        assert_eq!(view.occluded1(r, &mut clean), view.occluded1(r, &mut dirty));
    }
    let mut pclean = vec![PacketStackEntry::default(); n];
    let mut pdirty: Vec<PacketStackEntry> = (0..n)
        .map(|_| {
            let mut e = PacketStackEntry::default();
            bytemuck_fill(&mut e);
            e
        })
        .collect();
    for chunk in rays.chunks(8) {
        let p = RayPacket8::from_rays(&core::array::from_fn(|i| chunk[i]));
        let a = view.intersect8(&p, &mut pclean, &mut clean);
        let b = view.intersect8(&p, &mut pdirty, &mut dirty);
        for i in 0..8 {
            assert_eq!(a.hit(i), b.hit(i));
        }
    }
}

fn bytemuck_fill(e: &mut PacketStackEntry) {
    // Any bit pattern is a valid `PacketStackEntry` (it is `Pod`): fill it with 0xFF.
    let bytes: &mut [u8] = bytemuck_bytes(e);
    bytes.fill(0xFF);
}

fn bytemuck_bytes(e: &mut PacketStackEntry) -> &mut [u8] {
    // Safe cast through the `Pod` impl.
    bytemuck::bytes_of_mut(e)
}

#[test]
fn grid_build_ignores_buffer_contents() {
    let photons: Vec<Photon> = (0..5000)
        .map(|i| {
            let f = i as f32;
            Photon::new(
                [
                    (f * 0.618).fract(),
                    (f * 0.414).fract(),
                    (f * 0.732).fract(),
                ],
                [0.0, 0.0, 1.0],
                [0.0, 0.0, -1.0],
                [1.0; 3],
                [0.0; 3],
                PhotonKind::Diffuse,
            )
        })
        .collect();
    let req = HashGrid::requirements(photons.len());
    let run = |fill_f: f32, fill_u: u32| {
        let mut garbage = [fill_f.to_bits(); 16];
        garbage[12..].fill(fill_u);
        let garbage: GridBlock = bytemuck::cast(garbage);
        let (mut c, mut s) = (vec![fill_u; req.table_len], vec![garbage; req.blocks]);
        let g = HashGrid::build(
            &photons,
            0.05,
            GridBuffers {
                cell_end: &mut c,
                blocks: &mut s,
            },
        )
        .unwrap();
        let mut found = Vec::new();
        for k in 0..50 {
            let q = [k as f32 / 50.0, 0.5, 0.5];
            g.query(q, 0.05, &QueryFilter::ALL, |i, d2| {
                found.push((i, d2.to_bits()))
            });
        }
        let slots: Vec<u32> = g.slot_photons().collect();
        (found, slots)
    };
    assert_eq!(run(0.0, 0), run(f32::NAN, u32::MAX));
    assert_eq!(run(0.0, 0), run(f32::INFINITY, 0xDEAD_BEEF));
}

#[test]
fn solver_scratch_ignores_contents() {
    let terms: Vec<BallTerm> = (0..100)
        .map(|i| BallTerm {
            f: 0.1 + f64::from(i) * 0.01,
            d: 1.0 + f64::from(i % 7),
            e: 1.0,
            p: 0.0,
        })
        .collect();
    let mut clean = vec![BallTerm::default(); 100];
    let mut dirty = vec![
        BallTerm {
            f: f64::NAN,
            d: -1.0,
            e: f64::INFINITY,
            p: 0.0,
        };
        100
    ];
    let a = box_root_breakpoints(&terms, 0.3, 1.0, &mut clean).unwrap();
    let b = box_root_breakpoints(&terms, 0.3, 1.0, &mut dirty).unwrap();
    assert_eq!(a.to_bits(), b.to_bits());
}
