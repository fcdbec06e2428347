//! Fitted cameras refined by the training objective (issue 25).
//!
//! A camera fitted to a deviated sketch absorbs whatever of the deviation a pose can imitate
//! with the *analytic* projection, including parts that only look like a pose in this one
//! view; new views then carry that error. The paper's own objective knows better: trained
//! on the fitted camera, the data term plus the regularizers (shape, slope, smoothness,
//! depth) end 21–33% higher at the median than on the true camera, and higher in 32 of 36
//! cases (`camera_fit_report --end-to-end`, report seeds 101–103, three modes); on the way
//! from the fitted pose to the true one it is lowest halfway or beyond, never at the fitted
//! pose (all 9 tuning cases of `--objective-path`; docs/camera-fit-refinement.md).
//!
//! So a training that starts from a fitted camera first moves the camera: per pair, a
//! rigid motion `E(ω, τ)` of the eye frame about the object's centre, applied in clip space
//! as `P·E·P⁻¹` before `D(p̂)` (eq. 4 with `C' = P·E·M`), learned with a throw-away MLP.
//! The camera then takes the part of the deviation that is cheapest as a pose *for the
//! paper's regularizers*, rather than the part that is cheapest for the analytic drawing.
//! Given cameras stay fixed (their motion is masked out).

use glam::{DMat3, DMat4, DQuat, DVec3, DVec4};
use tch::{Device, Kind, Tensor, nn};

use crate::geometry::fitting::pose::rotation_angle_deg;
use crate::io::camera::Camera;

/// The learnable camera motions of a stage's pairs.
pub struct CameraRefinement {
    /// Holds `ω` and `τ`, apart from the model's variables (they are not saved with it).
    pub vs: nn::VarStore,
    /// `[K, 3]` rotation vectors of the eye frame about the object's centre, radians.
    omega: Tensor,
    /// `[K, 3]` translations of the eye frame, object radii.
    tau: Tensor,
    /// `[K, 1]` 1 for a pair whose camera is refined, 0 for a fixed one.
    mask: Tensor,
    /// `[K, 4, 4]` each pair's projection `P` and its inverse.
    projection: Tensor,
    projection_inverse: Tensor,
    /// `[K, 3]` the object's centre in each pair's eye frame.
    center: Tensor,
    /// The object's radius, world units (what `τ` is measured in).
    radius: f64,
    /// `[N]` the pair of each of the stage's samples (pairs in order, `lengths` each).
    pair: Tensor,
}

fn mat4(m: &DMat4) -> Vec<f32> {
    // Row-major, as a `[4, 4]` tensor reads it.
    (0..4).flat_map(|r| (0..4).map(move |c| m.col(c)[r] as f32)).collect()
}

impl CameraRefinement {
    /// The motions of `cameras` (each with whether it is refined) about the object's
    /// `center` (world) of `radius`, for a stage whose pairs have `lengths` samples.
    pub fn new(cameras: &[(&Camera, bool)], center: DVec3, radius: f64, lengths: &[usize]) -> Self {
        let k = cameras.len() as i64;
        let vs = nn::VarStore::new(Device::Cpu);
        let omega = vs.root().zeros("omega", &[k, 3]);
        let tau = vs.root().zeros("tau", &[k, 3]);
        let floats = |v: Vec<f32>, shape: &[i64]| Tensor::from_slice(&v).view(shape);
        let mask =
            floats(cameras.iter().map(|(_, r)| if *r { 1.0 } else { 0.0 }).collect(), &[k, 1]);
        let projection =
            floats(cameras.iter().flat_map(|(c, _)| mat4(&c.projection)).collect(), &[k, 4, 4]);
        let projection_inverse = floats(
            cameras.iter().flat_map(|(c, _)| mat4(&c.projection.inverse())).collect(),
            &[k, 4, 4],
        );
        let centers: Vec<f32> = cameras
            .iter()
            .flat_map(|(c, _)| {
                let e = c.view * DVec4::from((center, 1.0));
                [e.x as f32, e.y as f32, e.z as f32]
            })
            .collect();
        let pair: Vec<i64> = lengths
            .iter()
            .enumerate()
            .flat_map(|(i, n)| std::iter::repeat_n(i as i64, *n))
            .collect();
        Self {
            vs,
            omega,
            tau,
            mask,
            projection,
            projection_inverse,
            center: floats(centers, &[k, 3]),
            radius: radius.max(1e-12),
            pair: Tensor::from_slice(&pair),
        }
    }

