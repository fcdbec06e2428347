//! The container's runtime stage, reproduced without a container engine. The test reads
//! `docker/Dockerfile`, copies exactly what the runtime stage's `COPY --from=build` lines
//! copy (from the local torch venv and build) into a temporary root, points a copy of the
//! binary's rpath into that root only (patchelf, `scripts/pypi-tool.sh patchelf`), and runs
//! it with an empty environment plus the stage's `ENV`: `--version`, a `contours` render, the
//! `ENTRYPOINT` (`serve`) and the `HEALTHCHECK`. `ldd` must resolve every library inside
//! the root or the system's own directories — so a library directory the Dockerfile
//! forgets fails here as the container would (exit 127) — and a training run in the root
//! (`LD_DEBUG=files`) must load nothing from elsewhere and every library the stage copies:
//! the file set is what the binary loads, no more (issue 30).

#[path = "service/common/mod.rs"]
mod service_common;

use std::io::{BufRead, BufReader};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::mpsc;
use std::time::Duration;

const BINARY: &str = env!("CARGO_BIN_EXE_human-perspective");
const REPO: &str = env!("CARGO_MANIFEST_DIR");

/// One Dockerfile instruction: its keyword (upper case) and the rest of its line(s).
struct Instruction {
    keyword: String,
    args: String,
}

/// The instructions of each stage (`FROM` starts one), continuation lines joined.
fn stages(dockerfile: &str) -> Vec<Vec<Instruction>> {
    let mut joined = Vec::new();
    let mut current = String::new();
    for line in dockerfile.lines() {
        let line = line.trim();
        if current.is_empty() && (line.is_empty() || line.starts_with('#')) {
            continue;
        }
        match line.strip_suffix('\\') {
            Some(head) => current.push_str(head),
            None => {
                current.push_str(line);
                joined.push(std::mem::take(&mut current));
            }
        }
    }
    let mut stages: Vec<Vec<Instruction>> = Vec::new();
    for text in joined {
        let (keyword, args) = text.split_once(char::is_whitespace).unwrap_or((&text, ""));
        let instruction =
            Instruction { keyword: keyword.to_ascii_uppercase(), args: args.trim().to_string() };
        if instruction.keyword == "FROM" {
            stages.push(Vec::new());
        }
        stages.last_mut().expect("the Dockerfile starts with FROM").push(instruction);
    }
    stages
}

/// `${NAME}` in `text` replaced by the stage's `ARG NAME=default` values.
fn expand_args(text: &str, args: &[(String, String)]) -> String {
    let expanded =
        args.iter().fold(text.to_string(), |t, (k, v)| t.replace(&format!("${{{k}}}"), v));
    assert!(!expanded.contains("${"), "an ARG without a default in the runtime stage: {text}");
    expanded
}

/// `ENV K=V K2=V2` pairs (the only form this Dockerfile uses).
fn env_pairs(args: &str) -> Vec<(String, String)> {
    args.split_whitespace()
        .map(|pair| {
            let (k, v) = pair.split_once('=').unwrap_or_else(|| panic!("ENV {args}: use K=V"));
            (k.to_string(), v.to_string())
        })
        .collect()
}

/// An exec-form command (`["a", "b"]`).
fn exec_form(args: &str) -> Vec<String> {
    serde_json::from_str(args).unwrap_or_else(|e| panic!("not an exec-form array ({e}): {args}"))
}

/// The Dockerfile's stages.
fn dockerfile_stages() -> Vec<Vec<Instruction>> {
    stages(&std::fs::read_to_string(format!("{REPO}/docker/Dockerfile")).unwrap())
}

/// The stage named `build`, which the runtime stage copies from.
fn build_stage(stages: &[Vec<Instruction>]) -> &[Instruction] {
    stages.iter().find(|s| s[0].args.ends_with(" AS build")).expect("a build stage")
}

/// What the runtime (last) stage is made of.
struct RuntimeStage {
    /// `COPY --from=build SRC DST`, as (SRC, DST).
    copies: Vec<(String, String)>,
    env: Vec<(String, String)>,
    entrypoint: Vec<String>,
    healthcheck: Vec<String>,
    /// The build stage's `HP_TORCH_VENV`: where the torch venv lives in it.
    build_venv: String,
}

