//! Learning quality on synthetic sketches with a known deviation field: issue 4's acceptance
//! table. For each mesh, field, seed and variant (full model; no self-augmentation; no
//! self-augmentation but its iterations spent on the initial stage; the 2D baseline):
//! synthesize a sketch in the training view, match, train, then measure
//! - the training view: chamfer(deviated, sketch) / chamfer(analytic, sketch);
//! - novel views at ±15° and ±30° azimuth: chamfer(render, true-field render) /
//!   chamfer(analytic, true-field render), the mean of the two signs;
//! - cross-shape (spot's model on cow, teapot's on spot), against the true field there;
//! - the smoothness ratio and the T-junctions held by the regularized training-view render.
//!
//! Every field is calibrated on the training view so the artist's drawing is
//! `--deviation-norm` (default: the paper's average, 7.75e-3 of the diagonal) away from the
//! analytic one, so the presets are comparable across meshes.
//!
//! `cargo run --release --example learning_report -- [--seeds 101,102] [--meshes spot,teapot,fandisk]
//!  [--fields height-scale,foreshortening,twist,mixed]
//!  [--variants full,no-augmentation,no-augmentation-same-iterations,baseline-2d]
//!  [--weights data,shape,slope,smooth,depth] [--iterations N] [--deviation-norm X] [--threads 2]
//!  [--translation-gain G] [--camera-axis-views]
//!  [--synth '{"slip_probability": 0.3}'] [--augmentation '{"rounds": [{"range_deg": 5}]}']`
//! (`--synth`: the synthetic artist's `SynthParams` as JSON; `--augmentation`: the full
//! variant's `AugmentationConfig`; `--camera-axis-views`: the novel views turn the object
//! about the camera's up axis, as views did before issue 25, for a controlled comparison)
//!
//! Prints one row per run, then the means per mesh and per field (for each variant);
//! `docs/learning-report.md` is its output for the README's tables.

use std::ops::ControlFlow;

use glam::{DVec2, DVec3};
use human_perspective::cancel::CancelFlag;
use human_perspective::geometry::contours::{Contours, extract_default_contours};
use human_perspective::geometry::metrics::{chamfer, roughness};
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::Camera;
use human_perspective::io::mesh::Normalization;
use human_perspective::learning::mlp::{MlpConfig, ModelKind};
use human_perspective::learning::model::DeviationModel;
use human_perspective::learning::pipeline::{AugmentationConfig, TrainConfig, train_from_sketch};
use human_perspective::learning::train::{LossWeights, OptimConfig};
use human_perspective::render::regularize::{
    RegularizeParams, count_held_junctions, curves_only, find_junctions,
    regularize_with_kept_ranges, render_deviated,
};
use human_perspective::synth::{DeviationField, SynthParams, synthesize};

#[path = "../tests/common/mod.rs"]
mod common;

/// A real mesh turned `yaw_deg` about its vertical axis and prepared, with a 1024² camera
/// framing it from the report's direction.
fn framed_surface(name: &str, yaw_deg: f64) -> (Surface, Camera) {
    let mesh = common::turned_mesh(name, yaw_deg);
    let camera = common::framed(&mesh, common::SQUARE_1024, DVec3::new(0.6, 0.4, 1.0));
    (Surface::new(mesh, SurfaceParams::default()), camera)
}

/// In one view: [`common::ratio_to_truth`], and the render's roughness relative to the
/// analytic drawing's.
fn ratio_to_truth(
    model: &DeviationModel,
    field: &DeviationField,
    contours: &Contours,
    view: &Camera,
    norm: &Normalization,
) -> (f64, f64) {
    let (ratio, render) = common::ratio_to_truth(model, field, contours, view, norm);
    (ratio, roughness(&render) / roughness(&contours.polylines()))
}

#[derive(Default, Clone)]
struct Row {
    train: f64,
    novel15: f64,
    novel30: f64,
    /// Roughness ratio of the ±30° renders.
    smoothness30: f64,
    cross: Option<f64>,
    smoothness: f64,
    junctions: (usize, usize),
}

/// Rows grouped by (mesh or field, variant), in the order first met.
#[derive(Default)]
struct Groups(Vec<((String, String), Vec<Row>)>);

