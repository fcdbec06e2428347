//! Embeds an rpath to libtorch so binaries, tests and benches run without LD_LIBRARY_PATH,
//! and the libtorch version (`HP_TORCH_VERSION`, for `/metrics`' build info).
//!
//! `DEP_TCH_LIBTORCH_LIB` is exported by `torch-sys`'s build script (its `links = "tch"`),
//! which is why `torch-sys` is a direct dependency of this crate.
fn main() {
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    if let Ok(lib_dir) = std::env::var("DEP_TCH_LIBTORCH_LIB") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lib_dir}");
        if let Some(version) = torch_version(std::path::Path::new(&lib_dir)) {
            println!("cargo:rustc-env=HP_TORCH_VERSION={version}");
        }
    }
}

/// The version next to the libraries: PyTorch's `torch/version.py` (`__version__ = '…'`)
/// or a libtorch archive's `build-version`.
fn torch_version(lib_dir: &std::path::Path) -> Option<String> {
    let root = lib_dir.parent()?;
    if let Ok(text) = std::fs::read_to_string(root.join("version.py")) {
        let line = text.lines().find_map(|l| l.strip_prefix("__version__ = "))?;
        return Some(line.trim_matches(|c| c == '\'' || c == '"').to_string());
    }
    let text = std::fs::read_to_string(root.join("build-version")).ok()?;
    Some(text.trim().to_string())
}