fn runtime_stage() -> RuntimeStage {
    let stages = dockerfile_stages();
    let build = build_stage(&stages);
    let build_venv = build
        .iter()
        .filter(|i| i.keyword == "ENV")
        .flat_map(|i| env_pairs(&i.args))
        .find(|(k, _)| k == "HP_TORCH_VENV")
        .expect("the build stage sets HP_TORCH_VENV")
        .1;
    let runtime = stages.last().unwrap();
    let mut stage = RuntimeStage {
        copies: Vec::new(),
        env: Vec::new(),
        entrypoint: Vec::new(),
        healthcheck: Vec::new(),
        build_venv,
    };
    let mut build_args = Vec::new();
    for instruction in runtime {
        let args = &expand_args(&instruction.args, &build_args);
        match instruction.keyword.as_str() {
            "ARG" => build_args.extend(env_pairs(args)),
            "COPY" => {
                let words: Vec<&str> = args.split_whitespace().collect();
                assert!(
                    words.contains(&"--from=build"),
                    "the runtime stage takes files from the build stage only: COPY {args}"
                );
                let paths: Vec<&str> =
                    words.iter().copied().filter(|w| !w.starts_with("--")).collect();
                let [src, dst] = paths[..] else { panic!("COPY {args}: one source, one target") };
                stage.copies.push((src.to_string(), dst.to_string()));
            }
            "ENV" => stage.env.extend(env_pairs(args)),
            "ENTRYPOINT" => stage.entrypoint = exec_form(args),
            "HEALTHCHECK" => {
                let (_, command) = args.split_once("CMD ").expect("HEALTHCHECK … CMD [...]");
                stage.healthcheck = exec_form(command);
            }
            _ => {}
        }
    }
    assert!(!stage.entrypoint.is_empty() && !stage.healthcheck.is_empty());
    stage
}

/// Where the local build keeps what the build stage has at `path`: the binary is this
/// build's; files of the torch venv come from the local venv's site-packages (its Python
/// version may differ from the image's).
fn local_source(path: &str, build_venv: &str, local_site_packages: &Path) -> PathBuf {
    if Path::new(path).file_name() == Path::new(BINARY).file_name() {
        return PathBuf::from(BINARY);
    }
    let in_site_packages = path
        .strip_prefix(build_venv)
        .and_then(|rest| rest.split_once("/site-packages/"))
        .map(|(_, rest)| local_site_packages.join(rest));
    in_site_packages.unwrap_or_else(|| panic!("no local counterpart for the build stage's {path}"))
}

/// `dst` inside `root` (`dst` is absolute, as in the image).
fn rooted(root: &Path, dst: &str) -> PathBuf {
    root.join(dst.trim_start_matches('/'))
}

/// Hard-links `src` (a file or a directory, recursively) to `dst`, copying where a link is
/// impossible (another filesystem): the same files as a `COPY`, without 2 GB of writes.
fn link_tree(src: &Path, dst: &Path) {
    if src.is_dir() {
        std::fs::create_dir_all(dst).unwrap();
        for entry in std::fs::read_dir(src).unwrap() {
            let entry = entry.unwrap();
            link_tree(&entry.path(), &dst.join(entry.file_name()));
        }
    } else {
        std::fs::create_dir_all(dst.parent().unwrap()).unwrap();
        if std::fs::hard_link(src, dst).is_err() {
            std::fs::copy(src, dst).unwrap_or_else(|e| panic!("{}: {e}", src.display()));
        }
    }
}

