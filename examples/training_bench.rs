//! Training speed against eager PyTorch, side by side in one run (issue 16).
//!
//! Trains a synthetic sketch of a mesh at 1024² (the learning report's case: `mixed` field,
//! seed 101) with two schedules, timing each whole `train` (contours, matching, every stage,
//! metrics) and its optimisation alone:
//!
//! - `default`: the default configuration (rounds on one rotated view per iteration,
//!   skipped when their views already agree with the model);
//! - `full-batch`: the paper's schedule as written — every augmented view in every iteration
//!   of both rounds (`"views_per_iteration": null`, `"skip_below_norm": 0`).
//!
//! It then exports every batch both schedules trained on (safetensors, in `--out`) and runs
//! `examples/training_bench.py` with the project's torch venv: the same MLP, losses,
//! sampled pairs and Adam written as eager PyTorch, timing the optimisation of each
//! schedule. It prints the seconds and the ratios; docs/training-speed.md records
//! them.
//!
//! `source scripts/env.sh && cargo run --release --example training_bench -- [--mesh spot]
//! [--threads 2] [--seed 101] [--field mixed] [--out DIR] [--no-python]
//! [--schedules default,full-batch]`
//! (`--mesh`: a mesh of `../shared/data`, or `scene` for `examples/scene.obj` in
//! `examples/camera.json`).

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::DVec3;
use human_perspective::cancel::CancelFlag;
use human_perspective::geometry::contours::extract_contours;
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::Camera;
use human_perspective::io::mesh::{MeshLimits, parse_obj};
use human_perspective::learning::camera_refinement::CameraFreedom;
use human_perspective::learning::data::{PairSamples, TrainingTensors};
use human_perspective::learning::pipeline::{
    PairInput, RoundViews, TrainConfig, TrainedModel, round_batches, train_from_sketch,
};
use human_perspective::learning::train::Stage;
use human_perspective::matching::match_contours;
use human_perspective::render::regularize::regularize_with_kept_ranges;
use human_perspective::synth::{DeviationField, SynthParams, synthesize};
use serde_json::json;

#[path = "../tests/common/mod.rs"]
mod common;

type Error = Box<dyn std::error::Error>;

/// What one schedule's `train` took.
struct Timed {
    trained: TrainedModel,
    /// The whole `train_from_sketch`.
    wall_seconds: f64,
    /// Each stage's optimisation (first to last iteration, scaled to all of them).
    stages: Vec<(String, usize, f64)>,
}

fn train(
    surface: &Surface,
    camera: &Camera,
    sketch: &human_perspective::io::sketch::Sketch,
    config: &TrainConfig,
) -> Result<Timed, Error> {
    let mut stages: Vec<(String, usize, Instant, Instant)> = Vec::new();
    let started = Instant::now();
    let trained = train_from_sketch(
        surface,
        "bench",
        camera,
        sketch,
        config,
        &regularize_with_kept_ranges,
        &mut |p| {
            let now = Instant::now();
            match stages.last_mut() {
                Some((name, n, _, last)) if name == p.stage => (*n, *last) = (p.iterations, now),
                _ => stages.push((p.stage.to_string(), p.iterations, now, now)),
            }
            ControlFlow::Continue(())
        },
    )?;
    let wall_seconds = started.elapsed().as_secs_f64();
    let stages = stages
        .into_iter()
        .map(|(name, n, first, last)| {
            let between = (last - first).as_secs_f64();
            let seconds = if n > 1 { between * n as f64 / (n - 1) as f64 } else { 0.0 };
            (name, n, seconds)
        })
        .collect();
    Ok(Timed { trained, wall_seconds, stages })
}

/// Writes a batch as safetensors and returns its manifest entry.
fn export(batch: &TrainingTensors, path: &Path) -> Result<serde_json::Value, Error> {
    let (t, e) = (&batch.triplets, &batch.edges);
    let named: Vec<(&str, &tch::Tensor)> = vec![
        ("points", &batch.points),
        ("clip", &batch.clip),
        ("size_px", &batch.size_px),
        ("diag", &batch.diag),
        ("analytic", &batch.analytic),
        ("analytic_depth", &batch.analytic_depth),
        ("target", &batch.target),
        ("alpha", &batch.alpha),
        ("triplets.j", &t.j),
        ("triplets.i", &t.i),
        ("triplets.k", &t.k),
        ("triplets.cos", &t.cos),
        ("triplets.sin", &t.sin),
        ("triplets.ratio", &t.ratio),
        ("triplets.weight", &t.weight),
        ("edges.a", &e.a),
        ("edges.b", &e.b),
        ("edges.normal", &e.normal),
        ("edges.length", &e.length),
        ("edges.weight", &e.weight),
    ];
    tch::Tensor::write_safetensors(&named, path)?;
    let c = batch.counts;
    Ok(json!({
        "file": path,
        "counts": {
            "matched": c.matched,
            "analytic_distance": c.analytic_distance,
            "triplets": c.triplets,
            "edges": c.edges,
        },
    }))
}

