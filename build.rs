//! Build script: lets `mrs` binaries find libtorch at run time by themselves (an rpath from torch-sys).

fn main() {
    // torch-sys (links = "tch") exports the directory holding libtorch's shared libraries.
    if let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
    }
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
}
