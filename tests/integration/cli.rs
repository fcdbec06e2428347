//! The `human-perspective` binary as a user runs it (SPEC §10): exit 0 with a valid drawing
//! for good input, exit 2 with a message that says what is wrong for bad input, and
//! `--quiet` keeps stderr empty on success.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use glam::DVec3;
use human_perspective::geometry::procedural::icosphere;
use human_perspective::io::mesh::write_obj;
use serde_json::{Value, json};

const BIN: &str = env!("CARGO_BIN_EXE_human-perspective");

/// A temporary directory holding a small sphere mesh and a camera that frames it.
struct Scene {
    dir: tempfile::TempDir,
}

impl Scene {
    fn new() -> Self {
        let dir = tempfile::tempdir().expect("tempdir");
        let sphere = icosphere(DVec3::new(0.5, -0.25, 0.0), 1.0, 2);
        let mut obj = Vec::new();
        write_obj(&sphere.positions, &sphere.triangles, &mut obj).unwrap();
        std::fs::write(dir.path().join("sphere.obj"), obj).unwrap();
        std::fs::write(dir.path().join("camera.json"), camera_json().to_string()).unwrap();
        Self { dir }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    fn write(&self, name: &str, contents: impl AsRef<[u8]>) -> PathBuf {
        let path = self.path(name);
        std::fs::write(&path, contents).unwrap();
        path
    }

    /// `contours` with the scene's mesh and camera unless `args` name others.
    fn contours(&self, args: &[&str]) -> Output {
        let mut full: Vec<String> = vec!["contours".into()];
        if !args.contains(&"--mesh") {
            full.extend(["--mesh".into(), self.path("sphere.obj").display().to_string()]);
        }
        if !args.contains(&"--camera") {
            full.extend(["--camera".into(), self.path("camera.json").display().to_string()]);
        }
        full.extend(args.iter().map(|s| s.to_string()));
        run(&full)
    }

    /// `contours` into `out.svg`, with `flag` (`--mesh`, `--camera`) naming a file `name`
    /// that holds `contents`.
    fn contours_with(&self, flag: &str, name: &str, contents: impl AsRef<[u8]>) -> Output {
        let input = self.write(name, contents);
        self.contours(&[flag, path_str(&input), "--out", path_str(&self.path("out.svg"))])
    }

    /// Any verb with the scene's mesh and camera.
    fn verb(&self, verb: &str, args: &[&str]) -> Output {
        let mut full: Vec<String> =
            vec![verb.into(), "--mesh".into(), self.path("sphere.obj").display().to_string()];
        full.extend(["--camera".into(), self.path("camera.json").display().to_string()]);
        full.extend(args.iter().map(|s| s.to_string()));
        run(&full)
    }
}

fn camera_json() -> Value {
    json!({
        "image": { "width": 320, "height": 240 },
        "view": { "eye": [2.0, 1.5, 5.0], "target": [0.5, -0.25, 0.0], "up": [0.0, 1.0, 0.0] },
        "projection": { "type": "perspective", "fov_y_deg": 40.0, "near": 0.1, "far": 100.0 }
    })
}

fn run<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Output {
    Command::new(BIN).args(args).output().expect("run the binary")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn assert_success(out: &Output) {
    assert_eq!(out.status.code(), Some(0), "stderr: {}", stderr(out));
}

/// Exit code 2 and a message on stderr mentioning every one of `mentions`.
fn assert_bad_input(out: &Output, mentions: &[&str]) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(2), "expected exit 2; stderr: {err}");
    for m in mentions {
        assert!(err.contains(m), "stderr does not mention {m:?}: {err}");
    }
    assert!(out.stdout.is_empty(), "nothing on stdout: {}", String::from_utf8_lossy(&out.stdout));
}

fn path_str(p: &Path) -> &str {
    p.to_str().unwrap()
}

// ---------------------------------------------------------------------------------------
// Success

