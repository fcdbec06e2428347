//! From a (mesh, sketch, camera) pair to a stored model: the function the CLI's `train`
//! and the service's training jobs both call.
//!
//! Stages: analytic contours in the training camera → matching to the strokes → Adam on
//! the five losses ("initial") → self-augmentation rounds (SPEC §7, paper §4.5): the object
//! turned about its own up axis, its analytic contours paired with the current
//! model's regularized render as known correspondences, and the model retrained on the
//! original pair plus those (`augmentation.rounds[0]`, `[1]`, …) → metrics (SPEC §9) → metadata.
//!
//! Regularization lives in the render layer, above this one, so the caller passes it in.

use std::ops::ControlFlow;

use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use super::camera_refinement::{CameraFreedom, CameraRefinement, rotation_between_deg};
use super::data::{PairSamples, TrainingTensors, term_counts};
use super::mlp::MlpConfig;
use super::model::DeviationModel;
use super::model_file::{FORMAT_VERSION, ModelMetadata};
use super::train::{
    LossTerms, LossWeights, OptimConfig, Progress, Stage, TrainError, optimise,
    optimise_with_cameras,
};
use crate::cancel::CancelFlag;
use crate::geometry::contours::{ContourParams, Contours, extract_contours};
use crate::geometry::fitting::pose::Subject;
use crate::geometry::metrics::{chamfer, roughness};
use crate::geometry::surface::Surface;
use crate::io::camera::Camera;
use crate::io::sketch::Sketch;
use crate::matching::{MatchParams, match_contours};

/// Everything that configures a training run (the `--config` JSON; every field optional).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Seeds the initial weights and every stage's sampling: the same seed trains the same model.
    pub seed: u64,
    /// libtorch intra-op threads (0: leave libtorch's default).
    pub threads: usize,
    /// The network's architecture.
    pub mlp: MlpConfig,
    /// Weights of the five loss terms.
    pub weights: LossWeights,
    /// The global deviation's stage, before the initial one, when the model has a global
    /// part ([`MlpConfig::global_deviation`](super::mlp::MlpConfig::global_deviation)): the
    /// affine part fitted alone to the sketch, so that the low-order trend is its and the
    /// network learns what is left.
    pub global: OptimConfig,
    /// The initial stage, on the sketch alone.
    pub initial: OptimConfig,
    /// Matching of the contours to the strokes.
    pub matching: MatchParams,
    /// Contour extraction (sample spacing `l`, short curves).
    pub contours: ContourParams,
    /// Self-augmentation after the initial stage.
    pub augmentation: AugmentationConfig,
    /// Fitted cameras ([`PairInput::camera_freedom`]) refined by the training objective
    /// first; given cameras never move.
    pub camera_refinement: CameraRefinementConfig,
}

/// How fitted cameras are refined by the training objective before the initial stage
/// ([`crate::learning::camera_refinement`]): `rounds` stages `camera_refinement` as long as
/// the initial stage, each training a model with the cameras moving, then drawing and
/// matching the contours again in the moved cameras.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraRefinementConfig {
    /// Whether fitted cameras are refined at all.
    pub enabled: bool,
    /// Refinement stages (each as long as the initial stage).
    pub rounds: usize,
    /// Adam's initial learning rate for the cameras' motions (radians and object radii per
    /// step), on the initial stage's schedule.
    pub learning_rate: f64,
    /// Whether the pairs whose field of view may move ([`CameraFreedom::PoseAndFov`]: fitted
    /// jointly from several sketches) refine it, inside the fit's interval (one zoom shared
    /// by all of them); `false` refines their pose only.
    pub fov: bool,
    /// Adam's initial learning rate for the log of that zoom (the focal length's factor),
    /// on the same schedule (the zoom shares the motions' Adam, scaled by this over
    /// `learning_rate`, so with `learning_rate` 0 nothing moves).
    pub fov_learning_rate: f64,
}

impl Default for CameraRefinementConfig {
    fn default() -> Self {
        Self { enabled: true, rounds: 2, learning_rate: 2e-3, fov: true, fov_learning_rate: 5e-3 }
    }
}

/// Self-augmentation rounds (SPEC §7). The paper uses ±5° then ±10° in 1° steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AugmentationConfig {
    /// Whether the rounds run at all.
    pub enabled: bool,
    /// The rounds, in order: `augmentation.rounds[0]`, `[1]`, …
    pub rounds: Vec<AugmentationRound>,
    /// A round is skipped when its rotated views already agree with the model's own
    /// regularized renders of them: when their [`RoundRecord::disagreement_norm`] (the
    /// mean distance from the model's render to the round's targets, image diagonals) is
    /// below this. Such a round's targets are where the model already draws, so retraining
    /// on them is a fixed point (see docs/learning-quality.md). 0: every round runs.
    pub skip_below_norm: f64,
}

