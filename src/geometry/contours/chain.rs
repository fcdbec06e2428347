//! Chaining: segments joined through nodes of degree two into maximal polylines, cut where
//! they leave the camera's depth range.

use glam::{DMat4, DVec3};

use super::segments::{Node, Segment, Support};
use super::types::CurveKind;
use crate::io::camera::Camera;

/// A chained 3D polyline before projection: `points[i]..points[i+1]` lies on `support[i]`.
pub(super) struct Chain {
    pub(super) kind: CurveKind,
    pub(super) closed: bool,
    pub(super) points: Vec<DVec3>,
    pub(super) support: Vec<Support>,
}

/// Chains segments into maximal polylines. A curve passes through a node only when exactly
/// two segments of its kind meet there and (at mesh vertices) it turns by less than
/// `corner_angle`, in 3D and in the image; otherwise the node is a junction, an end or a corner. A crease
/// ending on a silhouette therefore stops there while the silhouette runs on.
pub(super) fn chain_segments(
    segments: &[Segment],
    camera: &Camera,
    corner_angle: f64,
) -> Vec<Chain> {
    // Sorted by node, then kind, the segment ends of one kind at a node are adjacent. A chain
    // passes only a node where exactly two of them meet, so each end keeps the other segment
    // of such a pair: one lookup per step, and a node where thousands of segments meet costs
    // no more than any other.
    const NONE: u32 = u32::MAX;
    let key = |node: Node, kind: CurveKind| -> u64 {
        let (tag, id) = match node {
            Node::Vertex(v) => (0, v),
            Node::EdgePoint(e) => (1, e),
            Node::FaceEdgePoint(c) => (2, c),
        };
        (tag << 34) | (u64::from(id) << 2) | kind as u64
    };
    let mut incidence: Vec<(u64, u32)> = segments
        .iter()
        .enumerate()
        .flat_map(|(i, s)| s.nodes.map(|node| (key(node, s.kind), i as u32)))
        .collect();
    incidence.sort_unstable();
    let mut partner = vec![[NONE; 2]; segments.len()];
    for group in incidence.chunk_by(|a, b| a.0 == b.0) {
        if let &[(k, s0), (_, s1)] = group {
            for (s, other) in [(s0, s1), (s1, s0)] {
                let seg = &segments[s as usize];
                let end = usize::from(key(seg.nodes[0], seg.kind) != k);
                partner[s as usize][end] = other;
            }
        }
    }
    let cos_corner = corner_angle.cos();
    // The other segment through `node` if the chain may continue there from `from`.
    let continue_through = |node: Node, from: u32| -> Option<u32> {
        let end = usize::from(segments[from as usize].nodes[0] != node);
        let next = partner[from as usize][end];
        if next == NONE || next == from {
            return None; // a junction or an end, or a one-segment loop
        }
        let (a, b) = (&segments[from as usize], &segments[next as usize]);
        if let Node::Vertex(_) = node {
            // A corner of the shape (cube edges meeting) or of its projection ends a curve.
            let far = |s: &Segment| if s.nodes[0] == node { s.points[1] } else { s.points[0] };
            let here = if a.nodes[0] == node { a.points[0] } else { a.points[1] };
            let turns = |p0: DVec3, p1: DVec3, p2: DVec3| {
                (p1 - p0).normalize_or_zero().dot((p2 - p1).normalize_or_zero()) < cos_corner
            };
            if turns(far(a), here, far(b)) {
                return None;
            }
            if let (Some(p0), Some(p1), Some(p2)) =
                (camera.project(far(a)), camera.project(here), camera.project(far(b)))
                && turns(p0.extend(0.0), p1.extend(0.0), p2.extend(0.0))
            {
                return None;
            }
        }
        Some(next)
    };

    let mut used = vec![false; segments.len()];
    let mut chains = Vec::new();
    for start in 0..segments.len() {
        if used[start] {
            continue;
        }
        used[start] = true;
        let s = &segments[start];
        // Walks from `node`, leaving segment `start`: the points reached, each with the
        // support of the segment reaching it, and whether the walk came back to `start`.
        let mut walk = |mut node: Node| -> (Vec<(DVec3, Support)>, bool) {
            let (mut reached, mut from) = (Vec::new(), start as u32);
            while let Some(next) = continue_through(node, from) {
                if next as usize == start {
                    return (reached, true);
                }
                if used[next as usize] {
                    break;
                }
                used[next as usize] = true;
                let seg = &segments[next as usize];
                let (far_node, far_point) = if seg.nodes[0] == node {
                    (seg.nodes[1], seg.points[1])
                } else {
                    (seg.nodes[0], seg.points[0])
                };
                reached.push((far_point, seg.support));
                node = far_node;
                from = next;
            }
            (reached, false)
        };
        let (forward, closed) = walk(s.nodes[1]);
        let backward = if closed { Vec::new() } else { walk(s.nodes[0]).0 };
        // Assemble: reversed backward walk, the start segment, the forward walk.
        let mut points = Vec::with_capacity(backward.len() + forward.len() + 2);
        let mut support = Vec::with_capacity(backward.len() + forward.len() + 1);
        // Each backward entry's segment runs from its point toward the start.
        for &(p, sup) in backward.iter().rev() {
            points.push(p);
            support.push(sup);
        }
        points.push(s.points[0]);
        support.push(s.support);
        points.push(s.points[1]);
        for &(p, sup) in &forward {
            points.push(p);
            support.push(sup);
        }
        // A closed walk's last point is already back at the start node.
        chains.push(Chain { kind: s.kind, closed, points, support });
    }
    chains
}

/// Cuts a chain where it leaves the camera's depth range (in front of the near plane, behind
/// the eye, past the far plane). No sample there is visible, and a point just in front of the
/// eye projects arbitrarily far: the chain's length in the image would mean nothing.
pub(super) fn split_outside_depth_range(chain: Chain, clip: DMat4) -> Vec<Chain> {
    let in_range: Vec<bool> = chain
        .points
        .iter()
        .map(|&p| {
            let clip = clip * p.extend(1.0);
            clip.w > 1e-9 && clip.z.abs() <= clip.w
        })
        .collect();
    if in_range.iter().all(|&b| b) {
        return vec![chain];
    }
    let mut pieces = Vec::new();
    let empty =
        || Chain { kind: chain.kind, closed: false, points: Vec::new(), support: Vec::new() };
    let mut current = empty();
    for (i, &p) in chain.points.iter().enumerate() {
        if in_range[i] {
            if !current.points.is_empty() {
                current.support.push(chain.support[i - 1]);
            }
            current.points.push(p);
        } else if !current.points.is_empty() {
            pieces.push(std::mem::replace(&mut current, empty()));
        }
    }
    if !current.points.is_empty() {
        pieces.push(current);
    }
    pieces.retain(|c| c.points.len() >= 2);
    pieces
}
