//! The fitted camera's parameters: a rotation, where the object's centre sits in the image
//! and how large it is drawn there, and the lens (a field of view, or orthographic).
//!
//! Framing is parametrized by the image of the object's centre and the scale at it (pixels
//! per world unit) rather than by a 3D translation, so that the optimizer's coordinates are
//! nearly independent: changing the field of view at a fixed scale is a dolly zoom, which
//! only changes the perspective, not the size or the place of the drawing.

use glam::{DMat3, DMat4, DQuat, DVec2, DVec3};
use serde_json::json;

use crate::geometry::surface::Surface;
use crate::io::camera::{Camera, CameraError, ImageSize, ProjectionKind};

/// The lens of a pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Lens {
    /// Perspective with this vertical field of view.
    Perspective {
        /// Vertical field of view, degrees.
        fov_y_deg: f64,
    },
    /// Parallel projection.
    Orthographic,
}

/// A camera as the fitter moves it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// World → camera rotation (OpenGL camera: x right, y up, looking down −z).
    pub rotation: DQuat,
    /// Where the object's centre is drawn, pixels (origin top-left, y down).
    pub center_px: DVec2,
    /// Pixels per world unit at the object's centre.
    pub scale_px: f64,
    /// The projection.
    pub lens: Lens,
}

/// The object the poses look at: its centre and the radius of a sphere around it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Subject {
    /// Centre (the normalized frame's origin), world units.
    pub center: DVec3,
    /// Largest distance of a vertex from `center`.
    pub radius: f64,
}

impl Subject {
    /// The prepared mesh's subject: its normalized frame's origin and the sphere about it
    /// that holds every vertex (kept off 0 for a degenerate mesh).
    pub fn of(surface: &Surface) -> Self {
        let center = surface.mesh.normalization.center();
        let radius = surface.mesh.positions.iter().map(|p| p.distance(center)).fold(0.0, f64::max);
        Self { center, radius: radius.max(1e-9) }
    }
}

impl Pose {
    /// Focal length in pixels of a perspective lens in `image` (`None` for orthographic).
    fn focal_px(&self, image: ImageSize) -> Option<f64> {
        match self.lens {
            Lens::Perspective { fov_y_deg } => {
                Some(0.5 * image.height as f64 / (0.5 * fov_y_deg.to_radians()).tan())
            }
            Lens::Orthographic => None,
        }
    }

    /// The object's centre in camera coordinates (its depth `-z` in front of the camera).
    fn center_in_camera(&self, image: ImageSize, subject: &Subject) -> DVec3 {
        let offset = self.center_px - DVec2::new(image.width as f64, image.height as f64) * 0.5;
        match self.focal_px(image) {
            Some(f) => {
                let depth = f / self.scale_px;
                DVec3::new(offset.x * depth / f, -offset.y * depth / f, -depth)
            }
            // Orthographic: depth only places near and far.
            None => DVec3::new(
                offset.x / self.scale_px,
                -offset.y / self.scale_px,
                -3.0 * subject.radius,
            ),
        }
    }

    /// The camera of this pose, as SPEC §3 JSON with an eye, a target and an up vector (so a
    /// person can read it), near and far around the object.
    pub fn camera(&self, image: ImageSize, subject: &Subject) -> Result<Camera, CameraError> {
        let inverse = self.rotation.inverse();
        let in_camera = self.center_in_camera(image, subject);
        let eye = subject.center - inverse * in_camera;
        let depth = -in_camera.z;
        let target = eye + inverse * DVec3::NEG_Z * depth;
        let up = inverse * DVec3::Y;
        let r = subject.radius;
        let (near, far) = (f64::max(depth - 2.0 * r, 1e-3 * depth), depth + 2.0 * r);
        let projection = match self.lens {
            Lens::Perspective { fov_y_deg } => {
                json!({ "type": "perspective", "fov_y_deg": fov_y_deg, "near": near, "far": far })
            }
            Lens::Orthographic => json!({
                "type": "orthographic",
                "half_height": 0.5 * image.height as f64 / self.scale_px,
                "near": near,
                "far": far,
            }),
        };
        Camera::from_json(&json!({
            "image": { "width": image.width, "height": image.height },
            "view": { "eye": eye.to_array(), "target": target.to_array(), "up": up.to_array() },
            "projection": projection,
        }))
    }

