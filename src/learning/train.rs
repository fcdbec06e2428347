//! Optimisation (SPEC §7): Adam with a cosine learning-rate decay per stage, deterministic
//! for a seed, reporting progress and cancellable between iterations.

use std::ops::ControlFlow;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use tch::{Tensor, nn, nn::OptimizerConfig};

use super::camera_refinement::CameraRefinement;
use super::data::TrainingTensors;
use super::losses::{data_loss, depth_loss, shape_loss, slope_loss, smoothness_loss};
use super::mlp::{ModelKind, Viewport, project};
use super::model::DeviationModel;

/// Weights of the five loss terms.
///
/// The paper's weights are `w1..w5 = 0.001, 10, 1, 1, 1e-5`, but it leaves the terms'
/// normalizations unstated. With ours (means over samples, positions in image diagonals,
/// slope relative to edge length) those weights under-fit: on synthetic sketches of spot
/// the deviation barely leaves the analytic drawing (training-view chamfer ratio 0.63, ±15°
/// 0.49). The defaults keep the paper's ordering — shape above everything, priors above
/// data — with data ×10 and slope and smoothness ×0.1, chosen by measurement on seed 1
/// (`examples/learning_report.rs`): ratios 0.37 / 0.19 on the same case.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LossWeights {
    /// Weight of `L_data` (eq. 8), the sketch's pull.
    pub data: f64,
    /// Weight of `L_shape` (eq. 9), local shape preservation.
    pub shape: f64,
    /// Weight of `L_slope` (eq. 10), edges keeping their analytic direction.
    pub slope: f64,
    /// Weight of `L_S` (eq. 11), smoothness of `D` over normalized space.
    pub smoothness: f64,
    /// Weight of `L_depth` (eq. 12), depth order of sample pairs.
    pub depth: f64,
    /// Weight of the residual penalty (issue 29; models with a global part only): the mean
    /// squared residual `‖R(p̂)‖²` over the samples and the smoothness points, so that the
    /// low-order part carries what it can explain and the network only what it cannot.
    pub residual: f64,
}

impl Default for LossWeights {
    fn default() -> Self {
        Self { data: 0.01, shape: 10.0, slope: 0.1, smoothness: 0.1, depth: 1e-5, residual: 0.0 }
    }
}

impl LossWeights {
    /// The paper's weights, for comparison (see the type's docs).
    pub const PAPER: LossWeights = LossWeights {
        data: 0.001,
        shape: 10.0,
        slope: 1.0,
        smoothness: 1.0,
        depth: 1e-5,
        residual: 0.0,
    };
}

/// How one stage is optimised.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OptimConfig {
    /// Adam steps in the stage.
    pub iterations: usize,
    /// Adam's initial learning rate; it decays to `final_lr_factor` times this (cosine).
    pub learning_rate: f64,
    /// The learning rate at the stage's end, as a fraction of `learning_rate`.
    pub final_lr_factor: f64,
    /// σ of the smoothness weights, normalized object units.
    pub smoothness_sigma: f64,
    /// Anchors per iteration for `L_S`, half on contour samples, half uniform in the box.
    pub smoothness_pairs: usize,
    /// How far beyond the normalized box `[-1, 1]³` the uniform anchors of `L_S` reach
    /// (normalized units, each side): `D` kept smooth where other shapes and far views will
    /// ask for it, not only where the training mesh is.
    pub smoothness_margin_norm: f64,
    /// Random pairs per iteration for `L_depth`.
    pub depth_pairs: usize,
}

impl Default for OptimConfig {
    fn default() -> Self {
        Self {
            iterations: 600,
            learning_rate: 1e-4,
            final_lr_factor: 0.05,
            smoothness_sigma: 0.1,
            smoothness_pairs: 512,
            depth_pairs: 512,
            smoothness_margin_norm: 0.0,
        }
    }
}

/// The value of each loss term (unweighted) and the weighted total.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LossTerms {
    /// The weighted sum, the quantity minimised.
    pub total: f64,
    /// `L_data`.
    pub data: f64,
    /// `L_shape`.
    pub shape: f64,
    /// `L_slope`.
    pub slope: f64,
    /// `L_S` (0 for the 2D ablation).
    pub smoothness: f64,
    /// `L_depth` (0 for the 2D ablation).
    pub depth: f64,
    /// The residual penalty ([`LossWeights::residual`]; 0 when it is off).
    #[serde(default)]
    pub residual: f64,
}

