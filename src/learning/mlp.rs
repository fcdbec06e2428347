//! The deviation field `D(p̂)` (paper §3): an MLP on normalized object coordinates whose 15
//! outputs fill a 4×4 matrix with `D[3][3] = 1`, and the projection `proj(p̂, D)` shared by
//! training and inference.

use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor, nn, nn::Module};

/// What the network models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// The method: a 4×4 deviation `D(p̂)` of the projection, from 3D normalized coordinates.
    #[default]
    Deviation3d,
    /// The paper's 2D ablation: a 2D offset of each analytic image point, from its image
    /// coordinates (trained with the data, shape and slope terms only).
    Offset2d,
}

/// Architecture of the deviation MLP.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MlpConfig {
    /// 3D deviation field (the paper's) or the 2D ablation.
    pub kind: ModelKind,
    /// Hidden layers (SPEC §7 default 3).
    pub hidden_layers: usize,
    /// Units per hidden layer (default 128).
    pub width: usize,
    /// Gain on the outputs `Δ[0..2][2..4]`, the entries that multiply clip `z` and `w` into
    /// image `x` and `y`, i.e. that shift the image point. With gain 1, gradient descent
    /// explains the training view's deviations mostly by shifts (their gradient is the
    /// largest), and shifts do not carry to other views the way scales and rotations do; a
    /// small gain makes the linear entries the first explanation. 0.02 was chosen on the
    /// tuning seed (`examples/learning_report.rs --translation-gain`): ±30° ratio 0.46 →
    /// 0.31 on fandisk, 0.29 → 0.24 on spot, the training view unchanged.
    pub translation_gain: f64,
    /// A low-order part of `Δ` beside the network (issue 29): `Δ(p̂) = G(p̂) + R(p̂)` with
    /// `G` affine in `p̂` and the network `R` a residual on it, `G` trained first (stage
    /// `global`) or fitted to the network. An ablation, off by default: measured in the
    /// learning report (docs/extrapolation.md), no variant of it drew other shapes or far
    /// views better by more than 0.03, and the trained ones drew the near views worse.
    pub global_deviation: GlobalDeviation,
    /// σ, normalized object units, of the Gaussian with which the residual `R` fades with
    /// the distance from the training samples when the model draws (0: it never fades): a
    /// point as far as the sketch never showed takes the global part's deviation (or none)
    /// instead of whatever the network extrapolates there. Training sees no fade (its
    /// samples are at distance 0).
    pub residual_fade_norm: f64,
    /// Training samples kept to measure that distance from (a farthest-point subset of the
    /// sketch's matched samples, stored with the weights as `support`); 0 when there is no
    /// fade.
    pub support_points: usize,
}

/// The low-order part of the deviation ([`MlpConfig::global_deviation`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GlobalDeviation {
    /// None: `Δ` is the network alone (the paper's model; models before issue 29).
    #[default]
    None,
    /// Affine in the normalized coordinates, `G(p̂) = W·p̂ + b`, in the entries of `Δ` that
    /// act in the image plane the same way in every view: the 2×2 block of image `x`, `y`
    /// (scales, rotation, shear) and the shifts of `x`, `y` by `w` (times the translation
    /// gain); 24 numbers. The other entries (depth, the perspective divide) are left to the
    /// network.
    Affine,
    /// Affine in every entry of `Δ` (60 numbers). Trained alone it draws ±60° a little worse
    /// than [`GlobalDeviation::Affine`] (0.877 vs 0.847 on the tuning cases); the learning
    /// report's oracle is one, fitted to the true field.
    AffineFull,
    /// Not trained: after each stage, the least-squares affine fit (every entry) of the
    /// network's `Δ` over the support; the network is trained alone, as without a global
    /// part, and the drawing blends from it to this fit with the distance from the support
    /// (`fade·R + (1 − fade)·G`), so near the sketch's data the model draws exactly as the
    /// network does, and beyond it the low-order trend of what it learned.
    Fitted,
}

