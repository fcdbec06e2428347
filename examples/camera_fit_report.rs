//! Camera fitting on synthetic sketches (issue 12's table): for every mesh and seed, a random
//! true camera (direction anywhere on the sphere, roll within ±20°, field of view 20°–60°, one
//! case in four orthographic, the object filling 55–85% of the image and off centre by up to
//! 5%), the analytic drawing drawn by the synthetic artist through a calibrated deviation
//! field with the stroke degradations on, then `fit_camera` with the true camera hidden (the
//! projection kind is given, as `fit-camera --projection` takes it). A case succeeds when the
//! rotation error is ≤ 3°, the relative field-of-view error ≤ 15% (perspective) and the residual
//! ≤ 1.1× the true camera's.
//!
//! `cargo run --release --example camera_fit_report -- [--seeds 1,2,3,4,5,6,7,8]
//!  [--meshes spot,teapot,...] [--fields mixed,height-scale,...] [--deviation-norm X]
//!  [--params '{...}'] [--end-to-end]`
//! (`--deviation-norm`: the fields are calibrated to this chamfer / diagonal, default the
//! paper's average 7.75e-3; `--fields identity` draws with no deviation)
//! (`--params`: JSON overrides of `FitParams`' numbers: directions, rolls, refined,
//! max_evaluations, truncation_norm, sample_spacing_norm, initial_fov_deg)
//!
//! Tuning seeds: 1–8. Report seeds: 101–108 (docs/camera-fitting.md).
//!
//! `--real`: instead, fit every shipped mesh to every real human sketch in
//! `../shared/data/sketches` (they depict other objects: a check that real strokes end in
//! bounded time with a result or a clear error; DifferSketching files in an 800² image).
//!
//! `--end-to-end`: also train a model (the default configuration) with the true camera and
//! one with the fitted camera, and print both models' training-view ratio (chamfer of the
//! deviated training-view render to the sketch / chamfer of the true camera's analytic
//! drawing to the sketch: one denominator, so a fitted camera that explains part of the
//! deviation is not rewarded for it) and ±30° ratio (chamfer of the render at ±30° from the
//! model's own camera to the true artist's drawing at ±30° from the true camera / the true
//! camera's analytic drawing's, as the learning report measures novel views). Views turn the
//! object in its own frame (about its up axis, issue 25).
//!
//! Issue 25's field-of-view modes (perspective cases only make a difference):
//! `--fov-given`: the true field of view is given to the fit (`--fov`), only the pose is
//! fitted. `--joint DEG`: a second sketch by the same artist (the same field, attached to the
//! object) from the true camera turned by DEG about the object's up axis; both cameras are
//! fitted together with one field of view (`fit_cameras_jointly`), and the end-to-end models
//! learn from both sketches (the true one from both true cameras). Each row also says
//! whether the true field of view lies in the fit's `fov_interval_deg`. `--fit-style`: the
//! fits take a shared low-order style beside the cameras (`FitParams::fit_style`).

use std::time::Instant;

use glam::{DQuat, DVec3};
use human_perspective::cancel::CancelFlag;
use human_perspective::geometry::contours::extract_default_contours;
use human_perspective::geometry::fitting::pose::{Pose, Subject, rotation_angle_deg};
use human_perspective::geometry::fitting::{
    CameraFit, FitParams, InitialView, fit_camera, fit_cameras_jointly, residual,
};
use human_perspective::geometry::metrics::chamfer;
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::{Camera, ImageSize};
use human_perspective::io::sketch::Sketch;
use human_perspective::learning::camera_refinement::CameraFreedom;
use human_perspective::learning::pipeline::{PairInput, TrainConfig, train_from_pairs};
use human_perspective::render::regularize::{
    curves_only, regularize_with_kept_ranges, render_deviated,
};
use human_perspective::synth::{DeviationField, SynthParams, synthesize};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;

#[path = "../tests/common/mod.rs"]
mod common;

const IMAGE: ImageSize = ImageSize { width: 1024, height: 1024 };

