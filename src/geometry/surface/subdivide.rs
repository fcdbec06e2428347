//! Subdivision of a coarse mesh before its contours are drawn (issues 13 and 29).
//!
//! On a mesh of a few hundred faces the interpolated contour (the zero set of `n·v` over
//! the faces) runs a facet's width inside the object's outline, and the outline breaks where
//! the facets flicker. Loop steps (Loop 1987, with the crease rules of Hoppe et al. 1994)
//! make every face four and keep every crease, boundary and corner sharp, but Loop's surface
//! lies inside a coarse mesh's facets: suzanne's drawing missed 12–23% of the outline of the
//! triangles as loaded. So [`subdivide`] keeps Loop's smoothness and puts the surface back
//! on the input:
//!
//! - the first of two or more steps keeps every edge over the sharp angle sharp, crease or
//!   not (a semi-sharp crease of sharpness 1, DeRose, Kass and Truong 1998): a strong fold
//!   such as suzanne's 93° one, which the crease-contrast test calls faceting, is not
//!   rounded off by a facet's width; the later steps smooth it;
//! - the control points are then fitted so that the subdivided mesh lies on the input's
//!   facets (progressive iterative approximation in least squares, LSPIA, Deng and Lin
//!   2014): each input vertex on itself, each new vertex on the plane through its place on
//!   the facets;
//! - only edges descending from the coarse mesh's creases may be creases of the result
//!   ([`Subdivided::creases`]): the bends a step leaves beside a fold are not new creases.

use std::collections::{HashMap, HashSet};

use glam::DVec3;

use super::topology::{Topology, split_normals};
use super::types::{Edge, EdgeClass, MAX_SUBDIVIDED_FACES, MAX_SUBDIVISION_STEPS, SurfaceParams};
use crate::cancel::{CancelFlag, Cancelled};
use crate::io::mesh::Mesh;

/// Rounds of the fit: bounded work (two Loop steps each on suzanne), and by then the drawing
/// has settled (suzanne's rms miss falls 6.7e-3 → 4.0e-3 object units; 160 rounds drew it
/// with the same coverage and at most one fragment more or less per view).
const FIT_ROUNDS: usize = 20;

/// A mesh after [`subdivide`].
pub(super) struct Subdivided {
    /// The subdivided mesh (the input unchanged if it was not subdivided).
    pub(super) mesh: Mesh,
    /// The edges (sorted endpoints) that descend from a crease of the input, the only ones
    /// that may be classified [`EdgeClass::Sharp`]; `None` when the mesh was not subdivided.
    pub(super) creases: Option<HashSet<[u32; 2]>>,
}

/// The subdivision a mesh under `params.subdivide_below_faces` faces is given: Loop steps
/// until it has at least that many (at most [`MAX_SUBDIVISION_STEPS`], never past
/// [`MAX_SUBDIVIDED_FACES`]), the first of two or more with every edge over the angle kept
/// sharp, then the control points fitted to the input's facets. The object space stays the
/// input mesh's: a model's points mean the same.
pub(super) fn subdivide(
    mut mesh: Mesh,
    params: SurfaceParams,
    cancel: &CancelFlag,
) -> Result<Subdivided, Cancelled> {
    let mut steps = 0;
    let mut faces = mesh.triangles.len();
    while steps < MAX_SUBDIVISION_STEPS
        && faces < params.subdivide_below_faces
        && 4 * faces <= MAX_SUBDIVIDED_FACES
    {
        steps += 1;
        faces *= 4;
    }
    if steps == 0 {
        return Ok(Subdivided { mesh, creases: None });
    }
    let input = mesh.positions.clone();
    let mut levels = Vec::with_capacity(steps);
    let mut creases: Option<HashSet<[u32; 2]>> = None;
    let sharp_cos = params.sharp_angle_deg.to_radians().cos();
    let mut input_topology = None;
    for step in 0..steps {
        // The coarse mesh's creases (contrast test included) decide what stays sharp.
        let topology = Topology::of(&mesh, params, cancel)?;
        if step == 0 {
            input_topology = Some(topology.clone());
        }
        let Topology { triangles, face_normals, mut edges, .. } = topology;
        if let Some(allowed) = &creases {
            keep_only(&mut edges, allowed);
        }
        let n = mesh.positions.len() as u32;
        creases = Some(
            edges
                .iter()
                .enumerate()
                .filter(|(_, e)| e.class == EdgeClass::Sharp)
                .flat_map(|(i, e)| e.v.map(|v| [v.min(n + i as u32), v.max(n + i as u32)]))
                .collect(),
        );
        if step == 0 && steps >= 2 {
            // Semi-sharp for this step: what the later steps smooth is a facet finer.
            for e in edges.iter_mut().filter(|e| e.class == EdgeClass::Smooth) {
                let [a, b] = e.faces.map(|f| face_normals[f as usize]);
                if a.dot(b) < sharp_cos {
                    e.class = EdgeClass::Sharp;
                }
            }
        }
        let (positions, fine_triangles) = loop_step(&mesh.positions, &triangles, &edges);
        levels.push(Level { vertices: mesh.positions.len(), triangles, edges });
        mesh = Mesh { positions, triangles: fine_triangles, ..mesh };
        cancel.check()?;
    }
    if let Some(input_topology) = &input_topology {
        mesh.positions = fit_to_input(&input, &levels, &mesh.triangles, input_topology, cancel)?;
    }
    Ok(Subdivided { mesh, creases })
}