/// One self-augmentation round: rotated views paired with the current model's renders, then
/// a stage of training on them and the originals.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AugmentationRound {
    /// Azimuths from `-range_deg` to `range_deg`…
    pub range_deg: f64,
    /// …every `step_deg` (0° is the original pair, not repeated).
    pub step_deg: f64,
    /// Confidence `α` of the augmented targets, 1 by default (the paper's known
    /// correspondences). Below 1 the shape term keeps a weight `1 − α + ε` on the augmented
    /// views (eq. 9), so the priors act there too; measured on seed 1 (0.5, 0.2) that
    /// pulls the drawing toward the analytic one and worsens every view.
    pub target_confidence: f64,
    /// The original pairs' share of the data term in this round, in (0, 1). Default 0.5:
    /// the sketch counts as much as all augmented views together, so the only real
    /// evidence is not diluted 10–20× by the model's own renders (measured on seed 1: the
    /// training view then no longer loses from augmentation). `null`: every target
    /// sample counts alike, the paper's literal "original plus augmented data".
    pub original_share: Option<f64>,
    /// Rotated views each iteration trains on beside the original pairs: the round's views
    /// are shuffled once and taken this many at a time, in turn, their items scaled so
    /// that each iteration is an unbiased estimate of the full batch's objective
    /// ([`TrainingTensors::batch`]). `null`: every view in every iteration (the full
    /// batch, as the paper describes it; ~10× the work of one view).
    pub views_per_iteration: Option<usize>,
    /// The round's stage of training.
    pub optim: OptimConfig,
}

impl Default for AugmentationRound {
    fn default() -> Self {
        Self {
            range_deg: 5.0,
            step_deg: 1.0,
            target_confidence: 1.0,
            original_share: Some(0.5),
            views_per_iteration: Some(DEFAULT_VIEWS_PER_ITERATION),
            optim: OptimConfig { iterations: 200, ..OptimConfig::default() },
        }
    }
}

/// [`AugmentationRound::views_per_iteration`]'s default.
pub const DEFAULT_VIEWS_PER_ITERATION: usize = 1;
/// [`AugmentationConfig::skip_below_norm`]'s default: 5e-4 of the diagonal, 0.7 px at
/// 1024². Chosen on the tuning seed (`examples/learning_report.rs --seeds 1`, every mesh and
/// field, with and without slips): the rounds measured 0.6–4.7e-4 and changed the novel
/// views by noise only (±30° within 0.02 either way per run, 0.004 per mesh), so they are skipped
/// where the model's drawing needs no more regularization than that.
pub const DEFAULT_SKIP_BELOW_NORM: f64 = 5e-4;

impl Default for AugmentationConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            rounds: vec![
                AugmentationRound::default(),
                AugmentationRound { range_deg: 10.0, ..AugmentationRound::default() },
            ],
            skip_below_norm: DEFAULT_SKIP_BELOW_NORM,
        }
    }
}

impl AugmentationRound {
    /// The azimuths of this round, without 0.
    pub fn azimuths_deg(&self) -> Vec<f64> {
        if !(self.step_deg > 0.0) || !(self.range_deg > 0.0) {
            return Vec::new();
        }
        let n = (self.range_deg / self.step_deg).floor() as i64;
        (-n..=n).filter(|&k| k != 0).map(|k| k as f64 * self.step_deg).collect()
    }
}

/// Restores the analytic topology of a deviated drawing (the render layer's regularization):
/// per curve, the range of its samples that survive (overshoots are trimmed) and their
/// regularized positions.
pub type Regularizer<'a> =
    &'a dyn Fn(&Contours, &[Vec<DVec2>]) -> Vec<(std::ops::Range<usize>, Vec<DVec2>)>;

/// The regularizer that changes nothing (tests of learning alone).
pub fn no_regularization(
    _: &Contours,
    deviated: &[Vec<DVec2>],
) -> Vec<(std::ops::Range<usize>, Vec<DVec2>)> {
    deviated.iter().map(|c| (0..c.len(), c.clone())).collect()
}

/// Just the curves of a regularized drawing (a [`Regularizer`]'s output), without the
/// sample ranges they kept.
pub fn curves_only(regularized: Vec<(std::ops::Range<usize>, Vec<DVec2>)>) -> Vec<Vec<DVec2>> {
    regularized.into_iter().map(|(_, c)| c).collect()
}

/// [`TrainConfig::global`]'s default: the affine part's 60 numbers need a larger step than
/// the network's weights, and few iterations (each costs no pass through the network).
pub fn default_global_stage() -> OptimConfig {
    OptimConfig { iterations: 200, learning_rate: 2e-3, ..OptimConfig::default() }
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            seed: 1,
            threads: 0,
            mlp: MlpConfig::default(),
            weights: LossWeights::default(),
            global: default_global_stage(),
            initial: OptimConfig::default(),
            matching: MatchParams::default(),
            contours: ContourParams::default(),
            augmentation: AugmentationConfig::default(),
            camera_refinement: CameraRefinementConfig::default(),
        }
    }
}

