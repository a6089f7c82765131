//! Golden images: the exact bits of a small render of every canonical scene, for a fixed
//! BDD and for the mixture, pinned by a hash. A refactoring that must not change behaviour
//! (the house tidy-ups) keeps every hash; a change that is meant to alter images updates the
//! table in the same commit and says why. The hashes hold for one compiler and target (the
//! float operations are fixed there; `-C target-cpu=native` may fuse them differently).
//!
//! To print the table of the current code: `BDPM_GOLDEN_PRINT=1 cargo test --release -p
//! bdpm-tests --test integration golden -- --nocapture`.

use bdpm_core::mis::Strategy;
use bdpm_host::accel::BuildQuality;
use bdpm_host::render::{ContinuationRule, Prepared, RenderSettings, Weights};

use crate::support::{image_hash, small_builtin};

/// (scene, strategy label, hash) of the current code.
const GOLDEN: &[(&str, &str, u64)] = &[
    ("svcm-point", "fixed", 0x2261edf20a45b451),
    ("svcm-point", "optimal-box", 0x196acba772c2991a),
    (
        "svcm-point",
        "optimal-box+roulette+cached",
        0x04023a72df9bc217,
    ),
    ("svcm-point", "camis", 0x15f5b93f4a91f40b),
    ("svcm-sun", "fixed", 0x34eabb309b5ac37f),
    ("svcm-sun", "optimal-box", 0x45807f3a1bb6c911),
    (
        "svcm-sun",
        "optimal-box+roulette+cached",
        0x1f27dcb1e6b741a9,
    ),
    ("svcm-sun", "camis", 0x00d1d4273fc4b5cb),
    ("svcm-area", "fixed", 0xd044c3369e53a8d4),
    ("svcm-area", "optimal-box", 0xb97237349506ce14),
    (
        "svcm-area",
        "optimal-box+roulette+cached",
        0x883e20b25cec3049,
    ),
    ("svcm-area", "camis", 0xa48960e4465402e2),
    ("svcm-env", "fixed", 0xa1b4cf079d0ebd5c),
    ("svcm-env", "optimal-box", 0xb5365b713b646a5d),
    (
        "svcm-env",
        "optimal-box+roulette+cached",
        0xf96ab8c9a41ddcbb,
    ),
    ("svcm-env", "camis", 0x744b48fd584acc7c),
    ("cornell", "fixed", 0xdbea4fee30fc79c6),
    ("cornell", "optimal-box", 0xee209cff0ff97c42),
    ("cornell", "optimal-box+roulette+cached", 0x46ba8f3eb503cc9a),
    ("cornell", "camis", 0x6d8be0490de0bfc9),
    ("cornell-glossy", "fixed", 0xfadffdaed42e3e57),
    ("cornell-glossy", "optimal-box", 0x33385b0f7ff55c9a),
    (
        "cornell-glossy",
        "optimal-box+roulette+cached",
        0x3e16fe5d6fb604a8,
    ),
    ("cornell-glossy", "camis", 0x56e2d49baf3e593c),
    ("cornell-point", "fixed", 0x1dd14910a8d353f1),
    ("cornell-point", "optimal-box", 0x3b190f8336d4e912),
    (
        "cornell-point",
        "optimal-box+roulette+cached",
        0xe3079c6afcee67d2,
    ),
    ("cornell-point", "camis", 0x7fcefc711b7e8a83),
    ("furnace-sphere", "fixed", 0xf70391b70b64f46c),
    ("furnace-sphere", "optimal-box", 0x6b4c7bb7a92ee6ba),
    (
        "furnace-sphere",
        "optimal-box+roulette+cached",
        0xf70391b70b64f46c,
    ),
    ("furnace-sphere", "camis", 0xecaf8a67106c0d78),
    ("two-albedo-sphere", "fixed", 0x5b715a151e75d508),
    ("two-albedo-sphere", "optimal-box", 0x83c5869d43c964da),
    (
        "two-albedo-sphere",
        "optimal-box+roulette+cached",
        0x5b715a151e75d508,
    ),
    ("two-albedo-sphere", "camis", 0x6b09a14f31256f44),
    ("three-zone-sphere", "fixed", 0x037bf79d5759193b),
    ("three-zone-sphere", "optimal-box", 0x31424d819680aebe),
    (
        "three-zone-sphere",
        "optimal-box+roulette+cached",
        0x037bf79d5759193b,
    ),
    ("three-zone-sphere", "camis", 0xd341f71ca8234937),
];

fn render_hash(name: &str, strategy: Strategy, plain: bool) -> u64 {
    let scene = small_builtin(name, 12);
    let prepared = Prepared::new(&scene, BuildQuality::Medium).unwrap();
    let mut s = RenderSettings::from_scene(&scene);
    s.iterations = Some(1);
    s.light_paths = 4000;
    s.threads = 2;
    s.strategy = strategy;
    if plain {
        // The paper's plain mixture: every continuation traced, exact frozen-map queries.
        s.continuation = ContinuationRule::Always;
        s.weights = Weights::Exact;
    }
    image_hash(&prepared.render(&s, |_| {}).unwrap().image)
}

#[test]
fn canonical_images_keep_their_bits() {
    let print = std::env::var_os("BDPM_GOLDEN_PRINT").is_some();
    let mut table = String::new();
    let mut wrong = Vec::new();
    for name in bdpm_host::scene::builtin::NAMES {
        for (label, strategy, plain) in [
            ("fixed", Strategy::Fixed, false),
            ("optimal-box", Strategy::OptimalBox, true),
            ("optimal-box+roulette+cached", Strategy::OptimalBox, false),
            ("camis", Strategy::Camis, false),
        ] {
            let h = render_hash(name, strategy, plain);
            table.push_str(&format!("    (\"{name}\", \"{label}\", 0x{h:016x}),\n"));
            match GOLDEN.iter().find(|(n, l, _)| *n == name && *l == label) {
                Some(&(_, _, g)) if g == h => {}
                Some(&(_, _, g)) => {
                    wrong.push(format!("{name} {label}: 0x{h:016x}, pinned 0x{g:016x}"))
                }
                None => wrong.push(format!("{name} {label}: not pinned")),
            }
        }
    }
    if print {
        eprintln!("const GOLDEN: &[(&str, &str, u64)] = &[\n{table}];");
    }
    assert!(
        wrong.is_empty(),
        "images changed:\n{}\ncurrent table:\n{table}",
        wrong.join("\n")
    );
}
