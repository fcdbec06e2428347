//! What a training configuration will cost before it runs: work (multiply-adds, and the
//! seconds they take here) and peak memory, from the architecture, the iterations of every
//! stage, the pairs sampled per iteration and the training view's contour samples. The
//! service refuses jobs over its budget with this estimate (issue 11: a few hundred bytes of
//! configuration must not hold a worker for days or exhaust memory).
//!
//! The model follows [`optimise`](super::train::optimise): per iteration, a stage sends its
//! contour samples (the training view's, times one plus the rotated views it takes per iteration) and the
//! smoothness anchors with their partners (`2·smoothness_pairs`, 3D models) forward and
//! backward through the MLP (≈ 3 forward passes), samples its pairs on the host, and takes
//! an Adam step over every parameter. Autograd keeps two `[points, width]` activations per
//! hidden layer (the linear output and its SiLU) until the backward pass; Adam keeps three
//! copies of the parameters beside them. The constants are calibrated on the development
//! machine with one libtorch thread by `examples/training_cost.rs`, which prints measured
//! against estimated seconds and peak memory for a range of configurations (re-run for
//! issue 16: estimates 1.0–4.4× the measured seconds, never under; every augmentation
//! round is assumed to run, since whether one is skipped is measured only during training).

use super::pipeline::TrainConfig;
use super::train::OptimConfig;

/// Multiply-adds per second of the MLP's forward and backward passes on one libtorch thread
/// (measured by `examples/training_cost.rs`).
pub const MULTIPLY_ADDS_PER_SECOND: f64 = 2.5e10;
/// Fixed cost of one Adam iteration (the loss graph's small tensors), seconds.
pub const SECONDS_PER_ITERATION: f64 = 5.0e-4;
/// Host-side cost of one sampled pair per iteration (random draws, index tensors, the depth
/// term), seconds.
pub const SECONDS_PER_SAMPLED_PAIR: f64 = 1.2e-7;
/// Fixed cost of one hidden layer per iteration (its kernels' dispatch, forward and
/// backward), seconds.
pub const SECONDS_PER_LAYER_ITERATION: f64 = 3.0e-4;
/// Per-point elementwise work besides the MLP (projection, losses), in multiply-adds.
const POINT_OVERHEAD_MULTIPLY_ADDS: f64 = 400.0;
/// Adam's elementwise work per parameter and iteration, in multiply-adds.
const ADAM_MULTIPLY_ADDS_PER_PARAMETER: f64 = 12.0;
/// Bytes a training sample holds outside the MLP (host pairs, tensors, loss terms).
const BYTES_PER_SAMPLE: f64 = 1024.0;
/// Float copies of each hidden activation alive at the backward pass's peak (saved linear
/// output and SiLU, and the gradients being formed).
const ACTIVATION_COPIES: f64 = 4.0;

/// The estimate for one configuration.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct TrainingCost {
    /// Contour samples of the training view the estimate assumed.
    pub training_samples: usize,
    /// Adam iterations in all stages.
    pub iterations: usize,
    /// Multiply-adds of the whole training (forward, backward, Adam).
    pub multiply_adds: f64,
    /// Estimated wall time on one libtorch thread of the development machine, seconds.
    pub seconds: f64,
    /// Estimated peak memory of the training itself (activations, Adam state, samples),
    /// bytes; libtorch's runtime comes on top.
    pub peak_memory_bytes: f64,
}

/// The most a training may cost; [`TrainingCost::check`] compares an estimate with it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainingBudget {
    /// Most estimated seconds ([`TrainingCost::seconds`]).
    pub max_seconds: f64,
    /// Most estimated peak memory, bytes.
    pub max_memory_bytes: f64,
}

impl TrainingBudget {
    /// No limit (the CLI's default).
    pub const UNLIMITED: TrainingBudget =
        TrainingBudget { max_seconds: f64::INFINITY, max_memory_bytes: f64::INFINITY };
}

/// One stage's share: its settings, the views each iteration's samples come from, and the
/// views rendered before it. A round is assumed to run (whether it is skipped is measured
/// only once the model exists).
fn stages(config: &TrainConfig, fitted: bool) -> Vec<(OptimConfig, usize, usize)> {
    let mut stages = vec![(config.initial, 1, 0); 1 + config.refinement_stages(fitted)];
    if config.mlp.has_trained_global() {
        // Counted as an initial iteration: an over-estimate (it skips the network).
        stages.push((config.global, 1, 0));
    }
    if config.augmentation.enabled {
        for round in &config.augmentation.rounds {
            let views = round.azimuths_deg().len();
            let per_iteration = round.views_per_iteration.unwrap_or(views).min(views);
            stages.push((round.optim, 1 + per_iteration, views));
        }
    }
    stages
}

