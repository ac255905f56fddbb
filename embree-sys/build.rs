//! Finds Embree 3, generates the bindings and compiles the C shim.
//!
//! Search order: pkg-config (`embree3`; Debian 12 ships none, but other systems do),
//! then `EMBREE_DIR` (a prefix with `include/embree3/rtcore.h` and `lib/`), then the
//! system paths Debian and Ubuntu install to.

use std::path::{Path, PathBuf};

const MISSING: &str = "Embree 3 was not found. On Debian or Ubuntu install it with\n\n    \
    sudo apt-get install libembree-dev libclang-dev\n\n\
    (libembree-dev provides the library and headers, libclang-dev lets bindgen read them),\n\
    or set EMBREE_DIR to a prefix holding include/embree3/rtcore.h and lib/libembree3.so.";

fn system_paths() -> Option<(PathBuf, PathBuf)> {
    let includes = ["/usr/include", "/usr/local/include"];
    let libs = [
        "/usr/lib/x86_64-linux-gnu",
        "/usr/lib/aarch64-linux-gnu",
        "/usr/lib64",
        "/usr/lib",
        "/usr/local/lib",
    ];
    let inc = includes
        .iter()
        .map(Path::new)
        .find(|p| p.join("embree3/rtcore.h").exists())?;
    let lib = libs
        .iter()
        .map(Path::new)
        .find(|p| p.join("libembree3.so").exists())?;
    Some((inc.to_path_buf(), lib.to_path_buf()))
}

fn main() {
    println!("cargo:rerun-if-changed=wrapper.h");
    println!("cargo:rerun-if-changed=shim.c");
    println!("cargo:rerun-if-env-changed=EMBREE_DIR");

    let mut include_dirs: Vec<PathBuf> = Vec::new();
    if let Ok(lib) = pkg_config::Config::new()
        .atleast_version("3.0")
        .probe("embree3")
    {
        include_dirs = lib.include_paths;
    } else if let Ok(dir) = std::env::var("EMBREE_DIR") {
        let dir = PathBuf::from(dir);
        if !dir.join("include/embree3/rtcore.h").exists() {
            panic!(
                "EMBREE_DIR={} has no include/embree3/rtcore.h.\n{MISSING}",
                dir.display()
            );
        }
        let lib = if dir.join("lib64").exists() {
            dir.join("lib64")
        } else {
            dir.join("lib")
        };
        println!("cargo:rustc-link-search=native={}", lib.display());
        println!("cargo:rustc-link-lib=dylib=embree3");
        include_dirs.push(dir.join("include"));
    } else if let Some((inc, lib)) = system_paths() {
        println!("cargo:rustc-link-search=native={}", lib.display());
        println!("cargo:rustc-link-lib=dylib=embree3");
        include_dirs.push(inc);
    } else {
        panic!("{MISSING}");
    }

    let mut shim = cc::Build::new();
    shim.file("shim.c").warnings(true);
    for d in &include_dirs {
        shim.include(d);
    }
    shim.compile("halfway_embree_shim");

    let mut builder = bindgen::Builder::default()
        .header("wrapper.h")
        .allowlist_function("rtc.*")
        .allowlist_type("RTC.*")
        .allowlist_var("RTC.*")
        .default_enum_style(bindgen::EnumVariation::Consts)
        .prepend_enum_name(false)
        .derive_default(true)
        .layout_tests(false)
        .parse_callbacks(Box::new(bindgen::CargoCallbacks::new()));
    for d in &include_dirs {
        builder = builder.clang_arg(format!("-I{}", d.display()));
    }
    let bindings = builder
        .generate()
        .unwrap_or_else(|e| panic!("bindgen could not read the Embree headers: {e}\n{MISSING}"));
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR"));
    bindings
        .write_to_file(out.join("bindings.rs"))
        .expect("write bindings");
}