/// The entries of `Δ` (row-major, of the 15 outputs) the [`GlobalDeviation::Affine`] part
/// has: `Δ[0][0]`, `Δ[0][1]`, `Δ[0][3]`, `Δ[1][0]`, `Δ[1][1]`, `Δ[1][3]`.
const IMAGE_PLANE_ENTRIES: [usize; 6] = [0, 1, 3, 4, 5, 7];

impl Default for MlpConfig {
    fn default() -> Self {
        Self {
            kind: ModelKind::Deviation3d,
            hidden_layers: 3,
            width: 128,
            translation_gain: 0.02,
            global_deviation: GlobalDeviation::None,
            residual_fade_norm: DEFAULT_RESIDUAL_FADE_NORM,
            support_points: DEFAULT_SUPPORT_POINTS,
        }
    }
}

/// [`MlpConfig::residual_fade_norm`]'s default, a quarter of the normalized box: chosen on the
/// tuning seed among 0 (no fade), 0.2, 0.3 and 0.5 (`examples/learning_report.rs --seeds 1
/// --config '{"mlp": {"residual_fade_norm": 0.5}}'`; docs/extrapolation.md): the
/// cross-shape mean over every field 0.783 → 0.760 and the worst case with local features
/// 1.49 → 1.11, near views unchanged, low-order fields onto other shapes 0.656 → 0.690. On
/// the report seeds the cases worse than the analytic drawing fall from 12 to 5 of 144 and
/// the worst from 1.62 to 1.21, but the cross-shape mean is 0.650 → 0.667.
pub const DEFAULT_RESIDUAL_FADE_NORM: f64 = 0.5;
/// [`MlpConfig::support_points`]' default.
pub const DEFAULT_SUPPORT_POINTS: usize = 512;

impl MlpConfig {
    /// The architecture models had before issue 29 (no global part, no fade): what a model
    /// file of format 3 or older describes.
    pub fn without_extrapolation(self) -> Self {
        Self {
            global_deviation: GlobalDeviation::None,
            residual_fade_norm: 0.0,
            support_points: 0,
            ..self
        }
    }

    /// Whether the model has a global part (3D models only).
    pub fn has_global(&self) -> bool {
        self.kind == ModelKind::Deviation3d && self.global_deviation != GlobalDeviation::None
    }

    /// Whether the model's global part is trained (not [`GlobalDeviation::Fitted`]).
    pub fn has_trained_global(&self) -> bool {
        self.has_global() && self.global_deviation != GlobalDeviation::Fitted
    }

    /// Whether the model keeps support points to fade its residual with (3D models only).
    pub fn has_support(&self) -> bool {
        self.kind == ModelKind::Deviation3d && self.residual_fade_norm > 0.0
    }

    /// The support points the model keeps (0 without a fade).
    pub fn support_len(&self) -> usize {
        if self.has_support() { self.support_points.max(1) } else { 0 }
    }
}

/// Most units per hidden layer a model may have (training configurations and model files
/// alike), so neither a request nor a file can make the network itself exhaust memory.
pub const MAX_MLP_WIDTH: usize = 1024;
/// Most hidden layers a model may have (see [`MAX_MLP_WIDTH`]).
pub const MAX_HIDDEN_LAYERS: usize = 16;
/// Most support points a model may keep ([`MlpConfig::support_points`]): each render
/// measures every drawn sample's distance to each of them.
pub const MAX_SUPPORT_POINTS: usize = 4096;

impl MlpConfig {
    /// Inputs and outputs of the network for its kind.
    pub fn inputs_outputs(&self) -> (usize, usize) {
        match self.kind {
            ModelKind::Deviation3d => (3, 15),
            ModelKind::Offset2d => (2, 2),
        }
    }