/// Every edge classified [`EdgeClass::Sharp`] that is not in `allowed` made smooth.
pub(super) fn keep_only(edges: &mut [Edge], allowed: &HashSet<[u32; 2]>) {
    for e in edges.iter_mut().filter(|e| e.class == EdgeClass::Sharp) {
        if !allowed.contains(&e.v) {
            e.class = EdgeClass::Smooth;
        }
    }
}

/// One subdivision step's input: the oriented faces and classified edges of a mesh of
/// `vertices` vertices.
struct Level {
    vertices: usize,
    triangles: Vec<[u32; 3]>,
    edges: Vec<Edge>,
}

/// Linear (midpoint) subdivision of `values` over `level`: the old values, then each edge's
/// mean, in [`loop_step`]'s order. Of the input's positions: each fine vertex's place on the
/// input's facets.
fn midpoint_step(values: &[DVec3], level: &Level) -> Vec<DVec3> {
    let mut out = values.to_vec();
    out.extend(
        level.edges.iter().map(|e| 0.5 * (values[e.v[0] as usize] + values[e.v[1] as usize])),
    );
    out
}

/// The input surface's normal at each fine vertex's place `target` on its facets: the input's
/// normals (split at its creases, [`split_normals`]) interpolated across the facet each fine
/// face lies in, averaged over the vertex's fine faces (a vertex on a crease gets the mean of
/// its sides'). Every step makes four faces of each in order, so fine face `t` lies in input
/// face `t / 4^steps`.
fn facet_normals(
    input: &[DVec3],
    target: &[DVec3],
    fine_triangles: &[[u32; 3]],
    input_topology: &Topology,
    steps: usize,
) -> Vec<DVec3> {
    let Topology { triangles, face_normals, edges, .. } = input_topology;
    let corners = split_normals(input, triangles, face_normals, edges);
    let per_face = 4usize.pow(steps as u32);
    let mut normals = vec![DVec3::ZERO; target.len()];
    for (i, t) in fine_triangles.iter().enumerate() {
        let f = i / per_face;
        let Some(&[a, b, c]) = triangles.get(f) else { break };
        let [a, b, c] = [a, b, c].map(|v| input[v as usize]);
        let doubled_area = (b - a).cross(c - a);
        let area2 = doubled_area.length_squared();
        for &v in t {
            let p = target[v as usize];
            // Barycentric coordinates of p in the facet (it lies in it).
            let weights = if area2 > 0.0 {
                let u = (c - b).cross(p - b).dot(doubled_area) / area2;
                let w = (b - a).cross(p - a).dot(doubled_area) / area2;
                [u, 1.0 - u - w, w]
            } else {
                [1.0 / 3.0; 3]
            };
            normals[v as usize] += (0..3).map(|k| weights[k] * corners[3 * f + k]).sum::<DVec3>();
        }
    }
    normals.into_iter().map(DVec3::normalize_or_zero).collect()
}

/// The transpose of [`midpoint_step`]: each coarse vertex gathers its own fine value and half
/// of each of its edges'.
fn midpoint_transpose(fine: &[DVec3], level: &Level) -> Vec<DVec3> {
    let mut out = fine[..level.vertices].to_vec();
    for (i, e) in level.edges.iter().enumerate() {
        let half = 0.5 * fine[level.vertices + i];
        out[e.v[0] as usize] += half;
        out[e.v[1] as usize] += half;
    }
    out
}

