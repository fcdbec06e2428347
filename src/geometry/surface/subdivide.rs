//! Loop subdivision of a coarse mesh before its contours are drawn (issue 13).
//!
//! On a mesh of a few hundred faces the interpolated contour (the zero set of `n·v` over
//! the faces) runs a facet's width inside the object's outline, and the outline breaks where
//! the facets flicker. One Loop step (Loop 1987, with the crease rules of Hoppe et al. 1994)
//! makes every face four, moves the vertices towards the smooth surface the coarse mesh
//! stands for and keeps every crease, boundary and corner sharp, so the drawing follows that
//! surface's outline and the creases the preparation kept.

use std::collections::HashMap;

use glam::DVec3;

use super::types::{Edge, EdgeClass};

/// One Loop step of the consistently oriented `triangles` over `positions`, with `edges`
/// (every edge once, sorted endpoints) and their classes: returns the new positions (the old
/// vertices first, moved, then one per edge in `edges` order) and four triangles per old one,
/// oriented as their parent.
pub(super) fn loop_step(
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    edges: &[Edge],
) -> (Vec<DVec3>, Vec<[u32; 3]>) {
    let n = positions.len();
    let index: HashMap<[u32; 2], u32> =
        edges.iter().enumerate().map(|(i, e)| (e.v, i as u32)).collect();
    let edge_of = |a: u32, b: u32| index.get(&[a.min(b), a.max(b)]).copied();
    let keeps_sharp = |e: &Edge| e.class != EdgeClass::Smooth;

    // Edge points: 3/8 of each end and 1/8 of each opposite corner across a smooth edge, the
    // midpoint of a crease, boundary or non-manifold one.
    let mut opposite_sum = vec![DVec3::ZERO; edges.len()];
    for t in triangles {
        for k in 0..3 {
            if let Some(e) = edge_of(t[k], t[(k + 1) % 3]) {
                opposite_sum[e as usize] += positions[t[(k + 2) % 3] as usize];
            }
        }
    }
    let edge_points = edges.iter().zip(&opposite_sum).map(|(e, &opposite)| {
        let [a, b] = e.v.map(|v| positions[v as usize]);
        if keeps_sharp(e) || e.face_count != 2 {
            0.5 * (a + b)
        } else {
            0.375 * (a + b) + 0.125 * opposite
        }
    });

    // Vertex points from the neighbours along edges: smooth vertices by Loop's weights,
    // a vertex on one crease line by the curve rule, corners (three or more sharp edges)
    // stay; a single sharp edge ending at a vertex (a dart) takes the smooth rule.
    let mut ring_sum = vec![DVec3::ZERO; n];
    let mut valence = vec![0u32; n];
    let mut sharp_sum = vec![DVec3::ZERO; n];
    let mut sharp_count = vec![0u32; n];
    for e in edges {
        let [a, b] = e.v.map(|v| v as usize);
        ring_sum[a] += positions[b];
        ring_sum[b] += positions[a];
        valence[a] += 1;
        valence[b] += 1;
        if keeps_sharp(e) {
            sharp_sum[a] += positions[b];
            sharp_sum[b] += positions[a];
            sharp_count[a] += 1;
            sharp_count[b] += 1;
        }
    }
    let vertex_points = (0..n).map(|v| {
        let p = positions[v];
        match sharp_count[v] {
            0 | 1 if valence[v] >= 3 => {
                let k = valence[v] as f64;
                let beta = if valence[v] == 3 { 3.0 / 16.0 } else { 3.0 / (8.0 * k) };
                (1.0 - k * beta) * p + beta * ring_sum[v]
            }
            2 => 0.75 * p + 0.125 * sharp_sum[v],
            _ => p,
        }
    });

    let mut new_positions = Vec::with_capacity(n + edges.len());
    new_positions.extend(vertex_points);
    new_positions.extend(edge_points);
    let mut new_triangles = Vec::with_capacity(4 * triangles.len());
    for t in triangles {
        let mid = |k: usize| edge_of(t[k], t[(k + 1) % 3]).map(|e| n as u32 + e);
        let (Some(ab), Some(bc), Some(ca)) = (mid(0), mid(1), mid(2)) else {
            continue; // every edge of a triangle is in `edges`; kept total for safety
        };
        let [a, b, c] = *t;
        new_triangles.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
    }
    (new_positions, new_triangles)
}

#[cfg(test)]
mod tests {
    use crate::geometry::surface::{Surface, SurfaceParams};
    use crate::io::mesh::{Mesh, MeshLimits};

    /// An octahedron of radius 1: every edge bends 70.5°, faceting by the contrast test.
    fn octahedron() -> Mesh {
        let p = [
            glam::DVec3::X,
            glam::DVec3::NEG_X,
            glam::DVec3::Y,
            glam::DVec3::NEG_Y,
            glam::DVec3::Z,
            glam::DVec3::NEG_Z,
        ];
        let t = [
            [0, 2, 4],
            [2, 1, 4],
            [1, 3, 4],
            [3, 0, 4],
            [2, 0, 5],
            [1, 2, 5],
            [3, 1, 5],
            [0, 3, 5],
        ];
        Mesh::from_triangles(p.to_vec(), t.to_vec(), &MeshLimits::default())
            .expect("a valid octahedron")
    }

    /// The largest angle between the normals of two faces sharing an edge, degrees.
    fn largest_bend_deg(surface: &Surface) -> f64 {
        surface
            .edges
            .iter()
            .map(|e| {
                let [a, b] = e.faces.map(|f| surface.face_normals[f as usize]);
                a.dot(b).clamp(-1.0, 1.0).acos().to_degrees()
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn a_coarse_smooth_mesh_gets_four_times_the_faces_and_smoother() {
        let params = SurfaceParams { subdivide_below_faces: 30, ..SurfaceParams::default() };
        let off = SurfaceParams { subdivide_below_faces: 0, ..SurfaceParams::default() };
        let coarse = Surface::new(octahedron(), off);
        let fine = Surface::new(octahedron(), params);
        assert_eq!(fine.triangles.len(), 32, "one step: 8 → 32 faces, not below 30 again");
        let (before, after) = (largest_bend_deg(&coarse), largest_bend_deg(&fine));
        assert!(after < 0.9 * before, "bends {before:.1}° → {after:.1}°");
        // Loop's weights average: every point stays inside the coarse mesh.
        let inside = |p: &glam::DVec3| p.x.abs() + p.y.abs() + p.z.abs() <= 1.0 + 1e-12;
        assert!(fine.mesh.positions.iter().all(inside));
        assert_eq!(fine.mesh.normalization, coarse.mesh.normalization, "same object space");
    }

    #[test]
    fn creases_and_their_corners_stay_where_they_are() {
        let params = SurfaceParams {
            subdivide_below_faces: 100,
            crease_contrast: 0.0,
            ..SurfaceParams::default()
        };
        let surface = Surface::new(octahedron(), params);
        // Every edge is a crease: the six corners stay, every edge point is a midpoint.
        assert_eq!(surface.triangles.len(), 128);
        let on_a_face = |p: glam::DVec3| (p.x.abs() + p.y.abs() + p.z.abs() - 1.0).abs() < 1e-12;
        assert!(surface.mesh.positions.iter().all(|&p| on_a_face(p)), "the shape is kept");
    }
}