/// `patchelf ARGS`, its stdout.
fn patchelf_output(patchelf: &str, args: &[&str]) -> String {
    let out = Command::new(patchelf).args(args).output().unwrap();
    assert!(out.status.success(), "patchelf {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap().trim().to_string()
}

/// The runtime stage's files under a temporary root, and what else the stage says.
struct Image {
    root: tempfile::TempDir,
    stage: RuntimeStage,
    /// Each library the stage copies: where it is in the root, and its local source.
    libraries: Vec<(PathBuf, PathBuf)>,
}

impl Image {
    fn build() -> Image {
        let stage = runtime_stage();
        let patchelf = service_common::pypi_tool("patchelf");
        // The local build's rpath is its venv's torch/lib; the image's is the same directory
        // of the build stage's venv.
        let local_rpath = PathBuf::from(patchelf_output(&patchelf, &["--print-rpath", BINARY]));
        let local_site_packages = Some(local_rpath.as_path())
            .filter(|rpath| rpath.ends_with("torch/lib"))
            .and_then(|rpath| rpath.parent()?.parent())
            .filter(|p| p.ends_with("site-packages"))
            .unwrap_or_else(|| panic!("the binary's rpath {local_rpath:?} is a venv's torch/lib"))
            .to_path_buf();
        let image_site_packages = stage
            .copies
            .iter()
            .find_map(|(src, _)| {
                Some(format!("{}/site-packages", src.split_once("/site-packages/")?.0))
            })
            .unwrap_or_else(|| format!("{}/lib/python3/site-packages", stage.build_venv));
        let root = tempfile::Builder::new()
            .prefix("hp-container-")
            .tempdir_in(env!("CARGO_TARGET_TMPDIR"))
            .unwrap();
        let mut libraries = Vec::new();
        for (src, dst) in &stage.copies {
            let local = local_source(src, &stage.build_venv, &local_site_packages);
            let target = rooted(root.path(), dst);
            if local == Path::new(BINARY) {
                // A copy, not a link: patchelf rewrites it.
                std::fs::create_dir_all(target.parent().unwrap()).unwrap();
                std::fs::copy(&local, &target).unwrap();
                let rpath = rooted(root.path(), &format!("{image_site_packages}/torch/lib"));
                patchelf_output(
                    &patchelf,
                    &["--set-rpath", rpath.to_str().unwrap(), target.to_str().unwrap()],
                );
            } else {
                assert!(local.exists(), "the Dockerfile copies {src}, locally {local:?}: missing");
                link_tree(&local, &target);
                libraries.push((target, local));
            }
        }
        Image { root, stage, libraries }
    }

    /// A path of the image, in the root.
    fn path(&self, image_path: &str) -> PathBuf {
        rooted(self.root.path(), image_path)
    }

    /// `argv` (an image path first) with no environment but the image's and `extra`.
    fn command(&self, argv: &[String], extra: &[(&str, String)]) -> Command {
        let mut command = Command::new(self.path(&argv[0]));
        command.args(&argv[1..]).env_clear().envs(self.stage.env.iter().cloned());
        command.envs(extra.iter().map(|(k, v)| (k.to_string(), v.clone())));
        command
    }

    fn binary(&self) -> Vec<String> {
        vec![self.stage.entrypoint[0].clone()]
    }
}

fn assert_ran(what: &str, out: &Output) {
    assert!(
        out.status.success(),
        "{what}: {:?}\nstdout: {}\nstderr: {}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Every library `ldd` resolves for the binary, as (name, canonical path); panics on any
/// it cannot find.
fn libraries(binary: &Path) -> Vec<(String, PathBuf)> {
    let out = Command::new("ldd").arg(binary).env_clear().output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(!text.contains("not found"), "libraries missing from the image:\n{text}");
    assert_ran("ldd", &out);
    text.lines()
        .filter_map(|line| {
            let line = line.trim();
            let (name, path) = match line.split_once(" => ") {
                Some((name, rest)) => (name, rest.split(" (").next()?),
                None if line.starts_with('/') => (line, line.split(" (").next()?),
                None => return None, // the vDSO
            };
            let path = std::fs::canonicalize(path).unwrap_or_else(|e| panic!("{line}: {e}"));
            Some((name.to_string(), path))
        })
        .collect()
}

/// The shared objects a run loaded (its dependencies and any `dlopen`), from the dynamic
/// loader's `LD_DEBUG=files` trace on stderr: one `calling init: PATH` line per object. Only
/// objects with initializers print one; every C++ library does (libstdc++'s static init),
/// and one without would fail the "copied but never loaded" check loudly, not pass it.
fn loaded_objects(ld_debug: &str) -> Vec<PathBuf> {
    let mut objects: Vec<PathBuf> = ld_debug
        .lines()
        .filter_map(|line| line.split_once("calling init: ").map(|(_, path)| path.trim()))
        .map(|path| std::fs::canonicalize(path).unwrap_or_else(|e| panic!("{path}: {e}")))
        .collect();
    objects.sort();
    objects.dedup();
    objects
}

/// The total size of the files directly in `dir`.
fn directory_bytes(dir: &Path) -> u64 {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|entry| entry.unwrap().metadata().unwrap())
        .filter(|meta| meta.is_file())
        .map(|meta| meta.len())
        .sum()
}

/// The shared objects `debian:bookworm-slim` (the runtime stage's base) has: those of its
/// `libc6`, `libstdc++6` and `libgcc-s1` packages that the binary links. This machine's own
/// directories hold more (`libgomp.so.1` comes with gcc), so a library found there is the
/// base image's only when its name is one of these.
const BASE_IMAGE_LIBRARIES: &[&str] = &[
    "ld-linux-x86-64.so.2",
    "libc.so.6",
    "libm.so.6",
    "libdl.so.2",
    "libpthread.so.0",
    "librt.so.1",
    "libutil.so.1",
    "libstdc++.so.6",
    "libgcc_s.so.1",
];

/// A library the base image provides: in the system's own directories, and one it has.
fn is_system_library(path: &Path) -> bool {
    let dir = path.parent().unwrap();
    let standard = ["/lib", "/lib64", "/usr/lib", "/usr/lib64"].map(Path::new);
    let in_system_directory = standard.contains(&dir)
        || dir.parent().is_some_and(|up| standard.contains(&up))
            && dir.file_name().is_some_and(|n| n.to_string_lossy().contains("-linux-gnu"));
    // Canonical paths name the file itself (`libstdc++.so.6.0.30` for `libstdc++.so.6`).
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    in_system_directory && BASE_IMAGE_LIBRARIES.iter().any(|soname| name.starts_with(soname))
}

/// Kills the server when the test ends, passing or not.
struct Running(Child);

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn the_runtime_stage_runs_the_binary() {
    let image = Image::build();
    let binary = image.binary();
    let root = std::fs::canonicalize(image.root.path()).unwrap();

    // Every library from the image's files or the system's; libtorch's from the image.
    let libraries = libraries(&image.path(&binary[0]));
    for (name, path) in &libraries {
        assert!(
            path.starts_with(&root) || is_system_library(path),
            "{name} resolves to {path:?}, neither in the image nor one of the base image's libraries"
        );
    }
    for name in ["libtorch_cpu.so", "libc10.so", "libcudart.so.13"] {
        let (_, path) = libraries.iter().find(|(n, _)| n == name).unwrap_or_else(|| {
            panic!("the binary loads {name}: {libraries:?}");
        });
        assert!(path.starts_with(&root), "{name} comes from the image: {path:?}");
    }

    let mut version = binary.clone();
    version.push("--version".into());
    let out = image.command(&version, &[]).output().unwrap();
    assert_ran("--version", &out);
    let expected = format!("human-perspective {}\n", env!("CARGO_PKG_VERSION"));
    assert_eq!(String::from_utf8_lossy(&out.stdout), expected);

    // A render: the same drawing as the build tree's binary makes.
    let out_dir = image.path("/tmp/out");
    std::fs::create_dir_all(&out_dir).unwrap();
    let render = |program: &Path, svg: &Path, clear_env: bool| {
        let mut command = Command::new(program);
        command.args(["contours", "--quiet", "--mesh"]).arg(format!("{REPO}/examples/scene.obj"));
        command.arg("--camera").arg(format!("{REPO}/examples/camera.json")).arg("--out").arg(svg);
        if clear_env {
            command.env_clear().envs(image.stage.env.iter().cloned());
        }
        let out = command.output().unwrap();
        assert_ran(&format!("contours with {}", program.display()), &out);
        std::fs::read(svg).unwrap()
    };
    let in_image = render(&image.path(&binary[0]), &out_dir.join("scene.svg"), true);
    let in_tree = render(Path::new(BINARY), &out_dir.join("scene-tree.svg"), false);
    assert!(String::from_utf8_lossy(&in_image).contains("<svg"), "an SVG drawing");
    assert!(in_image == in_tree, "the image's binary draws what the build's draws");

    // A short training (libtorch's CPU kernels, OpenMP threads), traced by the loader: every
    // object it loads is the image's or the system's, and every library the stage copies is
    // loaded — the file set is exactly what the binary needs.
    let in_root = |program: &[&str]| {
        let mut argv = binary.clone();
        argv.extend(program.iter().map(|s| s.to_string()));
        image.command(&argv, &[("LD_DEBUG", "files".to_string())]).output().unwrap()
    };
    let (scene, camera) =
        (format!("{REPO}/examples/scene.obj"), format!("{REPO}/examples/camera.json"));
    let sketch = out_dir.join("sketch.svg").display().to_string();
    let config = out_dir.join("quick.json");
    std::fs::write(&config, r#"{"initial":{"iterations":60},"augmentation":{"enabled":false}}"#)
        .unwrap();
    let out =
        in_root(&["synth", "--quiet", "--mesh", &scene, "--camera", &camera, "--out", &sketch]);
    assert_ran("synth in the image", &out);
    let model = out_dir.join("model.hpm").display().to_string();
    let config = config.display().to_string();
    let out = in_root(&[
        "train", "--quiet", "--mesh", &scene, "--sketch", &sketch, "--camera", &camera, "--config",
        &config, "--out", &model,
    ]);
    assert_ran("train in the image", &out);
    let loaded = loaded_objects(&String::from_utf8_lossy(&out.stderr));
    assert!(loaded.len() >= 5, "the loader's trace lists the objects: {loaded:?}");
    for object in &loaded {
        assert!(
            object.starts_with(&root) || is_system_library(object),
            "training loaded {object:?}, neither from the image nor one of the base image's libraries"
        );
    }
    let (mut image_bytes, mut directories) = (0, Vec::new());
    for (library, local) in &image.libraries {
        let library = std::fs::canonicalize(library).unwrap();
        assert!(
            loaded.contains(&library),
            "the stage copies {library:?}, which nothing loads: {loaded:?}"
        );
        image_bytes += std::fs::metadata(local).unwrap().len();
        directories.push(local.parent().unwrap().to_path_buf());
    }
    directories.sort();
    directories.dedup();
    // What the stage copied before issue 30: the whole directories these libraries live in.
    let directory_total: u64 = directories.iter().map(|d| directory_bytes(d)).sum();
    eprintln!(
        "runtime libraries: {} files, {:.2} GB (their directories: {:.2} GB)",
        image.libraries.len(),
        image_bytes as f64 / 1e9,
        directory_total as f64 / 1e9
    );
    assert!(image_bytes * 4 < directory_total, "the file set is a fraction of the directories'");

    // The entrypoint (serve) and the health check, with the image's environment; only the
    // port (a free one) and the data directory (in the root) differ.
    let listen_env = image.stage.env.iter().find(|(k, _)| k == "HP_LISTEN").expect("ENV HP_LISTEN");
    let host = listen_env.1.rsplit_once(':').expect("HP_LISTEN is host:port").0.to_string();
    let port = TcpListener::bind(format!("{host}:0")).unwrap().local_addr().unwrap().port();
    let data_env =
        image.stage.env.iter().find(|(k, _)| k == "HP_DATA_DIR").expect("ENV HP_DATA_DIR");
    let overrides = [
        ("HP_LISTEN", format!("{host}:{port}")),
        ("HP_DATA_DIR", image.path(&data_env.1).display().to_string()),
    ];
    let mut serve = image.command(&image.stage.entrypoint, &overrides);
    let mut server = Running(serve.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap());
    let stdout = server.0.stdout.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let line = rx.recv_timeout(Duration::from_secs(60)).unwrap_or_else(|_| {
        let _ = server.0.kill();
        let err = std::io::read_to_string(server.0.stderr.take().unwrap()).unwrap_or_default();
        panic!("the entrypoint printed no address: {:?}\n{err}", server.0.wait())
    });
    assert!(line.contains(&format!(":{port}")), "{line}");

    let health = image.command(&image.stage.healthcheck, &overrides).output().unwrap();
    assert_ran("HEALTHCHECK against the running entrypoint", &health);
    drop(server);
    let health = image.command(&image.stage.healthcheck, &overrides).output().unwrap();
    assert_eq!(health.status.code(), Some(1), "HEALTHCHECK once it stopped: {health:?}");
}

/// The build stage copies the bootstrap scripts alone before the sources (so a source edit
/// keeps the torch layer): those files must exist, under the names the Dockerfile uses.
#[test]
fn the_build_stages_early_copies_exist() {
    let stages = dockerfile_stages();
    let build = build_stage(&stages);
    let copies: Vec<&str> =
        build.iter().filter(|i| i.keyword == "COPY").map(|i| i.args.as_str()).collect();
    let sources = copies.first().expect("a COPY before the sources'").split_whitespace();
    let sources: Vec<&str> = sources.filter(|w| !w.starts_with("--")).collect();
    for source in &sources[..sources.len() - 1] {
        assert!(Path::new(REPO).join(source).is_file(), "the build stage copies {source}");
    }
    assert_eq!(copies.last(), Some(&". ."), "the sources come last: {copies:?}");
}