    /// `[K, 4, 4]` the eye-frame motions `E`: `e' = R(ω)(e − c) + c + τ·radius`.
    fn motions(&self) -> Tensor {
        let k = self.omega.size()[0];
        let w = &self.omega * &self.mask;
        let (x, y, z) = (w.select(1, 0), w.select(1, 1), w.select(1, 2));
        let zero = x.zeros_like();
        let skew = Tensor::stack(&[&zero, &(-&z), &y, &z, &zero, &(-&x), &(-&y), &x, &zero], 1)
            .view([k, 3, 3]);
        // Rodrigues, R = I + (sin θ/θ)·K + ((1 − cos θ)/θ²)·K², elementwise: libtorch's
        // `matrix_exp` on these 3×3s was 13× slower per iteration than the whole rest of
        // a training step with two threads on a busy machine. θ is kept off 0 so that the
        // gradient at the start (ω = 0) is defined.
        let theta = (w.pow_tensor_scalar(2).sum_dim_intlist(1, true, Kind::Float) + 1e-12).sqrt();
        let a = (theta.sin() / &theta).unsqueeze(-1);
        let b = ((-theta.cos() + 1.0) / theta.pow_tensor_scalar(2)).unsqueeze(-1);
        let eye = Tensor::eye(3, (Kind::Float, Device::Cpu)).unsqueeze(0);
        let rotation = eye + &skew * a + skew.bmm(&skew) * b;
        let c = self.center.unsqueeze(-1);
        let shift = &c - rotation.bmm(&c) + (&self.tau * &self.mask * self.radius).unsqueeze(-1);
        let top = Tensor::cat(&[rotation, shift], 2);
        let bottom =
            Tensor::from_slice(&[0.0f32, 0.0, 0.0, 1.0]).view([1, 1, 4]).expand([k, 1, 4], true);
        Tensor::cat(&[top, bottom], 1)
    }

    /// The stage's clip coordinates `[N, 4]` in the moved cameras: `P·E·P⁻¹·x`.
    pub fn apply(&self, clip: &Tensor) -> Tensor {
        let per_pair = self.projection.bmm(&self.motions()).bmm(&self.projection_inverse);
        per_pair.index_select(0, &self.pair).bmm(&clip.unsqueeze(-1)).squeeze_dim(-1)
    }

    /// The cameras moved by what was learned (given ones unchanged).
    pub fn refined(&self, cameras: &[&Camera]) -> Vec<Camera> {
        let motions = tch::no_grad(|| self.motions()).to_kind(Kind::Double);
        cameras
            .iter()
            .enumerate()
            .map(|(i, camera)| {
                let m = motions.get(i as i64);
                // `[4, 4]` row-major → glam's columns.
                let column =
                    |c: i64| DVec4::from_array([0, 1, 2, 3].map(|r| m.double_value(&[r, c])));
                let e = DMat4::from_cols(column(0), column(1), column(2), column(3));
                if e == DMat4::IDENTITY {
                    return (*camera).clone();
                }
                // view' = E·view, as a model transform folded into the view (`view·model`).
                camera.with_model_transform(camera.view.inverse() * e * camera.view)
            })
            .collect()
    }
}

/// The angle between two cameras' orientations, degrees.
pub fn rotation_between_deg(a: &Camera, b: &Camera) -> f64 {
    let orientation = |c: &Camera| {
        let m = DMat3::from_mat4(c.view);
        DQuat::from_mat3(&DMat3::from_cols(
            m.x_axis.normalize_or_zero(),
            m.y_axis.normalize_or_zero(),
            m.z_axis.normalize_or_zero(),
        ))
    };
    rotation_angle_deg(orientation(a), orientation(b))
}