/// Estimates the cost of training with `config` on a view of `training_samples` contour
/// samples (each augmented view is assumed to have as many). Call it only on configurations
/// [`check_train_config`](crate::api::check_train_config) accepts: the number of views is
/// bounded there.
pub fn estimate_training_cost(config: &TrainConfig, training_samples: usize) -> TrainingCost {
    estimate_training_cost_of(config, training_samples, false)
}

/// [`estimate_training_cost`] of a training whose cameras are `fitted` (then refined first:
/// [`TrainConfig::camera_refinement`]'s stages count too).
pub fn estimate_training_cost_of(
    config: &TrainConfig,
    training_samples: usize,
    fitted: bool,
) -> TrainingCost {
    let mlp = &config.mlp;
    let three_d = mlp.kind == super::mlp::ModelKind::Deviation3d;
    let forward = mlp.forward_multiply_adds() as f64;
    let parameters = mlp.parameter_count() as f64;
    let hidden_floats = (mlp.hidden_layers * mlp.width) as f64;
    let (mut multiply_adds, mut host_seconds, mut iterations) = (0.0, 0.0, 0usize);
    let mut peak_points = 0f64;
    let mut peak_samples = 0f64;
    for (optim, views, rendered) in stages(config, fitted) {
        let samples = (training_samples * views) as f64;
        // Anchors in the box and every anchor's partner (`optimise`; the anchors on the
        // curves are samples, already in the pass).
        let smoothness_points =
            if three_d { 3.0 * (optim.smoothness_pairs / 2).max(1) as f64 } else { 0.0 };
        let sampled_pairs = if three_d {
            2.0 * smoothness_points + 2.0 * optim.depth_pairs.max(1) as f64
        } else {
            0.0
        };
        let points = samples + smoothness_points;
        let per_iteration = points * (3.0 * forward + POINT_OVERHEAD_MULTIPLY_ADDS)
            + parameters * ADAM_MULTIPLY_ADDS_PER_PARAMETER;
        let n = optim.iterations as f64;
        multiply_adds += n * per_iteration;
        host_seconds += n
            * (SECONDS_PER_ITERATION
                + mlp.hidden_layers as f64 * SECONDS_PER_LAYER_ITERATION
                + sampled_pairs * SECONDS_PER_SAMPLED_PAIR);
        // Each augmented view is rendered once by the current model (a forward pass).
        multiply_adds += (training_samples * rendered) as f64 * forward;
        iterations = iterations.saturating_add(optim.iterations);
        if optim.iterations > 0 {
            peak_points = peak_points.max(points);
        }
        // Every rotated view's pair is held (and batched) for the whole round, whatever
        // share of them an iteration takes.
        peak_samples = peak_samples.max((training_samples * (1 + rendered)) as f64).max(samples);
    }
    let activations = 4.0 * ACTIVATION_COPIES * peak_points * hidden_floats.max(1.0);
    let adam = 4.0 * 4.0 * parameters;
    TrainingCost {
        training_samples,
        iterations,
        multiply_adds,
        seconds: multiply_adds / MULTIPLY_ADDS_PER_SECOND + host_seconds,
        peak_memory_bytes: activations + adam + BYTES_PER_SAMPLE * peak_samples,
    }
}

impl TrainingCost {
    /// `Err` with a message naming the estimate, the budget and every field of `config`
    /// that drives the cost, when the estimate is over `budget`.
    pub fn check(&self, config: &TrainConfig, budget: &TrainingBudget) -> Result<(), String> {
        let over_time = self.seconds > budget.max_seconds;
        let over_memory = self.peak_memory_bytes > budget.max_memory_bytes;
        if !over_time && !over_memory {
            return Ok(());
        }
        let mut over = Vec::new();
        if over_time {
            over.push(format!(
                "{} of work, more than the budget of {}",
                human_seconds(self.seconds),
                human_seconds(budget.max_seconds)
            ));
        }
        if over_memory {
            over.push(format!(
                "{} MiB of peak memory, more than the budget of {} MiB",
                (self.peak_memory_bytes / MIB).ceil(),
                (budget.max_memory_bytes / MIB).floor()
            ));
        }
        Err(format!(
            "the training is estimated at {} ({:.3e} multiply-adds over {} iterations); \
             the cost is driven by {}",
            over.join(" and "),
            self.multiply_adds,
            self.iterations,
            drivers(config, self.training_samples)
        ))
    }

    /// One line for logs and the CLI: seconds, multiply-adds and peak memory.
    pub fn summary(&self) -> String {
        format!(
            "estimated {} on one thread ({:.2e} multiply-adds, {} iterations, {} contour \
             samples), peak memory ~{:.0} MiB",
            human_seconds(self.seconds),
            self.multiply_adds,
            self.iterations,
            self.training_samples,
            self.peak_memory_bytes / MIB
        )
    }
}

