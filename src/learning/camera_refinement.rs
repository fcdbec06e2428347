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

use crate::geometry::fitting::CameraFit;
use crate::geometry::fitting::pose::rotation_angle_deg;
use crate::io::camera::Camera;

/// What of a pair's camera the training may refine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CameraFreedom {
    /// Nothing: the camera was given.
    Given,
    /// Its pose (a fitted camera whose field of view was given, or orthographic).
    Pose,
    /// Its pose and its field of view (a perspective camera fitted jointly with others, the
    /// field of view free: [`CameraFreedom::of_fits`]), the field of view kept inside
    /// `interval_deg`, the fields of view that fit the sketches as well: the refinement
    /// chooses among the lenses the drawing allows, it does not leave them (where the
    /// sketches barely constrain the lens, the smooth `D` found it cheaper elsewhere:
    /// unbounded, two of nine tuning cases ended 63% and 89% off the truth). The pairs that
    /// may refine theirs share one change of it: one artist, one lens, as the joint fit has
    /// them.
    PoseAndFov {
        /// `[low, high]`, degrees: the fit's [`FovDetermination::interval_deg`].
        ///
        /// [`FovDetermination::interval_deg`]: crate::geometry::fitting::FovDetermination::interval_deg
        interval_deg: [f64; 2],
    },
}

impl CameraFreedom {
    /// What each of one training's cameras may refine given how it was found: nothing when
    /// it was given (no fit), its pose when it was fitted, and its field of view too when
    /// the fit measured it ([`CameraFit::fov`]: a perspective fit whose field of view was
    /// free) from *several* sketches. One sketch cannot tell the field of view (a
    /// deviation explains a wider or narrower lens as well), and refining it from one did
    /// not help: report seeds, one sketch, ±30° +0.199 with it against +0.195 without;
    /// two sketches 40° apart, +0.185 against +0.215 (docs/camera-fit-refinement.md).
    pub fn of_fits(fits: &[Option<&CameraFit>]) -> Vec<Self> {
        let intervals: Vec<Option<Option<[f64; 2]>>> =
            fits.iter().map(|f| f.map(|f| f.fov.as_ref().map(|fov| fov.interval_deg))).collect();
        Self::of_intervals(&intervals)
    }

    /// [`CameraFreedom::of_fits`] of each camera's fit (`None`: given) and the field of
    /// view interval it measured (`None`: none).
    fn of_intervals(fits: &[Option<Option<[f64; 2]>>]) -> Vec<Self> {
        let measured = fits.iter().filter(|f| matches!(f, Some(Some(_)))).count();
        fits.iter()
            .map(|fit| match *fit {
                None => Self::Given,
                Some(Some(interval_deg)) if measured >= 2 => Self::PoseAndFov { interval_deg },
                Some(_) => Self::Pose,
            })
            .collect()
    }

    /// Whether anything moves.
    pub fn is_refined(self) -> bool {
        self != Self::Given
    }

    /// The factors of `camera`'s focal length that keep its field of view inside the
    /// interval, `[low, high]` (always holding 1: the camera as it is); `None` when its
    /// field of view is not refined.
    fn zoom_bounds(self, camera: &Camera) -> Option<[f64; 2]> {
        let Self::PoseAndFov { interval_deg: [low_deg, high_deg] } = self else {
            return None;
        };
        let half_tan = |deg: f64| (0.5 * deg.clamp(1e-3, 179.0)).to_radians().tan();
        let now = half_tan(camera.fov_y_deg()?);
        // A wider lens is a shorter focal length: the high bound gives the low factor. An
        // interval that is not a number (no minimum found) bounds nothing.
        let low = if high_deg.is_finite() { now / half_tan(high_deg) } else { 0.0 };
        let high = if low_deg.is_finite() { now / half_tan(low_deg) } else { f64::INFINITY };
        Some([low.min(1.0), high.max(1.0)])
    }
}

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
    /// `[1]` the zoom (the focal length's factor) shared by the pairs whose field of view
    /// is refined, unbounded and over `zoom_rate`: image coordinates scale about the image
    /// centre by [`CameraRefinement::zoom_factors`].
    log_zoom: Tensor,
    /// What `log_zoom` is multiplied by: its learning rate over the motions' (one Adam
    /// moves both, each variable by about its rate per step).
    zoom_rate: f64,
    /// The log of the zoom's bounds, the intersection of every refined pair's
    /// ([`CameraFreedom::zoom_bounds`]).
    log_zoom_bounds: [f64; 2],
    /// `[K, 1]` 1 for a pair whose field of view is refined, 0 otherwise.
    zoom_mask: Tensor,
    /// `[K, 4, 4]` each pair's projection `P` and its inverse.
    projection: Tensor,
    projection_inverse: Tensor,
    /// `[K, 3]` the object's centre in each pair's eye frame.
    center: Tensor,
    /// The object's radius, world units (what `τ` is measured in).
    radius: f64,
    /// The object's centre, world.
    world_center: DVec3,
    /// `[N]` the pair of each of the stage's samples (pairs in order, `lengths` each).
    pair: Tensor,
}

