//! Embeds libtorch's rpath in the fuzz binaries, as the project's build.rs does for its own
//! (a dependency's link arguments do not reach this crate's binaries).
fn main() {
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    if let Ok(lib_dir) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib_dir}");
    }
}
