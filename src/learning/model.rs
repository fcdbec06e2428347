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

    /// `[N, 3]` normalized points → `[N, 4, 4]` as the model draws (the residual faded
    /// away from its support), without gradients (3D models only).
    pub fn matrices(&self, points: &Tensor) -> Tensor {
        tch::no_grad(|| self.mlp.drawing_matrices(points))
    }

    /// Keeps a farthest-point subset of `points` (normalized training samples with a
    /// target) as the support the residual fades from ([`MlpConfig::residual_fade_norm`]);
    /// nothing when the model has no fade or `points` is empty. Deterministic: the first
    /// point starts the subset.
    pub fn set_support(&mut self, points: &[glam::DVec3]) {
        let k = self.config.support_len();
        if k == 0 || points.is_empty() {
            return;
        }
        let chosen = farthest_points(points, k);
        let flat: Vec<f32> =
            (0..k).flat_map(|i| chosen[i % chosen.len()].to_array().map(|x| x as f32)).collect();
        self.mlp.set_support(&Tensor::from_slice(&flat).view([k as i64, 3]));
    }
}

impl DeviationModel {
    /// Runs `stage` with only the global part trained: the residual network off (not
    /// evaluated, its variables not trained), then on again.
    pub fn fit_global_alone<T>(&mut self, stage: impl FnOnce(&mut Self) -> T) -> T {
        self.residual_trainable(false);
        let result = stage(self);
        self.residual_trainable(true);
        result
    }

    fn residual_trainable(&mut self, on: bool) {
        self.mlp.set_residual(on);
        for (name, var) in self.vs.variables() {
            if DeviationMlp::is_residual_variable(&name) {
                let _ = var.set_requires_grad(on);
            }
        }
    }
}

/// Up to `k` of `points`, each the farthest from those chosen before it (O(n·k)).
fn farthest_points(points: &[glam::DVec3], k: usize) -> Vec<glam::DVec3> {
    let mut chosen = Vec::with_capacity(k.min(points.len()));
    let mut nearest = vec![f64::INFINITY; points.len()];
    let mut next = 0;
    while chosen.len() < k.min(points.len()) {
        let c = points[next];
        chosen.push(c);
        for (d, p) in nearest.iter_mut().zip(points) {
            *d = d.min(p.distance_squared(c));
        }
        match nearest.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) {
            Some((i, &d)) if d > 0.0 => next = i,
            _ => break, // every point is chosen or a duplicate of one
        }
    }
    chosen
}

/// How far outside its image a deviated point may land before a render cuts it out: this
/// many image sizes, centred on the image (a point at 2.5e10 px is no drawing, and a client
/// that resamples or rasterizes it runs out of memory).
pub const MAX_RENDER_EXTENT_IMAGES: f64 = 4.0;

