//! Build script: does nothing unless the `embree` feature is on. With it, compiles the C shim
//! `embree/shim.c` (the `cc` crate) and links `embree3`, from the system or from `EMBREE_DIR`
//! (`$EMBREE_DIR/include`, `$EMBREE_DIR/lib`).

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    if std::env::var_os("CARGO_FEATURE_EMBREE").is_some() {
        embree::build();
    }
}

/// Without the feature there is nothing to build (and no `cc`). Cargo sets
/// `CARGO_FEATURE_EMBREE` exactly when it compiles this script with the feature, so this is
/// never called.
#[cfg(not(feature = "embree"))]
mod embree {
    pub fn build() {}
}

#[cfg(feature = "embree")]
mod embree {
    use std::path::{Path, PathBuf};

    /// Where a system install keeps `embree3/rtcore.h`.
    const SYSTEM_INCLUDES: [&str; 2] = ["/usr/include", "/usr/local/include"];

    pub fn build() {
        println!("cargo:rerun-if-changed=embree/shim.c");
        println!("cargo:rerun-if-env-changed=EMBREE_DIR");
        let dir = std::env::var_os("EMBREE_DIR").map(PathBuf::from);
        let include = match &dir {
            Some(d) => Some(d.join("include")).filter(|i| has_header(i)),
            None => SYSTEM_INCLUDES
                .iter()
                .map(PathBuf::from)
                .find(|i| has_header(i)),
        };
        let Some(include) = include else {
            let looked = match &dir {
                Some(d) => format!("{}", d.join("include/embree3/rtcore.h").display()),
                None => SYSTEM_INCLUDES
                    .map(|i| format!("{i}/embree3/rtcore.h"))
                    .join(", "),
            };
            eprintln!(
                "error: the `embree` feature of bdpm-host needs Embree 3's headers and library, \
                 and found no embree3/rtcore.h (looked at {looked}).\n\
                 Install them with `apt-get install libembree-dev` (Debian/Ubuntu), or set \
                 EMBREE_DIR to an Embree 3 install (with include/embree3/rtcore.h and \
                 lib/libembree3.so)."
            );
            std::process::exit(1);
        };
        let mut build = cc::Build::new();
        build
            .file("embree/shim.c")
            .std("c11")
            .opt_level(2)
            .warnings(true)
            .extra_warnings(true);
        if dir.is_some() {
            build.include(&include);
        }
        build.compile("bdpm_embree_shim");
        if let Some(d) = &dir {
            println!("cargo:rustc-link-search=native={}", d.join("lib").display());
        }
        println!("cargo:rustc-link-lib=embree3");
    }

    fn has_header(include: &Path) -> bool {
        include.join("embree3/rtcore.h").is_file()
    }
}