impl TrainConfig {
    /// The camera-refinement stages a training runs (each as long as the initial stage)
    /// when its cameras are `fitted`.
    pub fn refinement_stages(&self, fitted: bool) -> usize {
        let refines = fitted
            && self.camera_refinement.enabled
            && self.mlp.kind == super::mlp::ModelKind::Deviation3d;
        if refines { self.camera_refinement.rounds } else { 0 }
    }
}

/// Metrics of a model in its training view (SPEC §9).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrainingMetrics {
    /// chamfer(analytic, sketch), fraction of the image diagonal.
    pub chamfer_analytic: f64,
    /// chamfer(deviated, sketch).
    pub chamfer_deviated: f64,
    /// chamfer_deviated / chamfer_analytic.
    pub alignment_ratio: f64,
    /// Roughness of the deviated curves over that of the analytic ones (1: as smooth).
    pub smoothness_ratio: f64,
    /// Contour samples with a matched stroke.
    pub matched_samples: usize,
    /// Contour samples in the training view.
    pub contour_samples: usize,
    /// Wall time of the whole training, seconds.
    pub training_seconds: f64,
}

/// A trained model with what it was trained on.
pub struct TrainedModel {
    /// The trained model.
    pub model: DeviationModel,
    /// What the `.hpm` file records about it.
    pub metadata: ModelMetadata,
    /// Its metrics in the (first) training view.
    pub metrics: TrainingMetrics,
    /// What each self-augmentation round measured and whether it ran.
    pub augmentation: Vec<RoundRecord>,
    /// The camera each pair trained in: its input camera, refined when it was fitted
    /// ([`PairInput::camera_freedom`]).
    pub cameras: Vec<Camera>,
}

/// What a self-augmentation round found before it trained, and what it did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoundRecord {
    /// The round's stage name (`augmentation.rounds[0]`, …).
    pub stage: String,
    /// Rotated views (of every pair) the round made targets of.
    pub views: usize,
    /// Mean distance from the model's render of those views to their regularized targets,
    /// image diagonals: how far the round would pull the model.
    pub disagreement_norm: f64,
    /// Whether the round trained (`false`: skipped, its disagreement below
    /// [`AugmentationConfig::skip_below_norm`]).
    pub trained: bool,
    /// Seconds the round took, its views' renders included.
    pub seconds: f64,
}

/// One (mesh, camera, sketch) pair to learn from. `sketch` must already live in `camera`'s
/// image (see `Sketch::fit_to_image`); `mesh_id` identifies the mesh file.
#[derive(Clone, Copy)]
pub struct PairInput<'a> {
    /// The mesh, prepared.
    pub surface: &'a Surface,
    /// The mesh file's id (SHA-256 of its bytes, hex), recorded in the model's metadata.
    pub mesh_id: &'a str,
    /// The camera the sketch was drawn in.
    pub camera: &'a Camera,
    /// The artist's sketch, in the camera's image.
    pub sketch: &'a Sketch,
    /// What of `camera` the training objective may refine
    /// ([`TrainConfig::camera_refinement`]): nothing when it was given.
    pub camera_freedom: CameraFreedom,
}

/// Trains a deviation model on one pair.
pub fn train_from_sketch(
    surface: &Surface,
    mesh_id: &str,
    camera: &Camera,
    sketch: &Sketch,
    config: &TrainConfig,
    regularize: Regularizer,
    progress: &mut dyn FnMut(&Progress) -> ControlFlow<()>,
) -> Result<TrainedModel, TrainError> {
    train_from_pairs(
        &[PairInput { surface, mesh_id, camera, sketch, camera_freedom: CameraFreedom::Given }],
        config,
        regularize,
        progress,
    )
}

/// What one pair contributes: its drawing, matching and samples.
struct Prepared<'a> {
    input: PairInput<'a>,
    contours: Contours,
    samples: PairSamples,
    matched: usize,
}

/// `inputs` with the cameras `refined` moved them to (all of them, or none yet).
fn moved_inputs<'a>(inputs: &[PairInput<'a>], refined: &'a [Camera]) -> Vec<PairInput<'a>> {
    inputs
        .iter()
        .enumerate()
        .map(|(i, input)| match refined.get(i) {
            Some(camera) => PairInput { camera, ..*input },
            None => *input,
        })
        .collect()
}

/// Draws each pair's contours in its camera and matches them to its sketch.
fn prepare<'a>(
    inputs: &[PairInput<'a>],
    config: &TrainConfig,
) -> Result<Vec<Prepared<'a>>, TrainError> {
    let mut prepared = Vec::with_capacity(inputs.len());
    for input in inputs {
        let normalization = input.surface.mesh.normalization;
        let contours =
            extract_contours(input.surface, input.camera, &config.contours, &CancelFlag::never())?;
        let matching = match_contours(&contours, input.sketch, &config.matching);
        let samples =
            PairSamples::from_matching(&contours, input.camera, &normalization, &matching);
        prepared.push(Prepared {
            input: *input,
            contours,
            samples,
            matched: matching.matched_count(),
        });
    }
    if prepared.is_empty() || prepared.iter().all(|p| p.matched == 0) {
        return Err(TrainError::NoTargets);
    }
    Ok(prepared)
}

