//! Learning quality on synthetic sketches with a known deviation field (issue 4's
//! acceptance table, in progress). For each mesh, field and seed: synthesize a sketch in
//! the training view, match, train, then compare
//! - the training view: chamfer(deviated, sketch) / chamfer(analytic, sketch);
//! - novel views at ±15° and ±30° azimuth: chamfer(render, true-field render) /
//!   chamfer(analytic, true-field render).
//!
//! `cargo run --release --example learning_report -- [--weights data,shape,slope,smooth,depth] [--iterations N] [--no-augmentation] [--baseline-2d] [--meshes a,b] [--fields a,b] [--seeds 1,2]`

use std::ops::ControlFlow;

use glam::{DVec2, DVec3};
use human_perspective::geometry::contours::{ContourParams, extract_contours};
use human_perspective::geometry::metrics::chamfer;
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::{Camera, ImageSize};
use human_perspective::io::mesh::{MeshLimits, load_obj};
use human_perspective::learning::mlp::{MlpConfig, ModelKind};
use human_perspective::learning::pipeline::{AugmentationConfig, TrainConfig, train_from_sketch};
use human_perspective::render::regularize::{curves_only, regularize_with_kept_ranges, render_deviated};
use human_perspective::learning::train::{LossWeights, OptimConfig};
use human_perspective::synth::{DeviationField, SynthParams, synthesize};