    /// Checks the architecture against [`MAX_MLP_WIDTH`] and [`MAX_HIDDEN_LAYERS`] and the
    /// gain's range; the error names the field (`width`, `hidden_layers`, …).
    pub fn check(&self) -> Result<(), String> {
        if self.width == 0 || self.width > MAX_MLP_WIDTH {
            return Err(format!("width {}: must be in 1..={MAX_MLP_WIDTH}", self.width));
        }
        if self.hidden_layers > MAX_HIDDEN_LAYERS {
            return Err(format!(
                "hidden_layers {}: must be at most {MAX_HIDDEN_LAYERS}",
                self.hidden_layers
            ));
        }
        if !(0.0..=10.0).contains(&self.translation_gain) {
            return Err(format!(
                "translation_gain {:?}: must be in [0, 10]",
                self.translation_gain
            ));
        }
        if !(0.0..=10.0).contains(&self.residual_fade_norm) {
            return Err(format!(
                "residual_fade_norm {:?}: must be in [0, 10] (0: no fade)",
                self.residual_fade_norm
            ));
        }
        if self.support_points > MAX_SUPPORT_POINTS {
            return Err(format!(
                "support_points {}: must be at most {MAX_SUPPORT_POINTS}",
                self.support_points
            ));
        }
        Ok(())
    }

    /// The network's variables as [`DeviationMlp::new`] names and shapes them
    /// (`hidden0.weight` `[width, inputs]`, …, `out.bias` `[outputs]`), computed without
    /// allocating them: what a model file's weights must be.
    pub fn parameter_shapes(&self) -> Vec<(String, Vec<usize>)> {
        let (mut inputs, outputs) = self.inputs_outputs();
        let mut shapes = Vec::with_capacity(2 * self.hidden_layers + 2);
        for l in 0..self.hidden_layers {
            shapes.push((format!("hidden{l}.weight"), vec![self.width, inputs]));
            shapes.push((format!("hidden{l}.bias"), vec![self.width]));
            inputs = self.width;
        }
        shapes.push(("out.weight".into(), vec![outputs, inputs]));
        shapes.push(("out.bias".into(), vec![outputs]));
        if self.has_global() {
            shapes.push(("global.weight".into(), vec![outputs, 3]));
            shapes.push(("global.bias".into(), vec![outputs]));
        }
        if self.has_support() {
            shapes.push(("support".into(), vec![self.support_len(), 3]));
        }
        shapes
    }

    /// Scalar parameters of the network (weights and biases).
    pub fn parameter_count(&self) -> usize {
        self.parameter_shapes().iter().map(|(_, s)| s.iter().product::<usize>()).sum()
    }

    /// Multiply-adds of one forward pass of one point through the network (and the global
    /// part; the fade's distances, a render's only, are not counted).
    pub fn forward_multiply_adds(&self) -> usize {
        let (inputs, outputs) = self.inputs_outputs();
        let global = if self.has_global() { inputs * outputs } else { 0 };
        global
            + match self.hidden_layers {
                0 => inputs * outputs,
                l => inputs * self.width + (l - 1) * self.width * self.width + self.width * outputs,
            }
    }
}

/// `D(p̂) = I + Δ(p̂)`: hidden SiLU layers, then a linear layer initialised to zero, so an
/// untrained model is exactly the analytic projection; the shift entries of `Δ` are scaled
/// by [`MlpConfig::translation_gain`]. With a global part, `Δ = G + R` (both zero at first)
/// and `R` may fade away from the training samples ([`MlpConfig::residual_fade_norm`]).
#[derive(Debug)]
pub struct DeviationMlp {
    layers: nn::Sequential,
    gain: Option<Tensor>,
    /// The global part and, for [`GlobalDeviation::Affine`], the mask of its entries.
    global: Option<(nn::Linear, Option<Tensor>)>,
    /// `[K, 3]` training samples (normalized), not trained: where `R` has data.
    support: Option<Tensor>,
    fade_sigma: f64,
    /// Whether the global part is fitted to `R` rather than trained ([`GlobalDeviation::Fitted`]).
    fitted_global: bool,
    /// Whether `R` is evaluated: off while the global part is fitted alone.
    residual_on: bool,
}

