//! Renders land in the picture (issue 12): another mesh is placed where the training mesh
//! was (any scale or origin in its file), `placement=file` keeps the file's coordinates, a
//! turn turns it, and a model that throws points behind the eye or far off the image has
//! those points cut, never emitted.

use std::ops::ControlFlow;

use human_perspective::api::{self, Placement, RenderFormat, ViewRequest, render_view};
use human_perspective::cancel::CancelFlag;
use human_perspective::geometry::contours::extract_default_contours;
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::mesh::{Mesh, MeshLimits};
use human_perspective::learning::mlp::MlpConfig;
use human_perspective::learning::model::{DeviationModel, MAX_RENDER_EXTENT_IMAGES};
use human_perspective::learning::pipeline::TrainConfig;
use human_perspective::learning::train::OptimConfig;
use human_perspective::render::drawing::RenderLayers;
use human_perspective::synth::{DeviationField, SynthParams, synthesize};
use serde_json::Value;

use crate::common;

/// A spot model (quickly trained on a synthetic sketch) and its training camera.
fn spot_model() -> api::LoadedModel {
    let obj = std::fs::read(common::mesh_path("spot")).unwrap();
    let surface = common::surface("spot");
    let camera =
        common::framed(&surface.mesh, common::SQUARE_1024, glam::DVec3::new(0.6, 0.4, 1.0));
    let contours = extract_default_contours(&surface, &camera).unwrap();
    let field = DeviationField::preset("height-scale").unwrap();
    let sketch = synthesize(
        &contours,
        &camera,
        &surface.mesh.normalization,
        &field,
        &SynthParams::default(),
        1,
    )
    .sketch;
    let config = TrainConfig {
        initial: OptimConfig { iterations: 150, ..OptimConfig::default() },
        augmentation: human_perspective::learning::pipeline::AugmentationConfig {
            enabled: false,
            ..Default::default()
        },
        threads: 2,
        ..TrainConfig::default()
    };
    let views = [api::TrainingView { camera: &camera, sketch: &sketch, fit: None }];
    let out = api::train_model(&obj, &surface, &views, &config, &mut |_| ControlFlow::Continue(()))
        .unwrap();
    api::load_model(&out.hpm, &MeshLimits::default()).unwrap()
}

/// `model`'s JSON render of `surface`, placed so, in `camera`'s training view.
fn render_json(
    model: &DeviationModel,
    surface: &Surface,
    camera: &human_perspective::io::camera::Camera,
    training: &human_perspective::io::mesh::Normalization,
    placement: Placement,
) -> Value {
    let view = ViewRequest {
        camera,
        azimuth_deg: 0.0,
        elevation_deg: 0.0,
        layers: RenderLayers::parse("deviated").unwrap(),
        format: RenderFormat::Json,
        sketch: None,
        placement,
        training,
        training_up: Default::default(),
    };
    let text = render_view(model, surface, &view, &CancelFlag::never()).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// The rendered points (JSON) and the share inside the image.
fn render_points(
    model: &api::LoadedModel,
    surface: &Surface,
    placement: Placement,
) -> (Vec<[f64; 2]>, f64) {
    let (camera, training) = (&model.training_camera, &model.metadata.normalization);
    let json = render_json(&model.model, surface, camera, training, placement);
    let points: Vec<[f64; 2]> = json["curves"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|c| {
            c["points"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()])
        })
        .collect();
    let image = model.training_camera.image;
    let inside = points
        .iter()
        .filter(|p| {
            p[0] >= 0.0 && p[1] >= 0.0 && p[0] <= image.width as f64 && p[1] <= image.height as f64
        })
        .count();
    let share = if points.is_empty() { 0.0 } else { inside as f64 / points.len() as f64 };
    (points, share)
}

/// `mesh` moved and scaled the way another modelling tool might have saved it.
fn rescaled(mesh: &Mesh, scale: f64, offset: glam::DVec3) -> Surface {
    let positions = mesh.positions.iter().map(|p| *p * scale + offset).collect();
    let moved =
        Mesh::from_triangles(positions, mesh.triangles.clone(), &MeshLimits::default()).unwrap();
    Surface::new(moved, SurfaceParams::default())
}

#[test]
fn a_spot_model_draws_every_shipped_mesh_inside_the_image() {
    let model = spot_model();
    for name in common::MESHES {
        let surface = common::surface(name);
        let (points, share) = render_points(&model, &surface, Placement::default());
        assert!(points.len() > 100, "{name}: {} points", points.len());
        assert!(share >= 0.95, "{name}: {:.1}% of the points inside the image", 100.0 * share);
    }
    // The cow's file is modelled at another scale and origin: in the file's coordinates
    // (as renders were before placement) little of it lands in the image.
    let cow = common::surface("cow");
    let (_, in_file) = render_points(&model, &cow, Placement::File);
    assert!(in_file < 0.5, "the file placement is not the training one: {in_file}");
    // Placement does not care how the file is scaled or where it sits.
    let far = rescaled(&cow.mesh, 250.0, glam::DVec3::new(1e4, -3e3, 77.0));
    let (_, share) = render_points(&model, &far, Placement::default());
    assert!(share >= 0.95, "a moved and scaled cow: {share}");
}

