//! Issue 11 through the CLI and the library: a training configuration's estimated cost is
//! printed by `train` and refused over `--max-training-seconds` / `--max-training-memory-mib`
//! (exit 2, naming the fields that drive it) without training; the server's default budget
//! admits the default and the README's configurations and refuses the issue's; model files
//! that claim a huge architecture, carry a mesh that is not OBJ or a camera of width 0 are
//! refused (exit 2) before anything large is allocated.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use crate::hostile::model_file_bytes;
use human_perspective::api;
use human_perspective::geometry::contours::extract_default_contours;
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::{Camera, ImageSize};
use human_perspective::io::mesh::{MeshLimits, parse_obj};
use human_perspective::learning::cost::estimate_training_cost;
use human_perspective::learning::model_file::{ModelMetadata, sha256_hex};
use human_perspective::learning::pipeline::TrainConfig;
use human_perspective::service::ServiceConfig;
use human_perspective::synth::{DeviationField, SynthParams, synthesize};

const BIN: &str = env!("CARGO_BIN_EXE_human-perspective");

/// The issue's configuration: ≈ 36 h of work and > 3 GB per iteration.
const ISSUE_CONFIG: &str = r#"{"mlp": {"width": 1024, "hidden_layers": 16},
    "initial": {"iterations": 100000, "smoothness_pairs": 100000, "depth_pairs": 100000},
    "augmentation": {"enabled": false}}"#;

struct Run {
    code: Option<i32>,
    stderr: String,
    peak_rss_mib: f64,
}

/// Runs the binary, sampling its VmHWM until it exits (the last sample is the peak, or
/// within the few milliseconds before the exit).
fn run_measured(args: &[&str]) -> Run {
    let mut child = Command::new(BIN)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs");
    let status_path = format!("/proc/{}/status", child.id());
    let mut peak_kib = 0f64;
    let status = loop {
        if let Ok(status) = std::fs::read_to_string(&status_path)
            && let Some(kib) = status
                .lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        {
            peak_kib = peak_kib.max(kib);
        }
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    Run { code: status.code(), stderr, peak_rss_mib: peak_kib / 1024.0 }
}

fn spot_obj() -> Vec<u8> {
    std::fs::read(crate::common::mesh_path("spot")).unwrap()
}

fn spot_camera(obj: &[u8], side: u32) -> Camera {
    let mesh = parse_obj(obj, &MeshLimits::default()).unwrap();
    let (center, radius) = mesh.bounding_sphere();
    let image = ImageSize { width: side, height: side };
    Camera::framing(image, center, radius, glam::DVec3::new(0.6, 0.4, 1.0), 35.0).unwrap()
}

struct Scene {
    dir: tempfile::TempDir,
}

impl Scene {
    /// spot, a 512² camera framing it and a synthetic sketch, as files.
    fn new() -> Self {
        let dir = tempfile::Builder::new().prefix("hp-budget-").tempdir().unwrap();
        let obj = spot_obj();
        let camera = spot_camera(&obj, 512);
        let surface = Surface::new(
            parse_obj(&obj, &MeshLimits::default()).unwrap(),
            SurfaceParams::default(),
        );
        let contours = extract_default_contours(&surface, &camera).unwrap();
        let field = DeviationField::preset("height-scale").unwrap();
        let params = SynthParams::default();
        let sketch =
            synthesize(&contours, &camera, &surface.mesh.normalization, &field, &params, 7);
        std::fs::write(dir.path().join("spot.obj"), &obj).unwrap();
        std::fs::write(dir.path().join("camera.json"), camera.to_json().to_string()).unwrap();
        std::fs::write(dir.path().join("sketch.json"), sketch.sketch.to_json().to_string())
            .unwrap();
        Scene { dir }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    fn write(&self, name: &str, contents: impl AsRef<[u8]>) -> String {
        std::fs::write(self.path(name), contents).unwrap();
        self.path(name).to_str().unwrap().to_string()
    }

    fn train(&self, config: &str, extra: &[&str]) -> Run {
        let config = self.write("config.json", config);
        let p = |name: &str| self.path(name).to_str().unwrap().to_string();
        let (mesh, camera, sketch, out) =
            (p("spot.obj"), p("camera.json"), p("sketch.json"), p("m.hpm"));
        let args = ["train", "--mesh", &mesh, "--camera", &camera, "--sketch", &sketch];
        let args = [&args[..], &["--config", &config, "--out", &out], extra].concat();
        run_measured(&args)
    }
}

#[test]
fn train_prints_its_estimate_and_refuses_over_a_budget_it_is_given() {
    let scene = Scene::new();
    let refused = scene.train(ISSUE_CONFIG, &["--max-training-seconds", "3600"]);
    assert_eq!(refused.code, Some(2), "{}", refused.stderr);
    for field in
        ["mlp.width 1024", "mlp.hidden_layers 16", "initial.iterations 100000", "contour samples"]
    {
        assert!(refused.stderr.contains(field), "{field}: {}", refused.stderr);
    }
    assert!(
        refused.stderr.contains("train: estimated "),
        "the estimate is printed: {}",
        refused.stderr
    );
    assert!(!scene.path("m.hpm").exists(), "nothing was trained");
    assert!(refused.peak_rss_mib < 1536.0, "peak RSS {:.0} MiB", refused.peak_rss_mib);

    let memory = scene.train(
        r#"{"mlp": {"width": 1024, "hidden_layers": 16}, "initial": {"iterations": 1},
            "augmentation": {"enabled": false}}"#,
        &["--max-training-memory-mib", "64"],
    );
    assert_eq!(memory.code, Some(2), "{}", memory.stderr);
    assert!(memory.stderr.contains("MiB of peak memory"), "{}", memory.stderr);

    // Within the budget it trains, the estimate printed first.
    let quick =
        r#"{"initial": {"iterations": 20}, "threads": 1, "augmentation": {"enabled": false}}"#;
    let trained = scene.train(quick, &["--max-training-seconds", "3600"]);
    assert_eq!(trained.code, Some(0), "{}", trained.stderr);
    assert!(trained.stderr.starts_with("train: estimated "), "{}", trained.stderr);
    assert!(scene.path("m.hpm").exists());
}

#[test]
fn the_default_budget_admits_the_documented_configurations_and_refuses_the_issues() {
    let obj = spot_obj();
    let surface =
        Surface::new(parse_obj(&obj, &MeshLimits::default()).unwrap(), SurfaceParams::default());
    let budget = ServiceConfig::default().training_budget();
    let config = |json: &str| api::parse_train_config(json.as_bytes()).unwrap();
    // The README's configurations and the service benchmark's job (spot, 1024²).
    let camera = spot_camera(&obj, 1024);
    for json in [
        "{}",
        r#"{"seed": 7, "threads": 2, "initial": {"iterations": 1000}, "weights": {"data": 0.02},
            "augmentation": {"enabled": false}}"#,
        r#"{"initial": {"iterations": 100000}, "augmentation": {"enabled": false}}"#,
        r#"{"mlp": {"kind": "offset2d"}}"#,
    ] {
        let c = config(json);
        let cost = api::training_cost(&surface, &camera, 1, false, &c)
            .expect("spot's training view is within the sample budget");
        assert!(cost.training_samples > 100, "{json}: {cost:?}");
        // Comfortably: half the budget at most.
        assert!(cost.seconds < budget.max_seconds / 2.0, "{json}: {}", cost.summary());
        assert!(
            cost.peak_memory_bytes < budget.max_memory_bytes / 2.0,
            "{json}: {}",
            cost.summary()
        );
    }
    let issue = config(ISSUE_CONFIG);
    let cost = api::training_cost(&surface, &camera, 1, false, &issue)
        .expect("spot's training view is within the sample budget");
    let refused = api::check_training_cost(&issue, &cost, &budget);
    assert!(matches!(refused, Err(api::ApiError::TrainingBudget(_))), "{}", cost.summary());
    // Even with no contour sample at all, the issue's configuration is over: the service
    // refuses it before preparing the mesh.
    assert!(estimate_training_cost(&issue, 0).seconds > budget.max_seconds);
    assert!(estimate_training_cost(&TrainConfig::default(), 0).seconds < cost.seconds);
}

