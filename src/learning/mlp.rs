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
}

impl Default for MlpConfig {
    fn default() -> Self {
        Self { kind: ModelKind::Deviation3d, hidden_layers: 3, width: 128, translation_gain: 0.02 }
    }
}

/// Most units per hidden layer a model may have (training configurations and model files
/// alike), so neither a request nor a file can make the network itself exhaust memory.
pub const MAX_MLP_WIDTH: usize = 1024;
/// Most hidden layers a model may have (see [`MAX_MLP_WIDTH`]).
pub const MAX_HIDDEN_LAYERS: usize = 16;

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
        shapes
    }

    /// Scalar parameters of the network (weights and biases).
    pub fn parameter_count(&self) -> usize {
        self.parameter_shapes().iter().map(|(_, s)| s.iter().product::<usize>()).sum()
    }

    /// Multiply-adds of one forward pass of one point through the network.
    pub fn forward_multiply_adds(&self) -> usize {
        let (inputs, outputs) = self.inputs_outputs();
        match self.hidden_layers {
            0 => inputs * outputs,
            l => inputs * self.width + (l - 1) * self.width * self.width + self.width * outputs,
        }
    }
}

/// `D(p̂) = I + Δ(p̂)`: hidden SiLU layers, then a linear layer initialised to zero, so an
/// untrained model is exactly the analytic projection; the shift entries of `Δ` are scaled
/// by [`MlpConfig::translation_gain`].
#[derive(Debug)]
pub struct DeviationMlp {
    layers: nn::Sequential,
    gain: Option<Tensor>,
}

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
        Self { layers, gain }
    }

    /// `[N, 2]` image points (diagonal units) → `[N, 2]` offsets, for [`ModelKind::Offset2d`].
    pub fn offsets(&self, points: &Tensor) -> Tensor {
        self.layers.forward(points)
    }

    /// `[N, 3]` normalized points → `[N, 4, 4]` deviation matrices.
    pub fn matrices(&self, points: &Tensor) -> Tensor {
        let n = points.size()[0];
        let delta15 = match &self.gain {
            Some(g) => self.layers.forward(points) * g,
            None => self.layers.forward(points),
        };
        // Append the fixed zero for Δ[3][3] so that D[3][3] = 1.
        let delta =
            Tensor::cat(&[delta15, Tensor::zeros([n, 1], (Kind::Float, points.device()))], 1)
                .view([n, 4, 4]);
        delta + Tensor::eye(4, (Kind::Float, points.device()))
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