/// The batches `timed`'s schedule trained on, exported into `dir`: the initial stage's
/// full batch, then each round that trained, its views drawn by the trained model (the
/// same sizes and structure as the run's own; the values do not change the work).
fn export_schedule(
    name: &str,
    timed: &Timed,
    config: &TrainConfig,
    input: &PairInput,
    originals: &[PairSamples],
    dir: &Path,
) -> Result<serde_json::Value, Error> {
    let file = |stage: usize, batch: usize| dir.join(format!("{name}-{stage}-{batch}.safetensors"));
    let mut stages = vec![json!({"name": "initial", "optim": config.initial, "batches": [export(
            &TrainingTensors::new(originals),
            &file(0, 0),
        )?]})];
    for (r, (round, record)) in
        config.augmentation.rounds.iter().zip(&timed.trained.augmentation).enumerate()
    {
        if !record.trained {
            continue;
        }
        let mut views = RoundViews::default();
        views.add(
            input,
            &timed.trained.model,
            round,
            &config.contours,
            &regularize_with_kept_ranges,
        )?;
        let stage = Stage::augmentation_round(r);
        let batches = round_batches(originals, views.pairs, round, &stage, config.seed);
        let entries = batches
            .iter()
            .enumerate()
            .map(|(b, batch)| export(batch, &file(r + 1, b)))
            .collect::<Result<Vec<_>, _>>()?;
        stages.push(json!({"name": stage.name(), "optim": round.optim, "batches": entries}));
    }
    Ok(json!({ "stages": stages }))
}