#[test]
fn svg_output_is_a_drawing() {
    let scene = Scene::new();
    let out_path = scene.path("out.svg");
    let out = scene.contours(&["--out", path_str(&out_path)]);
    assert_success(&out);
    let svg = std::fs::read_to_string(&out_path).expect("the SVG is written");
    assert!(
        svg.trim_start().starts_with("<?xml") || svg.trim_start().starts_with("<svg"),
        "{svg:.200}"
    );
    assert!(svg.contains("<svg") && svg.trim_end().ends_with("</svg>"), "{svg:.200}");
    assert!(
        svg.contains(r#"width="320""#) && svg.contains(r#"height="240""#),
        "image size in the SVG: {svg:.300}"
    );
    assert!(
        svg.contains("<path") || svg.contains("<polyline"),
        "the sphere's silhouette is drawn: {svg:.400}"
    );
    // Progress goes to stderr, not stdout.
    assert!(stderr(&out).contains("contours"), "{}", stderr(&out));
    assert!(out.stdout.is_empty());
}

#[test]
fn json_output_has_curves_with_2d_and_3d_points() {
    let scene = Scene::new();
    let out_path = scene.path("out.json");
    assert_success(&scene.contours(&["--out", path_str(&out_path)]));
    let doc: Value =
        serde_json::from_str(&std::fs::read_to_string(&out_path).unwrap()).expect("valid JSON");
    assert_eq!(doc["image"], json!({ "width": 320, "height": 240 }), "{doc:.200}");
    let curves = doc["curves"].as_array().expect("curves array");
    assert!(!curves.is_empty(), "a sphere has a silhouette");
    let centre = DVec3::new(0.5, -0.25, 0.0);
    for curve in curves {
        assert!(curve["kind"].is_string(), "{curve:.200}");
        let points = curve["points"].as_array().expect("points");
        let points3d = curve["points3d"].as_array().expect("points3d");
        assert!(points.len() >= 2, "{curve:.200}");
        assert_eq!(points.len(), points3d.len());
        for p in points {
            let xy: Vec<f64> = p.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
            assert_eq!(xy.len(), 2);
            assert!(
                (0.0..=320.0).contains(&xy[0]) && (0.0..=240.0).contains(&xy[1]),
                "{xy:?} inside the image"
            );
        }
        for p in points3d {
            let v: Vec<f64> = p.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
            let r = (DVec3::new(v[0], v[1], v[2]) - centre).length();
            assert!(
                (r - 1.0).abs() < 0.05,
                "3D points lie on the unit sphere, in world units: r = {r}"
            );
        }
    }
    assert!(
        curves.iter().any(|c| c["kind"] == "silhouette"),
        "{:?}",
        curves.iter().map(|c| &c["kind"]).collect::<Vec<_>>()
    );
}

#[test]
fn quiet_prints_nothing_on_success() {
    let scene = Scene::new();
    let out_path = scene.path("out.svg");
    let out = scene.contours(&["--quiet", "--out", path_str(&out_path)]);
    assert_success(&out);
    assert!(out.stderr.is_empty(), "stderr: {}", stderr(&out));
    assert!(out.stdout.is_empty());
    assert!(out_path.exists());
    // `--quiet` is global: it may also come before the verb.
    let out_path = scene.path("out2.json");
    let out = run(&[
        "--quiet",
        "contours",
        "--mesh",
        path_str(&scene.path("sphere.obj")),
        "--camera",
        path_str(&scene.path("camera.json")),
        "--out",
        path_str(&out_path),
    ]);
    assert_success(&out);
    assert!(out.stderr.is_empty(), "stderr: {}", stderr(&out));
}

#[test]
fn quiet_still_reports_errors() {
    let scene = Scene::new();
    let out = scene.contours(&["--quiet", "--out", path_str(&scene.path("out.png"))]);
    assert_bad_input(&out, &[".svg or .json"]);
}

#[test]
fn view_offsets_are_accepted_and_change_the_drawing() {
    let scene = Scene::new();
    // A box, so that turning it changes what is drawn.
    let cube =
        human_perspective::geometry::procedural::cuboid(DVec3::ZERO, DVec3::new(1.0, 0.6, 0.8));
    let mut obj = Vec::new();
    write_obj(&cube.positions, &cube.triangles, &mut obj).unwrap();
    let mesh = scene.write("box.obj", obj);
    let mut outputs = Vec::new();
    for (i, (az, el)) in [("0", "0"), ("-35", "20"), ("35", "-20")].iter().enumerate() {
        let out_path = scene.path(&format!("box{i}.json"));
        let out = scene.contours(&[
            "--mesh",
            path_str(&mesh),
            "--azimuth",
            az,
            "--elevation",
            el,
            "--out",
            path_str(&out_path),
        ]);
        assert_success(&out);
        outputs.push(std::fs::read_to_string(&out_path).unwrap());
    }
    assert_ne!(outputs[0], outputs[1]);
    assert_ne!(outputs[1], outputs[2]);
}

/// The `--help` text of `verb`'s option `flag`: its line and the indented lines under it.
fn option_help(verb: &str, flag: &str) -> Option<String> {
    let out = run(&[verb, "--help"]);
    assert_success(&out);
    let help = String::from_utf8_lossy(&out.stdout).into_owned();
    let mut lines = help.lines().skip_while(|l| !l.trim_start().starts_with(&format!("{flag} ")));
    let first = lines.next()?;
    let rest = lines.take_while(|l| !l.trim_start().starts_with('-'));
    Some(std::iter::once(first).chain(rest).collect::<Vec<_>>().join("\n"))
}

/// The verbs `human-perspective --help` lists (but `help`).
fn verbs() -> Vec<String> {
    let out = run(&["--help"]);
    let help = String::from_utf8_lossy(&out.stdout).into_owned();
    let listed = help.lines().skip_while(|l| !l.starts_with("Commands:")).skip(1);
    let verbs: Vec<String> = listed
        .take_while(|l| l.starts_with("  "))
        // A verb's line; a wrapped description's go on further indented.
        .filter(|l| !l.starts_with("   "))
        .filter_map(|l| l.split_whitespace().next().map(String::from))
        .filter(|v| v != "help")
        .collect();
    assert!(verbs.len() >= 10, "{help}");
    verbs
}

/// Every verb that reads a sketch says which formats it takes (each is told by its content:
/// SVG, stroke JSON, DifferSketching JSON, PNG and JPEG, the last two vectorized), `render`
/// names PNG among its outputs, and `serve` says what its data directory holds.
#[test]
fn help_names_every_sketch_format_png_renders_and_what_the_data_dir_holds() {
    let mut readers = Vec::new();
    for verb in verbs() {
        let Some(help) = option_help(&verb, "--sketch") else { continue };
        let formats: &[&str] =
            if verb == "vectorize" { &["PNG", "JPEG"] } else { &["SVG", "JSON", "PNG", "JPEG"] };
        for format in formats {
            assert!(help.contains(format), "{verb} --sketch does not name {format}: {help}");
        }
        readers.push(verb);
    }
    assert_eq!(readers, ["match", "fit-camera", "train", "render", "vectorize"]);
    let format = option_help("render", "--format").unwrap();
    assert!(["svg", "json", "png"].iter().all(|f| format.contains(f)), "{format}");
    assert!(option_help("render", "--scale").unwrap().contains("0.25–4"));
    let data_dir = option_help("serve", "--data-dir").unwrap();
    for holds in ["hp.db", "meshes", "training jobs", "models", "work/"] {
        assert!(data_dir.contains(holds), "--data-dir does not say it holds {holds}: {data_dir}");
    }
}

/// `render` writes a PNG picture of its SVG (chosen by `--format png` or by `--out x.png`,
/// `--scale` times the camera's image), the very pixels the library's rasterizer makes of
/// that SVG; contradicting flags are refused; `--layers sketch` draws the training sketch
/// the model file carries, stroke for stroke, or says why it cannot.
#[test]
fn render_draws_pngs_and_the_sketch_its_model_carries() {
    use human_perspective::io::picture::rasterize_svg;
    use human_perspective::learning::model::DeviationModel;
    use human_perspective::learning::model_file::{read_model, write_model};
    let scene = Scene::new();
    let sketch = scene.path("sketch.json");
    assert_success(&scene.verb("synth", &["--field", "twist", "--out", path_str(&sketch)]));
    let config = scene.write(
        "config.json",
        r#"{"initial": {"iterations": 30}, "threads": 1, "augmentation": {"enabled": false}}"#,
    );
    let model = scene.path("model.hpm");
    let args =
        ["--sketch", path_str(&sketch), "--config", path_str(&config), "--out", path_str(&model)];
    assert_success(&scene.verb("train", &args));
    let render = |extra: &[&str]| {
        run(&[&["render", "--model", path_str(&model), "--azimuth", "10"][..], extra].concat())
    };

    // PNG: by the extension, at the camera's size; by --format, at --scale.
    let svg_path = scene.path("view.svg");
    assert_success(&render(&["--out", path_str(&svg_path)]));
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    for (args, scale, name) in
        [(&[][..], 1.0, "view.png"), (&["--format", "png", "--scale", "0.5"][..], 0.5, "picture")]
    {
        let out = scene.path(name);
        assert_success(&render(&[args, &["--out", path_str(&out)]].concat()));
        let png = std::fs::read(&out).unwrap();
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "{name} is a PNG");
        let picture = image::load_from_memory(&png).unwrap().to_rgb8();
        let expected = rasterize_svg(&svg, scale, 1 << 24).unwrap();
        assert_eq!(picture.dimensions(), ((320.0 * scale) as u32, (240.0 * scale) as u32));
        assert!(picture == expected, "{name}: the library's picture of the same SVG");
        let inked = picture.pixels().filter(|p| p.0 != [255; 3]).count();
        assert!(inked > 100, "{name} shows the drawing: {inked} pixels not white");
    }
    let out = |name: &str| scene.path(name).display().to_string();
    assert_bad_input(
        &render(&["--format", "png", "--out", &out("x.svg")]),
        &["--format png", ".svg"],
    );
    assert_bad_input(
        &render(&["--format", "svg", "--out", &out("x.png")]),
        &["--format svg", ".png"],
    );
    assert_bad_input(&render(&["--scale", "2", "--out", &out("x.svg")]), &["--scale", "svg"]);
    assert_bad_input(&render(&["--scale", "2", "--out", &out("x.json")]), &["--scale", "json"]);
    assert_bad_input(&render(&["--scale", "9", "--out", &out("x.png")]), &["--scale 9", "0.25"]);
    assert_bad_input(&render(&["--out", &out("x.txt")]), &["x.txt", ".png", "--format"]);
    assert!(!scene.path("x.svg").exists() && !scene.path("x.png").exists());

    // The sketch layer without --sketch: the training sketch, each stroke one path, its
    // points as the sketch file has them.
    let layered = scene.path("layered.svg");
    assert_success(&render(&["--layers", "sketch,deviated", "--out", path_str(&layered)]));
    let drawn = std::fs::read_to_string(&layered).unwrap();
    let group = drawn.split(r#"<g id="sketch""#).nth(1).expect("a sketch layer");
    let group = &group[..group.find("</g>").unwrap()];
    let paths: Vec<&str> =
        group.split(r#"<path d=""#).skip(1).map(|p| &p[..p.find('"').unwrap()]).collect();
    let sketch_doc: Value = serde_json::from_slice(&std::fs::read(&sketch).unwrap()).unwrap();
    let strokes: Vec<String> = sketch_doc["strokes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["points"].as_array().unwrap().clone())
        .filter(|points| points.len() >= 2)
        .map(|points| {
            let at =
                |p: &Value| format!("{:.2} {:.2}", p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
            let tail: Vec<String> = points[1..].iter().map(|p| format!(" L{}", at(p))).collect();
            format!("M{}{}", at(&points[0]), tail.concat())
        })
        .collect();
    assert!(strokes.len() > 5, "{strokes:?}");
    assert_eq!(paths, strokes, "the sketch layer is the training sketch");
    assert!(drawn.contains(r#"id="deviated""#) && !drawn.contains(r#"id="analytic""#));

    // A camera of another image size cannot show it; a model file from before the sketch was
    // kept (format version 2) has none; --sketch draws either.
    let mut wide = camera_json();
    wide["image"] = json!({"width": 640, "height": 240});
    let wide = scene.write("wide.json", wide.to_string());
    let other_camera = ["--camera", path_str(&wide), "--layers", "sketch"];
    assert_bad_input(
        &render(&[&other_camera[..], &["--out", &out("x.svg")]].concat()),
        &["--layers sketch", "320×240", "640×240", "--sketch"],
    );
    let file = read_model(&std::fs::read(&model).unwrap()).unwrap();
    let mut v2 = file.metadata.clone();
    v2.format_version = 2;
    // A version 2 file's architecture has no residual fade: its weights without the support.
    v2.mlp = v2.mlp.without_extrapolation();
    let old_model = DeviationModel::new(v2.mlp, 0);
    let trained: std::collections::HashMap<String, tch::Tensor> =
        file.model.vs.variables().into_iter().collect();
    for (name, mut var) in old_model.vs.variables() {
        tch::no_grad(|| var.copy_(&trained[&name]));
    }
    let bytes = write_model(&old_model, &v2, file.mesh_obj.as_deref(), None).unwrap();
    let old = scene.write("old.hpm", &bytes[..bytes.len() - 8]);
    let old_render = |extra: &[&str]| {
        run(&[&["render", "--model", path_str(&old), "--layers", "sketch"][..], extra].concat())
    };
    assert_bad_input(
        &old_render(&["--out", &out("x.svg")]),
        &["old.hpm", "no training sketch", "--sketch"],
    );
    assert_success(&old_render(&["--sketch", path_str(&sketch), "--out", &out("old.svg")]));
    assert!(std::fs::read_to_string(scene.path("old.svg")).unwrap().contains(r#"id="sketch""#));
}

#[test]
fn help_and_version_exit_zero() {
    let out = run(&["--help"]);
    assert_success(&out);
    assert!(String::from_utf8_lossy(&out.stdout).contains("contours"));
    let out = run(&["contours", "--help"]);
    assert_success(&out);
    assert!(String::from_utf8_lossy(&out.stdout).contains("--azimuth"));
    assert_success(&run(&["--version"]));
}

// ---------------------------------------------------------------------------------------
// Bad input: exit 2, and the message says what and where

#[test]
fn missing_mesh_file() {
    let scene = Scene::new();
    let missing = scene.path("nope.obj");
    let out_path = scene.path("out.svg");
    let out = scene.contours(&["--mesh", path_str(&missing), "--out", path_str(&out_path)]);
    assert_bad_input(&out, &["nope.obj", "cannot read"]);
    assert!(!out_path.exists(), "no output on failure");
}

#[test]
fn malformed_obj() {
    let scene = Scene::new();
    let out = scene.contours_with("--mesh", "bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n");
    assert_bad_input(&out, &["bad.obj", "line 4", "`x`"]);
}

#[test]
fn obj_with_out_of_range_index() {
    let scene = Scene::new();
    let out =
        scene.contours_with("--mesh", "bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\n");
    assert_bad_input(&out, &["bad.obj", "line 5", "4"]);
}

#[test]
fn obj_without_faces() {
    let scene = Scene::new();
    let out = scene.contours_with("--mesh", "empty.obj", "# nothing here\nv 0 0 0\n");
    assert_bad_input(&out, &["empty.obj", "no faces"]);
}

#[test]
fn binary_mesh_file() {
    let scene = Scene::new();
    let out =
        scene.contours_with("--mesh", "mesh.obj", [0x7fu8, b'E', b'L', b'F', 0xff, 0x00, 0x13]);
    assert_bad_input(&out, &["mesh.obj", "not OBJ text"]);
}

#[test]
fn malformed_camera_json() {
    let scene = Scene::new();
    let out = scene.contours_with(
        "--camera",
        "cam.json",
        "{ \"image\": { \"width\": 320, \"height\": 240 }, ",
    );
    assert_bad_input(&out, &["cam.json", "not valid JSON", "line 1"]);
}

#[test]
fn camera_field_error() {
    let scene = Scene::new();
    let mut value = camera_json();
    value["projection"]["fov_y_deg"] = json!(180);
    let out = scene.contours_with("--camera", "cam.json", value.to_string());
    assert_bad_input(&out, &["cam.json", "projection.fov_y_deg"]);
}

#[test]
fn camera_number_out_of_range() {
    let scene = Scene::new();
    let text = camera_json().to_string().replace("\"fov_y_deg\":40.0", "\"fov_y_deg\":1e999");
    assert!(text.contains("1e999"));
    let out = scene.contours_with("--camera", "cam.json", text);
    assert_bad_input(&out, &["cam.json", "projection.fov_y_deg", "finite"]);
}

#[test]
fn missing_camera_file() {
    let scene = Scene::new();
    let out = scene.contours(&[
        "--camera",
        path_str(&scene.path("nocam.json")),
        "--out",
        path_str(&scene.path("out.svg")),
    ]);
    assert_bad_input(&out, &["nocam.json", "cannot read"]);
}

#[test]
fn unsupported_output_extension() {
    let scene = Scene::new();
    for name in ["x.png", "x", "x.svg.bak"] {
        let out_path = scene.path(name);
        let out = scene.contours(&["--out", path_str(&out_path)]);
        assert_bad_input(&out, &[name, ".svg or .json"]);
        assert!(!out_path.exists());
    }
    // The extension is case-insensitive.
    assert_success(&scene.contours(&["--quiet", "--out", path_str(&scene.path("X.SVG"))]));
}

#[test]
fn non_finite_or_absurd_angles() {
    let scene = Scene::new();
    let out_path = scene.path("out.svg");
    for (flag, value) in [
        ("--azimuth", "nan"),
        ("--azimuth", "inf"),
        ("--elevation", "1000"),
        ("--azimuth", "-360.5"),
    ] {
        let out = scene.contours(&[flag, value, "--out", path_str(&out_path)]);
        assert_bad_input(&out, &[flag, "finite angle"]);
    }
    // A value that does not look like a number must be attached to be read as one.
    let out = scene.contours(&["--elevation=-inf", "--out", path_str(&out_path)]);
    assert_bad_input(&out, &["--elevation", "finite angle"]);
    let out = scene.contours(&["--azimuth", "ten", "--out", path_str(&out_path)]);
    assert_bad_input(&out, &["--azimuth", "ten"]);
    let out = scene.contours(&["--sharp-angle-deg", "0", "--out", path_str(&out_path)]);
    assert_bad_input(&out, &["--sharp-angle-deg"]);
    assert!(!out_path.exists());
}

#[test]
fn unwritable_output_path() {
    let scene = Scene::new();
    let file = scene.write("a-file", "not a folder");
    assert_bad_input(
        &scene.contours(&["--out", path_str(&file.join("out.svg"))]),
        &["--out", "a-file", "cannot write"],
    );
    assert_bad_input(
        &scene.verb(
            "synth",
            &["--truth", path_str(&file.join("t.json")), "--out", path_str(&scene.path("s.json"))],
        ),
        &["--truth", "a-file", "cannot write"],
    );
    let dir = scene.path("dir.svg");
    std::fs::create_dir(&dir).unwrap();
    assert_bad_input(
        &scene.contours(&["--out", path_str(&dir)]),
        &["--out", "dir.svg", "cannot write"],
    );
}

/// Every output path creates the folders it names: the README's quick start writes
/// `out/sketch.svg` in a fresh checkout. (`train` and `render`: `train_then_render`.)
#[test]
fn outputs_create_missing_parent_folders() {
    let scene = Scene::new();
    let (mesh, camera) = (scene.path("sphere.obj"), scene.path("camera.json"));
    let view = ["--mesh", path_str(&mesh), "--camera", path_str(&camera)];
    // Relative paths, from the scene's folder, as the README runs them.
    let in_scene = |args: &[&str]| {
        let out = Command::new(BIN).args(args).current_dir(scene.dir.path()).output();
        out.expect("run the binary")
    };
    let synth =
        [&["synth"][..], &view, &["--truth", "out/truth/t.json", "--out", "out/sketch.svg"]];
    assert_success(&in_scene(&synth.concat()));
    assert!(scene.path("out/sketch.svg").is_file() && scene.path("out/truth/t.json").is_file());
    // A bare file name has no folder to create.
    assert_success(&in_scene(&[&["contours"][..], &view, &["--out", "c.json"]].concat()));
    assert!(scene.path("c.json").is_file());
    let matched = scene.path("match/deeper/m.svg");
    let sketch = scene.path("out/sketch.svg");
    assert_success(
        &scene.verb("match", &["--sketch", path_str(&sketch), "--out", path_str(&matched)]),
    );
    assert!(matched.is_file());
}

#[test]
fn unknown_flag() {
    let scene = Scene::new();
    let out = scene.contours(&["--bogus", "--out", path_str(&scene.path("out.svg"))]);
    assert_bad_input(&out, &["--bogus"]);
}

#[test]
fn missing_required_arguments_and_verbs() {
    let scene = Scene::new();
    assert_bad_input(&scene.contours(&[]), &["--out"]);
    assert_bad_input(&run(&["contours", "--out", "x.svg"]), &["--mesh"]);
    assert_bad_input(&run::<&str>(&[]), &["Usage"]);
    assert_bad_input(&run(&["frobnicate"]), &["frobnicate"]);
}

/// `synth` writes a sketch and its ground truth; the same seed gives the same bytes.
#[test]
fn synth_writes_a_seeded_sketch_and_its_truth() {
    let scene = Scene::new();
    let (a, b, truth) = (scene.path("a.json"), scene.path("b.json"), scene.path("truth.json"));
    for out in [&a, &b] {
        let o = scene.verb(
            "synth",
            &[
                "--field",
                "twist",
                "--seed",
                "5",
                "--truth",
                truth.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
        );
        assert_success(&o);
    }
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap(), "same seed, same sketch");
    let sketch: Value = serde_json::from_slice(&std::fs::read(&a).unwrap()).unwrap();
    assert!(sketch["strokes"].as_array().is_some_and(|s| !s.is_empty()));
    assert_eq!(sketch["image"]["width"], 320);
    let truth: Value = serde_json::from_slice(&std::fs::read(&truth).unwrap()).unwrap();
    assert_eq!(truth["field"]["twist_deg"], 4.0);
    assert_eq!(
        truth["strokes"].as_array().unwrap().len(),
        sketch["strokes"].as_array().unwrap().len()
    );
    let svg = scene.path("s.svg");
    assert_success(&scene.verb("synth", &["--seed", "6", "--out", svg.to_str().unwrap()]));
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<path"));
}

#[test]
fn synth_rejects_an_unknown_field() {
    let scene = Scene::new();
    let out = scene.path("s.json");
    assert_bad_input(
        &scene.verb("synth", &["--field", "wobbly", "--out", out.to_str().unwrap()]),
        &["--field wobbly", "not a preset"],
    );
    let bad = scene.write("field.json", r#"{"twist_degrees": 3}"#);
    assert_bad_input(
        &scene.verb("synth", &["--field", bad.to_str().unwrap(), "--out", out.to_str().unwrap()]),
        &["twist_degrees"],
    );
}

/// `match` on a synthetic sketch of the same view: a picture with the three layers, and
/// JSON with a match for most contour samples.
#[test]
fn match_draws_and_lists_the_matches() {
    let scene = Scene::new();
    let sketch = scene.path("sketch.svg");
    assert_success(&scene.verb("synth", &["--out", sketch.to_str().unwrap()]));
    let (svg, json) = (scene.path("m.svg"), scene.path("m.json"));
    assert_success(
        &scene
            .verb("match", &["--sketch", sketch.to_str().unwrap(), "--out", svg.to_str().unwrap()]),
    );
    let text = std::fs::read_to_string(&svg).unwrap();
    for layer in [r#"id="strokes""#, r#"id="contours""#, r#"id="matches""#, "<line "] {
        assert!(text.contains(layer), "matching SVG lacks {layer}");
    }
    assert_success(
        &scene.verb(
            "match",
            &["--sketch", sketch.to_str().unwrap(), "--out", json.to_str().unwrap()],
        ),
    );
    let doc: Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let (matched, total) =
        (doc["matched_samples"].as_u64().unwrap(), doc["contour_samples"].as_u64().unwrap());
    assert!(matched * 10 >= total * 8, "{matched} of {total} matched");
    let first =
        doc["curves"][0]["matches"].as_array().unwrap().iter().find(|m| !m.is_null()).unwrap();
    for key in ["stroke", "sample", "point_px", "confidence"] {
        assert!(!first[key].is_null(), "match lacks {key}");
    }
}

/// A real 512² sketch against a 320×240 camera: refused unless rescaling is asked for, and
/// then refused for its different aspect ratio; a malformed sketch names the problem.
#[test]
fn match_rejects_bad_sketches() {
    let scene = Scene::new();
    let out = scene.path("m.json");
    let real = format!(
        "{}/../shared/data/sketches/opensketch-designer2-trash-bin.svg",
        env!("CARGO_MANIFEST_DIR")
    );
    assert_bad_input(
        &scene.verb("match", &["--sketch", &real, "--out", out.to_str().unwrap()]),
        &["512", "320"],
    );
    assert_bad_input(
        &scene.verb(
            "match",
            &["--sketch", &real, "--rescale-sketch", "--out", out.to_str().unwrap()],
        ),
        &["aspect"],
    );
    let broken =
        scene.write("broken.svg", "<svg xmlns=\"http://www.w3.org/2000/svg\"><path d=\"M 0 0 L");
    assert_bad_input(
        &scene
            .verb("match", &["--sketch", broken.to_str().unwrap(), "--out", out.to_str().unwrap()]),
        &["broken.svg"],
    );
    assert_bad_input(
        &scene.verb(
            "match",
            &[
                "--sketch",
                scene.path("missing.svg").to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
        ),
        &["missing.svg"],
    );
}

/// `train` on a synthetic sketch writes a model that `render` draws from other views and
/// as JSON; a corrupt model or an unknown layer is bad input.
#[test]
fn train_then_render() {
    let scene = Scene::new();
    let sketch = scene.path("sketch.json");
    assert_success(
        &scene.verb("synth", &["--field", "height-scale", "--out", sketch.to_str().unwrap()]),
    );
    let config = scene.write(
        "config.json",
        r#"{"initial": {"iterations": 40}, "threads": 1, "augmentation": {"enabled": false}}"#,
    );
    let model = scene.path("models/model.hpm");
    let out = run(&[
        "train",
        "--mesh",
        scene.path("sphere.obj").to_str().unwrap(),
        "--camera",
        scene.path("camera.json").to_str().unwrap(),
        "--sketch",
        sketch.to_str().unwrap(),
        "--config",
        config.to_str().unwrap(),
        "--out",
        model.to_str().unwrap(),
    ]);
    assert_success(&out);
    assert!(
        stderr(&out).contains("alignment ratio"),
        "train reports its metrics: {}",
        stderr(&out)
    );
    let svg = scene.path("renders/r.svg");
    assert_success(&run(&[
        "render",
        "--model",
        model.to_str().unwrap(),
        "--azimuth",
        "20",
        "--layers",
        "analytic,deviated",
        "--out",
        svg.to_str().unwrap(),
    ]));
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains(r#"id="deviated""#) && text.contains(r#"id="analytic""#));
    assert_success(&run(&[
        "render",
        "--model",
        model.to_str().unwrap(),
        "--sketch",
        sketch.to_str().unwrap(),
        "--layers",
        "sketch,analytic,deviated",
        "--out",
        svg.to_str().unwrap(),
    ]));
    assert!(std::fs::read_to_string(&svg).unwrap().contains(r#"id="sketch""#));
    let json = scene.path("r.json");
    assert_success(&run(&[
        "render",
        "--model",
        model.to_str().unwrap(),
        "--mesh",
        scene.path("sphere.obj").to_str().unwrap(),
        "--out",
        json.to_str().unwrap(),
    ]));
    let doc: Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let curve = &doc["curves"][0];
    assert_eq!(
        curve["points"].as_array().unwrap().len(),
        curve["analytic_points"].as_array().unwrap().len()
    );

    let eval = run(&["eval", "--model", model.to_str().unwrap(), "--consistency-deg", "10"]);
    assert_success(&eval);
    let report: Value = serde_json::from_slice(&eval.stdout).unwrap();
    assert!(report["metrics"]["training_view"]["alignment_ratio"].as_f64().is_some());
    assert!(
        report["cross_view_consistency"]["chamfer"]
            .as_f64()
            .is_some_and(|c| c.is_finite() && c >= 0.0)
    );

    let broken = scene.write("broken.hpm", &std::fs::read(&model).unwrap()[..100]);
    assert_bad_input(
        &run(&["render", "--model", broken.to_str().unwrap(), "--out", svg.to_str().unwrap()]),
        &["broken.hpm", "truncated"],
    );
    assert_bad_input(
        &run(&[
            "render",
            "--model",
            model.to_str().unwrap(),
            "--layers",
            "shadows",
            "--out",
            svg.to_str().unwrap(),
        ]),
        &["shadows"],
    );
    let bad_config = scene.write("bad.json", r#"{"iterations": 5}"#);
    assert_bad_input(
        &run(&[
            "train",
            "--mesh",
            scene.path("sphere.obj").to_str().unwrap(),
            "--camera",
            scene.path("camera.json").to_str().unwrap(),
            "--sketch",
            sketch.to_str().unwrap(),
            "--config",
            bad_config.to_str().unwrap(),
            "--out",
            model.to_str().unwrap(),
        ]),
        &["iterations"],
    );
}

/// `train` with stderr not a terminal (a pipe here) prints plain lines: each stage's first and
/// last, at most one per tenth of the stage in between, then the metrics; `--quiet`, nothing.
#[test]
fn train_reports_each_stage_in_a_few_plain_lines() {
    let scene = Scene::new();
    let sketch = scene.path("sketch.json");
    assert_success(&scene.verb("synth", &["--out", path_str(&sketch)]));
    let config = scene.write(
        "config.json",
        r#"{"initial": {"iterations": 60}, "threads": 1, "augmentation": {"rounds": [
            {"range_deg": 1, "step_deg": 1, "optim": {"iterations": 30}}],
            "skip_below_norm": 0}}"#,
    );
    let model = scene.path("model.hpm");
    let args =
        ["--sketch", path_str(&sketch), "--config", path_str(&config), "--out", path_str(&model)];
    let out = scene.verb("train", &args);
    assert_success(&out);
    let err = stderr(&out);
    let mut lines = err.lines().peekable();
    let estimate = lines.next().unwrap_or_default();
    assert!(
        estimate.starts_with("train: estimated ") && estimate.contains("90 iterations"),
        "{err}"
    );
    for (stage, n) in [("initial", 60), ("augmentation.rounds[0]", 30)] {
        assert_eq!(lines.next(), Some(format!("train: {stage}: {n} iterations").as_str()), "{err}");
        let (end, mut between, mut last) = (format!("train: {stage} {n}/{n} loss "), 0, 0);
        while let Some(line) = lines.next_if(|l| !l.starts_with(&end)) {
            let progress = line.strip_prefix(&format!("train: {stage} ")).unwrap_or_default();
            let done: usize = progress.split('/').next().and_then(|k| k.parse().ok()).unwrap_or(0);
            assert!(done > last && done < n && progress.contains(" loss "), "{line}\n{err}");
            (between, last) = (between + 1, done);
        }
        assert!(between <= 9, "at most one line per tenth of {stage}: {err}");
        let line = lines.next().unwrap_or_default();
        assert!(line.starts_with(&end) && line.contains("(data "), "{stage} ends: {err}");
    }
    assert!(lines.next().is_some_and(|l| l.starts_with("train: alignment ratio ")), "{err}");
    assert_eq!(lines.next(), None, "{err}");

    std::fs::remove_file(&model).unwrap();
    let quiet = scene.verb("train", &[&["--quiet"][..], &args].concat());
    assert_success(&quiet);
    assert!(quiet.stderr.is_empty(), "--quiet: {}", stderr(&quiet));
    assert!(model.is_file());
}
