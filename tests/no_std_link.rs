//! The `#![no_std]` staticlib `bdpm-no-std-check` builds, and its archive links into a C
//! program without `std` and returns the expected value.
//!
//! The crate's default crate-type is `rlib`, so `cargo build -p bdpm-no-std-check` (and
//! `cargo build/clippy --workspace`) compile it as `no_std` code without further settings.
//! The staticlib needs `panic = "abort"`: with the default `unwind` rustc rejects a `no_std`
//! staticlib ("unwinding panics are not supported without std"; `eh_personality` is
//! nightly-only), and profiles can only be set in the root `Cargo.toml`. So the test builds
//! the archive with `cargo rustc -p bdpm-no-std-check --crate-type staticlib -- -C
//! panic=abort` (abort for the final crate only; `unwind`-compiled dependencies are
//! compatible with it). The precompiled `core` still references `rust_eh_personality` in
//! debug builds, so the C program supplies an empty stub for it (never called under abort).
//! A separate target dir (`target/no_std_check`) avoids contention with the outer build.

use std::path::{Path, PathBuf};
use std::process::Command;

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

#[test]
fn staticlib_builds_and_links() {
    let root = workspace_root();
    let target = root.join("target").join("no_std_check");
    let cargo = |args: &[&str]| {
        let out = Command::new(env!("CARGO"))
            .current_dir(&root)
            .args(args)
            .env("CARGO_TARGET_DIR", &target)
            .output()
            .expect("run cargo");
        assert!(
            out.status.success(),
            "cargo {} failed:\n{}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr)
        );
    };
    cargo(&["build", "-p", "bdpm-no-std-check"]);
    cargo(&[
        "rustc",
        "-p",
        "bdpm-no-std-check",
        "--crate-type",
        "staticlib",
        "--",
        "-C",
        "panic=abort",
    ]);
    let lib = target.join("debug").join("libbdpm_no_std_check.a");
    assert!(lib.is_file(), "{} missing", lib.display());

    // Link into a C program when a C compiler is present (it is on the CI image).
    let Ok(cc) = which_cc() else {
        eprintln!("no C compiler found: skipping the link check");
        return;
    };
    let dir = target.join("link");
    std::fs::create_dir_all(&dir).expect("mkdir");
    let c = dir.join("main.c");
    std::fs::write(
        &c,
        "unsigned bdpm_no_std_check(void);\n\
         void rust_eh_personality(void) {}\n\
         int main(void) { return bdpm_no_std_check() == 135u ? 0 : 1; }\n",
    )
    .expect("write main.c");
    let exe = dir.join("no_std_check");
    let st = Command::new(&cc)
        .arg(&c)
        .arg(&lib)
        .args(["-Wl,--gc-sections", "-o"])
        .arg(&exe)
        .output()
        .expect("run cc");
    assert!(
        st.status.success(),
        "link failed:\n{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let run = Command::new(&exe).status().expect("run linked program");
    assert!(run.success(), "bdpm_no_std_check() did not return 135");
}

fn which_cc() -> Result<String, ()> {
    for cc in ["cc", "gcc", "clang"] {
        if Command::new(cc)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success())
        {
            return Ok(cc.to_string());
        }
    }
    Err(())
}