/// The stage that refines the fitted cameras of `inputs` with a model trained alongside
/// (then dropped): the cameras moved.
fn refine_cameras(
    inputs: &[PairInput],
    config: &TrainConfig,
    progress: &mut dyn FnMut(&Progress) -> ControlFlow<()>,
) -> Result<Vec<Camera>, TrainError> {
    let prepared = prepare(inputs, config)?;
    let samples: Vec<PairSamples> = prepared.iter().map(|p| p.samples.clone()).collect();
    let subject = Subject::of(inputs[0].surface);
    let cameras: Vec<(&Camera, CameraFreedom)> = inputs
        .iter()
        .map(|i| match i.camera_freedom {
            CameraFreedom::PoseAndFov { .. } if !config.camera_refinement.fov => {
                (i.camera, CameraFreedom::Pose)
            }
            freedom => (i.camera, freedom),
        })
        .collect();
    let lengths: Vec<usize> = samples.iter().map(PairSamples::len).collect();
    let rates = &config.camera_refinement;
    let zoom_rate = rates.fov_learning_rate / rates.learning_rate.max(1e-12);
    let refinement =
        CameraRefinement::new(&cameras, subject.center, subject.radius, &lengths, zoom_rate);
    let mut model = DeviationModel::new(config.mlp, config.seed);
    optimise_with_cameras(
        &mut model,
        &[TrainingTensors::new(&samples)],
        Some((&refinement, config.camera_refinement.learning_rate)),
        &config.weights,
        &config.initial,
        &Stage::camera_refinement(),
        progress,
    )?;
    let plain: Vec<&Camera> = inputs.iter().map(|i| i.camera).collect();
    Ok(refinement.refined(&plain))
}

/// What the refinement rounds left: the last round's cameras (empty: the inputs' own), not
/// yet drawn in, and the ones before them, which were.
struct RefinementRounds {
    last: Vec<Camera>,
    before: Vec<Camera>,
    kept: usize,
}

impl RefinementRounds {
    /// Runs `rounds` rounds, each `round` moving the cameras the last one left. A round
    /// starts by drawing and matching in them; when that finds every match lost
    /// (`NoTargets`: moved off the drawing), the round that moved them is undone, so the
    /// refinement never fails a training the fitted cameras could run.
    fn run(
        rounds: usize,
        mut round: impl FnMut(&[Camera]) -> Result<Vec<Camera>, TrainError>,
    ) -> Result<Self, TrainError> {
        let mut done = Self { last: Vec::new(), before: Vec::new(), kept: 0 };
        for r in 0..rounds {
            match round(&done.last) {
                Ok(cameras) => {
                    done.before = std::mem::replace(&mut done.last, cameras);
                    done.kept += 1;
                }
                // The inputs' own cameras have no targets: that is the training's error.
                Err(TrainError::NoTargets) if r > 0 => {
                    done.last = std::mem::take(&mut done.before);
                    done.kept -= 1;
                    break;
                }
                Err(e) => return Err(e),
            }
        }
        Ok(done)
    }

    /// `draw` (drawing and matching) in the last round's cameras, or, when they lost every
    /// match, in the ones before (that round undone): the cameras drawn in, the rounds kept
    /// and what `draw` made.
    fn draw_in<'c, T>(
        &'c self,
        draw: impl Fn(&'c [Camera]) -> Result<T, TrainError>,
    ) -> Result<(&'c [Camera], usize, T), TrainError> {
        match draw(&self.last) {
            Err(TrainError::NoTargets) if self.kept > 0 => {
                Ok((&self.before, self.kept - 1, draw(&self.before)?))
            }
            drawn => Ok((&self.last, self.kept, drawn?)),
        }
    }
}