/// Ridge of the [`GlobalDeviation::Fitted`] part's slopes, per support point (normalized
/// units squared).
const FITTED_RIDGE: f64 = 1e-3;

/// Query points per block when measuring distances to the support (bounds the `[n, K]`
/// distance matrix at 8192·K floats).
const FADE_BLOCK: i64 = 8192;

impl DeviationMlp {
    /// Creates the layers under `root` (the weights of the last one zero).
    pub fn new(root: &nn::Path, config: &MlpConfig) -> Self {
        let (inputs, outputs) = config.inputs_outputs();
        let (mut inputs, outputs) = (inputs as i64, outputs as i64);
        let mut layers = nn::seq();
        for l in 0..config.hidden_layers {
            layers = layers
                .add(nn::linear(
                    root / format!("hidden{l}"),
                    inputs,
                    config.width as i64,
                    Default::default(),
                ))
                .add_fn(|x| x.silu());
            inputs = config.width as i64;
        }
        let zero = nn::LinearConfig {
            ws_init: nn::Init::Const(0.0),
            bs_init: Some(nn::Init::Const(0.0)),
            bias: true,
        };
        layers = layers.add(nn::linear(root / "out", inputs, outputs, zero));
        let gain =
            (config.kind == ModelKind::Deviation3d && config.translation_gain != 1.0).then(|| {
                let mut g = vec![1.0f32; 15];
                for i in [2, 3, 6, 7] {
                    g[i] = config.translation_gain as f32;
                }
                Tensor::from_slice(&g).view([1, 15])
            });
        let global = config.has_global().then(|| {
            let mask = (config.global_deviation == GlobalDeviation::Affine).then(|| {
                let m: Vec<f32> = (0..15)
                    .map(|i| if IMAGE_PLANE_ENTRIES.contains(&i) { 1.0 } else { 0.0 })
                    .collect();
                Tensor::from_slice(&m).view([1, 15])
            });
            (nn::linear(root / "global", 3, outputs, zero), mask)
        });
        let support = config
            .has_support()
            .then(|| root.zeros_no_train("support", &[config.support_len() as i64, 3]));
        Self {
            layers,
            gain,
            global,
            support,
            fade_sigma: config.residual_fade_norm,
            fitted_global: config.global_deviation == GlobalDeviation::Fitted,
            residual_on: true,
        }
    }

    /// Whether the residual network is evaluated (and trained): off while the global part
    /// is fitted alone.
    pub fn set_residual(&mut self, on: bool) {
        self.residual_on = on;
    }

    /// Sets the support (`[K, 3]` normalized training samples, `K` the configuration's
    /// [`MlpConfig::support_points`]); nothing without a fade.
    pub fn set_support(&mut self, points: &Tensor) {
        if let Some(support) = &mut self.support {
            tch::no_grad(|| support.copy_(points));
        }
    }

