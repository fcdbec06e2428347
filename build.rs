//! Embeds an rpath to libtorch so binaries, tests and benches run without LD_LIBRARY_PATH.
//!
//! `DEP_TCH_LIBTORCH_LIB` is exported by `torch-sys`'s build script (its `links = "tch"`),
//! which is why `torch-sys` is a direct dependency of this crate.
fn main() {
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    if let Ok(lib_dir) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib_dir}");
    }
}