/// Trains one model on several pairs (SPEC §7: multi-pair training). Each pair's mesh is
/// normalized on its own; the model's metadata (default mesh, training camera) and
/// metrics are those of the first pair, with every pair's metrics listed too.
pub fn train_from_pairs(
    inputs: &[PairInput],
    config: &TrainConfig,
    regularize: Regularizer,
    progress: &mut dyn FnMut(&Progress) -> ControlFlow<()>,
) -> Result<TrainedModel, TrainError> {
    if config.threads > 0 {
        tch::set_num_threads(config.threads as i32);
    }
    let started = std::time::Instant::now();
    let fitted = inputs.iter().any(|i| i.camera_freedom.is_refined());
    let rounds = RefinementRounds::run(config.refinement_stages(fitted), |cameras| {
        refine_cameras(&moved_inputs(inputs, cameras), config, progress)
    })?;
    let (refined, rounds_kept, prepared) =
        rounds.draw_in(|cameras| prepare(&moved_inputs(inputs, cameras), config))?;
    let originals: Vec<PairSamples> = prepared.iter().map(|p| p.samples.clone()).collect();
    let initial_batch = [TrainingTensors::new(&originals)];
    let mut model = new_model(config, &originals, &initial_batch, progress)?;
    optimise(
        &mut model,
        &initial_batch,
        &config.weights,
        &config.initial,
        &Stage::initial(),
        progress,
    )?;
    model.mlp.fit_global_to_residual();
    let mut records = Vec::new();
    if config.augmentation.enabled {
        for (r, round) in config.augmentation.rounds.iter().enumerate() {
            let round_started = std::time::Instant::now();
            let stage = Stage::augmentation_round(r);
            let mut views = RoundViews::default();
            for p in &prepared {
                views.add(&p.input, &model, round, &config.contours, regularize)?;
            }
            let (disagreement_norm, augmented) = (views.disagreement_norm(), views.pairs);
            let view_count = augmented.len();
            let trained = disagreement_norm >= config.augmentation.skip_below_norm;
            if trained {
                let batches = round_batches(&originals, augmented, round, &stage, model.seed);
                optimise(&mut model, &batches, &config.weights, &round.optim, &stage, progress)?;
                model.mlp.fit_global_to_residual();
            } else if progress(&Progress {
                stage: stage.name(),
                iteration: 0,
                iterations: 0,
                loss: LossTerms::default(),
            })
            .is_break()
            {
                return Err(TrainError::Cancelled);
            }
            records.push(RoundRecord {
                stage: stage.name().to_string(),
                views: view_count,
                disagreement_norm,
                trained,
                seconds: round_started.elapsed().as_secs_f64(),
            });
        }
    }
    let seconds = started.elapsed().as_secs_f64();
    let per_pair: Vec<TrainingMetrics> =
        prepared.iter().map(|p| pair_metrics(&model, p, regularize, seconds)).collect();
    let first = &prepared[0];
    let metrics = per_pair[0];
    let metadata = ModelMetadata {
        format_version: FORMAT_VERSION,
        crate_version: env!("CARGO_PKG_VERSION").to_string(),
        mlp: config.mlp,
        normalization: first.input.surface.mesh.normalization,
        up_axis: first.input.surface.mesh.up,
        training_camera: first.input.camera.to_json(),
        mesh_id: first.input.mesh_id.to_string(),
        config: serde_json::to_value(config).unwrap_or(serde_json::Value::Null),
        metrics: serde_json::json!({
            "training_view": metrics,
            "pairs": per_pair,
            "augmentation": records,
            "camera_refinement": refined
                .iter()
                .zip(inputs)
                .map(|(camera, input)| {
                    serde_json::json!({
                        "rotation_deg": rotation_between_deg(input.camera, camera),
                        "fov_y_deg": camera.fov_y_deg(),
                        "rounds_kept": rounds_kept,
                    })
                })
                .collect::<Vec<_>>(),
        }),
        camera_fit: None,
        other_views: Vec::new(),
        warnings: Vec::new(),
    };
    let cameras = prepared.iter().map(|p| p.input.camera.clone()).collect();
    Ok(TrainedModel { model, metadata, metrics, augmentation: records, cameras })
}

/// A model for `pairs` (`batch`: their tensors, the initial stage's): its support set from
/// their matched samples, and its global part fitted alone first (stage `global`) when it
/// has one.
fn new_model(
    config: &TrainConfig,
    pairs: &[PairSamples],
    batch: &[TrainingTensors],
    progress: &mut dyn FnMut(&Progress) -> ControlFlow<()>,
) -> Result<DeviationModel, TrainError> {
    let mut model = DeviationModel::new(config.mlp, config.seed);
    let matched: Vec<DVec3> = pairs
        .iter()
        .flat_map(|p| p.points_norm.iter().zip(&p.alpha).filter(|(_, a)| **a > 0.0))
        .map(|(p, _)| *p)
        .collect();
    model.set_support(&matched);
    if config.mlp.has_trained_global() && config.global.iterations > 0 {
        model.fit_global_alone(|model| {
            optimise(model, batch, &config.weights, &config.global, &Stage::global(), progress)
        })?;
    }
    Ok(model)
}

/// A self-augmentation round's rotated views: their pairs, the model's regularized render
/// of each as its targets, and how far those targets are from the model's own render.
#[derive(Default)]
pub struct RoundViews {
    /// One pair per rotated view.
    pub pairs: Vec<PairSamples>,
    /// Summed distance from the model's render to the targets, image diagonals.
    distance_norm: f64,
    /// Targets in all views.
    targets: usize,
}