    /// Fits the [`GlobalDeviation::Fitted`] part to the network over the support: per entry
    /// of `Δ`, the affine function of `p̂` closest in least squares to the network's outputs
    /// at the support points (a small ridge keeps it defined when the support is flat, as a
    /// single view's contour nearly is: along the unseen direction the fit stays level).
    pub fn fit_global_to_residual(&mut self) {
        let (Some(support), true) = (&self.support, self.fitted_global) else {
            return;
        };
        let (x, y): (Vec<f32>, Vec<f32>) = tch::no_grad(|| {
            let r = self.layers.forward(support);
            let r = match &self.gain {
                Some(g) => r * g,
                None => r,
            };
            (
                Vec::<f32>::try_from(support.view([-1])).unwrap_or_default(),
                Vec::<f32>::try_from(r.view([-1])).unwrap_or_default(),
            )
        });
        let points: Vec<glam::DVec3> = x
            .chunks_exact(3)
            .map(|c| glam::DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64))
            .collect();
        let deltas: Vec<[f64; 15]> =
            y.chunks_exact(15).map(|c| std::array::from_fn(|e| c[e] as f64)).collect();
        self.fit_global(&points, &deltas);
    }

    /// Sets the global part to the least-squares affine fit of `deltas` (the 15 entries of
    /// `Δ`, row-major, gains applied) at `points` (normalized), with a small ridge on the
    /// slopes; nothing without a global part or points. The learning report's oracle fits
    /// it to the synthetic artist's true field this way.
    pub fn fit_global(&mut self, points: &[glam::DVec3], deltas: &[[f64; 15]]) {
        let Some((global, _)) = &mut self.global else {
            return;
        };
        let k = points.len().min(deltas.len());
        if k == 0 {
            return;
        }
        let gain: Vec<f64> = match &self.gain {
            Some(g) => Vec::<f32>::try_from(g.view([-1]))
                .unwrap_or_default()
                .into_iter()
                .map(f64::from)
                .collect(),
            None => vec![1.0; 15],
        };
        // Normal equations of [p̂, 1] → Δ, ridge on the slopes only.
        let mut xtx = glam::DMat4::ZERO;
        let mut xty = [glam::DVec4::ZERO; 15];
        for (p, delta) in points.iter().zip(deltas) {
            let row = p.extend(1.0);
            xtx += glam::DMat4::from_cols(row * row.x, row * row.y, row * row.z, row * row.w);
            for ((acc, d), g) in xty.iter_mut().zip(delta).zip(&gain) {
                // The raw output the gain will scale to `d` (a zero gain: no entry to fit).
                *acc += row * if *g != 0.0 { d / g } else { 0.0 };
            }
        }
        let ridge = FITTED_RIDGE * k as f64;
        xtx += glam::DMat4::from_diagonal(glam::DVec4::new(ridge, ridge, ridge, 0.0));
        if xtx.determinant().abs() < 1e-12 {
            return;
        }
        let inverse = xtx.inverse();
        let (mut weight, mut bias) = (Vec::with_capacity(45), Vec::with_capacity(15));
        for acc in &xty {
            let w = inverse * *acc;
            weight.extend([w.x as f32, w.y as f32, w.z as f32]);
            bias.push(w.w as f32);
        }
        tch::no_grad(|| {
            global.ws.copy_(&Tensor::from_slice(&weight).view([15, 3]));
            if let Some(b) = &mut global.bs {
                b.copy_(&Tensor::from_slice(&bias));
            }
        });
    }

    /// The residual network's trainable variables' names start with these (the global
    /// part's with `global.`).
    pub fn is_residual_variable(name: &str) -> bool {
        name.starts_with("hidden") || name.starts_with("out.")
    }

    /// `[N, 2]` image points (diagonal units) → `[N, 2]` offsets, for [`ModelKind::Offset2d`].
    pub fn offsets(&self, points: &Tensor) -> Tensor {
        self.layers.forward(points)
    }

    /// `[N, 3]` normalized points → `[N, 4, 4]` deviation matrices, as training sees them
    /// (no fade).
    pub fn matrices(&self, points: &Tensor) -> Tensor {
        self.matrices_faded(points, None).0
    }

    /// [`DeviationMlp::matrices`] and, when the model has a global part, the residual's
    /// share of `Δ` (`[N, 15]`, gains applied): what the residual penalty measures.
    pub fn matrices_and_residual(&self, points: &Tensor) -> (Tensor, Option<Tensor>) {
        self.matrices_faded(points, None)
    }

    /// [`DeviationMlp::matrices`] as the model draws: the residual faded with the distance
    /// from the support ([`MlpConfig::residual_fade_norm`]).
    pub fn drawing_matrices(&self, points: &Tensor) -> Tensor {
        let fade = self.support.as_ref().filter(|_| self.fade_sigma > 0.0).map(|support| {
            let n = points.size()[0];
            let blocks: Vec<Tensor> = (0..n)
                .step_by(FADE_BLOCK as usize)
                .map(|start| {
                    let block = points.narrow(0, start, FADE_BLOCK.min(n - start));
                    Tensor::cdist(&block, support, 2.0, None::<i64>).amin([1i64].as_slice(), false)
                })
                .collect();
            let d = Tensor::cat(&blocks, 0);
            (d.pow_tensor_scalar(2) / (-2.0 * self.fade_sigma * self.fade_sigma)).exp().unsqueeze(1)
        });
        self.matrices_faded(points, fade.as_ref()).0
    }

    /// `D = I + gain·(G + fade·R)`, and `gain·fade·R` when there is a global part.
    fn matrices_faded(&self, points: &Tensor, fade: Option<&Tensor>) -> (Tensor, Option<Tensor>) {
        let n = points.size()[0];
        let residual = self.residual_on.then(|| {
            let r = self.layers.forward(points);
            match fade {
                Some(f) => r * f,
                None => r,
            }
        });
        // A fitted global part is not trained (training sees the network alone) and draws
        // where the residual has faded.
        let global = match (&self.global, self.fitted_global, fade) {
            (None, ..) | (Some(_), true, None) => None,
            (Some((g, _)), true, Some(f)) => Some(g.forward(points) * (1.0 - f)),
            (Some((g, mask)), false, _) => Some(match mask {
                Some(m) => g.forward(points) * m,
                None => g.forward(points),
            }),
        };
        let gained = |t: Tensor| match &self.gain {
            Some(g) => t * g,
            None => t,
        };
        let residual_share =
            residual.as_ref().filter(|_| global.is_some()).map(|r| gained(r.shallow_clone()));
        let delta15 = match (residual, global) {
            (Some(r), Some(g)) => r + g,
            (Some(r), None) => r,
            (None, Some(g)) => g,
            (None, None) => Tensor::zeros([n, 15], (Kind::Float, points.device())),
        };
        let delta15 = gained(delta15);
        // Append the fixed zero for Δ[3][3] so that D[3][3] = 1.
        let delta =
            Tensor::cat(&[delta15, Tensor::zeros([n, 1], (Kind::Float, points.device()))], 1)
                .view([n, 4, 4]);
        (delta + Tensor::eye(4, (Kind::Float, points.device())), residual_share)
    }
}

