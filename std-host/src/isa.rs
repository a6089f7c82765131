//! The instruction set this build was compiled for, and whether the running CPU has it.
//!
//! The core's SIMD types (`wide`) choose 128- or 256-bit code at compile time, so the ISA is a
//! property of the build, not of a call: the workspace's `.cargo/config.toml` builds for
//! x86-64-v3 (AVX2 + FMA) by default. A binary run on a CPU without those features would die
//! on an illegal instruction somewhere deep in a kernel; [`missing_features`] lets `bdpm` refuse
//! at start with a message that names the features and the portable build instead.

/// Target features that change the core's code, in the order they are reported: (name, compiled in).
fn compiled_features() -> [(&'static str, bool); 9] {
    [
        ("sse4.1", cfg!(target_feature = "sse4.1")),
        ("sse4.2", cfg!(target_feature = "sse4.2")),
        ("avx", cfg!(target_feature = "avx")),
        ("avx2", cfg!(target_feature = "avx2")),
        ("fma", cfg!(target_feature = "fma")),
        ("bmi1", cfg!(target_feature = "bmi1")),
        ("bmi2", cfg!(target_feature = "bmi2")),
        ("lzcnt", cfg!(target_feature = "lzcnt")),
        ("neon", cfg!(target_feature = "neon")),
    ]
}

/// The target and the SIMD features compiled in, e.g. `x86_64+sse4.1+sse4.2+avx+avx2+fma+bmi1+bmi2+lzcnt`
/// (images are bit-identical only between builds of the same string; it is recorded in every
/// JSON summary, accumulation file and `bench-rays` report).
pub fn compiled() -> String {
    let mut f = vec![std::env::consts::ARCH];
    f.extend(
        compiled_features()
            .into_iter()
            .filter(|&(_, on)| on)
            .map(|(n, _)| n),
    );
    f.join("+")
}

/// Width of the core's `f32x8` in this build: 256 when AVX is compiled in, else two 128-bit halves.
pub fn simd_bits() -> u32 {
    if cfg!(target_feature = "avx") {
        256
    } else {
        128
    }
}

/// The compiled-in features the running CPU lacks (empty when the binary can run here).
pub fn missing_features() -> Vec<&'static str> {
    compiled_features()
        .into_iter()
        .filter(|&(name, on)| on && !detected(name))
        .map(|(name, _)| name)
        .collect()
}

#[cfg(target_arch = "x86_64")]
fn detected(name: &str) -> bool {
    match name {
        "sse4.1" => std::arch::is_x86_feature_detected!("sse4.1"),
        "sse4.2" => std::arch::is_x86_feature_detected!("sse4.2"),
        "avx" => std::arch::is_x86_feature_detected!("avx"),
        "avx2" => std::arch::is_x86_feature_detected!("avx2"),
        "fma" => std::arch::is_x86_feature_detected!("fma"),
        "bmi1" => std::arch::is_x86_feature_detected!("bmi1"),
        "bmi2" => std::arch::is_x86_feature_detected!("bmi2"),
        "lzcnt" => std::arch::is_x86_feature_detected!("lzcnt"),
        _ => true,
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn detected(_name: &str) -> bool {
    // Other targets are built for their baseline unless the user asks; nothing to check.
    true
}

/// The message `bdpm` prints when [`missing_features`] is not empty.
pub fn unsupported_cpu_message(missing: &[&str]) -> String {
    format!(
        "this bdpm was built for {} but the CPU lacks {}; build the portable binary with \
         RUSTFLAGS=\"-C target-cpu=x86-64\" cargo build --release (see README \"Performance\")",
        compiled(),
        missing.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_test_binary_runs_so_nothing_it_needs_is_missing() {
        assert!(missing_features().is_empty(), "{:?}", missing_features());
    }

    #[test]
    fn compiled_string_starts_with_the_arch() {
        assert!(compiled().starts_with(std::env::consts::ARCH));
        assert_eq!(compiled().contains("+avx2"), cfg!(target_feature = "avx2"));
    }

    #[test]
    fn message_names_the_missing_features_and_the_portable_build() {
        let m = unsupported_cpu_message(&["avx2", "fma"]);
        assert!(
            m.contains("avx2, fma") && m.contains("target-cpu=x86-64"),
            "{m}"
        );
    }
}