/// The hidden camera of one case.
fn true_camera(
    surface: &Surface,
    rng: &mut ChaCha8Rng,
) -> Result<Camera, Box<dyn std::error::Error>> {
    let (center, radius) = surface.mesh.bounding_sphere();
    let z: f64 = rng.random_range(-1.0..1.0);
    let phi: f64 = rng.random_range(0.0..std::f64::consts::TAU);
    let r = (1.0 - z * z).sqrt();
    let from = DVec3::new(r * phi.cos(), z, r * phi.sin());
    let roll_deg: f64 = rng.random_range(-20.0..20.0);
    let orthographic = rng.random_bool(0.25);
    let fov_y_deg: f64 = rng.random_range(20.0..60.0);
    let fill: f64 = rng.random_range(0.55..0.85);
    let shift = [rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05)];
    let up_world = if from.cross(DVec3::Y).length() < 1e-3 { DVec3::Z } else { DVec3::Y };
    let forward = -from;
    let right = forward.cross(up_world).normalize();
    let up0 = right.cross(forward);
    let up = DQuat::from_axis_angle(forward, roll_deg.to_radians()) * up0;
    // The sphere's image radius is `fill` of half the image.
    let half = 0.5 * fill;
    let (eye, projection) = if orthographic {
        let half_height = radius / (2.0 * half);
        (
            center + from * 4.0 * radius,
            json!({"type": "orthographic", "half_height": half_height,
            "near": 2.0 * radius, "far": 6.0 * radius}),
        )
    } else {
        let t = (0.5 * fov_y_deg.to_radians()).tan();
        let distance = radius / (2.0 * half * t).atan().sin();
        (
            center + from * distance,
            json!({"type": "perspective", "fov_y_deg": fov_y_deg,
            "near": (distance - 1.5 * radius).max(0.05 * distance), "far": distance + 1.5 * radius}),
        )
    };
    // Off centre: look at a point beside the centre.
    let span = if orthographic {
        radius / (2.0 * half)
    } else {
        eye.distance(center) * (0.5 * fov_y_deg.to_radians()).tan()
    };
    let target = center - (right * shift[0] + up * shift[1]) * 2.0 * span;
    Ok(Camera::from_json(&json!({
        "image": {"width": IMAGE.width, "height": IMAGE.height},
        "view": {"eye": eye.to_array(), "target": target.to_array(), "up": up.to_array()},
        "projection": projection,
    }))?)
}

/// The training-view and ±30° ratios of a model trained on `views` (sketch, camera; the
/// first is the training view), see the module docs, against the artist's truth (`field`
/// in `truth`, the first view's true camera), and the paper's objective (the weighted loss
/// the first stage ends at, on the sketches alone): which camera the training itself prefers.
fn end_to_end(
    surface: &Surface,
    views: &[(&Sketch, &Camera)],
    truth: &Camera,
    field: &DeviationField,
    seed: u64,
    freedom: CameraFreedom,
) -> Result<(f64, f64, f64, Camera), Box<dyn std::error::Error>> {
    let norm = surface.mesh.normalization;
    let mut config = TrainConfig { seed, threads: 2, ..TrainConfig::default() };
    // `HP_REPORT_TRAIN_CONFIG`: JSON overrides of the training configuration (tuning).
    if let Ok(text) = std::env::var("HP_REPORT_TRAIN_CONFIG") {
        let mut value = serde_json::to_value(&config)?;
        common::merge_json(&mut value, serde_json::from_str(&text)?);
        config = serde_json::from_value(value)?;
    }
    let pairs: Vec<PairInput> = views
        .iter()
        .map(|(sketch, camera)| PairInput {
            surface,
            mesh_id: "report",
            camera,
            sketch,
            camera_freedom: freedom,
        })
        .collect();
    let mut objective = f64::NAN;
    let trained = train_from_pairs(&pairs, &config, &regularize_with_kept_ranges, &mut |p| {
        if p.stage == "initial" && p.iteration == p.iterations {
            objective = p.loss.total;
        }
        std::ops::ControlFlow::Continue(())
    })?;
    let sketch = views[0].0;
    // The model's own camera: the first view's, refined by the training when it was fitted.
    let camera = &Camera::from_json(&trained.metadata.training_camera)?;
    let model = &trained.model;
    let strokes: Vec<Vec<glam::DVec2>> =
        sketch.strokes.iter().map(|s| s.points_px.clone()).collect();
    let own = extract_default_contours(surface, camera)?;
    let analytic = extract_default_contours(surface, truth)?;
    let (l, diag) = (analytic.spacing_px, truth.diag_px());
    let deviated = curves_only(render_deviated(model, &own, camera, &norm));
    let train = chamfer(&deviated, &strokes, l, diag).unwrap_or(f64::NAN)
        / chamfer(&analytic.polylines(), &strokes, l, diag).unwrap_or(f64::NAN);
    let mut novel = 0.0;
    for az in [-30.0, 30.0] {
        let view = camera.with_view_offset(az, 0.0, norm.center(), surface.mesh.up.vector());
        let true_view = truth.with_view_offset(az, 0.0, norm.center(), surface.mesh.up.vector());
        let seen = extract_default_contours(surface, &view)?;
        let true_seen = extract_default_contours(surface, &true_view)?;
        let artist = field.drawing(&true_seen, &true_view, &norm);
        let render = curves_only(render_deviated(model, &seen, &view, &norm));
        novel += 0.5 * chamfer(&render, &artist, l, diag).unwrap_or(f64::NAN)
            / chamfer(&true_seen.polylines(), &artist, l, diag).unwrap_or(f64::NAN);
    }
    Ok((train, novel, objective, camera.clone()))
}