/// The viewport of one camera: pixels of the image (for `[N, 2]` per-sample sizes when
/// pairs of different images are trained together).
pub struct Viewport<'a> {
    /// `[N, 2]` image width and height per sample.
    pub size_px: &'a Tensor,
}

/// `proj(p̂, D)` (paper §4.1): `y = D · x` for clip coordinates `x = C·[p; 1]`, then the
/// perspective divide by `y_w` and the viewport transform to pixels (y down). `clip` is
/// `[N, 4]`, `d` is `[N, 4, 4]`; returns `[N, 2]` pixels and `[N]` NDC depth.
pub fn project(d: &Tensor, clip: &Tensor, viewport: &Viewport) -> (Tensor, Tensor) {
    let y = d.bmm(&clip.unsqueeze(-1)).squeeze_dim(-1);
    let w = y.select(1, 3).unsqueeze(1);
    let ndc = y.narrow(1, 0, 3) / &w;
    let x_px = (ndc.select(1, 0) + 1.0) * 0.5 * viewport.size_px.select(1, 0);
    let y_px = (1.0 - ndc.select(1, 1)) * 0.5 * viewport.size_px.select(1, 1);
    (Tensor::stack(&[x_px, y_px], 1), ndc.select(1, 2))
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    #[test]
    fn untrained_mlp_is_exactly_the_identity() {
        tch::manual_seed(3);
        let vs = nn::VarStore::new(Device::Cpu);
        let mlp = DeviationMlp::new(&vs.root(), &MlpConfig::default());
        let offsets = DeviationMlp::new(
            &(vs.root() / "baseline"),
            &MlpConfig { kind: ModelKind::Offset2d, ..MlpConfig::default() },
        );
        let image_points = Tensor::rand([64, 2], (Kind::Float, Device::Cpu));
        assert_eq!(
            offsets.offsets(&image_points).abs().max().double_value(&[]),
            0.0,
            "the 2D baseline starts at zero offset"
        );
        let points = Tensor::rand([64, 3], (Kind::Float, Device::Cpu)) * 2.0 - 1.0;
        let d = mlp.matrices(&points);
        let eye = Tensor::eye(4, (Kind::Float, Device::Cpu)).expand([64, 4, 4], false);
        assert_eq!((d - eye).abs().max().double_value(&[]), 0.0);
    }

    #[test]
    fn parameter_shapes_are_the_networks_variables() {
        for config in [
            MlpConfig { hidden_layers: 0, width: 4, ..MlpConfig::default() },
            MlpConfig { hidden_layers: 2, width: 5, ..MlpConfig::default() },
            MlpConfig {
                kind: ModelKind::Offset2d,
                hidden_layers: 1,
                width: 3,
                ..MlpConfig::default()
            },
        ] {
            let vs = nn::VarStore::new(Device::Cpu);
            let _mlp = DeviationMlp::new(&vs.root(), &config);
            let mut built: Vec<(String, Vec<usize>)> = vs
                .variables()
                .into_iter()
                .map(|(name, t)| (name, t.size().iter().map(|&s| s as usize).collect()))
                .collect();
            built.sort();
            let mut expected = config.parameter_shapes();
            expected.sort();
            assert_eq!(built, expected, "{config:?}");
            let total: usize = built.iter().map(|(_, s)| s.iter().product::<usize>()).sum();
            assert_eq!(config.parameter_count(), total);
        }
    }

    #[test]
    fn the_gain_scales_exactly_the_shift_entries() {
        let vs = nn::VarStore::new(Device::Cpu);
        let mlp = DeviationMlp::new(
            &vs.root(),
            &MlpConfig { translation_gain: 0.25, ..MlpConfig::default() },
        );
        // Every raw output 1: Δ is 1 everywhere but the shift entries (0.25) and Δ[3][3] (0).
        tch::no_grad(|| {
            for (name, mut t) in vs.variables() {
                if name == "out.bias" {
                    let _ = t.fill_(1.0);
                }
            }
        });
        let delta = mlp.matrices(&Tensor::zeros([1, 3], (Kind::Float, Device::Cpu)))
            - Tensor::eye(4, (Kind::Float, Device::Cpu));
        let delta: Vec<f32> = delta.view([-1]).try_into().unwrap();
        let expected: Vec<f32> = (0..16)
            .map(|i| {
                if i == 15 {
                    0.0
                } else if [2, 3, 6, 7].contains(&i) {
                    0.25
                } else {
                    1.0
                }
            })
            .collect();
        assert_eq!(delta, expected);
    }

    #[test]
    fn projection_with_identity_matches_the_analytic_projection() {
        // A clip point (x, y, z, w) = (0.5, -0.25, 0.1, 2): NDC (0.25, -0.125).
        let clip = Tensor::from_slice(&[0.5f32, -0.25, 0.1, 2.0]).view([1, 4]);
        let size = Tensor::from_slice(&[800.0f32, 600.0]).view([1, 2]);
        let d = Tensor::eye(4, (Kind::Float, Device::Cpu)).unsqueeze(0);
        let (px, depth) = project(&d, &clip, &Viewport { size_px: &size });
        let px: Vec<f32> = px.view([-1]).try_into().unwrap();
        assert!((px[0] - 500.0).abs() < 1e-4 && (px[1] - 337.5).abs() < 1e-4, "{px:?}");
        assert!((depth.double_value(&[0]) - 0.05).abs() < 1e-6);
    }
}