impl RoundViews {
    /// Adds `input`'s rotated views for `round`, drawn by `model`.
    pub fn add(
        &mut self,
        input: &PairInput,
        model: &DeviationModel,
        round: &AugmentationRound,
        contours: &ContourParams,
        regularize: Regularizer,
    ) -> Result<(), TrainError> {
        let normalization = input.surface.mesh.normalization;
        for azimuth in round.azimuths_deg() {
            let view = input.camera.with_view_offset(
                azimuth,
                0.0,
                normalization.center(),
                input.surface.mesh.up.vector(),
            );
            let analytic = extract_contours(input.surface, &view, contours, &CancelFlag::never())?;
            let drawn = model.deviate(&analytic, &view, &normalization);
            let targets = regularize(&analytic, &drawn);
            let (distance_px, n) = distance_to_targets(&drawn, &targets);
            self.distance_norm += distance_px / view.diag_px();
            self.targets += n;
            self.pairs.push(PairSamples::from_targets(
                &analytic,
                &view,
                &normalization,
                &targets,
                round.target_confidence,
            ));
        }
        Ok(())
    }

    /// [`RoundRecord::disagreement_norm`]: the mean distance per target (0 without any).
    pub fn disagreement_norm(&self) -> f64 {
        if self.targets > 0 { self.distance_norm / self.targets as f64 } else { 0.0 }
    }
}

/// Summed distance (pixels) from a drawing's samples to the targets a regularizer made of
/// them, and how many targets there are.
fn distance_to_targets(
    drawn: &[Vec<DVec2>],
    targets: &[(std::ops::Range<usize>, Vec<DVec2>)],
) -> (f64, usize) {
    let (mut distance, mut n) = (0.0, 0usize);
    for (curve, (kept, points)) in drawn.iter().zip(targets) {
        for (i, target) in kept.clone().zip(points) {
            if let Some(p) = curve.get(i) {
                distance += p.distance(*target);
                n += 1;
            }
        }
    }
    (distance, n)
}

/// The batches a round's iterations cycle through (see
/// [`AugmentationRound::views_per_iteration`]): the original pairs, their data term given
/// the round's `original_share`, in every batch; the augmented ones shuffled (seeded by the
/// stage and `model_seed`) and taken `views_per_iteration` at a time, scaled by the number
/// of batches so that each batch estimates the full objective; one full batch when every
/// view is taken at once.
pub fn round_batches(
    originals: &[PairSamples],
    augmented: Vec<PairSamples>,
    round: &AugmentationRound,
    stage: &Stage,
    model_seed: u64,
) -> Vec<TrainingTensors> {
    let mut pairs = originals.to_vec();
    pairs.extend(augmented);
    if let Some(share) = round.original_share {
        share_data_term(&mut pairs, originals.len(), share);
    }
    let (original, augmented) = pairs.split_at(originals.len());
    let per_batch = round.views_per_iteration.unwrap_or(augmented.len()).max(1);
    if per_batch >= augmented.len() {
        return vec![TrainingTensors::new(&pairs)];
    }
    let counts = term_counts(&pairs);
    let mut order: Vec<&PairSamples> = augmented.iter().collect();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(stage.view_order_seed(model_seed)));
    let chunks: Vec<&[&PairSamples]> = order.chunks(per_batch).collect();
    let scale = chunks.len() as f64;
    chunks
        .iter()
        .map(|views| {
            let batch: Vec<(&PairSamples, f64)> = original
                .iter()
                .map(|p| (p, 1.0))
                .chain(views.iter().map(|&p| (p, scale)))
                .collect();
            TrainingTensors::batch(&batch, counts)
        })
        .collect()
}

/// Weights the first `originals` pairs' data term so they carry `share` of the total
/// confidence (the rest being the augmented pairs').
fn share_data_term(pairs: &mut [PairSamples], originals: usize, share: f64) {
    let (original, augmented) = pairs.split_at_mut(originals.min(pairs.len()));
    let (o, a) = (data_confidence(original), data_confidence(augmented));
    if o > 0.0 && a > 0.0 && share > 0.0 && share < 1.0 {
        let scale = share / (1.0 - share) * a / o;
        original.iter_mut().for_each(|p| p.data_weight *= scale);
    }
}

/// The pairs' summed confidence as the data term weighs it.
fn data_confidence(pairs: &[PairSamples]) -> f64 {
    pairs.iter().map(|p| p.alpha.iter().sum::<f64>() * p.data_weight).sum()
}

/// SPEC §9 metrics of the model on one pair's training view (regularized render).
fn pair_metrics(
    model: &DeviationModel,
    p: &Prepared,
    regularize: Regularizer,
    training_seconds: f64,
) -> TrainingMetrics {
    let (l, diag) = (p.contours.spacing_px, p.input.camera.diag_px());
    let strokes: Vec<Vec<DVec2>> =
        p.input.sketch.strokes.iter().map(|s| s.points_px.clone()).collect();
    let analytic = p.contours.polylines();
    let deviated = curves_only(regularize(
        &p.contours,
        &model.deviate(&p.contours, p.input.camera, &p.input.surface.mesh.normalization),
    ));
    let chamfer_analytic = chamfer(&analytic, &strokes, l, diag).unwrap_or(f64::NAN);
    let chamfer_deviated = chamfer(&deviated, &strokes, l, diag).unwrap_or(f64::NAN);
    let rough_analytic = roughness(&analytic);
    TrainingMetrics {
        chamfer_analytic,
        chamfer_deviated,
        alignment_ratio: chamfer_deviated / chamfer_analytic,
        smoothness_ratio: if rough_analytic > 0.0 {
            roughness(&deviated) / rough_analytic
        } else {
            1.0
        },
        matched_samples: p.matched,
        contour_samples: p.contours.sample_count(),
        training_seconds,
    }
}

