//! Segment emission: the zero crossings of `g(v) = n_v·(v − eye)` inside faces (interpolated
//! occluding contours) and the feature edges, split where they turn into silhouettes.

use glam::DVec3;

use super::types::CurveKind;
use crate::geometry::surface::{EdgeClass, Surface};
use crate::io::camera::Eye;

/// Node where segments meet, for chaining. Interpolated contour points on a smooth edge are
/// shared by both faces; on a sharp edge or boundary each face ends its own curve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub(super) enum Node {
    Vertex(u32),
    EdgePoint(u32),
    /// `3·face + k`: the crossing of face edge `k` when that edge is not smooth.
    FaceEdgePoint(u32),
}

/// What a segment lies on, for visibility: its own faces never hide it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Support {
    /// Inside one face: an interpolated contour.
    Face(u32),
    /// On a mesh edge (crease, boundary): its incident faces (the same twice at a boundary).
    Edge([u32; 2]),
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Segment {
    pub(super) nodes: [Node; 2],
    pub(super) points: [DVec3; 2],
    pub(super) kind: CurveKind,
    pub(super) support: Support,
}

/// Where the linear function with values `ga` at `pa` and `gb` at `pb` vanishes, if it
/// changes sign (`g ≥ 0` counts as positive). Always evaluated in the edge's canonical
/// direction, so every caller gets bit-identical points for the same edge.
fn crossing(ga: f64, gb: f64, pa: DVec3, pb: DVec3) -> Option<(f64, DVec3)> {
    if (ga >= 0.0) == (gb >= 0.0) {
        return None;
    }
    let t = ga / (ga - gb);
    Some((t, pa + (pb - pa) * t))
}

pub(super) fn emit_segments(surface: &Surface, eye: Eye) -> Vec<Segment> {
    let positions = &surface.mesh.positions;
    // g at every face corner, with that corner's (split) normal. One loop per kind of eye
    // rather than a closure per corner: this runs over every corner of the mesh per view.
    let mut g: Vec<f64> = Vec::with_capacity(3 * surface.triangles.len());
    let corners = surface.triangles.iter().flatten().zip(&surface.corner_normals);
    match eye {
        Eye::Point(e) => g.extend(corners.map(|(&v, n)| n.dot(positions[v as usize] - e))),
        Eye::Direction(d) => g.extend(corners.map(|(_, n)| n.dot(d))),
    }
    // g of face `f` at both ends of its edge `k`, in the edge's canonical order.
    let edge_g = |f: usize, k: usize| -> (f64, f64) {
        let (ga, gb) = (g[3 * f + k], g[3 * f + (k + 1) % 3]);
        let e = &surface.edges[surface.face_edges[f][k] as usize];
        if surface.triangles[f][k] == e.v[0] { (ga, gb) } else { (gb, ga) }
    };
    let mut segments = Vec::new();

    // Interpolated occluding contours: the zero set of g inside each face.
    for (f, corner_g) in g.chunks_exact(3).enumerate() {
        // A face whose corners agree in sign has no crossing (most faces, in any view); one
        // whose corners disagree has exactly two.
        let front = corner_g.iter().filter(|&&x| x >= 0.0).count();
        if front == 0 || front == 3 {
            continue;
        }
        let mut ends = [(Node::Vertex(0), DVec3::ZERO); 2];
        let mut found = 0;
        for k in 0..3 {
            let e = surface.face_edges[f][k];
            let edge = &surface.edges[e as usize];
            let (ga, gb) = edge_g(f, k);
            if let Some((_, point)) =
                crossing(ga, gb, surface.position(edge.v[0]), surface.position(edge.v[1]))
            {
                let node = if edge.class == EdgeClass::Smooth {
                    Node::EdgePoint(e)
                } else {
                    Node::FaceEdgePoint((3 * f + k) as u32)
                };
                ends[found] = (node, point);
                found += 1;
            }
        }
        let [(n0, p0), (n1, p1)] = ends;
        segments.push(Segment {
            nodes: [n0, n1],
            points: [p0, p1],
            kind: CurveKind::Silhouette,
            support: Support::Face(f as u32),
        });
    }

    // Feature edges. A sharp edge is a silhouette where its two sides disagree in the sign
    // of g (one front-, one back-facing) and a crease elsewhere; it is split at each side's
    // zero crossing, the very node where that side's interpolated contour ends, so the
    // occluding contour runs on along the crease instead of breaking into fragments.
    for &e in &surface.feature_edges {
        let e = e as usize;
        let edge = &surface.edges[e];
        let (pa, pb) = (surface.position(edge.v[0]), surface.position(edge.v[1]));
        let whole = |kind| Segment {
            nodes: [Node::Vertex(edge.v[0]), Node::Vertex(edge.v[1])],
            points: [pa, pb],
            kind,
            support: Support::Edge(edge.faces),
        };
        match edge.class {
            EdgeClass::Smooth => {}
            EdgeClass::Boundary => segments.push(whole(CurveKind::Boundary)),
            EdgeClass::NonManifold => segments.push(whole(CurveKind::Crease)),
            EdgeClass::Sharp => {
                let sides: [(usize, usize); 2] = edge.faces.map(|f| {
                    let f = f as usize;
                    (f, (0..3).find(|&k| surface.face_edges[f][k] as usize == e).unwrap_or(0))
                });
                let side_g = sides.map(|(f, k)| edge_g(f, k));
                let mut breaks: Vec<(f64, Node, DVec3)> = vec![(0.0, Node::Vertex(edge.v[0]), pa)];
                for (&(f, k), &(ga, gb)) in sides.iter().zip(&side_g) {
                    if let Some((t, point)) = crossing(ga, gb, pa, pb) {
                        breaks.push((t, Node::FaceEdgePoint((3 * f + k) as u32), point));
                    }
                }
                breaks.push((1.0, Node::Vertex(edge.v[1]), pb));
                breaks.sort_by(|a, b| a.0.total_cmp(&b.0));
                for w in breaks.windows(2) {
                    let (t0, n0, p0) = w[0];
                    let (t1, n1, p1) = w[1];
                    let tm = 0.5 * (t0 + t1);
                    let sign = |(ga, gb): (f64, f64)| ga + (gb - ga) * tm >= 0.0;
                    let kind = if sign(side_g[0]) != sign(side_g[1]) {
                        CurveKind::Silhouette
                    } else {
                        CurveKind::Crease
                    };
                    segments.push(Segment {
                        nodes: [n0, n1],
                        points: [p0, p1],
                        kind,
                        support: Support::Edge(edge.faces),
                    });
                }
            }
        }
    }
    segments
}
