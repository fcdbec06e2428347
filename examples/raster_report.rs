//! Raster sketches against their vector originals: issue 13's measure. For each mesh and
//! seed, the synthetic artist draws the mesh at 1024² (the `mixed` field, calibrated to the
//! paper's average deviation as in `learning_report`); the drawing is rendered as a picture
//! in each variant (lines 1–4 px wide, each blurred (σ 0.8 px), noised (σ 6 grey levels) and
//! saved as JPEG quality 60; at 2 px also light on dark, pencil texture, and shaded paper),
//! vectorized, and compared with the vector sketch:
//! - chamfer(vectorized strokes, original strokes) / image diagonal (target ≤ 1.5e-3);
//! - matching precision of the vectorized sketch minus the vector sketch's (within 0.03);
//! - with `--train`: the training-view ratio (chamfer(deviated, original strokes) /
//!   chamfer(analytic, original strokes)) of a model trained on the vectorized sketch minus
//!   that of one trained on the vector sketch (within 0.03), for `--train-variants`.
//!
//! `cargo run --release --example raster_report -- [--seeds 101,102,103,104]
//!  [--meshes spot,teapot,fandisk] [--variants w1,w2,w3,w4,light-on-dark,pencil,shading]
//!  [--train] [--train-variants w2,pencil] [--threads 2] [--gallery docs/gallery]`
//!
//! The vectorizer's constants were chosen on seeds 1–4; `docs/raster-report.md` is this
//! program's output on seeds 101–104, which were used for no choice. `--gallery DIR` also
//! writes spot's first-seed pencil-and-shading picture and its vectorization there.

use std::ops::ControlFlow;
use std::time::Instant;

use glam::{DVec2, DVec3};
use human_perspective::cancel::CancelFlag;
use human_perspective::geometry::contours::extract_default_contours;
use human_perspective::geometry::metrics::chamfer;
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::sketch::{Sketch, SketchLimits, vectorize_raster};
use human_perspective::learning::pipeline::{TrainConfig, train_from_sketch};
use human_perspective::matching::{MatchParams, match_contours, score_matching};
use human_perspective::render::regularize::{
    curves_only, regularize_with_kept_ranges, render_deviated,
};
use human_perspective::synth::{DeviationField, SynthParams, synthesize};

#[path = "../tests/common/mod.rs"]
mod common;
#[path = "../tests/common/raster.rs"]
mod raster;

use raster::Degradation;

/// The picture of a variant.
fn degradation(variant: &str) -> Result<Degradation, String> {
    let standard = Degradation::standard(2.0);
    Ok(match variant {
        "w1" => Degradation::standard(1.0),
        "w2" => standard,
        "w3" => Degradation::standard(3.0),
        "w4" => Degradation::standard(4.0),
        "light-on-dark" => Degradation { light_on_dark: true, ..standard },
        "pencil" => Degradation { pencil: true, ..standard },
        "shading" => Degradation { shading: true, ..standard },
        "pencil-shading" => Degradation { pencil: true, shading: true, ..standard },
        other => return Err(format!("unknown variant {other}")),
    })
}

fn polylines(sketch: &Sketch) -> Vec<Vec<DVec2>> {
    sketch.strokes.iter().map(|s| s.points_px.clone()).collect()
}

