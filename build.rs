//! Embeds an rpath to the project's MuJoCo folder (see scripts/fetch-mujoco), so that the
//! built binary, the tests and the benches run without LD_LIBRARY_PATH; records the git
//! revision for the manifest and whether the tree was dirty for the suite's reports.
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
    // Re-run on a commit, a checkout or a staged change (the index), in a plain checkout and
    // in a worktree (where .git is a file naming the real git folder), and on any change to
    // the sources the binary is built from. The limit: an edit to another tracked file (docs/,
    // tests/) is seen at the next re-run only.
    for (arg, files) in [("--git-dir", &["HEAD", "index"][..]), ("--git-common-dir", &["refs/heads"][..])] {
        let dir = std::process::Command::new("git")
            .args(["rev-parse", arg])
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| PathBuf::from(String::from_utf8_lossy(&o.stdout).trim()));
        for f in files {
            println!(
                "cargo::rerun-if-changed={}",
                dir.as_deref().unwrap_or(".git".as_ref()).join(f).display()
            );
        }
    }
    for path in ["src", "Cargo.toml", "Cargo.lock"] {
        println!("cargo::rerun-if-changed={path}");
    }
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
