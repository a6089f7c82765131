use bdpm_core::geometry::*;
use crate::support::*;

#[test]
fn dbg_crack() {
    let tris = bdpm_host::mesh::icosphere(5, 1.0, [0.0,0.0,0.0]);
    let ray = Ray::new([0.0;3], [-0.55854475, -0.7918975, -0.24683218]);
    println!("brute {:?}", brute_closest(&tris, &ray));
    let t = [-0.55854475f32, -0.7918975, -0.24683218];
    for (i, tr) in tris.iter().enumerate() {
        for v in [tr.v0, tr.v1, tr.v2] { let d = sub(v, t); if dot(d,d) < 1e-4 { println!("{i} {:?} {:?}", tr, tri_hit(tr, &ray)); break; } }
    }
}
