//! Learning quality on synthetic sketches with a known deviation field: issue 4's acceptance
//! table, extended by issue 29 to extrapolation. For each mesh, field, seed and variant (full
//! model; no self-augmentation; no self-augmentation but its iterations spent on the initial
//! stage; the 2D baseline): synthesize a sketch in the training view, match, train, then
//! measure
//! - the training view: chamfer(deviated, sketch) / chamfer(analytic, sketch);
//! - near views at ±15° and ±30° azimuth and far views at ±45°, ±60° azimuth and ±30°
//!   elevation: chamfer(render, true-field render) / chamfer(analytic, true-field render),
//!   the mean of the two signs;
//! - cross-shape: the model drawing two other meshes each (every mesh is the target of two
//!   sources: tall onto flat, thin onto round, [`CROSS`]), against the true field there (1:
//!   no better than the analytic drawing);
//! - the smoothness ratio and the T-junctions held by the regularized training-view render.
//!
//! The fields (`--fields`) are the low-order families and, for local style, `bumps` and
//! `mixed-bumps` (smooth bumps at fixed places of the normalized box: a model must not
//! invent them where the sketch did not show them). The synthetic artist's field is known
//! everywhere, so every view and shape has ground truth.
//!
//! Every field is calibrated on the training view so the artist's drawing is
//! `--deviation-norm` (default: the paper's average, 7.75e-3 of the diagonal) away from the
//! analytic one, so the presets are comparable across meshes.
//!
//! `cargo run --release --example learning_report -- [--seeds 101,102]
//!  [--meshes spot,teapot,fandisk,cow,suzanne,stanford-bunny]
//!  [--fields height-scale,foreshortening,twist,mixed,bumps,mixed-bumps]
//!  [--variants full,no-augmentation,no-augmentation-same-iterations,baseline-2d]
//!  [--weights data,shape,slope,smooth,depth] [--iterations N] [--deviation-norm X] [--threads 2]
//!  [--translation-gain G] [--camera-axis-views]
//!  [--synth '{"slip_probability": 0.3}'] [--augmentation '{"rounds": [{"range_deg": 5}]}']
//!  [--config '{"mlp": {"global_deviation": "none"}}']`
//! (`--synth`: the synthetic artist's `SynthParams` as JSON; `--augmentation`: the full
//! variant's `AugmentationConfig`; `--config`: a JSON object merged into every variant's
//! training configuration, for ablations; `--camera-axis-views`: the novel views turn the
//! object about the camera's up axis, as views did before issue 25, for a controlled
//! comparison)
//!
//! Prints one row per run, then the means per mesh, per field and per variant (with the
//! cross-shape worst case); `docs/learning-report*.md` are its outputs for the book's
//! tables. The defaults were tuned on seeds 1 and 2; report on others (101, 102).

use std::ops::ControlFlow;

use glam::{DVec2, DVec3};
use human_perspective::cancel::CancelFlag;
use human_perspective::geometry::contours::{Contours, extract_default_contours};
use human_perspective::geometry::metrics::{chamfer, roughness};
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::Camera;
use human_perspective::io::mesh::Normalization;
use human_perspective::learning::mlp::{GlobalDeviation, MlpConfig, ModelKind};
use human_perspective::learning::model::DeviationModel;
use human_perspective::learning::pipeline::{AugmentationConfig, TrainConfig, train_from_sketch};
use human_perspective::learning::train::{LossWeights, OptimConfig};
use human_perspective::render::regularize::{
    RegularizeParams, count_held_junctions, curves_only, find_junctions,
    regularize_with_kept_ranges, render_deviated,
};
use human_perspective::synth::{DeviationField, SynthParams, synthesize};
use serde_json::Value;

#[path = "../tests/common/mod.rs"]
mod common;

/// Each source mesh's cross-shape targets: every mesh is the target of two sources, and
/// most pairs reach beyond the source's volume (tall onto flat, thin onto round).
const CROSS: [(&str, [&str; 2]); 6] = [
    ("spot", ["cow", "stanford-bunny"]),
    ("teapot", ["spot", "suzanne"]),
    ("fandisk", ["teapot", "stanford-bunny"]),
    ("cow", ["fandisk", "suzanne"]),
    ("suzanne", ["cow", "teapot"]),
    ("stanford-bunny", ["spot", "fandisk"]),
];

