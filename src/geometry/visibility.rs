//! Visibility by ray casting against a BVH (`obvhs`): a sample is visible when the segment
//! from the eye to it crosses no triangle clearly in front of it.
//!
//! Casting from the eye is exact where a depth buffer is not: at silhouettes the ray grazes
//! the surface, so the caller ignores the sample's own faces and hits within a small,
//! locally scaled distance of the sample (`tolerance`).

use glam::{DVec3, Vec3A};
use obvhs::{
    BvhBuildParams,
    cwbvh::{CwBvh, builder::build_cwbvh_from_tris},
    ray::Ray,
    triangle::Triangle,
};

use crate::io::camera::Eye;

/// Ray casting against a triangle BVH (`obvhs`), in a local frame centred on the mesh so that
/// f32 traversal keeps precision far from the origin.
pub struct RayCaster {
    bvh: CwBvh,
    /// Triangles in BVH order, in the caster's local frame.
    triangles: Vec<Triangle>,
    /// Original face index of each BVH-ordered triangle.
    face_of: Vec<u32>,
    /// World → local: `(p − origin) · scale`, keeps f32 well-conditioned for any model size.
    origin: DVec3,
    scale: f64,
    /// Distance from which orthographic rays start, local units.
    far_local: f64,
}

impl RayCaster {
    /// Builds the BVH over `triangles`.
    pub fn new(positions: &[DVec3], triangles: &[[u32; 3]]) -> Self {
        let (lo, hi) = positions.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        );
        let origin = (lo + hi) * 0.5;
        let half = ((hi - lo) * 0.5).max_element().max(f64::MIN_POSITIVE);
        let scale = 1.0 / half;
        let local = |p: DVec3| -> Vec3A { ((p - origin) * scale).as_vec3().into() };
        let tris: Vec<Triangle> = triangles
            .iter()
            .map(|t| Triangle {
                v0: local(positions[t[0] as usize]),
                v1: local(positions[t[1] as usize]),
                v2: local(positions[t[2] as usize]),
            })
            .collect();
        let mut build_time = std::time::Duration::default();
        let bvh = build_cwbvh_from_tris(&tris, BvhBuildParams::medium_build(), &mut build_time);
        // Reorder triangles to the BVH's primitive order for cache-friendly traversal.
        let face_of: Vec<u32> = bvh.primitive_indices.clone();
        let ordered = face_of.iter().map(|&i| tris[i as usize]).collect();
        Self { bvh, triangles: ordered, face_of, origin, scale, far_local: 8.0 }
    }

    /// True when a triangle other than `own_faces` crosses the line of sight from the eye to
    /// `point` more than `tolerance` (world units) in front of the point.
    pub fn occluded(&self, eye: Eye, point: DVec3, own_faces: &[u32], tolerance: f64) -> bool {
        let p = (point - self.origin) * self.scale;
        let tol = tolerance * self.scale;
        let (origin, dir, dist) = match eye {
            Eye::Point(e) => {
                let e = (e - self.origin) * self.scale;
                let d = p - e;
                let len = d.length();
                if !(len > 0.0) {
                    return false;
                }
                (e, d / len, len)
            }
            Eye::Direction(d) => (p - d * self.far_local, d, self.far_local),
        };
        let tmax = dist - tol;
        if !(tmax > 0.0) {
            return false;
        }
        let ray = Ray::new(origin.as_vec3().into(), dir.as_vec3().into(), 0.0, tmax as f32);
        !self.bvh.ray_traverse_miss(ray, |ray, id| {
            if own_faces.contains(&self.face_of[id]) {
                f32::INFINITY
            } else {
                self.triangles[id].intersect(ray)
            }
        })
    }
}
