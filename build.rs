//! Build metadata for `halfway --version` and the EXR header: the git commit (when
//! built from a checkout) and whether the Embree backend is compiled in. Finding
//! Embree itself is `embree-sys/build.rs`'s job; this only reports the choice.

fn main() {
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/refs");
    let commit = std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into());
    let embree = std::env::var_os("CARGO_FEATURE_EMBREE").is_some();
    println!("cargo:rustc-env=HALFWAY_COMMIT={commit}");
    println!(
        "cargo:rustc-env=HALFWAY_BACKENDS={}",
        if embree {
            "embree, bvh"
        } else {
            "bvh (build with --features embree for Embree)"
        }
    );
}