/// Cross-view consistency (SPEC §9, paper §5): render with `model` at `angle_deg`, learn a
/// new model from that render as if it were a sketch, render the original view with the
/// new model, and measure the chamfer distance (image diagonals) to `model`'s own render
/// of the original view. Small means the deviation is a consistent function of the shape,
/// not of the view.
pub fn cross_view_consistency(
    model: &DeviationModel,
    surface: &Surface,
    camera: &Camera,
    angle_deg: f64,
    config: &TrainConfig,
    regularize: Regularizer,
) -> Result<f64, TrainError> {
    let normalization = surface.mesh.normalization;
    let rotated =
        camera.with_view_offset(angle_deg, 0.0, normalization.center(), surface.mesh.up.vector());
    let at_angle = extract_contours(surface, &rotated, &config.contours, &CancelFlag::never())?;
    let strokes =
        curves_only(regularize(&at_angle, &model.deviate(&at_angle, &rotated, &normalization)));
    let sketch = Sketch {
        image: Some(rotated.image),
        strokes: strokes
            .into_iter()
            .filter(|s| s.len() >= 2)
            .map(|points_px| crate::io::sketch::Stroke { points_px })
            .collect(),
    };
    let relearned = train_from_sketch(
        surface,
        "consistency",
        &rotated,
        &sketch,
        config,
        regularize,
        &mut |_| ControlFlow::Continue(()),
    )?;
    let original = extract_contours(surface, camera, &config.contours, &CancelFlag::never())?;
    let reference =
        curves_only(regularize(&original, &model.deviate(&original, camera, &normalization)));
    let again = curves_only(regularize(
        &original,
        &relearned.model.deviate(&original, camera, &normalization),
    ));
    Ok(chamfer(&again, &reference, original.spacing_px, camera.diag_px()).unwrap_or(f64::NAN))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::camera::ImageSize;

    fn pair(targets: usize, alpha: f64) -> PairSamples {
        PairSamples {
            image: ImageSize { width: 10, height: 10 },
            points_norm: vec![DVec3::ZERO; targets],
            clip: vec![glam::DVec4::ONE; targets],
            // A gently bending curve, so every inner sample makes a shape triplet.
            analytic_px: (0..targets).map(|i| DVec2::new(i as f64, 0.1 * (i * i) as f64)).collect(),
            target_px: vec![DVec2::ONE; targets],
            alpha: vec![alpha; targets],
            data_weight: 1.0,
            curves: vec![std::ops::Range { start: 0, end: targets }],
        }
    }

    /// A camera whose eye is at `x` on the x axis, so rounds can be told apart.
    fn camera_at(x: f64) -> Camera {
        let image = ImageSize { width: 10, height: 10 };
        Camera::look_at(image, DVec3::new(x, 0.0, 5.0), DVec3::ZERO, DVec3::Y, 30.0).unwrap()
    }

    /// Each round moves the eye by 1 and loses the drawing from round `lose_at` on (`None`:
    /// never): the rounds kept, and the eye the training draws in.
    fn run(rounds: usize, lose_at: Option<usize>) -> Result<(usize, f64), TrainError> {
        let eye_x = |cameras: &[Camera]| match cameras.first().map(Camera::eye) {
            Some(crate::io::camera::Eye::Point(p)) => p.x,
            _ => 0.0,
        };
        // Drawing and matching in cameras with the eye at `lose_at` or beyond finds nothing.
        let draw = |cameras: &[Camera]| {
            let x = eye_x(cameras);
            if lose_at.is_some_and(|r| x > r as f64 - 0.5) {
                Err(TrainError::NoTargets)
            } else {
                Ok(x)
            }
        };
        // A round first draws and matches in the cameras it starts from.
        let done =
            RefinementRounds::run(rounds, |cameras| Ok(vec![camera_at(draw(cameras)? + 1.0)]))?;
        let (_, kept, x) = done.draw_in(draw)?;
        Ok((kept, x))
    }

    #[test]
    fn refinement_rounds_undo_the_round_that_lost_the_drawing() {
        let close = |(kept, x): (usize, f64), want: (usize, f64)| {
            assert_eq!(kept, want.0);
            assert!((x - want.1).abs() < 1e-9, "eye at {x}, want {}", want.1);
        };
        close(run(3, None).unwrap(), (3, 3.0));
        // Round 2's cameras (eye at 2) lose it: round 3 finds out, round 2 is undone.
        close(run(3, Some(2)).unwrap(), (1, 1.0));
        // The last round's cameras lose it: found out before the training uses them.
        close(run(3, Some(3)).unwrap(), (2, 2.0));
        close(run(0, None).unwrap(), (0, 0.0));
        // The inputs' own cameras have nothing to learn from: the training's error stays,
        // refined or not.
        assert!(matches!(run(2, Some(0)), Err(TrainError::NoTargets)));
        assert!(matches!(run(0, Some(0)), Err(TrainError::NoTargets)));
    }

    #[test]
    fn the_original_pairs_get_their_share_of_the_data_term() {
        // Two originals (part-confident matches), ten augmented views.
        let mut pairs = vec![pair(40, 0.5), pair(60, 0.8)];
        pairs.extend((0..10).map(|_| pair(100, 1.0)));
        share_data_term(&mut pairs, 2, 0.5);
        let (o, a) = (data_confidence(&pairs[..2]), data_confidence(&pairs[2..]));
        assert!((o / (o + a) - 0.5).abs() < 1e-12, "share {}", o / (o + a));
        assert_eq!(
            pairs[0].data_weight, pairs[1].data_weight,
            "the originals keep their relative weights"
        );
        assert!(pairs[2..].iter().all(|p| p.data_weight == 1.0));
        share_data_term(&mut pairs, 2, 0.25);
        let (o, a) = (data_confidence(&pairs[..2]), data_confidence(&pairs[2..]));
        assert!((o / (o + a) - 0.25).abs() < 1e-12, "share {}", o / (o + a));
    }

    /// The shape of `pair`, with targets moved per sample so that every view differs.
    fn view(targets: usize, shift: f64) -> PairSamples {
        let mut p = pair(targets, 1.0);
        p.target_px = (0..targets).map(|i| DVec2::new(shift * i as f64, 0.3 * shift)).collect();
        p
    }

    #[test]
    fn round_batches_cycle_to_the_full_batch_objective() {
        use crate::learning::losses::{data_loss, shape_loss, slope_loss};
        let originals = vec![pair(30, 0.6)];
        let augmented: Vec<PairSamples> =
            (0..7).map(|v| view(20 + 3 * v, 0.5 + v as f64)).collect();
        // Each term of a drawing that depends on the samples alone (the same in any batch).
        let terms = |t: &TrainingTensors| -> [f64; 3] {
            let drawn = (&t.analytic * 0.7 + &t.target * 0.3) * (&t.analytic + 1.0);
            [
                data_loss(&drawn, &t.target, &t.alpha, &t.counts).double_value(&[]),
                shape_loss(&drawn, &t.triplets).double_value(&[]),
                slope_loss(&drawn, &t.edges).double_value(&[]),
            ]
        };
        let round = |views_per_iteration| AugmentationRound {
            views_per_iteration,
            ..AugmentationRound::default()
        };
        let stage = Stage::augmentation_round(0);
        let full = round_batches(&originals, augmented.clone(), &round(None), &stage, 1);
        assert_eq!(full.len(), 1);
        let expected = terms(&full[0]);
        for per_batch in [1, 2, 3] {
            let batches =
                round_batches(&originals, augmented.clone(), &round(Some(per_batch)), &stage, 1);
            assert_eq!(batches.len(), augmented.len().div_ceil(per_batch));
            let mut mean = [0.0; 3];
            for b in &batches {
                assert!(b.len > 30, "the originals and at least one view");
                for (m, t) in mean.iter_mut().zip(terms(b)) {
                    *m += t / batches.len() as f64;
                }
            }
            for (name, (m, e)) in ["data", "shape", "slope"].iter().zip(mean.iter().zip(expected)) {
                assert!(
                    (m - e).abs() <= 1e-5 * e.abs(),
                    "{name}, {per_batch} per batch: {m} vs {e}"
                );
                assert!(e > 0.0, "{name} is not trivially zero");
            }
        }
        let one = round_batches(&originals, augmented.clone(), &round(Some(7)), &stage, 1);
        assert_eq!(one.len(), 1, "as many views as there are: the full batch");
    }

    #[test]
    fn a_pairs_data_weight_scales_its_data_term_only() {
        let mut weighted = pair(5, 0.5);
        weighted.data_weight = 3.0;
        let plain = TrainingTensors::new(&[pair(5, 0.5)]);
        let t = TrainingTensors::new(&[weighted]);
        let values = |x: &tch::Tensor| Vec::<f32>::try_from(x.flatten(0, -1)).unwrap_or_default();
        assert_eq!(values(&t.alpha), vec![1.5; 5], "data term: α × weight");
        assert_eq!(
            values(&t.triplets.weight),
            values(&plain.triplets.weight),
            "shape term: 1 − α + ε, unweighted"
        );
        assert_eq!(values(&t.triplets.weight).len(), 3, "one triplet per inner sample");
        assert!(values(&t.triplets.weight).iter().all(|w| (w - 0.501).abs() < 1e-6));
    }
}
