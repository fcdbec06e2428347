//! The learned deviation `D(p̂)` as a trainable object (paper §4.3): the variables, the
//! network reading them, and where the model's artist draws each contour sample.

use tch::{Tensor, nn};

use super::mlp::{DeviationMlp, MlpConfig, ModelKind, Viewport, project};

/// A trainable deviation field: the variables and the network reading them.
pub struct DeviationModel {
    /// The variables (weights), on the CPU.
    pub vs: nn::VarStore,
    /// The network reading them.
    pub mlp: DeviationMlp,
    /// Its architecture.
    pub config: MlpConfig,
    /// Seeds the weights and every per-iteration sample drawn while training.
    pub seed: u64,
}

impl DeviationModel {
    /// An untrained model (exactly the analytic projection), its weights drawn from `seed`.
    pub fn new(config: MlpConfig, seed: u64) -> Self {
        // libtorch's generator is process-global: seeding and drawing the initial weights
        // must not interleave with another model being built on another thread.
        static INIT: std::sync::Mutex<()> = std::sync::Mutex::new(());
        let _guard = INIT.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        tch::manual_seed(seed as i64);
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let mlp = DeviationMlp::new(&vs.root(), &config);
        Self { vs, mlp, config, seed }
    }

    /// `[N, 3]` normalized points → `[N, 4, 4]`, without gradients (3D models only).
    pub fn matrices(&self, points: &Tensor) -> Tensor {
        tch::no_grad(|| self.mlp.matrices(points))
    }
}

impl DeviationModel {
    /// Where this model's artist draws each contour sample of `contours` (seen by `camera`,
    /// the mesh normalized by `normalization`): `proj(p̂, D(p̂))` per sample, no
    /// regularization.
    pub fn deviate(
        &self,
        contours: &crate::geometry::contours::Contours,
        camera: &crate::io::camera::Camera,
        normalization: &crate::io::mesh::Normalization,
    ) -> Vec<Vec<glam::DVec2>> {
        let pair = super::data::PairSamples::untargeted(contours, camera, normalization);
        if pair.is_empty() {
            return contours.curves.iter().map(|_| Vec::new()).collect();
        }
        let n = pair.len() as i64;
        let px = if self.config.kind == ModelKind::Offset2d {
            let diag = camera.diag_px();
            let analytic: Vec<f32> = pair
                .analytic_px
                .iter()
                .flat_map(|p| (*p / diag).to_array().map(|x| x as f32))
                .collect();
            let analytic = Tensor::from_slice(&analytic).view([n, 2]);
            tch::no_grad(|| (&analytic + self.mlp.offsets(&analytic)) * diag)
        } else {
            let points: Vec<f32> =
                pair.points_norm.iter().flat_map(|p| p.to_array().map(|x| x as f32)).collect();
            let clip: Vec<f32> =
                pair.clip.iter().flat_map(|p| p.to_array().map(|x| x as f32)).collect();
            let size: Vec<f32> = (0..n)
                .flat_map(|_| [camera.image.width as f32, camera.image.height as f32])
                .collect();
            let size = Tensor::from_slice(&size).view([n, 2]);
            let d = self.matrices(&Tensor::from_slice(&points).view([n, 3]));
            tch::no_grad(|| {
                project(&d, &Tensor::from_slice(&clip).view([n, 4]), &Viewport { size_px: &size })
            })
            .0
        };
        let flat: Vec<f32> = px.view([-1]).try_into().unwrap_or_default();
        if flat.len() != 2 * pair.len() {
            // Cannot happen for a float tensor of this shape; fall back to the analytic drawing.
            return contours.curves.iter().map(|c| c.points_px.clone()).collect();
        }
        let mut out = Vec::with_capacity(contours.curves.len());
        let mut k = 0;
        for c in &contours.curves {
            out.push(
                (0..c.points_px.len())
                    .map(|i| {
                        glam::DVec2::new(flat[2 * (k + i)] as f64, flat[2 * (k + i) + 1] as f64)
                    })
                    .collect(),
            );
            k += c.points_px.len();
        }
        out
    }
}