/// The fine positions of control points fitted so that their subdivision over `levels` lies
/// on the input's facets: LSPIA (Deng and Lin 2014), each round moving every control point by
/// the mean of the misses of the fine vertices it stands for, weighted by their linear (hat)
/// weights. An input vertex misses its own position; a new vertex only the plane through its
/// place on the facets (normal: that of the facets there), so it may slide along the surface
/// as Loop's weights put it.
fn fit_to_input(
    input: &[DVec3],
    levels: &[Level],
    fine_triangles: &[[u32; 3]],
    input_topology: &Topology,
    cancel: &CancelFlag,
) -> Result<Vec<DVec3>, Cancelled> {
    let subdivided = |controls: &[DVec3]| {
        levels
            .iter()
            .fold(controls.to_vec(), |x, level| loop_step(&x, &level.triangles, &level.edges).0)
    };
    let target = levels.iter().fold(input.to_vec(), |q, level| midpoint_step(&q, level));
    let normals = facet_normals(input, &target, fine_triangles, input_topology, levels.len());
    let weights = levels
        .iter()
        .rev()
        .fold(vec![DVec3::ONE; target.len()], |w, level| midpoint_transpose(&w, level));
    let mut controls = input.to_vec();
    for _ in 0..FIT_ROUNDS {
        let fine = subdivided(&controls);
        let misses: Vec<DVec3> = (0..fine.len())
            .map(|i| {
                let miss = target[i] - fine[i];
                if i < input.len() { miss } else { normals[i] * normals[i].dot(miss) }
            })
            .collect();
        let moves = levels.iter().rev().fold(misses, |m, level| midpoint_transpose(&m, level));
        for ((c, m), w) in controls.iter_mut().zip(&moves).zip(&weights) {
            *c += *m / *w;
        }
        cancel.check()?;
    }
    Ok(subdivided(&controls))
}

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
    use glam::DVec3;

    use super::{loop_step, midpoint_step};
    use crate::cancel::CancelFlag;
    use crate::geometry::procedural::{TriangleMesh, cuboid, icosphere};
    use crate::geometry::surface::topology::Topology;
    use crate::geometry::surface::{EdgeClass, Surface, SurfaceParams};
    use crate::io::mesh::{Mesh, MeshLimits};

    fn mesh_of(m: TriangleMesh) -> Mesh {
        Mesh::from_triangles(m.positions, m.triangles, &MeshLimits::default()).expect("valid")
    }

    /// An octahedron of radius 1: every edge bends 70.5°, faceting by the contrast test.
    fn octahedron() -> Mesh {
        let p = [DVec3::X, DVec3::NEG_X, DVec3::Y, DVec3::NEG_Y, DVec3::Z, DVec3::NEG_Z];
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

    /// `steps` plain Loop steps, no fit, no semi-sharp step: the surface before issue 29.
    fn plain_loop(mut mesh: Mesh, steps: usize) -> Mesh {
        for _ in 0..steps {
            let t = Topology::of(&mesh, SurfaceParams::default(), &CancelFlag::never()).unwrap();
            let (positions, triangles) = loop_step(&mesh.positions, &t.triangles, &t.edges);
            mesh = Mesh { positions, triangles, ..mesh };
        }
        mesh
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
        assert_eq!(fine.mesh.normalization, coarse.mesh.normalization, "same object space");
    }

    /// A coarse sphere: plain Loop shrinks it (every vertex moves inwards, 8% of the radius on
    /// 80 faces), the fitted surface lies on its facets: as close to the sphere as the facets'
    /// own points (the midpoints), its vertices moved half as far.
    #[test]
    fn a_coarse_sphere_is_subdivided_on_its_facets_not_inside_them() {
        let sphere = mesh_of(icosphere(DVec3::ZERO, 1.0, 1));
        let params = SurfaceParams { subdivide_below_faces: 1000, ..SurfaceParams::default() };
        let fitted = Surface::new(sphere.clone(), params);
        assert_eq!(fitted.triangles.len(), 80 * 16, "two steps");
        let loop_mesh = plain_loop(sphere.clone(), 2);
        let topology = Topology::of(&sphere, params, &CancelFlag::never()).unwrap();
        let level = super::Level {
            vertices: sphere.positions.len(),
            triangles: topology.triangles.clone(),
            edges: topology.edges.clone(),
        };
        let once = midpoint_step(&sphere.positions, &level);
        let once_mesh = Mesh {
            positions: once.clone(),
            triangles: loop_step(&sphere.positions, &topology.triangles, &topology.edges).1,
            ..sphere.clone()
        };
        let t1 = Topology::of(&once_mesh, params, &CancelFlag::never()).unwrap();
        let midpoints = midpoint_step(
            &once,
            &super::Level { vertices: once.len(), triangles: t1.triangles, edges: t1.edges },
        );
        let mean_radial_error =
            |p: &[DVec3]| p.iter().map(|p| (p.length() - 1.0).abs()).sum::<f64>() / p.len() as f64;
        let (fit, plain, mid) = (
            mean_radial_error(&fitted.mesh.positions),
            mean_radial_error(&loop_mesh.positions),
            mean_radial_error(&midpoints),
        );
        let moved = |p: &[DVec3]| {
            sphere.positions.iter().zip(p).map(|(a, b)| a.distance(*b)).fold(0.0, f64::max)
        };
        let (fit_moved, loop_moved) = (moved(&fitted.mesh.positions), moved(&loop_mesh.positions));
        assert!(
            fit <= 1.01 * mid && fit < 0.6 * plain,
            "fit {fit:.2e} loop {plain:.2e} midpoints {mid:.2e}"
        );
        assert!(
            fit_moved < 0.6 * loop_moved,
            "vertices moved {fit_moved:.2e}, by Loop {loop_moved:.2e}"
        );
    }

    /// A flat square of 32 triangles stays flat through two steps and the fit. Its boundary is
    /// one curve, corners included (as for Loop, which rounds them inwards): fitted to pass
    /// through them, it bulges past the square by up to 7% of an edge beside them.
    #[test]
    fn a_plane_stays_a_plane() {
        let n = 5;
        let positions = (0..n * n)
            .map(|i| {
                DVec3::new((i % n) as f64 / (n - 1) as f64, (i / n) as f64 / (n - 1) as f64, 0.0)
            })
            .collect();
        let mut triangles = Vec::new();
        for y in 0..n - 1 {
            for x in 0..n - 1 {
                let v = (y * n + x) as u32;
                let n = n as u32;
                triangles.extend([[v, v + 1, v + n + 1], [v, v + n + 1, v + n]]);
            }
        }
        let plane = Mesh::from_triangles(positions, triangles, &MeshLimits::default()).unwrap();
        let params = SurfaceParams { subdivide_below_faces: 500, ..SurfaceParams::default() };
        let surface = Surface::new(plane, params);
        assert_eq!(surface.triangles.len(), 32 * 16);
        let inside = |c: f64| (-0.025..=1.025).contains(&c);
        for p in &surface.mesh.positions {
            assert!(p.z.abs() < 1e-12 && inside(p.x) && inside(p.y), "{p} left the square");
        }
    }

    /// A box's creases and corners stay sharp and in place, its faces flat, and no new crease
    /// appears: 12 edges in 4 pieces each after two steps.
    #[test]
    fn a_box_keeps_its_faces_creases_and_corners() {
        let cube = mesh_of(cuboid(DVec3::ZERO, DVec3::ONE));
        let params = SurfaceParams { subdivide_below_faces: 100, ..SurfaceParams::default() };
        let surface = Surface::new(cube.clone(), params);
        assert_eq!(surface.triangles.len(), 12 * 16);
        for p in &surface.mesh.positions {
            assert!((p.abs().max_element() - 0.5).abs() < 1e-9, "{p} left the box's faces");
        }
        for (a, b) in cube.positions.iter().zip(&surface.mesh.positions) {
            assert!(a.distance(*b) < 1e-9, "corner {a} moved to {b}");
        }
        let creases: Vec<_> =
            surface.edges.iter().filter(|e| e.class == EdgeClass::Sharp).collect();
        assert_eq!(creases.len(), 48, "the box's 12 edges, 4 pieces each");
        for e in creases {
            let [a, b] = e.v.map(|v| surface.position(v));
            let on_edges = |p: DVec3| {
                p.abs().to_array().iter().filter(|c| (*c - 0.5).abs() < 1e-9).count() >= 2
            };
            assert!(on_edges(a) && on_edges(b), "crease {a}–{b} off the box's edges");
        }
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
        let on_a_face = |p: DVec3| (p.x.abs() + p.y.abs() + p.z.abs() - 1.0).abs() < 1e-12;
        assert!(surface.mesh.positions.iter().all(|&p| on_a_face(p)), "the shape is kept");
    }
}