/// A deviated sample whose homogeneous `w` is below this share of the analytic one (near
/// zero or negative: at or behind the eye after the deviation) has no image position.
pub const MIN_W_RATIO: f64 = 0.05;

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
        let (px, _) = self.forward(contours, camera, normalization);
        px
    }

    /// [`DeviationModel::deviate`] for a render: a sample is `None` where the deviation leaves
    /// it without a sane image position — its `w` near zero or negative
    /// ([`MIN_W_RATIO`]), or the point more than [`MAX_RENDER_EXTENT_IMAGES`] image sizes
    /// out (`render::bounds` cuts the curves there).
    pub fn deviate_bounded(
        &self,
        contours: &crate::geometry::contours::Contours,
        camera: &crate::io::camera::Camera,
        normalization: &crate::io::mesh::Normalization,
    ) -> Vec<Vec<Option<glam::DVec2>>> {
        let (px, w_ratio) = self.forward(contours, camera, normalization);
        let size = glam::DVec2::new(camera.image.width as f64, camera.image.height as f64);
        let (lo, hi) = (
            size * (0.5 - 0.5 * MAX_RENDER_EXTENT_IMAGES),
            size * (0.5 + 0.5 * MAX_RENDER_EXTENT_IMAGES),
        );
        px.into_iter()
            .zip(w_ratio)
            .map(|(curve, ratios)| {
                curve
                    .into_iter()
                    .zip(ratios)
                    .map(|(p, r)| {
                        let inside = p.x >= lo.x && p.y >= lo.y && p.x <= hi.x && p.y <= hi.y;
                        (r > MIN_W_RATIO && inside).then_some(p)
                    })
                    .collect()
            })
            .collect()
    }

    /// Per curve and sample: the deviated position, pixels, and the ratio of its homogeneous
    /// `w` to the analytic one (1 for the 2D baseline, which has no `w`).
    fn forward(
        &self,
        contours: &crate::geometry::contours::Contours,
        camera: &crate::io::camera::Camera,
        normalization: &crate::io::mesh::Normalization,
    ) -> (Vec<Vec<glam::DVec2>>, Vec<Vec<f64>>) {
        let pair = super::data::PairSamples::untargeted(contours, camera, normalization);
        let analytic = || -> (Vec<Vec<glam::DVec2>>, Vec<Vec<f64>>) {
            (
                contours.curves.iter().map(|c| c.points_px.clone()).collect(),
                contours.curves.iter().map(|c| vec![1.0; c.points_px.len()]).collect(),
            )
        };
        if pair.is_empty() {
            return (
                contours.curves.iter().map(|_| Vec::new()).collect(),
                contours.curves.iter().map(|_| Vec::new()).collect(),
            );
        }
        let n = pair.len() as i64;
        let (px, w_ratio) = if self.config.kind == ModelKind::Offset2d {
            let diag = camera.diag_px();
            let analytic: Vec<f32> = pair
                .analytic_px
                .iter()
                .flat_map(|p| (*p / diag).to_array().map(|x| x as f32))
                .collect();
            let analytic = Tensor::from_slice(&analytic).view([n, 2]);
            let px = tch::no_grad(|| (&analytic + self.mlp.offsets(&analytic)) * diag);
            (px, Tensor::ones([n], (tch::Kind::Float, tch::Device::Cpu)))
        } else {
            let points: Vec<f32> =
                pair.points_norm.iter().flat_map(|p| p.to_array().map(|x| x as f32)).collect();
            let clip: Vec<f32> =
                pair.clip.iter().flat_map(|p| p.to_array().map(|x| x as f32)).collect();
            let size: Vec<f32> = (0..n)
                .flat_map(|_| [camera.image.width as f32, camera.image.height as f32])
                .collect();
            let size = Tensor::from_slice(&size).view([n, 2]);
            let clip = Tensor::from_slice(&clip).view([n, 4]);
            let d = self.matrices(&Tensor::from_slice(&points).view([n, 3]));
            tch::no_grad(|| {
                let px = project(&d, &clip, &Viewport { size_px: &size }).0;
                let w = d.bmm(&clip.unsqueeze(-1)).squeeze_dim(-1).select(1, 3);
                (px, w / clip.select(1, 3))
            })
        };
        let flat: Vec<f32> = px.view([-1]).try_into().unwrap_or_default();
        let ratios: Vec<f32> = w_ratio.view([-1]).try_into().unwrap_or_default();
        if flat.len() != 2 * pair.len() || ratios.len() != pair.len() {
            // Cannot happen for float tensors of these shapes; fall back to the analytic drawing.
            return analytic();
        }
        let (mut out, mut out_w) = (Vec::new(), Vec::new());
        let mut k = 0;
        for c in &contours.curves {
            let m = c.points_px.len();
            out.push(
                (0..m)
                    .map(|i| {
                        glam::DVec2::new(flat[2 * (k + i)] as f64, flat[2 * (k + i) + 1] as f64)
                    })
                    .collect(),
            );
            out_w.push((k..k + m).map(|i| ratios[i] as f64).collect());
            k += m;
        }
        (out, out_w)
    }
}