fn mat4(m: &DMat4) -> Vec<f32> {
    // Row-major, as a `[4, 4]` tensor reads it.
    (0..4).flat_map(|r| (0..4).map(move |c| m.col(c)[r] as f32)).collect()
}

impl CameraRefinement {
    /// The motions of `cameras` (each with what of it is refined) about the object's
    /// `center` (world) of `radius`, for a stage whose pairs have `lengths` samples; the
    /// zoom learns `zoom_rate` times as fast as the motions.
    pub fn new(
        cameras: &[(&Camera, CameraFreedom)],
        center: DVec3,
        radius: f64,
        lengths: &[usize],
        zoom_rate: f64,
    ) -> Self {
        let k = cameras.len() as i64;
        let vs = nn::VarStore::new(Device::Cpu);
        let omega = vs.root().zeros("omega", &[k, 3]);
        let tau = vs.root().zeros("tau", &[k, 3]);
        let log_zoom = vs.root().zeros("log_zoom", &[1]);
        let floats = |v: Vec<f32>, shape: &[i64]| Tensor::from_slice(&v).view(shape);
        let indicator = |on: &dyn Fn(CameraFreedom) -> bool| {
            let v = cameras.iter().map(|(_, f)| if on(*f) { 1.0 } else { 0.0 }).collect();
            floats(v, &[k, 1])
        };
        let mask = indicator(&|f| f.is_refined());
        let zoom_mask = indicator(&|f| matches!(f, CameraFreedom::PoseAndFov { .. }));
        let log_zoom_bounds = cameras
            .iter()
            .filter_map(|(c, f)| f.zoom_bounds(c))
            .fold([f64::NEG_INFINITY, f64::INFINITY], |[low, high], [l, h]| {
                [low.max(l.ln()), high.min(h.ln())]
            });
        // Bounds that do not meet (pairs whose intervals disagree) keep the lens as it is.
        let log_zoom_bounds =
            [log_zoom_bounds[0].clamp(-20.0, 0.0), log_zoom_bounds[1].clamp(0.0, 20.0)];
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
            log_zoom,
            zoom_rate,
            log_zoom_bounds,
            zoom_mask,
            projection,
            projection_inverse,
            center: floats(centers, &[k, 3]),
            radius: radius.max(1e-12),
            world_center: center,
            pair: Tensor::from_slice(&pair),
        }
    }

    /// `[K, 4, 4]` the eye-frame motions `E`: `e' = R(ω)(e − c) + c + τ·radius + (s − 1)·c_z·ẑ`
    /// (the last term the dolly of the zoom `s`).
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
        // The zoom's dolly: the eye moves along its axis so that the plane through the
        // centre keeps its image size (a dolly zoom), and the perspective strength is what
        // changes; without it the zoom would mostly rescale the drawing.
        let dolly = (self.zoom_factors() - 1.0) * self.center.select(1, 2).unsqueeze(-1);
        let along_axis = Tensor::cat(&[dolly.zeros_like(), dolly.zeros_like(), dolly], 1);
        let shift = &c - rotation.bmm(&c)
            + (&self.tau * &self.mask * self.radius + along_axis).unsqueeze(-1);
        let top = Tensor::cat(&[rotation, shift], 2);
        let bottom =
            Tensor::from_slice(&[0.0f32, 0.0, 0.0, 1.0]).view([1, 1, 4]).expand([k, 1, 4], true);
        Tensor::cat(&[top, bottom], 1)
    }

    /// `[K, 1]` each pair's zoom: the factor of its focal length, held inside its bounds
    /// (past a bound the gradient is zero, so a zoom that reaches one stays there).
    fn zoom_factors(&self) -> Tensor {
        let [low, high] = self.log_zoom_bounds;
        let shared = (&self.log_zoom * self.zoom_rate).clamp(low, high);
        (shared * &self.zoom_mask).exp()
    }

    /// `[K, 4]` each pair's zoom as the diagonal of `Z` (x and y scaled, z and w kept).
    fn zooms(&self) -> Tensor {
        let s = self.zoom_factors();
        Tensor::cat(&[&s, &s, &s.ones_like(), &s.ones_like()], 1)
    }

    /// The stage's clip coordinates `[N, 4]` in the moved cameras: `Z·P·E·P⁻¹·x`.
    pub fn apply(&self, clip: &Tensor) -> Tensor {
        let per_pair = self.projection.bmm(&self.motions()).bmm(&self.projection_inverse);
        let moved = per_pair.index_select(0, &self.pair).bmm(&clip.unsqueeze(-1)).squeeze_dim(-1);
        moved * self.zooms().index_select(0, &self.pair)
    }

    /// The cameras moved by what was learned (given ones unchanged).
    pub fn refined(&self, cameras: &[&Camera]) -> Vec<Camera> {
        let motions = tch::no_grad(|| self.motions()).to_kind(Kind::Double);
        let zooms = tch::no_grad(|| self.zooms()).to_kind(Kind::Double);
        cameras
            .iter()
            .enumerate()
            .map(|(i, camera)| {
                let m = motions.get(i as i64);
                // `[4, 4]` row-major → glam's columns.
                let column =
                    |c: i64| DVec4::from_array([0, 1, 2, 3].map(|r| m.double_value(&[r, c])));
                let e = DMat4::from_cols(column(0), column(1), column(2), column(3));
                let zoom = zooms.double_value(&[i as i64, 0]);
                let moved = moved_in_eye_frame(camera, e);
                if zoom == 1.0 {
                    return moved;
                }
                let z = DMat4::from_diagonal(DVec4::new(zoom, zoom, 1.0, 1.0));
                // The dolly moved the object along the axis: near and far follow it, as a
                // fit places them, so that the zoomed camera does not clip the object.
                let depth = -(moved.view * DVec4::from((self.world_center, 1.0))).z;
                let r = self.radius;
                let (near, far) = (f64::max(depth - 2.0 * r, 1e-3 * depth), depth + 2.0 * r);
                let mut projection = z * moved.projection;
                let (a, b) = (-(far + near) / (far - near), -2.0 * far * near / (far - near));
                projection.z_axis.z = a;
                projection.w_axis.z = b;
                moved.with_projection(projection)
            })
            .collect()
    }
}