#[test]
fn a_turn_turns_the_placed_mesh_and_points3d_stay_in_the_file() {
    let model = spot_model();
    let cow = common::surface("cow");
    let straight = render_points(&model, &cow, Placement::default()).0;
    let turned =
        render_points(&model, &cow, Placement::Training { yaw_deg: 90.0, pitch_deg: 0.0 }).0;
    let extent = |pts: &[[f64; 2]]| {
        let xs = pts.iter().map(|p| p[0]);
        xs.clone().fold(f64::MIN, f64::max) - xs.fold(f64::MAX, f64::min)
    };
    // The cow faces +x: seen from the side it is long, turned 90° it is seen end-on.
    assert!(
        (extent(&straight) / extent(&turned) - 1.0).abs() > 0.2,
        "a 90° turn changes the drawing: {} vs {}",
        extent(&straight),
        extent(&turned)
    );
    // points3d are the cow file's points.
    let turn = Placement::Training { yaw_deg: 90.0, pitch_deg: 0.0 };
    let (camera, training) = (&model.training_camera, &model.metadata.normalization);
    let json = render_json(&model.model, &cow, camera, training, turn);
    let (lo, hi) = cow
        .mesh
        .positions
        .iter()
        .fold((glam::DVec3::MAX, glam::DVec3::MIN), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
    for curve in json["curves"].as_array().unwrap() {
        for p in curve["points3d"].as_array().unwrap() {
            let p = glam::DVec3::new(
                p[0].as_f64().unwrap(),
                p[1].as_f64().unwrap(),
                p[2].as_f64().unwrap(),
            );
            assert!(
                p.cmpge(lo - 1e-6).all() && p.cmple(hi + 1e-6).all(),
                "{p} outside the cow file's box"
            );
        }
    }
    assert!(Placement::parse(Some("file"), Some("90"), ["placement", "turn_deg"]).is_err());
    assert!(Placement::parse(Some("sideways"), None, ["placement", "turn_deg"]).is_err());
    assert!(Placement::parse(None, Some("90,x"), ["placement", "turn_deg"]).is_err());
    assert_eq!(
        Placement::parse(None, Some("30, -10"), ["placement", "turn_deg"]).unwrap(),
        Placement::Training { yaw_deg: 30.0, pitch_deg: -10.0 }
    );
}

#[test]
fn an_extreme_model_has_its_unbounded_points_cut_not_emitted() {
    // Random large weights: D(p) far from the identity, `w` near zero or negative in places
    // and points thrown far off the image.
    let model =
        DeviationModel::new(MlpConfig { hidden_layers: 2, width: 32, ..MlpConfig::default() }, 4);
    // Drawn from our own generator: libtorch's is global, and tests train in parallel.
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(4);
    tch::no_grad(|| {
        let mut variables: Vec<_> = model.vs.variables().into_iter().collect();
        variables.sort_by(|a, b| a.0.cmp(&b.0));
        for (_, mut t) in variables {
            let values: Vec<f32> = (0..t.numel())
                .map(|_| rand::RngExt::random_range(&mut rng, -4.0f32..4.0))
                .collect();
            let wild = tch::Tensor::from_slice(&values).view(t.size().as_slice());
            t.copy_(&wild);
        }
    });
    let surface = common::surface("spot");
    let camera =
        common::framed(&surface.mesh, common::SQUARE_1024, glam::DVec3::new(0.6, 0.4, 1.0));
    let contours = extract_default_contours(&surface, &camera).unwrap();
    let raw = model.deviate(&contours, &camera, &surface.mesh.normalization);
    let size = 1024.0 * MAX_RENDER_EXTENT_IMAGES;
    let wild = raw.iter().flatten().filter(|p| !(p.x.abs() < size && p.y.abs() < size)).count();
    assert!(wild > 0, "the extreme model throws points far off (else this test tests nothing)");
    let norm = &surface.mesh.normalization;
    let json = render_json(&model, &surface, &camera, norm, Placement::default());
    let (lo, hi) = (512.0 - 0.5 * size, 512.0 + 0.5 * size);
    for curve in json["curves"].as_array().unwrap() {
        for p in curve["points"].as_array().unwrap() {
            let (x, y) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
            assert!(x >= lo && x <= hi && y >= lo && y <= hi, "({x}, {y}) emitted");
        }
    }
}
