//! Embeds an rpath to the project's MuJoCo folder (see scripts/fetch-mujoco), so that the
//! built binary, the tests and the benches run without LD_LIBRARY_PATH; records the git
//! revision for the manifest and whether the tree was dirty for the suite's reports.
//!
//! Wheel mode (`AREKF_WHEEL=1`, set by scripts/wheel; docs/python.md): the binary ships in the
//! Python package next to `libmujoco.so.3.17.0`, so its only search path is the relative
//! RUNPATH `$ORIGIN`, and nothing points into the clone.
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
    // Dirty: a tracked file differs from HEAD (untracked files do not count).
    let dirty = std::process::Command::new("git")
        .args(["status", "--porcelain", "--untracked-files=no"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map_or("unknown", |o| if o.stdout.is_empty() { "no" } else { "yes" });
    println!("cargo::rustc-env=AREKF_GIT_DIRTY={dirty}");
    // Re-run on a commit, a checkout or a staged change, in a plain checkout and in a worktree
    // (where .git is a file naming the real git folder): HEAD and the index of this checkout,
    // and the branch HEAD names (its loose ref and packed-refs) — not every branch's ref, so a
    // commit on another branch or in another worktree rebuilds nothing here. Also on any change
    // to the sources the binary is built from. The limit: an edit to another tracked file
    // (docs/, tests/) is seen at the next re-run only.
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let git_dir = git(&["rev-parse", "--git-dir"]).map_or_else(|| PathBuf::from(".git"), PathBuf::from);
    let common = git(&["rev-parse", "--git-common-dir"]).map_or_else(|| git_dir.clone(), PathBuf::from);
    let mut watched = vec![git_dir.join("HEAD"), git_dir.join("index"), common.join("packed-refs")];
    if let Some(branch) = git(&["symbolic-ref", "-q", "HEAD"]) {
        watched.push(common.join(branch));
    }
    // Only files that exist: Cargo re-runs on every build for a missing one (a packed ref has
    // no loose file; a new loose ref or packed-refs appears next to a file that is watched).
    for f in watched.iter().filter(|f| f.exists()) {
        println!("cargo::rerun-if-changed={}", f.display());
    }
    for path in ["src", "Cargo.toml", "Cargo.lock"] {
        println!("cargo::rerun-if-changed={path}");
    }
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rerun-if-env-changed=AREKF_WHEEL");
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
    if std::env::var_os("AREKF_WHEEL").is_some_and(|v| v == "1") {
        // `$ORIGIN` reaches the linker as written: rustc runs it without a shell. RUNPATH (the
        // new tag), which LD_LIBRARY_PATH may override, as the clone's build gets.
        println!("cargo::rustc-link-arg=-Wl,--enable-new-dtags,-rpath,$ORIGIN");
    } else {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{}", dir.display());
    }
}