#[derive(Default)]
struct Summary {
    chamfers: Vec<f64>,
    precision_deltas: Vec<f64>,
    train_deltas: Vec<f64>,
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m, x| m.max(x.abs()))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let arg =
        |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let meshes = common::list_arg(&args, "--meshes", &["spot", "teapot", "fandisk"]);
    let seeds: Vec<u64> = common::list_arg(&args, "--seeds", &["101", "102", "103", "104"])
        .iter()
        .map(|s| s.parse())
        .collect::<Result<_, _>>()?;
    let variants = common::list_arg(
        &args,
        "--variants",
        &["w1", "w2", "w3", "w4", "light-on-dark", "pencil", "shading"],
    );
    let train = args.iter().any(|a| a == "--train");
    let train_variants = common::list_arg(&args, "--train-variants", &["w2", "pencil"]);
    let threads: usize = arg("--threads").map(|v| v.parse()).transpose()?.unwrap_or(2);
    let gallery = arg("--gallery");
    let limits = SketchLimits::default();
    let params = MatchParams::default();

    println!(
        "| mesh | seed | variant | strokes (vector → raster) | binarization | line width px | \
         chamfer / diag | at 0.5 px | precision vector → raster | train view ratio vector → raster | ms |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    let mut summaries: Vec<(String, Summary)> =
        variants.iter().map(|v| (v.clone(), Summary::default())).collect();
    for mesh_name in &meshes {
        let mesh = common::load_mesh(mesh_name);
        let camera = common::framed(&mesh, common::SQUARE_1024, DVec3::new(0.6, 0.4, 1.0));
        let surface = Surface::new(mesh, SurfaceParams::default());
        let norm = surface.mesh.normalization;
        let contours = extract_default_contours(&surface, &camera)?;
        let (l, diag) = (contours.spacing_px, camera.diag_px());
        let field = DeviationField::preset("mixed").ok_or("no mixed preset")?.calibrated(
            &contours,
            &camera,
            &norm,
            DeviationField::PAPER_DEVIATION_NORM,
        );
        for &seed in &seeds {
            let synthetic =
                synthesize(&contours, &camera, &norm, &field, &SynthParams::default(), seed);
            let original = polylines(&synthetic.sketch);
            let targets = synthetic.targets(&contours);
            let precision = |sketch: &Sketch| {
                score_matching(&match_contours(&contours, sketch, &params), &targets, 1.5 * l)
                    .precision
            };
            let train_ratio = |sketch: &Sketch| -> Result<f64, Box<dyn std::error::Error>> {
                let config = TrainConfig { seed, threads, ..TrainConfig::default() };
                let trained = train_from_sketch(
                    &surface,
                    "report",
                    &camera,
                    sketch,
                    &config,
                    &regularize_with_kept_ranges,
                    &mut |_| ControlFlow::Continue(()),
                )?;
                let deviated =
                    curves_only(render_deviated(&trained.model, &contours, &camera, &norm));
                Ok(chamfer(&deviated, &original, l, diag).unwrap_or(f64::NAN)
                    / chamfer(&contours.polylines(), &original, l, diag).unwrap_or(f64::NAN))
            };
            let vector_precision = precision(&synthetic.sketch);
            let mut vector_train: Option<f64> = None;
            for (variant, summary) in &mut summaries {
                let d = degradation(variant)?;
                let file = raster::degraded_file(&synthetic.sketch, &d, seed);
                let started = Instant::now();
                let (vectorized, found) = vectorize_raster(&file, &limits, &CancelFlag::never())?;
                let ms = started.elapsed().as_secs_f64() * 1e3;
                let c = chamfer(&polylines(&vectorized), &original, l, diag).unwrap_or(f64::NAN);
                let fine =
                    chamfer(&polylines(&vectorized), &original, 0.5, diag).unwrap_or(f64::NAN);
                let raster_precision = precision(&vectorized);
                summary.chamfers.push(c);
                summary.precision_deltas.push(raster_precision - vector_precision);
                let train_text = if train && train_variants.contains(variant) {
                    let v = match vector_train {
                        Some(v) => v,
                        None => *vector_train.insert(train_ratio(&synthetic.sketch)?),
                    };
                    let r = train_ratio(&vectorized)?;
                    summary.train_deltas.push(r - v);
                    format!("{v:.3} → {r:.3}")
                } else {
                    "–".into()
                };
                println!(
                    "| {mesh_name} | {seed} | {variant} | {} → {} | {:?} | {:.2} | {c:.2e} | {fine:.2e} | \
                     {vector_precision:.3} → {raster_precision:.3} | {train_text} | {ms:.0} |",
                    synthetic.sketch.strokes.len(),
                    vectorized.strokes.len(),
                    found.binarization,
                    found.line_width_px,
                );
                if let Some(dir) = &gallery
                    && mesh_name == "spot"
                    && seed == seeds[0]
                    && variant == "pencil"
                {
                    write_gallery(dir, &synthetic.sketch, seed, &vectorized)?;
                }
            }
        }
    }
    println!();
    println!(
        "| variant | sketches | chamfer / diag mean | max | precision change mean | max |abs| | \
         train view ratio change mean | max |abs| |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- |");
    for (variant, s) in &summaries {
        let train = if s.train_deltas.is_empty() {
            "– | –".to_string()
        } else {
            format!("{:+.3} | {:.3}", mean(&s.train_deltas), max_abs(&s.train_deltas))
        };
        println!(
            "| {variant} | {} | {:.2e} | {:.2e} | {:+.3} | {:.3} | {train} |",
            s.chamfers.len(),
            mean(&s.chamfers),
            s.chamfers.iter().fold(0.0f64, |m, &c| m.max(c)),
            mean(&s.precision_deltas),
            max_abs(&s.precision_deltas),
        );
    }
    Ok(())
}

/// A picture pair for the book (docs/sketches.md): spot drawn in pencil on shaded paper (JPEG 60), and its
/// vectorization as SVG.
fn write_gallery(
    dir: &str,
    sketch: &Sketch,
    seed: u64,
    _: &Sketch,
) -> Result<(), Box<dyn std::error::Error>> {
    let d = Degradation { pencil: true, shading: true, ..Degradation::standard(2.0) };
    let file = raster::degraded_file(sketch, &d, seed);
    let (vectorized, _) = vectorize_raster(&file, &SketchLimits::default(), &CancelFlag::never())?;
    std::fs::create_dir_all(dir)?;
    std::fs::write(format!("{dir}/raster-input.jpg"), &file)?;
    std::fs::write(format!("{dir}/raster-vectorized.svg"), vectorized.to_svg("black", 1.5))?;
    Ok(())
}