/// Where training is, for progress reports. A stage reported once with `iterations` 0 was
/// skipped ([`Progress::is_skip`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Progress<'a> {
    /// The stage's name ([`Stage::name`]).
    pub stage: &'a str,
    /// Iterations done in the stage, from 1.
    pub iteration: usize,
    /// Iterations the stage has.
    pub iterations: usize,
    /// The loss terms of that iteration.
    pub loss: LossTerms,
}

impl Progress<'_> {
    /// Whether this reports a stage that was skipped: a self-augmentation round whose
    /// rotated views already agreed with the model (a stage that trains reports
    /// iterations from 1).
    pub fn is_skip(&self) -> bool {
        self.iterations == 0
    }
}

/// Evaluates all five terms on the training tensors.
fn losses(
    model: &DeviationModel,
    data: &TrainingTensors,
    cameras: Option<&CameraRefinement>,
    weights: &LossWeights,
    optim: &OptimConfig,
    rng: &mut ChaCha8Rng,
) -> (Tensor, LossTerms) {
    if model.config.kind == ModelKind::Offset2d {
        // The 2D ablation: offsets of the analytic image points; no 3D terms.
        let deviated = &data.analytic + model.mlp.offsets(&data.analytic);
        return TermTensors::image(&deviated, data).weighted(weights);
    }
    // Smoothness anchors: contour samples and uniform points of [-1, 1]³; partners nearby.
    // Sampled from our own seeded generator, not libtorch's global one, so that training
    // is deterministic even with other models training on other threads.
    let half = (optim.smoothness_pairs / 2).max(1);
    let indices = |rng: &mut ChaCha8Rng, n: usize| -> Tensor {
        let v: Vec<i64> = (0..n).map(|_| rng.random_range(0..data.len)).collect();
        Tensor::from_slice(&v)
    };
    let reach = 1.0 + optim.smoothness_margin_norm.max(0.0) as f32;
    let uniform = |rng: &mut ChaCha8Rng, n: usize| -> Tensor {
        let v: Vec<f32> = (0..n).map(|_| rng.random_range(-reach..reach)).collect();
        Tensor::from_slice(&v)
    };
    let normal = |rng: &mut ChaCha8Rng, n: usize| -> Tensor {
        // Box–Muller.
        let v: Vec<f32> = (0..n)
            .map(|_| {
                let (u1, u2) = (rng.random_range(f32::EPSILON..1.0f32), rng.random::<f32>());
                (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
            })
            .collect();
        Tensor::from_slice(&v)
    };
    let on_curves = indices(rng, half);
    let in_box = uniform(rng, half * 3).view([half as i64, 3]);
    let anchor = Tensor::cat(&[&data.points.index_select(0, &on_curves), &in_box], 0);
    let partner =
        &anchor + normal(rng, 2 * half * 3).view([2 * half as i64, 3]) * optim.smoothness_sigma;
    // One pass through the network for the samples, the anchors in the box and all
    // partners: half the kernel launches of two passes, on a larger (more efficient) matrix
    // product; the anchors on the curves are samples, whose `D` the pass has already.
    let (n, h) = (data.len, half as i64);
    let (all, residual) =
        model.mlp.matrices_and_residual(&Tensor::cat(&[&data.points, &in_box, &partner], 0));
    let d = all.narrow(0, 0, n);
    let d_anchor = Tensor::cat(&[d.index_select(0, &on_curves), all.narrow(0, n, h)], 0);
    let clip = match cameras {
        Some(cameras) => cameras.apply(&data.clip),
        None => data.clip.shallow_clone(),
    };
    let (px, depth) = project(&d, &clip, &Viewport { size_px: &data.size_px });
    let deviated = px / &data.diag;
    let image_terms = TermTensors::image(&deviated, data);
    let l_smooth = smoothness_loss(
        &d_anchor,
        &all.narrow(0, n + h, 2 * h),
        &anchor,
        &partner,
        optim.smoothness_sigma,
    );
    let pairs = optim.depth_pairs.max(1);
    let (a, b) = (indices(rng, pairs), indices(rng, pairs));
    let l_depth = depth_loss(&depth, &data.analytic_depth, &a, &b);
    // The residual penalty: the network's share of `Δ`, squared, over the same points.
    let l_residual = residual.filter(|_| weights.residual > 0.0).map(|r| {
        r.pow_tensor_scalar(2).sum_dim_intlist(1, false, tch::Kind::Float).mean(tch::Kind::Float)
    });
    TermTensors {
        smoothness: Some(l_smooth),
        depth: Some(l_depth),
        residual: l_residual,
        ..image_terms
    }
    .weighted(weights)
}

/// The loss terms as tensors, unweighted; the 2D ablation has no 3D terms (`None`), a model
/// without a global part no residual penalty.
struct TermTensors {
    data: Tensor,
    shape: Tensor,
    slope: Tensor,
    smoothness: Option<Tensor>,
    depth: Option<Tensor>,
    residual: Option<Tensor>,
}

impl TermTensors {
    /// The terms of the deviated image points alone (data, shape, slope).
    fn image(deviated: &Tensor, data: &TrainingTensors) -> Self {
        Self {
            data: data_loss(deviated, &data.target, &data.alpha, &data.counts),
            shape: shape_loss(deviated, &data.triplets),
            slope: slope_loss(deviated, &data.edges),
            smoothness: None,
            depth: None,
            residual: None,
        }
    }

    /// The weighted total (summed in the terms' order, data first) and every term's value.
    fn weighted(self, weights: &LossWeights) -> (Tensor, LossTerms) {
        let image =
            &self.data * weights.data + &self.shape * weights.shape + &self.slope * weights.slope;
        // Not `+=`: tch's is in place; the sum stays the one training always computed.
        let total = [
            (&self.smoothness, weights.smoothness),
            (&self.depth, weights.depth),
            (&self.residual, weights.residual),
        ]
        .into_iter()
        .fold(image, |total, (term, weight)| match term {
            Some(term) => total + term * weight,
            None => total,
        });
        let value = |t: &Option<Tensor>| t.as_ref().map_or(0.0, |t| t.double_value(&[]));
        let terms = LossTerms {
            total: total.double_value(&[]),
            data: self.data.double_value(&[]),
            shape: self.shape.double_value(&[]),
            slope: self.slope.double_value(&[]),
            smoothness: value(&self.smoothness),
            depth: value(&self.depth),
            residual: value(&self.residual),
        };
        (total, terms)
    }
}

/// Why training stopped early.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The progress callback returned `Break`.
    #[error("training was cancelled")]
    Cancelled,
    /// No training sample has a target (confidence > 0).
    #[error("no training samples have a target")]
    NoTargets,
    /// libtorch failed.
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    /// The loss became NaN or infinite.
    #[error("the loss became non-finite at {stage} iteration {iteration}")]
    Diverged {
        /// The stage's name.
        stage: String,
        /// The iteration (from 0) whose loss was not finite.
        iteration: usize,
    },
    /// A view's contours are over their sample budget (the training view or an augmented one).
    #[error("contours: {0}")]
    Contours(crate::geometry::contours::ContourError),
}