    /// The pose of a camera (a user's initial guess, or the true camera in the benchmark):
    /// the rotation of its view matrix, the image of `subject`'s centre and the scale there.
    /// `None` when the camera does not see the centre.
    pub fn of_camera(camera: &Camera, subject: &Subject) -> Option<Self> {
        let view = camera.view;
        let basis = DMat3::from_mat4(view);
        let columns = [basis.x_axis, basis.y_axis, basis.z_axis];
        let scale = columns.iter().map(|c| c.length()).sum::<f64>() / 3.0;
        if !(scale > 1e-12) {
            return None;
        }
        let rotation = DQuat::from_mat3(&(basis * (1.0 / scale))).normalize();
        let center_px = camera.project(subject.center)?;
        // Scale: the image distance of a small step sideways at the centre.
        let (_, right) = camera.up_right();
        let step = subject.radius * 1e-3;
        let beside = camera.project(subject.center + right * step)?;
        let scale_px = beside.distance(center_px) / step;
        let p = camera.projection;
        let lens = match camera.kind {
            ProjectionKind::Perspective => {
                Lens::Perspective { fov_y_deg: (2.0 * (1.0 / p.y_axis.y).atan()).to_degrees() }
            }
            ProjectionKind::Orthographic => Lens::Orthographic,
        };
        (scale_px > 0.0 && scale_px.is_finite()).then_some(Self {
            rotation,
            center_px,
            scale_px,
            lens,
        })
    }
}

/// The rotation of a camera looking along `-from` (from the object towards the eye is
/// `from`), with `up` as close to the world's +y as it can be.
pub fn looking_from(from: DVec3) -> DQuat {
    let forward = -from.normalize();
    let up = if forward.cross(DVec3::Y).length() < 1e-3 { DVec3::Z } else { DVec3::Y };
    let s = forward.cross(up).normalize();
    let u = s.cross(forward);
    // Rows s, u, −f: world → camera.
    let m = DMat3::from_cols(s, u, -forward).transpose();
    DQuat::from_mat3(&m).normalize()
}

/// The angle between two rotations, degrees.
pub fn rotation_angle_deg(a: DQuat, b: DQuat) -> f64 {
    (2.0 * a.dot(b).abs().min(1.0).acos()).to_degrees()
}

/// Rotates `rotation` by `angle_rad` about the camera's viewing axis, which turns the drawing
/// by `-angle_rad` in the image (pixels have y down).
pub fn rolled(rotation: DQuat, angle_rad: f64) -> DQuat {
    (DQuat::from_rotation_z(angle_rad) * rotation).normalize()
}

/// The view matrix of a rotation about `center` (for tests).
pub fn view_matrix(rotation: DQuat, center_in_camera: DVec3, center: DVec3) -> DMat4 {
    DMat4::from_translation(center_in_camera)
        * DMat4::from_quat(rotation)
        * DMat4::from_translation(-center)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn subject() -> Subject {
        Subject { center: DVec3::new(0.5, -0.2, 1.0), radius: 2.0 }
    }

    /// A pose turned into a camera and read back is the same pose.
    #[test]
    fn a_pose_survives_the_camera_round_trip() {
        let image = ImageSize { width: 800, height: 600 };
        for lens in [Lens::Perspective { fov_y_deg: 38.0 }, Lens::Orthographic] {
            let pose = Pose {
                rotation: rolled(looking_from(DVec3::new(0.3, 0.5, 1.0)), 0.4),
                center_px: DVec2::new(430.0, 280.0),
                scale_px: 90.0,
                lens,
            };
            let camera = pose.camera(image, &subject()).unwrap();
            let back = Pose::of_camera(&camera, &subject()).unwrap();
            assert!(rotation_angle_deg(back.rotation, pose.rotation) < 1e-6, "{lens:?}");
            assert!(back.center_px.distance(pose.center_px) < 1e-6, "{lens:?}");
            assert!((back.scale_px / pose.scale_px - 1.0).abs() < 1e-3, "{lens:?}");
            match (back.lens, lens) {
                (Lens::Perspective { fov_y_deg: a }, Lens::Perspective { fov_y_deg: b }) => {
                    assert!((a - b).abs() < 1e-9)
                }
                (a, b) => assert_eq!(a, b),
            }
            let m = view_matrix(
                pose.rotation,
                pose.center_in_camera(image, &subject()),
                subject().center,
            );
            assert!(camera.view.abs_diff_eq(m, 1e-9), "{lens:?}");
        }
    }

    /// Rolling the camera by φ turns the drawing by −φ in the image.
    #[test]
    fn rolling_turns_the_drawing_the_other_way_in_the_image() {
        let image = ImageSize { width: 512, height: 512 };
        let base = Pose {
            rotation: looking_from(DVec3::Z),
            center_px: DVec2::splat(256.0),
            scale_px: 100.0,
            lens: Lens::Orthographic,
        };
        let s = subject();
        let point = s.center + DVec3::X;
        let a = base.camera(image, &s).unwrap().project(point).unwrap() - base.center_px;
        let turned = Pose { rotation: rolled(base.rotation, 0.3), ..base };
        let b = turned.camera(image, &s).unwrap().project(point).unwrap() - base.center_px;
        let angle = a.angle_to(b);
        assert!((angle + 0.3).abs() < 1e-9, "{angle}");
    }
}
