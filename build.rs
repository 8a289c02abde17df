//! Embeds an rpath to the project's MuJoCo folder (see scripts/fetch-mujoco), so that the
//! built binary, the tests and the benches run without LD_LIBRARY_PATH; records the git
//! revision for the manifest.
use std::path::PathBuf;

fn main() {
    let rev = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into());
    println!("cargo::rustc-env=AREKF_GIT_REVISION={rev}");
    println!("cargo::rerun-if-changed=.git/HEAD");
    println!("cargo::rerun-if-changed=.git/refs/heads");
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rerun-if-changed=build.rs");
    let dir = std::env::var_os("MUJOCO_DYNAMIC_LINK_DIR").map(PathBuf::from).unwrap_or_else(|| {
        PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default()).join(".mujoco/lib")
    });
    // Re-run when the library appears or disappears, so a removed install is reported here
    // in one line rather than as a linker error.
    println!("cargo::rerun-if-changed={}", dir.join("libmujoco.so").display());
    if !dir.join("libmujoco.so").exists() {
        println!("cargo::error=MuJoCo 3.17.0 not found in {}: run scripts/fetch-mujoco", dir.display());
        return;
    }
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", dir.display());
}