impl From<crate::geometry::contours::ContourError> for TrainError {
    fn from(e: crate::geometry::contours::ContourError) -> Self {
        match e {
            crate::geometry::contours::ContourError::Cancelled(_) => TrainError::Cancelled,
            other => TrainError::Contours(other),
        }
    }
}

/// A stage of training: its name in progress reports, jobs and logs — the path of its
/// settings in the training configuration (`initial`, `augmentation.rounds[0]`, …) — and
/// the key that seeds its per-iteration sampling.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Stage {
    name: String,
    seed_key: String,
}

impl Stage {
    /// The stage that refines fitted cameras with a model it then drops, before the
    /// initial stage (its own seed key, so the initial stage trains as it always did).
    pub fn camera_refinement() -> Self {
        Self { name: "camera_refinement".into(), seed_key: "camera_refinement".into() }
    }

    /// The global deviation's stage (issue 29): the affine part fitted alone, the residual
    /// network off, before the initial stage trains both.
    pub fn global() -> Self {
        Self { name: "global".into(), seed_key: "global".into() }
    }

    /// The initial stage, on the sketch alone.
    pub fn initial() -> Self {
        Self { name: "initial".into(), seed_key: "initial".into() }
    }

    /// Self-augmentation round `index` (from 0), set by `augmentation.rounds[index]`. Its
    /// seed key is the round's name from before stages were named after their settings
    /// (`augment-1`, …), so a seed trains the same model as it always did.
    pub fn augmentation_round(index: usize) -> Self {
        Self {
            name: format!("augmentation.rounds[{index}]"),
            seed_key: format!("augment-{}", index + 1),
        }
    }