/// `camera` with its eye frame moved by `e` (eye coordinates): `view' = E·view`, as a model
/// transform folded into the view (`view·model`).
fn moved_in_eye_frame(camera: &Camera, e: DMat4) -> Camera {
    if e == DMat4::IDENTITY {
        return camera.clone();
    }
    camera.with_model_transform(camera.view.inverse() * e * camera.view)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::camera::ImageSize;

    /// A refinement of one 40° camera whose field of view may move inside `interval_deg`,
    /// with the zoom's variable set to `log_zoom`: the refined camera's field of view.
    fn refined_fov_deg(interval_deg: [f64; 2], log_zoom: f64) -> f64 {
        let image = ImageSize { width: 64, height: 64 };
        let camera =
            Camera::look_at(image, DVec3::new(0.0, 0.0, 5.0), DVec3::ZERO, DVec3::Y, 40.0).unwrap();
        let freedom = CameraFreedom::PoseAndFov { interval_deg };
        let mut refinement =
            CameraRefinement::new(&[(&camera, freedom)], DVec3::ZERO, 1.0, &[1], 1.0);
        tch::no_grad(|| refinement.log_zoom.copy_(&Tensor::from_slice(&[log_zoom as f32])));
        refinement.refined(&[&camera])[0].fov_y_deg().unwrap()
    }

    #[test]
    fn a_field_of_view_is_refined_only_where_several_sketches_measured_it() {
        let (given, pose, measured) = (None, Some(None), Some(Some([30.0, 50.0])));
        let fov = CameraFreedom::PoseAndFov { interval_deg: [30.0, 50.0] };
        use CameraFreedom::{Given, Pose};
        assert_eq!(CameraFreedom::of_intervals(&[measured]), [Pose]);
        assert_eq!(CameraFreedom::of_intervals(&[measured, measured]), [fov, fov]);
        assert_eq!(CameraFreedom::of_intervals(&[given, measured]), [Given, Pose]);
        assert_eq!(CameraFreedom::of_intervals(&[pose, pose]), [Pose, Pose]);
        assert_eq!(CameraFreedom::of_fits(&[None]), [Given]);
    }

    #[test]
    fn the_refined_field_of_view_stays_inside_the_fits_interval() {
        // A long focal length narrows the lens to the interval's low end, a short one widens
        // it to the high end; inside, the zoom is free.
        assert!((refined_fov_deg([35.0, 45.0], 5.0) - 35.0).abs() < 1e-3);
        assert!((refined_fov_deg([35.0, 45.0], -5.0) - 45.0).abs() < 1e-3);
        let free = refined_fov_deg([10.0, 80.0], 0.05);
        let expected = 2.0 * (20f64.to_radians().tan() / 0.05f64.exp()).atan().to_degrees();
        assert!((free - expected).abs() < 1e-3, "{free} against {expected}");
        // An interval that leaves out the camera's own field of view still allows it.
        assert!((refined_fov_deg([50.0, 60.0], 5.0) - 40.0).abs() < 1e-3);
        // No interval measured (not a number): unbounded.
        assert!(refined_fov_deg([f64::NAN; 2], 1.0) < 20.0);
    }
}