fn main() -> Result<(), Error> {
    let args: Vec<String> = std::env::args().collect();
    let arg =
        |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let mesh_name = arg("--mesh").unwrap_or_else(|| "spot".into());
    let threads: usize = arg("--threads").map(|v| v.parse()).transpose()?.unwrap_or(2);
    let seed: u64 = arg("--seed").map(|v| v.parse()).transpose()?.unwrap_or(101);
    let field_name = arg("--field").unwrap_or_else(|| "mixed".into());
    let python = !args.iter().any(|a| a == "--no-python");
    let out = arg("--out").map(PathBuf::from).unwrap_or_else(|| {
        std::env::temp_dir().join(format!("hp-training-bench-{}", std::process::id()))
    });
    std::fs::create_dir_all(&out)?;

    let (surface, camera) = if mesh_name == "scene" {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
        let mesh = parse_obj(&std::fs::read(root.join("scene.obj"))?, &MeshLimits::default())?;
        let camera = Camera::from_json_str(&std::fs::read_to_string(root.join("camera.json"))?)?;
        (Surface::new(mesh, SurfaceParams::default()), camera)
    } else {
        let mesh = common::load_mesh(&mesh_name);
        let camera = common::framed(&mesh, common::SQUARE_1024, DVec3::new(0.6, 0.4, 1.0));
        (Surface::new(mesh, SurfaceParams::default()), camera)
    };
    let norm = surface.mesh.normalization;
    let defaults = TrainConfig { seed, threads, ..TrainConfig::default() };
    let contours = extract_contours(&surface, &camera, &defaults.contours, &CancelFlag::never())?;
    let field = DeviationField::preset(&field_name).ok_or("unknown --field")?.calibrated(
        &contours,
        &camera,
        &norm,
        DeviationField::PAPER_DEVIATION_NORM,
    );
    let sketch =
        synthesize(&contours, &camera, &norm, &field, &SynthParams::default(), seed).sketch;
    let matching = match_contours(&contours, &sketch, &defaults.matching);
    let originals = vec![PairSamples::from_matching(&contours, &camera, &norm, &matching)];
    println!(
        "{mesh_name} at {}×{} px: {} contour samples, {} matched; `{field_name}` field, seed \
         {seed}, {threads} libtorch threads",
        camera.image.width,
        camera.image.height,
        contours.sample_count(),
        matching.matched_count()
    );

    let mut full_batch = defaults.clone();
    full_batch.augmentation.skip_below_norm = 0.0;
    for round in &mut full_batch.augmentation.rounds {
        round.views_per_iteration = None;
    }
    let schedules = [("default", defaults), ("full-batch", full_batch)];
    let chosen = common::list_arg(&args, "--schedules", &["default", "full-batch"]);
    let mut timed = Vec::new();
    for (name, config) in schedules.iter().filter(|(name, _)| chosen.iter().any(|c| c == name)) {
        let t = train(&surface, &camera, &sketch, config)?;
        let optimisation: f64 = t.stages.iter().map(|s| s.2).sum();
        println!(
            "project, {name}: train {:.2} s (optimisation {optimisation:.2} s: {}); training-view \
             ratio {:.3}",
            t.wall_seconds,
            t.stages
                .iter()
                .map(|(stage, n, s)| format!("{stage} {n} it {s:.2} s"))
                .collect::<Vec<_>>()
                .join(", "),
            t.trained.metrics.alignment_ratio
        );
        for r in &t.trained.augmentation {
            println!(
                "  {}: {} views, disagreement {:.2e} of the diagonal, {}, {:.2} s",
                r.stage,
                r.views,
                r.disagreement_norm,
                if r.trained { "trained" } else { "skipped" },
                r.seconds
            );
        }
        timed.push((name, config, t, optimisation));
    }
    if !python {
        return Ok(());
    }

    let input = PairInput {
        surface: &surface,
        mesh_id: "bench",
        camera: &camera,
        sketch: &sketch,
        camera_freedom: CameraFreedom::Given,
    };
    let mut exported = serde_json::Map::new();
    for (name, config, t, _) in &timed {
        exported
            .insert(name.to_string(), export_schedule(name, t, config, &input, &originals, &out)?);
    }
    let manifest = json!({
        "threads": threads,
        "seed": seed,
        "mlp": defaults_mlp(&schedules[0].1),
        "weights": schedules[0].1.weights,
        "schedules": exported,
    });
    let manifest_path = out.join("manifest.json");
    std::fs::write(&manifest_path, serde_json::to_vec_pretty(&manifest)?)?;
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/training_bench.py");
    let output = std::process::Command::new("python3").arg(&script).arg(&manifest_path).output()?;
    if !output.status.success() {
        return Err(format!(
            "{} failed: {}",
            script.display(),
            String::from_utf8_lossy(&output.stderr)
        )
        .into());
    }
    let eager: serde_json::Value = serde_json::from_slice(&output.stdout)?;
    let eager_seconds =
        |name: &str| eager["schedules"][name]["seconds"].as_f64().unwrap_or(f64::NAN);
    println!(
        "\neager PyTorch {} ({} threads), optimisation only:",
        eager["torch"].as_str().unwrap_or("?"),
        eager["threads"]
    );
    println!();
    println!(
        "| schedule | project: whole train | project: optimisation | eager PyTorch: optimisation \
         | eager / project optimisation |"
    );
    println!("| --- | --- | --- | --- | --- |");
    for (name, _, t, optimisation) in &timed {
        let e = eager_seconds(name);
        println!(
            "| {name} | {:.2} s | {optimisation:.2} s | {e:.2} s | {:.2} |",
            t.wall_seconds,
            e / optimisation
        );
    }
    let Some((_, _, default_run, _)) = timed.iter().find(|t| *t.0 == "default") else {
        return Ok(());
    };
    let (default_wall, reference) = (default_run.wall_seconds, eager_seconds("full-batch"));
    println!(
        "\nthe project's default `train` (whole) against the paper's full-batch schedule in eager \
         PyTorch (optimisation only): {default_wall:.2} s vs {reference:.2} s, ratio {:.2}",
        reference / default_wall
    );
    Ok(())
}

/// The MLP settings the Python reference builds its network from.
fn defaults_mlp(config: &TrainConfig) -> serde_json::Value {
    json!({
        "width": config.mlp.width,
        "hidden_layers": config.mlp.hidden_layers,
        "translation_gain": config.mlp.translation_gain,
    })
}