    /// The stage's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    fn seed(&self, model_seed: u64) -> u64 {
        model_seed
            ^ self.seed_key.bytes().fold(0u64, |h, b| h.wrapping_mul(31).wrapping_add(b as u64))
    }

    /// Seeds the order in which the stage takes its views, apart from its sampling.
    pub(crate) fn view_order_seed(&self, model_seed: u64) -> u64 {
        self.seed(model_seed).rotate_left(32) ^ 0x9e37_79b9_7f4a_7c15
    }
}

/// Runs one stage of Adam. Iteration `i` trains on `batches[i % batches.len()]`: one batch
/// is the full batch; several are a stage's views in turn, each batch an unbiased estimate
/// of the whole stage's objective (see [`TrainingTensors::batch`]). `progress` is called
/// every iteration; returning `ControlFlow::Break` cancels.
pub fn optimise(
    model: &mut DeviationModel,
    batches: &[TrainingTensors],
    weights: &LossWeights,
    optim: &OptimConfig,
    stage: &Stage,
    progress: &mut dyn FnMut(&Progress) -> ControlFlow<()>,
) -> Result<LossTerms, TrainError> {
    optimise_with_cameras(model, batches, None, weights, optim, stage, progress)
}

/// [`optimise`], the cameras of the (one, full) batch's pairs moved with the model when
/// `cameras` is given (their own Adam from `cameras.1`, on the same schedule).
pub fn optimise_with_cameras(
    model: &mut DeviationModel,
    batches: &[TrainingTensors],
    cameras: Option<(&CameraRefinement, f64)>,
    weights: &LossWeights,
    optim: &OptimConfig,
    stage: &Stage,
    progress: &mut dyn FnMut(&Progress) -> ControlFlow<()>,
) -> Result<LossTerms, TrainError> {
    if !batches.iter().any(|b| b.alpha.gt(0.0).any().int64_value(&[]) != 0) {
        return Err(TrainError::NoTargets);
    }
    let mut opt = nn::Adam::default().build(&model.vs, optim.learning_rate)?;
    let mut camera_opt = match cameras {
        Some((c, rate)) => Some((nn::Adam::default().build(&c.vs, rate)?, rate)),
        None => None,
    };
    let cameras = cameras.map(|(c, _)| c);
    let mut last = LossTerms::default();
    let mut rng = ChaCha8Rng::seed_from_u64(stage.seed(model.seed));
    for (it, data) in (0..optim.iterations).zip(batches.iter().cycle()) {
        let t = it as f64 / optim.iterations.max(1) as f64;
        let lr = optim.learning_rate
            * (optim.final_lr_factor
                + (1.0 - optim.final_lr_factor) * 0.5 * (1.0 + (std::f64::consts::PI * t).cos()));
        opt.set_lr(lr);
        if let Some((camera_opt, rate)) = &mut camera_opt {
            camera_opt.set_lr(lr / optim.learning_rate * *rate);
            camera_opt.zero_grad();
        }
        let (total, terms) = losses(model, data, cameras, weights, optim, &mut rng);
        if !terms.total.is_finite() {
            return Err(TrainError::Diverged { stage: stage.name.clone(), iteration: it });
        }
        opt.backward_step(&total);
        if let Some((camera_opt, _)) = &mut camera_opt {
            camera_opt.step();
        }
        last = terms;
        if progress(&Progress {
            stage: &stage.name,
            iteration: it + 1,
            iterations: optim.iterations,
            loss: terms,
        })
        .is_break()
        {
            return Err(TrainError::Cancelled);
        }
    }
    Ok(last)
}