const MIB: f64 = 1024.0 * 1024.0;

fn human_seconds(seconds: f64) -> String {
    if seconds < 120.0 {
        format!("{seconds:.1} s")
    } else if seconds < 7200.0 {
        format!("{:.1} min", seconds / 60.0)
    } else {
        format!("{:.1} h", seconds / 3600.0)
    }
}

/// The fields the estimate grows with, with their values.
fn drivers(config: &TrainConfig, training_samples: usize) -> String {
    let mut fields = vec![
        format!("mlp.width {}", config.mlp.width),
        format!("mlp.hidden_layers {}", config.mlp.hidden_layers),
    ];
    let stage = |fields: &mut Vec<String>, name: &str, optim: &OptimConfig| {
        fields.push(format!("{name}.iterations {}", optim.iterations));
        fields.push(format!("{name}.smoothness_pairs {}", optim.smoothness_pairs));
        fields.push(format!("{name}.depth_pairs {}", optim.depth_pairs));
    };
    if config.mlp.has_trained_global() {
        stage(&mut fields, "global", &config.global);
    }
    stage(&mut fields, "initial", &config.initial);
    if config.augmentation.enabled {
        for (k, round) in config.augmentation.rounds.iter().enumerate() {
            stage(&mut fields, &format!("augmentation.rounds[{k}].optim"), &round.optim);
            fields.push(match round.views_per_iteration {
                Some(n) => format!("augmentation.rounds[{k}].views_per_iteration {n}"),
                None => format!("augmentation.rounds[{k}].views_per_iteration null (all)"),
            });
        }
        let views: usize = config.augmentation.rounds.iter().map(|r| r.azimuths_deg().len()).sum();
        fields.push(format!("augmentation ({views} rotated views: range_deg / step_deg)"));
    }
    fields.push(format!(
        "{training_samples} contour samples of the training view (contours.sample_spacing_norm {})",
        config.contours.sample_spacing_norm
    ));
    fields.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learning::mlp::MlpConfig;

    #[test]
    fn the_estimate_grows_with_every_driver() {
        let base = TrainConfig::default();
        let cost = |c: &TrainConfig, n: usize| estimate_training_cost(c, n);
        let reference = cost(&base, 3000);
        let wider = TrainConfig { mlp: MlpConfig { width: 256, ..base.mlp }, ..base.clone() };
        let deeper =
            TrainConfig { mlp: MlpConfig { hidden_layers: 6, ..base.mlp }, ..base.clone() };
        let mut longer = base.clone();
        longer.initial.iterations *= 2;
        let mut more_pairs = base.clone();
        more_pairs.initial.smoothness_pairs *= 8;
        let mut no_augmentation = base.clone();
        no_augmentation.augmentation.enabled = false;
        let mut full_batch = base.clone();
        full_batch.augmentation.rounds.iter_mut().for_each(|r| r.views_per_iteration = None);
        for (name, c, n) in [
            ("full batch", &full_batch, 3000),
            ("width", &wider, 3000),
            ("layers", &deeper, 3000),
            ("iterations", &longer, 3000),
            ("pairs", &more_pairs, 3000),
            ("samples", &base, 6000),
        ] {
            let other = cost(c, n);
            assert!(other.seconds > reference.seconds, "{name}: {other:?} vs {reference:?}");
            assert!(other.multiply_adds > reference.multiply_adds, "{name}");
        }
        assert!(cost(&wider, 3000).peak_memory_bytes > reference.peak_memory_bytes);
        assert!(cost(&no_augmentation, 3000).seconds < reference.seconds);
        assert_eq!(reference.iterations, 1000);
    }

    #[test]
    fn the_budget_names_the_fields_that_drive_the_cost() {
        let mut huge = TrainConfig::default();
        huge.mlp.width = 1024;
        huge.mlp.hidden_layers = 16;
        huge.initial.iterations = 100_000;
        huge.initial.smoothness_pairs = 100_000;
        let cost = estimate_training_cost(&huge, 3000);
        let budget = TrainingBudget { max_seconds: 3600.0, max_memory_bytes: 1024.0 * MIB };
        let message = cost.check(&huge, &budget).unwrap_err();
        for field in ["mlp.width 1024", "mlp.hidden_layers 16", "initial.iterations 100000"] {
            assert!(message.contains(field), "{message}");
        }
        assert!(message.contains("peak memory"), "{message}");
        assert!(cost.check(&huge, &TrainingBudget::UNLIMITED).is_ok());
        let default = TrainConfig::default();
        assert!(estimate_training_cost(&default, 3000).check(&default, &budget).is_ok());
    }
}
