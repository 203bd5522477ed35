//! Build script: lets `mrs` binaries find libtorch at run time by themselves (an rpath from torch-sys),
//! and records the git commit they are built from (`MRS_GIT_COMMIT`, written into every run's `job.json`).

fn main() {
    // torch-sys (links = "tch") exports the directory holding libtorch's shared libraries.
    if let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
    }
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");

    // Empty outside a git checkout (a source tarball) or without git.
    let commit = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    println!("cargo:rustc-env=MRS_GIT_COMMIT={commit}");
    // A new commit moves the branch HEAD points at (or HEAD itself, detached).
    if let Ok(head) = std::fs::read_to_string(".git/HEAD") {
        println!("cargo:rerun-if-changed=.git/HEAD");
        if let Some(branch) = head.strip_prefix("ref: ") {
            println!("cargo:rerun-if-changed=.git/{}", branch.trim());
        }
    }
}
