//! Build script: lets the extension module find libtorch at run time by itself (an rpath from torch-sys,
//! as the root build.rs does for the `mrs` binaries), so `import mrs` needs no LD_LIBRARY_PATH.

fn main() {
    // torch-sys (links = "tch") exports the directory holding libtorch's shared libraries to its direct
    // dependents only; this crate depends on it for that.
    if let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
    }
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
}