/// A real mesh prepared, with a 1024² camera framing it from the report's direction.
fn framed_surface(name: &str) -> Result<(Surface, Camera), Box<dyn std::error::Error>> {
    let mesh = load_obj(format!("{}/../shared/data/meshes/{name}.obj", env!("CARGO_MANIFEST_DIR")).as_ref(), &MeshLimits::default())?;
    let (center, radius) = mesh.bounding_sphere();
    let camera = Camera::framing(ImageSize { width: 1024, height: 1024 }, center, radius, DVec3::new(0.6, 0.4, 1.0), 35.0)?;
    Ok((Surface::new(mesh, SurfaceParams::default()), camera))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    tch::set_num_threads(2);
    let args: Vec<String> = std::env::args().collect();
    let arg = |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let mut weights = LossWeights::default();
    if let Some(w) = arg("--weights") {
        let v: Vec<f64> = w.split(',').map(|x| x.parse()).collect::<Result<_, _>>()?;
        if v.len() != 5 {
            return Err("--weights takes five comma-separated numbers".into());
        }
        weights = LossWeights { data: v[0], shape: v[1], slope: v[2], smoothness: v[3], depth: v[4] };
    }
    let mut optim = OptimConfig::default();
    if let Some(n) = arg("--iterations") {
        optim.iterations = n.parse()?;
    }
    let mut augmentation = AugmentationConfig::default();
    if args.iter().any(|a| a == "--no-augmentation") {
        augmentation.enabled = false;
    }
    let kind = if args.iter().any(|a| a == "--baseline-2d") { ModelKind::Offset2d } else { ModelKind::Deviation3d };
    let meshes: Vec<String> = arg("--meshes").map(|m| m.split(',').map(String::from).collect()).unwrap_or_else(|| vec!["spot".into(), "teapot".into(), "fandisk".into()]);
    let fields: Vec<String> = arg("--fields").map(|m| m.split(',').map(String::from).collect()).unwrap_or_else(|| vec!["height-scale".into(), "twist".into(), "mixed".into()]);
    let seeds: Vec<u64> = arg("--seeds").map(|m| m.split(',').map(|s| s.parse().unwrap_or(101)).collect()).unwrap_or_else(|| vec![101]);
    println!("{kind:?}, weights {weights:?}, {} iterations, augmentation {}", optim.iterations, augmentation.enabled);
    println!("| mesh | field | seed | train view | ±15° | ±30° | cross-shape | seconds |");
    println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
    for mesh_name in &meshes {
        let (surface, camera) = framed_surface(mesh_name)?;
        let norm = surface.mesh.normalization;
        let contours = extract_contours(&surface, &camera, &ContourParams::default());
        let (l, diag) = (contours.spacing_px, camera.diag_px());
        for field_name in &fields {
            let field = DeviationField::preset(field_name).ok_or("unknown field")?;
            for &seed in &seeds {
                let synthetic = synthesize(&contours, &camera, &norm, &field, &SynthParams::default(), seed);
                let started = std::time::Instant::now();
                let mlp = MlpConfig { kind, ..MlpConfig::default() };
                let config = TrainConfig { seed, weights, mlp, initial: optim, augmentation: augmentation.clone(), ..TrainConfig::default() };
                // Iterations per second of each stage, from the progress reports.
                let mut stages: Vec<(String, usize, std::time::Instant)> = Vec::new();
                let mut rates: Vec<String> = Vec::new();
                let trained = train_from_sketch(&surface, "report", &camera, &synthetic.sketch, &config, &regularize_with_kept_ranges, &mut |p| {
                    if p.iteration == 1 {
                        stages.push((p.stage.to_string(), 1, std::time::Instant::now()));
                    } else if p.iteration == p.iterations
                        && let Some((name, first, at)) = stages.last()
                    {
                        rates.push(format!("{name} {:.0} it/s", (p.iteration - first) as f64 / at.elapsed().as_secs_f64()));
                    }
                    ControlFlow::Continue(())
                })?;
                eprintln!("{mesh_name}/{field_name}/{seed}: {}", rates.join(", "));
                let model = trained.model;
                let seconds = started.elapsed().as_secs_f64();
                let strokes: Vec<Vec<DVec2>> = synthetic.sketch.strokes.iter().map(|s| s.points_px.clone()).collect();
                let deviated: Vec<Vec<DVec2>> = curves_only(render_deviated(&model, &contours, &camera, &norm));
                let train = chamfer(&deviated, &strokes, l, diag).unwrap_or(f64::NAN) / chamfer(&contours.polylines(), &strokes, l, diag).unwrap_or(f64::NAN);
                let mut novel = Vec::new();
                for angles in [[-15.0, 15.0], [-30.0, 30.0]] {
                    let mut ratios = Vec::new();
                    for az in angles {
                        let view = camera.with_view_offset(az, 0.0, norm.center());
                        let c = extract_contours(&surface, &view, &ContourParams::default());
                        let truth = field.drawing(&c, &view, &norm);
                        let render: Vec<Vec<DVec2>> = curves_only(render_deviated(&model, &c, &view, &norm));
                        ratios.push(chamfer(&render, &truth, l, diag).unwrap_or(f64::NAN) / chamfer(&c.polylines(), &truth, l, diag).unwrap_or(f64::NAN));
                    }
                    novel.push(ratios.iter().sum::<f64>() / ratios.len() as f64);
                }
                // Cross-shape (issue 4): spot's model on the cow, teapot's on spot, each target
                // framed from the same direction and normalized on its own.
                let cross = match mesh_name.as_str() {
                    "spot" => Some("cow"),
                    "teapot" => Some("spot"),
                    _ => None,
                };
                let cross = match cross {
                    Some(target) => {
                        let (ts, view) = framed_surface(target)?;
                        let tn = ts.mesh.normalization;
                        let c = extract_contours(&ts, &view, &ContourParams::default());
                        let truth = field.drawing(&c, &view, &tn);
                        let render: Vec<Vec<DVec2>> = curves_only(render_deviated(&model, &c, &view, &tn));
                        let r = chamfer(&render, &truth, l, diag).unwrap_or(f64::NAN) / chamfer(&c.polylines(), &truth, l, diag).unwrap_or(f64::NAN);
                        format!("{r:.3} ({target})")
                    }
                    None => "–".to_string(),
                };
                println!("| {mesh_name} | {field_name} | {seed} | {train:.3} | {:.3} | {:.3} | {cross} | {seconds:.1} |", novel[0], novel[1]);
            }
        }
    }
    Ok(())
}