impl Groups {
    fn push(&mut self, key: (String, String), row: Row) {
        match self.0.iter_mut().find(|(k, _)| *k == key) {
            Some((_, rows)) => rows.push(row),
            None => self.0.push((key, vec![row])),
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let arg =
        |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let threads: usize = arg("--threads").map(|v| v.parse()).transpose()?.unwrap_or(2);
    let mut weights = LossWeights::default();
    if let Some(w) = arg("--weights") {
        let v: Vec<f64> = w.split(',').map(|x| x.parse()).collect::<Result<_, _>>()?;
        if v.len() != 5 {
            return Err("--weights takes five comma-separated numbers".into());
        }
        weights =
            LossWeights { data: v[0], shape: v[1], slope: v[2], smoothness: v[3], depth: v[4] };
    }
    let mut optim = OptimConfig::default();
    if let Some(n) = arg("--iterations") {
        optim.iterations = n.parse()?;
    }
    let target_norm: f64 = arg("--deviation-norm")
        .map(|v| v.parse())
        .transpose()?
        .unwrap_or(DeviationField::PAPER_DEVIATION_NORM);
    let meshes = common::list_arg(&args, "--meshes", &["spot", "teapot", "fandisk"]);
    let fields =
        common::list_arg(&args, "--fields", &["height-scale", "foreshortening", "twist", "mixed"]);
    let seeds: Vec<u64> = common::list_arg(&args, "--seeds", &["101"])
        .iter()
        .map(|s| s.parse())
        .collect::<Result<_, _>>()?;
    let variants = common::list_arg(&args, "--variants", &["full"]);
    let camera_axis_views = args.iter().any(|a| a == "--camera-axis-views");
    let translation_gain: f64 = arg("--translation-gain")
        .map(|v| v.parse())
        .transpose()?
        .unwrap_or(MlpConfig::default().translation_gain);
    let full_augmentation: AugmentationConfig =
        arg("--augmentation").map(|j| serde_json::from_str(&j)).transpose()?.unwrap_or_default();
    let synth: SynthParams =
        arg("--synth").map(|j| serde_json::from_str(&j)).transpose()?.unwrap_or_default();
    println!(
        "weights {weights:?}, {} initial iterations, translation gain {translation_gain}, fields \
         calibrated to a deviation of {target_norm} of the diagonal",
        optim.iterations
    );
    println!();
    println!(
        "| mesh | field | seed | variant | train view | ±15° | ±30° | cross-shape | smoothness | \
         smoothness ±30° | junctions held | rounds: disagreement (trained?) | seconds |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    // Rows grouped for the summaries, in the order met.
    let (mut by_mesh, mut by_field) = (Groups::default(), Groups::default());
    for mesh_name in &meshes {
        let (surface, camera) = framed_surface(mesh_name, 0.0);
        let norm = surface.mesh.normalization;
        let contours = extract_default_contours(&surface, &camera).unwrap();
        let (l, diag) = (contours.spacing_px, camera.diag_px());
        let views: Vec<(f64, Camera, Contours)> = [-30.0, -15.0, 15.0, 30.0]
            .into_iter()
            .map(|az| {
                let up =
                    if camera_axis_views { camera.up_right().0 } else { surface.mesh.up.vector() };
                let view = camera.with_view_offset(az, 0.0, norm.center(), up);
                let c = extract_default_contours(&surface, &view).unwrap();
                (az, view, c)
            })
            .collect();
        // Cross-shape: spot's model on the cow, teapot's on spot, each target framed from
        // the same direction and normalized on its own, the cow turned to face like spot.
        let cross = match mesh_name.as_str() {
            "spot" => Some(("cow", common::COW_TO_SPOT_YAW_DEG)),
            "teapot" => Some(("spot", 0.0)),
            _ => None,
        };
        let cross = match cross {
            Some((name, yaw_deg)) => {
                let (ts, view) = framed_surface(name, yaw_deg);
                let c = extract_default_contours(&ts, &view).unwrap();
                Some((name, ts.mesh.normalization, view, c))
            }
            None => None,
        };
        let junctions =
            find_junctions(&contours, &RegularizeParams::default(), &CancelFlag::never())?;
        let tolerance = RegularizeParams::default().junction_tolerance_px(&contours);
        for field_name in &fields {
            let field = DeviationField::preset(field_name).ok_or("unknown field")?.calibrated(
                &contours,
                &camera,
                &norm,
                target_norm,
            );
            for &seed in &seeds {
                let synthetic = synthesize(&contours, &camera, &norm, &field, &synth, seed);
                for variant in &variants {
                    let off =
                        AugmentationConfig { enabled: false, ..AugmentationConfig::default() };
                    // The ablation at an equal budget spends the rounds' iterations on the
                    // initial stage instead.
                    let rounds_iterations =
                        full_augmentation.rounds.iter().map(|r| r.optim.iterations).sum::<usize>();
                    let (kind, augmentation, extra_iterations) = match variant.as_str() {
                        "full" => (ModelKind::Deviation3d, full_augmentation.clone(), 0),
                        "no-augmentation" => (ModelKind::Deviation3d, off, 0),
                        "no-augmentation-same-iterations" => {
                            (ModelKind::Deviation3d, off, rounds_iterations)
                        }
                        "baseline-2d" => (ModelKind::Offset2d, AugmentationConfig::default(), 0),
                        other => return Err(format!("unknown variant {other}").into()),
                    };
                    let started = std::time::Instant::now();
                    let mlp = MlpConfig { kind, translation_gain, ..MlpConfig::default() };
                    let initial =
                        OptimConfig { iterations: optim.iterations + extra_iterations, ..optim };
                    let config = TrainConfig {
                        seed,
                        threads,
                        weights,
                        mlp,
                        initial,
                        augmentation,
                        ..TrainConfig::default()
                    };
                    // Iterations per second of each stage, from the progress reports.
                    let mut stages: Vec<(String, std::time::Instant)> = Vec::new();
                    let mut rates: Vec<String> = Vec::new();
                    let trained = train_from_sketch(
                        &surface,
                        "report",
                        &camera,
                        &synthetic.sketch,
                        &config,
                        &regularize_with_kept_ranges,
                        &mut |p| {
                            if p.iteration == 1 {
                                stages.push((p.stage.to_string(), std::time::Instant::now()));
                            } else if p.iteration == p.iterations
                                && let Some((name, at)) = stages.last()
                                && name == p.stage
                            {
                                rates.push(format!(
                                    "{name} {:.0} it/s",
                                    (p.iteration - 1) as f64 / at.elapsed().as_secs_f64()
                                ));
                            }
                            ControlFlow::Continue(())
                        },
                    )?;
                    let seconds = started.elapsed().as_secs_f64();
                    eprintln!("{mesh_name}/{field_name}/{seed}/{variant}: {}", rates.join(", "));
                    let model = &trained.model;
                    let strokes: Vec<Vec<DVec2>> =
                        synthetic.sketch.strokes.iter().map(|s| s.points_px.clone()).collect();
                    let deviated = curves_only(render_deviated(model, &contours, &camera, &norm));
                    let train = chamfer(&deviated, &strokes, l, diag).unwrap_or(f64::NAN)
                        / chamfer(&contours.polylines(), &strokes, l, diag).unwrap_or(f64::NAN);
                    let novel = |range: f64| {
                        let r: Vec<(f64, f64)> = views
                            .iter()
                            .filter(|(az, _, _)| az.abs() == range)
                            .map(|(_, v, c)| ratio_to_truth(model, &field, c, v, &norm))
                            .collect();
                        let n = r.len() as f64;
                        (
                            r.iter().map(|x| x.0).sum::<f64>() / n,
                            r.iter().map(|x| x.1).sum::<f64>() / n,
                        )
                    };
                    let (novel15, novel30) = (novel(15.0), novel(30.0));
                    let row = Row {
                        train,
                        novel15: novel15.0,
                        novel30: novel30.0,
                        smoothness30: novel30.1,
                        cross: cross
                            .as_ref()
                            .map(|(_, tn, view, c)| ratio_to_truth(model, &field, c, view, tn).0),
                        smoothness: trained.metrics.smoothness_ratio,
                        junctions: (
                            count_held_junctions(&junctions, &deviated, tolerance),
                            junctions.len(),
                        ),
                    };
                    let rounds = trained
                        .augmentation
                        .iter()
                        .map(|r| {
                            format!(
                                "{:.1e} ({})",
                                r.disagreement_norm,
                                if r.trained { "yes" } else { "no" }
                            )
                        })
                        .collect::<Vec<_>>()
                        .join(", ");
                    let cross_text = match (&cross, row.cross) {
                        (Some((name, ..)), Some(r)) => format!("{r:.3} ({name})"),
                        _ => "–".into(),
                    };
                    println!(
                        "| {mesh_name} | {field_name} | {seed} | {variant} | {:.3} | {:.3} | \
                         {:.3} | {cross_text} | {:.2} | {:.2} | {}/{} | {rounds} | {seconds:.1} |",
                        row.train,
                        row.novel15,
                        row.novel30,
                        row.smoothness,
                        row.smoothness30,
                        row.junctions.0,
                        row.junctions.1
                    );
                    by_mesh.push((mesh_name.clone(), variant.clone()), row.clone());
                    by_field.push((field_name.clone(), variant.clone()), row);
                }
            }
        }
    }
    let summary = |title: &str, key: &str, groups: &Groups| {
        println!();
        println!("{title}");
        println!();
        println!(
            "| {key} | variant | runs | train view | ±15° | ±30° | cross-shape | smoothness (max) \
             | smoothness ±30° | all junctions held |"
        );
        println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
        for ((name, variant), rs) in &groups.0 {
            let mean = |f: &dyn Fn(&Row) -> f64| rs.iter().map(f).sum::<f64>() / rs.len() as f64;
            let cross: Vec<f64> = rs.iter().filter_map(|r| r.cross).collect();
            let cross = if cross.is_empty() {
                "–".to_string()
            } else {
                format!("{:.3}", cross.iter().sum::<f64>() / cross.len() as f64)
            };
            let smooth_max = rs.iter().map(|r| r.smoothness).fold(0.0, f64::max);
            let held = if rs.iter().all(|r| r.junctions.0 == r.junctions.1) { "yes" } else { "no" };
            println!(
                "| {name} | {variant} | {} | {:.3} | {:.3} | {:.3} | {cross} | {smooth_max:.2} | {:.2} | {held} |",
                rs.len(),
                mean(&|r| r.train),
                mean(&|r| r.novel15),
                mean(&|r| r.novel30),
                mean(&|r| r.smoothness30)
            );
        }
    };
    summary("Means per mesh and variant:", "mesh", &by_mesh);
    summary("Means per field and variant:", "field", &by_field);
    Ok(())
}