/// A small model of spot whose metadata and embedded mesh `change` alters, as a file.
fn model_file(dir: &Path, change: impl FnOnce(&mut ModelMetadata, &mut Option<Vec<u8>>)) -> String {
    let obj = spot_obj();
    let bytes = model_file_bytes(obj.clone(), &spot_camera(&obj, 256), change);
    let path = dir.join(format!("model-{}.hpm", &sha256_hex(&bytes)[..8]));
    std::fs::write(&path, bytes).unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn render_refuses_model_files_that_cannot_render_before_allocating_them() {
    let dir = tempfile::Builder::new().prefix("hp-hpm-").tempdir().unwrap();
    let out = dir.path().join("r.svg");
    let out = out.to_str().unwrap();
    let cases = [
        (
            "metadata claiming 4096 x 16",
            model_file(dir.path(), |meta, _| {
                meta.mlp.width = 4096;
                meta.mlp.hidden_layers = 16;
            }),
            "mlp.width 4096",
        ),
        (
            "an embedded mesh that is not OBJ",
            model_file(dir.path(), |_, mesh| {
                *mesh = Some(b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR".to_vec())
            }),
            "embedded mesh",
        ),
        (
            "a training camera of width 0",
            model_file(dir.path(), |meta, _| meta.training_camera["image"]["width"] = 0.into()),
            "training camera",
        ),
    ];
    for (what, model, mentions) in cases {
        let run = run_measured(&["render", "--model", &model, "--out", out]);
        assert_eq!(run.code, Some(2), "{what}: {}", run.stderr);
        assert!(run.stderr.contains(mentions), "{what}: {}", run.stderr);
        // The claimed 4096 × 16 network alone is 1.1 GB; libtorch's runtime is ~200 MB.
        assert!(run.peak_rss_mib < 512.0, "{what}: peak RSS {:.0} MiB", run.peak_rss_mib);
    }
    let sound = model_file(dir.path(), |_, _| {});
    let run = run_measured(&["render", "--model", &sound, "--out", out]);
    assert_eq!(run.code, Some(0), "{}", run.stderr);
}