/// `--real`: every shipped mesh against every real sketch.
fn real_sketches(meshes: &[String]) -> Result<(), Box<dyn std::error::Error>> {
    let dir = format!("{}/../shared/data/sketches", env!("CARGO_MANIFEST_DIR"));
    let mut files: Vec<_> =
        std::fs::read_dir(&dir)?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    files.sort();
    println!("| sketch | mesh | result | residual | confidence | alternatives | seconds |");
    println!("| --- | --- | --- | --- | --- | --- | --- |");
    let mut times = Vec::new();
    for mesh_name in meshes {
        let surface = Surface::new(common::load_mesh(mesh_name), SurfaceParams::default());
        for file in &files {
            let name = file.file_name().and_then(|n| n.to_str()).unwrap_or("?").to_string();
            let sketch = match human_perspective::io::sketch::load_sketch(file, &Default::default())
            {
                Ok(s) => s,
                Err(e) => {
                    println!("| {name} | {mesh_name} | sketch refused: {e} | | | | |");
                    continue;
                }
            };
            let image = sketch.image.unwrap_or(ImageSize { width: 800, height: 800 });
            let started = Instant::now();
            let fit = human_perspective::api::fit_camera(
                &surface,
                sketch,
                Some(image),
                &FitParams::default(),
                &mut |_| {},
                &CancelFlag::never(),
            );
            let seconds = started.elapsed().as_secs_f64();
            times.push(seconds);
            match fit {
                Ok((fit, _)) => println!(
                    "| {name} | {mesh_name} | camera | {:.4} | {:.2} | {} | {seconds:.2} |",
                    fit.residual,
                    fit.confidence,
                    fit.alternatives.len()
                ),
                Err(e) => println!("| {name} | {mesh_name} | error: {e} | | | | {seconds:.2} |"),
            }
        }
    }
    times.sort_by(f64::total_cmp);
    println!(
        "\n{} fits, median {:.2} s, max {:.2} s",
        times.len(),
        percentile(&times, 0.5),
        percentile(&times, 1.0)
    );
    Ok(())
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let seeds: Vec<u64> =
        common::list_arg(&args, "--seeds", &["1", "2", "3", "4", "5", "6", "7", "8"])
            .iter()
            .map(|s| s.parse())
            .collect::<Result<_, _>>()?;
    let meshes = common::list_arg(&args, "--meshes", &common::MESHES);
    let fields =
        common::list_arg(&args, "--fields", &["mixed", "height-scale", "foreshortening", "twist"]);
    let deviation_norm: f64 = match args.iter().position(|a| a == "--deviation-norm") {
        Some(i) => args.get(i + 1).ok_or("--deviation-norm X")?.parse()?,
        None => DeviationField::PAPER_DEVIATION_NORM,
    };
    let mut base = FitParams::default();
    if let Some(i) = args.iter().position(|a| a == "--params") {
        let v: serde_json::Value = serde_json::from_str(args.get(i + 1).ok_or("--params JSON")?)?;
        let num = |k: &str| v.get(k).and_then(|x| x.as_f64());
        if let Some(x) = num("directions") {
            base.directions = x as usize;
        }
        if let Some(x) = num("rolls") {
            base.rolls = x as usize;
        }
        if let Some(x) = num("refined") {
            base.refined = x as usize;
        }
        if let Some(x) = num("max_evaluations") {
            base.max_evaluations = x as usize;
        }
        if let Some(x) = num("truncation_norm") {
            base.truncation_norm = x;
        }
        if let Some(x) = num("sample_spacing_norm") {
            base.sample_spacing_norm = x;
        }
        if let Some(x) = num("initial_fov_deg") {
            base.initial_fov_deg = x;
        }
    }
    if args.iter().any(|a| a == "--real") {
        return real_sketches(&meshes);
    }
    let fov_given = args.iter().any(|a| a == "--fov-given");
    // `--no-refinement`: the fitted cameras' models train without refining them (the
    // default refines them, as `train` and the service do with fitted cameras).
    let refine_fitted = !args.iter().any(|a| a == "--no-refinement");
    let joint_deg: Option<f64> = match args.iter().position(|a| a == "--joint") {
        Some(i) => Some(args.get(i + 1).ok_or("--joint DEG")?.parse()?),
        None => None,
    };
    println!(
        "| mesh | seed | field | true camera | rotation error | fov error | fov interval (truth) | \
         residual / true | seconds | success | true view among alternatives |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    let (mut times, mut successes, mut cases) = (Vec::new(), 0usize, 0usize);
    let mut covered: Vec<bool> = Vec::new();
    let mut fov_errors: Vec<f64> = Vec::new();
    // The field of view of the model's camera (refined when it was fitted free).
    let mut model_fov_errors: Vec<f64> = Vec::new();
    let mut per_mesh: Vec<(String, usize, usize)> = Vec::new();
    let mut end_to_end_rows: Vec<(f64, f64)> = Vec::new();
    let mut objective_ratios: Vec<f64> = Vec::new();
    for mesh_name in &meshes {
        let surface = Surface::new(common::load_mesh(mesh_name), SurfaceParams::default());
        let norm = surface.mesh.normalization;
        let (mut mesh_ok, mut mesh_cases) = (0, 0);
        for (k, &seed) in seeds.iter().enumerate() {
            let mut rng = ChaCha8Rng::seed_from_u64(seed * 1000 + mesh_name.len() as u64);
            let truth = true_camera(&surface, &mut rng)?;
            let contours = extract_default_contours(&surface, &truth)?;
            let field_name = &fields[k % fields.len()];
            let field = DeviationField::preset(field_name).ok_or("unknown field")?.calibrated(
                &contours,
                &truth,
                &norm,
                deviation_norm,
            );
            let sketch =
                synthesize(&contours, &truth, &norm, &field, &SynthParams::default(), seed).sketch;
            let up = surface.mesh.up.vector();
            let second = match joint_deg {
                Some(deg) => {
                    let camera = truth.with_view_offset(deg, 0.0, norm.center(), up);
                    let seen = extract_default_contours(&surface, &camera)?;
                    let params = SynthParams::default();
                    let drawn = synthesize(&seen, &camera, &norm, &field, &params, seed + 7).sketch;
                    Some((camera, drawn))
                }
                None => None,
            };
            let fit_style = args.iter().any(|a| a == "--fit-style");
            let mut params = FitParams { projection: truth.kind, seed, fit_style, ..base.clone() };
            if let (true, Some(fov)) = (fov_given, truth.fov_y_deg()) {
                params = params.with_fixed_fov(fov);
            }
            if args.iter().any(|a| a == "--from-truth") {
                // Diagnosis: where the refinement goes from the true camera.
                params.initial = Some(InitialView::Camera(Box::new(truth.clone())));
                params.initial_cone_deg = 5.0;
            }
            let started = Instant::now();
            let fits: Vec<CameraFit> = match &second {
                None => vec![fit_camera(
                    &surface,
                    &sketch,
                    IMAGE,
                    &params,
                    &mut |_| {},
                    &CancelFlag::never(),
                )?],
                Some((_, drawn)) => {
                    let sketches = [(&sketch, IMAGE), (drawn, IMAGE)];
                    fit_cameras_jointly(
                        &surface,
                        &sketches,
                        &params,
                        &mut |_| {},
                        &CancelFlag::never(),
                    )?
                    .fits
                }
            };
            let fit = &fits[0];
            let seconds = started.elapsed().as_secs_f64();
            let true_residual = residual(&surface, &sketch, &truth, &params, &CancelFlag::never())?;
            let subject = Subject { center: norm.center(), radius: 1.0 };
            let rot = |c: &Camera| Pose::of_camera(c, &subject).map(|p| p.rotation);
            let (Some(rt), Some(rf)) = (rot(&truth), rot(&fit.camera)) else {
                return Err("a camera does not see the object's centre".into());
            };
            let rotation_error = rotation_angle_deg(rt, rf);
            let fov_error = match (truth.fov_y_deg(), fit.camera.fov_y_deg()) {
                (Some(t), Some(f)) => Some((f - t).abs() / t),
                _ => None,
            };
            let ratio = fit.residual / true_residual;
            if let Some(e) = fov_error {
                fov_errors.push(e);
            }
            let ok = rotation_error <= 3.0 && fov_error.is_none_or(|e| e <= 0.15) && ratio <= 1.1;
            let among = fit
                .alternatives
                .iter()
                .any(|a| rot(&a.camera).is_some_and(|r| rotation_angle_deg(rt, r) <= 3.0));
            let described = match truth.fov_y_deg() {
                Some(f) => format!("perspective {f:.0}°"),
                None => "orthographic".into(),
            };
            let interval = fit.fov.as_ref().map(|f| f.interval_deg);
            let inside = match (truth.fov_y_deg(), interval) {
                (Some(t), Some([lo, hi])) => {
                    covered.push(t >= lo && t <= hi);
                    format!("{lo:.0}–{hi:.0}° ({})", if t >= lo && t <= hi { "in" } else { "out" })
                }
                _ => "–".into(),
            };
            println!(
                "| {mesh_name} | {seed} | {field_name} | {described} | {rotation_error:.2}° | {} | \
                 {inside} | {ratio:.3} | {seconds:.2} | {} | {} |",
                fov_error.map_or("–".into(), |e| format!("{:.1}%", e * 100.0)),
                if ok { "yes" } else { "**no**" },
                if ok {
                    "–"
                } else if among {
                    "yes"
                } else {
                    "no"
                },
            );
            if args.iter().any(|a| a == "--end-to-end") {
                let mut true_views = vec![(&sketch, &truth)];
                let mut fitted_views = vec![(&sketch, &fit.camera)];
                if let (Some((camera, drawn)), Some(fit2)) = (&second, fits.get(1)) {
                    true_views.push((drawn, camera));
                    fitted_views.push((drawn, &fit2.camera));
                }
                let (t_true, n_true, o_true, _) =
                    end_to_end(&surface, &true_views, &truth, &field, seed, CameraFreedom::Given)?;
                // The views' fits share one lens, so the first one's freedom is every one's.
                let fitted: Vec<_> = fits.iter().take(fitted_views.len()).map(Some).collect();
                let freedom = match CameraFreedom::of_fits(&fitted).first() {
                    Some(&freedom) if refine_fitted => freedom,
                    _ => CameraFreedom::Given,
                };
                let (t_fit, n_fit, o_fit, trained_camera) =
                    end_to_end(&surface, &fitted_views, &truth, &field, seed, freedom)?;
                let refined_error = rot(&trained_camera).map(|r| rotation_angle_deg(rt, r));
                let refined_fov = match (truth.fov_y_deg(), trained_camera.fov_y_deg()) {
                    (Some(t), Some(f)) => {
                        model_fov_errors.push((f - t).abs() / t);
                        format!(", field of view {:.1}% off", 100.0 * (f - t).abs() / t)
                    }
                    _ => String::new(),
                };
                println!(
                    "|  | end to end | training view: true camera {t_true:.3}, fitted {t_fit:.3} \
                     ({:+.3}) | ±30°: true {n_true:.3}, fitted {n_fit:.3} ({:+.3}) | objective / \
                     true {:.3} | model's camera {:.2}° from the truth{refined_fov} |  |  |  |  |  |",
                    t_fit - t_true,
                    n_fit - n_true,
                    o_fit / o_true,
                    refined_error.unwrap_or(f64::NAN),
                );
                end_to_end_rows.push((t_fit - t_true, n_fit - n_true));
                objective_ratios.push(o_fit / o_true);
                if args.iter().any(|a| a == "--objective-path") && second.is_none() {
                    // Diagnosis: the trained objective and the ±30° ratio on the way from
                    // the fitted pose to the true one (rotation slerped, image centre and
                    // scale interpolated, the lens the fitted one's).
                    let subject = Subject::of(&surface);
                    let (Some(from), Some(to)) =
                        (Pose::of_camera(&fit.camera, &subject), Pose::of_camera(&truth, &subject))
                    else {
                        return Err("a camera does not see the object's centre".into());
                    };
                    let mut path = Vec::new();
                    for t in [0.0, 0.25, 0.5, 0.75, 1.0] {
                        let pose = Pose {
                            rotation: from.rotation.slerp(to.rotation, t),
                            center_px: from.center_px.lerp(to.center_px, t),
                            scale_px: from.scale_px.powf(1.0 - t) * to.scale_px.powf(t),
                            lens: from.lens,
                        };
                        let camera = pose.camera(IMAGE, &subject)?;
                        let (_, n, o, _) = end_to_end(
                            &surface,
                            &[(&sketch, &camera)],
                            &truth,
                            &field,
                            seed,
                            CameraFreedom::Given,
                        )?;
                        path.push(format!("t={t}: objective {:.3}, ±30° {n:.3}", o / o_true));
                    }
                    println!("|  | objective path | {} |  |  |  |  |  |  |  |  |", path.join("; "));
                }
            }
            times.push(seconds);
            cases += 1;
            mesh_cases += 1;
            if ok {
                successes += 1;
                mesh_ok += 1;
            }
        }
        per_mesh.push((mesh_name.clone(), mesh_ok, mesh_cases));
    }
    times.sort_by(f64::total_cmp);
    println!();
    for (mesh, ok, n) in &per_mesh {
        println!("- {mesh}: {ok}/{n}");
    }
    println!(
        "\nsuccess {successes}/{cases} ({:.0}%), fit time median {:.2} s, p90 {:.2} s, max {:.2} s",
        100.0 * successes as f64 / cases.max(1) as f64,
        percentile(&times, 0.5),
        percentile(&times, 0.9),
        percentile(&times, 1.0)
    );
    if !covered.is_empty() {
        fov_errors.sort_by(f64::total_cmp);
        println!(
            "field of view: error median {:.1}%, within 15% in {}/{}; the truth inside the fit's \
             interval in {}/{}",
            100.0 * percentile(&fov_errors, 0.5),
            fov_errors.iter().filter(|e| **e <= 0.15).count(),
            fov_errors.len(),
            covered.iter().filter(|c| **c).count(),
            covered.len()
        );
    }
    if !model_fov_errors.is_empty() {
        model_fov_errors.sort_by(f64::total_cmp);
        println!(
            "the model's field of view (the fitted one refined): error median {:.1}%, within 15% \
             in {}/{}",
            100.0 * percentile(&model_fov_errors, 0.5),
            model_fov_errors.iter().filter(|e| **e <= 0.15).count(),
            model_fov_errors.len(),
        );
    }
    if !end_to_end_rows.is_empty() {
        objective_ratios.sort_by(f64::total_cmp);
        println!(
            "the paper's objective with the fitted cameras over the true ones: median {:.3}, \
             at most 1 (the training prefers the fitted cameras, or is indifferent) in {}/{}",
            percentile(&objective_ratios, 0.5),
            objective_ratios.iter().filter(|r| **r <= 1.0).count(),
            objective_ratios.len()
        );
        let n = end_to_end_rows.len() as f64;
        let worst =
            |f: fn(&(f64, f64)) -> f64| end_to_end_rows.iter().map(f).fold(f64::MIN, f64::max);
        println!(
            "end to end, fitted minus true camera: training view mean {:+.3} (worst {:+.3}), \
             ±30° mean {:+.3} (worst {:+.3})",
            end_to_end_rows.iter().map(|r| r.0).sum::<f64>() / n,
            worst(|r| r.0),
            end_to_end_rows.iter().map(|r| r.1).sum::<f64>() / n,
            worst(|r| r.1),
        );
    }
    Ok(())
}