/// The far views: azimuths ±45°, ±60° and elevations ±30° (each pair's mean reported).
const FAR: [(&str, f64, f64); 6] = [
    ("az", 45.0, 0.0),
    ("az", -45.0, 0.0),
    ("az", 60.0, 0.0),
    ("az", -60.0, 0.0),
    ("el", 0.0, 30.0),
    ("el", 0.0, -30.0),
];

/// Fields with local features (the rest are low-order).
const LOCAL_FIELDS: [&str; 2] = ["bumps", "mixed-bumps"];

/// How much a mesh is turned about its vertical axis before anything is drawn: the cow's
/// file faces +x where the others face +z.
fn yaw_deg(name: &str) -> f64 {
    if name == "cow" { common::COW_TO_SPOT_YAW_DEG } else { 0.0 }
}

/// A real mesh (turned to face like the others) prepared, with a 1024² camera framing it
/// from the report's direction.
fn framed_surface(name: &str) -> (Surface, Camera) {
    let mesh = common::turned_mesh(name, yaw_deg(name));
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
    far45: f64,
    far60: f64,
    elevation30: f64,
    /// Roughness ratio of the ±30° renders.
    smoothness30: f64,
    /// Per target mesh.
    cross: Vec<(String, f64)>,
    smoothness: f64,
    junctions: (usize, usize),
    seconds: f64,
    /// `mesh/field/seed` of the run, to name the worst cross-shape case.
    case: String,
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

/// A view of the source mesh: its name in the table, camera and contours.
struct View {
    kind: &'static str,
    offset_deg: f64,
    camera: Camera,
    contours: Contours,
}

/// A cross-shape target: its name, normalization, camera and contours.
struct Target {
    name: String,
    norm: Normalization,
    camera: Camera,
    contours: Contours,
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
        weights = LossWeights {
            data: v[0],
            shape: v[1],
            slope: v[2],
            smoothness: v[3],
            depth: v[4],
            ..weights
        };
    }
    let mut optim = OptimConfig::default();
    if let Some(n) = arg("--iterations") {
        optim.iterations = n.parse()?;
    }
    let target_norm: f64 = arg("--deviation-norm")
        .map(|v| v.parse())
        .transpose()?
        .unwrap_or(DeviationField::PAPER_DEVIATION_NORM);
    let meshes = common::list_arg(
        &args,
        "--meshes",
        &["spot", "teapot", "fandisk", "cow", "suzanne", "stanford-bunny"],
    );
    let fields = common::list_arg(
        &args,
        "--fields",
        &["height-scale", "foreshortening", "twist", "mixed", "bumps", "mixed-bumps"],
    );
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
    let config_patch: Option<Value> =
        arg("--config").map(|j| serde_json::from_str(&j)).transpose()?;
    println!(
        "weights {weights:?}, {} initial iterations, translation gain {translation_gain}, fields \
         calibrated to a deviation of {target_norm} of the diagonal, configuration patch {}",
        optim.iterations,
        config_patch.clone().unwrap_or_default()
    );
    println!();
    println!(
        "| mesh | field | seed | variant | train view | ±15° | ±30° | ±45° | ±60° | elevation ±30° \
         | cross-shape | smoothness | smoothness ±30° | junctions held | rounds: disagreement (trained?) | seconds |"
    );
    println!(
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
    );
    let (mut by_mesh, mut by_field, mut by_variant) =
        (Groups::default(), Groups::default(), Groups::default());
    for mesh_name in &meshes {
        let (surface, camera) = framed_surface(mesh_name);
        let norm = surface.mesh.normalization;
        let contours = extract_default_contours(&surface, &camera)?;
        let (l, diag) = (contours.spacing_px, camera.diag_px());
        let up = if camera_axis_views { camera.up_right().0 } else { surface.mesh.up.vector() };
        let near = [-30.0, -15.0, 15.0, 30.0].map(|az| ("az", az, 0.0));
        let views: Vec<View> = near
            .iter()
            .chain(FAR.iter())
            .map(|&(kind, az, el)| {
                let view = camera.with_view_offset(az, el, norm.center(), up);
                let contours = extract_default_contours(&surface, &view)?;
                Ok(View {
                    kind,
                    offset_deg: if kind == "az" { az } else { el },
                    camera: view,
                    contours,
                })
            })
            .collect::<Result<_, human_perspective::geometry::contours::ContourError>>()?;
        let targets: Vec<Target> = CROSS
            .iter()
            .find(|(source, _)| source == mesh_name)
            .map(|(_, targets)| targets.to_vec())
            .unwrap_or_default()
            .into_iter()
            .map(|name| {
                let (ts, view) = framed_surface(name);
                let contours = extract_default_contours(&ts, &view)?;
                Ok(Target {
                    name: name.to_string(),
                    norm: ts.mesh.normalization,
                    camera: view,
                    contours,
                })
            })
            .collect::<Result<_, human_perspective::geometry::contours::ContourError>>()?;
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
                        // Oracles (not trained): the affine part fitted to the true field on
                        // the training view's contour samples, or on every vertex of the mesh.
                        "oracle-affine-contour" | "oracle-affine-surface" => {
                            (ModelKind::Deviation3d, off, 0)
                        }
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
                    let config: TrainConfig = match &config_patch {
                        Some(patch) => {
                            let mut config_json = serde_json::to_value(&config)?;
                            common::merge_json(&mut config_json, patch.clone());
                            serde_json::from_value(config_json)?
                        }
                        None => config,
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
                    let oracle = variant.strip_prefix("oracle-affine-").map(|on| {
                        let points: Vec<DVec3> = if on == "contour" {
                            contours
                                .curves
                                .iter()
                                .flat_map(|c| c.points3d.iter().copied())
                                .collect()
                        } else {
                            surface.mesh.positions.clone()
                        };
                        let points: Vec<DVec3> =
                            points.into_iter().map(|p| norm.to_normalized(p)).collect();
                        let deltas: Vec<[f64; 15]> = points
                            .iter()
                            .map(|p| {
                                let m = field.matrix(*p).to_cols_array_2d();
                                std::array::from_fn(|e| {
                                    let (i, j) = (e / 4, e % 4);
                                    m[j][i] - if i == j { 1.0 } else { 0.0 }
                                })
                            })
                            .collect();
                        let mlp = MlpConfig {
                            global_deviation: GlobalDeviation::AffineFull,
                            residual_fade_norm: 0.0,
                            ..config.mlp
                        };
                        let mut model = DeviationModel::new(mlp, seed);
                        model.mlp.fit_global(&points, &deltas);
                        model
                    });
                    let model = oracle.as_ref().unwrap_or(&trained.model);
                    let strokes: Vec<Vec<DVec2>> =
                        synthetic.sketch.strokes.iter().map(|s| s.points_px.clone()).collect();
                    let deviated = curves_only(render_deviated(model, &contours, &camera, &norm));
                    let train = chamfer(&deviated, &strokes, l, diag).unwrap_or(f64::NAN)
                        / chamfer(&contours.polylines(), &strokes, l, diag).unwrap_or(f64::NAN);
                    let mean_of = |kind: &str, range: f64| {
                        let r: Vec<(f64, f64)> = views
                            .iter()
                            .filter(|v| v.kind == kind && v.offset_deg.abs() == range)
                            .map(|v| ratio_to_truth(model, &field, &v.contours, &v.camera, &norm))
                            .collect();
                        let n = r.len() as f64;
                        (
                            r.iter().map(|x| x.0).sum::<f64>() / n,
                            r.iter().map(|x| x.1).sum::<f64>() / n,
                        )
                    };
                    let (novel15, novel30) = (mean_of("az", 15.0), mean_of("az", 30.0));
                    let row = Row {
                        train,
                        novel15: novel15.0,
                        novel30: novel30.0,
                        far45: mean_of("az", 45.0).0,
                        far60: mean_of("az", 60.0).0,
                        elevation30: mean_of("el", 30.0).0,
                        smoothness30: novel30.1,
                        cross: targets
                            .iter()
                            .map(|t| {
                                let r =
                                    ratio_to_truth(model, &field, &t.contours, &t.camera, &t.norm);
                                (t.name.clone(), r.0)
                            })
                            .collect(),
                        smoothness: trained.metrics.smoothness_ratio,
                        junctions: (
                            count_held_junctions(&junctions, &deviated, tolerance),
                            junctions.len(),
                        ),
                        seconds,
                        case: format!("{mesh_name}/{field_name}/{seed}"),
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
                    let cross_text = if row.cross.is_empty() {
                        "–".to_string()
                    } else {
                        row.cross
                            .iter()
                            .map(|(name, r)| format!("{r:.3} ({name})"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    };
                    println!(
                        "| {mesh_name} | {field_name} | {seed} | {variant} | {:.3} | {:.3} | \
                         {:.3} | {:.3} | {:.3} | {:.3} | {cross_text} | {:.2} | {:.2} | {}/{} | \
                         {rounds} | {seconds:.1} |",
                        row.train,
                        row.novel15,
                        row.novel30,
                        row.far45,
                        row.far60,
                        row.elevation30,
                        row.smoothness,
                        row.smoothness30,
                        row.junctions.0,
                        row.junctions.1
                    );
                    by_mesh.push((mesh_name.clone(), variant.clone()), row.clone());
                    let family = if LOCAL_FIELDS.contains(&field_name.as_str()) {
                        "local features"
                    } else {
                        "low-order"
                    };
                    by_field.push((field_name.clone(), variant.clone()), row.clone());
                    by_variant.push((family.to_string(), variant.clone()), row.clone());
                    by_variant.push(("all".to_string(), variant.clone()), row);
                }
            }
        }
    }
    let summary = |title: &str, key: &str, groups: &Groups| {
        println!();
        println!("{title}");
        println!();
        println!(
            "| {key} | variant | runs | train view | ±15° | ±30° | ±45° | ±60° | elevation ±30° \
             | cross-shape | cross-shape worst | cross-shape ≥ 1 | smoothness (max) | smoothness ±30° \
             | all junctions held | seconds |"
        );
        println!(
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
        );
        for ((name, variant), rs) in &groups.0 {
            let mean = |f: &dyn Fn(&Row) -> f64| rs.iter().map(f).sum::<f64>() / rs.len() as f64;
            let cross: Vec<(String, f64)> = rs
                .iter()
                .flat_map(|r| r.cross.iter().map(|(t, x)| (format!("{} → {t}", r.case), *x)))
                .collect();
            let (cross_mean, worst, above) = if cross.is_empty() {
                ("–".to_string(), "–".to_string(), "–".to_string())
            } else {
                let (case, worst) = cross
                    .iter()
                    .max_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|(c, x)| (c.clone(), *x))
                    .unwrap_or_default();
                (
                    format!("{:.3}", cross.iter().map(|c| c.1).sum::<f64>() / cross.len() as f64),
                    format!("{worst:.3} ({case})"),
                    format!("{} of {}", cross.iter().filter(|c| c.1 >= 1.0).count(), cross.len()),
                )
            };
            let smooth_max = rs.iter().map(|r| r.smoothness).fold(0.0, f64::max);
            let held = if rs.iter().all(|r| r.junctions.0 == r.junctions.1) { "yes" } else { "no" };
            println!(
                "| {name} | {variant} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {cross_mean} \
                 | {worst} | {above} | {smooth_max:.2} | {:.2} | {held} | {:.1} |",
                rs.len(),
                mean(&|r| r.train),
                mean(&|r| r.novel15),
                mean(&|r| r.novel30),
                mean(&|r| r.far45),
                mean(&|r| r.far60),
                mean(&|r| r.elevation30),
                mean(&|r| r.smoothness30),
                mean(&|r| r.seconds)
            );
        }
    };
    summary("Means per mesh and variant:", "mesh", &by_mesh);
    summary("Means per field and variant:", "field", &by_field);
    summary("Means per field family and variant:", "fields", &by_variant);
    Ok(())
}
