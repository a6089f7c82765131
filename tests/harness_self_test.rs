//! The comparison helpers themselves fail on wrong results (so the suite can fail): a `t`
//! one ulp off, a wrong prim, a spurious hit or miss, wrong `u`, wrong occlusion.

use std::panic::{AssertUnwindSafe, catch_unwind};

use bdpm_core::geometry::{Hit, Ray, Triangle};

use crate::support::*;

fn fails(f: impl FnOnce()) -> bool {
    let prev = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let r = catch_unwind(AssertUnwindSafe(f)).is_err();
    std::panic::set_hook(prev);
    r
}

#[test]
fn checkers_reject_wrong_results() {
    let tris = vec![
        Triangle {
            v0: [-1.0, -1.0, 1.0],
            v1: [1.0, -1.0, 1.0],
            v2: [0.0, 1.0, 1.0],
        },
        Triangle {
            v0: [-1.0, -1.0, 2.0],
            v1: [1.0, -1.0, 2.0],
            v2: [0.0, 1.0, 2.0],
        },
    ];
    let ray = Ray::new([0.1, 0.0, 0.0], [0.0, 0.0, 1.0]);
    let want = brute_closest(&tris, &ray).expect("hits");
    let good = Hit {
        t: want.t,
        u: want.u,
        v: want.v,
        prim: want.prim,
    };
    let ctx = || String::from("self-test");
    assert!(!fails(|| check_hit(&tris, Some(want), good, &ray, &ctx)));
    let mut h = good;
    h.t = h.t.next_up();
    assert!(fails(|| check_hit(&tris, Some(want), h, &ray, &ctx)));
    let mut h = good;
    h.prim = 1;
    assert!(fails(|| check_hit(&tris, Some(want), h, &ray, &ctx)));
    let mut h = good;
    h.u = h.u.next_up();
    assert!(fails(|| check_hit(&tris, Some(want), h, &ray, &ctx)));
    assert!(fails(|| check_hit(
        &tris,
        Some(want),
        Hit::NONE,
        &ray,
        &ctx
    )));
    assert!(fails(|| check_hit(&tris, None, good, &ray, &ctx)));
    assert!(fails(|| check_occluded(true, false, &ray, &ctx)));
    assert!(fails(|| check_occluded(false, true, &ray, &ctx)));
    // The farther triangle reported instead of the nearer one (a genuine hit, not the closest).
    let far = Ray::new([0.1, 0.0, 0.0], [0.0, 0.0, 1.0]);
    let wrong = Hit {
        t: 2.0,
        u: 0.0,
        v: 0.0,
        prim: 1,
    };
    let again = tri_hit(&tris[1], &far).expect("hits");
    let wrong = Hit {
        u: again.1,
        v: again.2,
        ..wrong
    };
    assert!(fails(|| check_hit(&tris, Some(want), wrong, &far, &ctx)));
}
