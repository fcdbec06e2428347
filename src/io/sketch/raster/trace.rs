//! Stage 4: the skeleton to polylines. The skeleton's pixels form a graph (8-neighbours);
//! its nodes are the ends (one neighbour) and the junctions (three or more; adjacent junction
//! pixels are one junction, placed at their centroid). Every branch between two nodes is one
//! polyline, and a loop with no node is one closed polyline: junctions split strokes, except
//! that the two branches continuing each other straight through a junction stay one.
//!
//! Thinning grows a short spur wherever a line's outline has a bump (pencil grain, a JPEG
//! block); a branch from an end to a junction shorter than the line is wide is such a spur
//! and is removed, and the two branches left at its junction become one.

use std::collections::{HashMap, HashSet};

use glam::DVec2;

use super::{NEIGHBOURS, Plane};
use crate::cancel::{CancelFlag, Cancelled};

/// The pixel loops check for cancellation once every this many pixels.
const CHECK_EVERY_PX: usize = 4096;

/// A traced branch: pixel centres (or junction centroids at its ends), image pixels.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Branch {
    pub(super) points_px: Vec<DVec2>,
    /// The last point joins the first (the first point is not repeated).
    pub(super) closed: bool,
}

/// The skeleton pixels walks have passed, a flag per pixel of the picture: a byte each, less
/// than a set of the skeleton's pixels takes once the skeleton is a few percent of them.
struct Visited(Vec<bool>);

impl Visited {
    fn new(pixels: usize) -> Self {
        Visited(vec![false; pixels])
    }

    fn contains(&self, i: usize) -> bool {
        self.0[i]
    }

    /// Marks `i`; false when it was marked already.
    fn insert(&mut self, i: usize) -> bool {
        !std::mem::replace(&mut self.0[i], true)
    }
}

/// A branch in the graph, with the nodes at its ends (`None` for a closed loop).
struct Edge {
    ends: Option<(usize, usize)>,
    branch: Branch,
}

fn centre(i: usize, width: usize) -> DVec2 {
    DVec2::new((i % width) as f64 + 0.5, (i / width) as f64 + 0.5)
}

/// The skeleton pixels 8-adjacent to `i`.
fn neighbours(skeleton: &Plane, i: usize) -> impl Iterator<Item = usize> + '_ {
    let (w, h) = (skeleton.width as isize, skeleton.height as isize);
    let (x, y) = ((i % skeleton.width) as isize, (i / skeleton.width) as isize);
    NEIGHBOURS.iter().filter_map(move |&(dx, dy)| {
        let (nx, ny) = (x + dx, y + dy);
        let inside = nx >= 0 && ny >= 0 && nx < w && ny < h;
        let j = (ny * w + nx) as usize;
        (inside && skeleton.data[j] != 0).then_some(j)
    })
}

/// Traces `skeleton` (1 on the skeleton) into branches; spurs shorter than `spur_px` are
/// removed first, and at junctions the branches that continue each other (directions
/// measured over `reach_px`; 0 splits every junction) stay one. Stops soon after `cancel` is
/// raised.
pub(super) fn trace(
    skeleton: &Plane,
    spur_px: f64,
    reach_px: f64,
    cancel: &CancelFlag,
) -> Result<Vec<Branch>, Cancelled> {
    let tick = |k: usize| if k.is_multiple_of(CHECK_EVERY_PX) { cancel.check() } else { Ok(()) };
    let w = skeleton.width;
    let pixels: Vec<usize> = (0..skeleton.data.len()).filter(|&i| skeleton.data[i] != 0).collect();
    // Counted when needed rather than kept: a map of every skeleton pixel's degree was most
    // of tracing's memory on a noisy picture.
    let degree = |i: usize| neighbours(skeleton, i).count();
    // Nodes: every end pixel alone, every 8-connected cluster of junction pixels together.
    let mut node_of: HashMap<usize, usize> = HashMap::new();
    let mut node_px: Vec<DVec2> = Vec::new();
    let mut node_is_end: Vec<bool> = Vec::new();
    for (k, &i) in pixels.iter().enumerate() {
        tick(k)?;
        let d = degree(i);
        if d == 2 || d == 0 || node_of.contains_key(&i) {
            continue;
        }
        let id = node_px.len();
        let mut cluster = vec![i];
        node_of.insert(i, id);
        if d >= 3 {
            let mut k = 0;
            // Each junction pixel joins one cluster once: the walk ends.
            while k < cluster.len() {
                let p = cluster[k];
                for j in neighbours(skeleton, p) {
                    if degree(j) >= 3 && !node_of.contains_key(&j) {
                        node_of.insert(j, id);
                        cluster.push(j);
                    }
                }
                k += 1;
            }
        }
        let sum: DVec2 = cluster.iter().map(|&p| centre(p, w)).sum();
        node_px.push(sum / cluster.len() as f64);
        node_is_end.push(d == 1);
    }
    let mut edges: Vec<Edge> = Vec::new();
    let mut visited = Visited::new(skeleton.data.len());
    let mut direct: HashSet<(usize, usize)> = HashSet::new();
    for (k, &p) in pixels.iter().enumerate() {
        tick(k)?;
        let Some(&a) = node_of.get(&p) else { continue };
        for q in neighbours(skeleton, p) {
            match node_of.get(&q) {
                Some(&b) if b == a => {}
                Some(&b) => {
                    if direct.insert((a.min(b), a.max(b))) {
                        let points_px = vec![node_px[a], node_px[b]];
                        let branch = Branch { points_px, closed: false };
                        edges.push(Edge { ends: Some((a, b)), branch });
                    }
                }
                None if visited.contains(q) => {}
                None => {
                    let (points, end) = walk(skeleton, p, q, &node_of, &mut visited);
                    let mut points_px = vec![node_px[a]];
                    points_px.extend(points.iter().map(|&i| centre(i, w)));
                    match end {
                        Some(b) => {
                            points_px.push(node_px[b]);
                            let branch = Branch { points_px, closed: false };
                            edges.push(Edge { ends: Some((a, b)), branch });
                        }
                        // A walk that met a visited pixel (not a node) stops there.
                        None => edges.push(Edge {
                            ends: Some((a, a)),
                            branch: Branch { points_px, closed: false },
                        }),
                    }
                }
            }
        }
    }
    // What is left are loops without a node: each a closed branch.
    for (k, &p) in pixels.iter().enumerate() {
        tick(k)?;
        if degree(p) != 2 || visited.contains(p) {
            continue;
        }
        visited.insert(p);
        let Some(q) = neighbours(skeleton, p).next() else { continue };
        let (mut points, _) = walk(skeleton, p, q, &node_of, &mut visited);
        points.insert(0, p);
        let points_px = points.iter().map(|&i| centre(i, w)).collect();
        edges.push(Edge { ends: None, branch: Branch { points_px, closed: true } });
    }
    let edges = prune_spurs(edges, &node_is_end, spur_px);
    cancel.check()?;
    Ok(merge_through(edges, &node_px, reach_px))
}

/// Walks from node pixel `from` through `first` along pixels of degree 2, marking them
/// visited, until a node pixel (returned) or a pixel already visited (`None`). Returns the
/// degree-2 pixels passed.
fn walk(
    skeleton: &Plane,
    from: usize,
    first: usize,
    node_of: &HashMap<usize, usize>,
    visited: &mut Visited,
) -> (Vec<usize>, Option<usize>) {
    let mut points = vec![first];
    visited.insert(first);
    let (mut previous, mut current) = (from, first);
    // Every step visits a new pixel or stops: at most one step per skeleton pixel.
    loop {
        let next = neighbours(skeleton, current).find(|&j| j != previous);
        let Some(next) = next else { return (points, None) };
        if let Some(&node) = node_of.get(&next) {
            return (points, Some(node));
        }
        if !visited.insert(next) {
            return (points, None);
        }
        points.push(next);
        (previous, current) = (current, next);
    }
}

fn length_px(points: &[DVec2]) -> f64 {
    points.windows(2).map(|w| w[0].distance(w[1])).sum()
}

/// Removes the branches from an end to a junction, and from a junction back to itself,
/// shorter than `spur_px`.
fn prune_spurs(edges: Vec<Edge>, node_is_end: &[bool], spur_px: f64) -> Vec<Edge> {
    let mut degree = vec![0usize; node_is_end.len()];
    for (a, b) in edges.iter().filter_map(|e| e.ends) {
        degree[a] += 1;
        degree[b] += 1;
    }
    edges
        .into_iter()
        .filter(|e| match e.ends {
            Some((a, b)) => {
                let spur = (node_is_end[a] && degree[b] >= 3) || (node_is_end[b] && degree[a] >= 3);
                // A tiny loop from a junction back to itself is a pinhole's remainder.
                let knot = a == b && !node_is_end[a];
                !((spur || knot) && length_px(&e.branch.points_px) < spur_px)
            }
            None => true,
        })
        .collect()
}

/// Most a stroke may turn where it is continued through a junction, degrees.
const CONTINUE_ANGLE_DEG: f64 = 30.0;

/// Joins the two branches at every node that has exactly two (a junction whose spur was
/// removed, or a loop's one node), so only real ends and junctions split strokes. At a
/// junction of three or more, the two branches that continue each other best (their
/// directions over `reach_px` from the node within [`CONTINUE_ANGLE_DEG`] of a straight line)
/// are one stroke and the others end there: a T-junction's bar stays whole, its stem ends
/// on it, as in the drawing it was scanned from; a crossing keeps both lines.
fn merge_through(edges: Vec<Edge>, node_px: &[DVec2], reach_px: f64) -> Vec<Branch> {
    let nodes = node_px.len();
    let mut edges: Vec<Option<Edge>> = edges.into_iter().map(Some).collect();
    let mut at: Vec<Vec<usize>> = vec![Vec::new(); nodes];
    for (k, e) in edges.iter().enumerate() {
        if let Some((a, b)) = e.as_ref().and_then(|e| e.ends) {
            at[a].push(k);
            at[b].push(k);
        }
    }
    // Every merge removes an edge or closes one: at most one per edge.
    for node in 0..nodes {
        let pairs = if at[node].len() == 2 {
            vec![(at[node][0], at[node][1])]
        } else {
            continuations(&edges, &at[node], node, node_px[node], reach_px)
        };
        for (k1, k2) in pairs {
            at[node].retain(|&k| k != k1 && k != k2);
            merge_at(&mut edges, &mut at, node, k1, k2);
        }
    }
    edges.into_iter().flatten().map(|e| e.branch).collect()
}

/// The pairs of branches at junction `node` that continue each other, straightest first,
/// each branch in one pair at most; branches with both ends there take no part.
fn continuations(
    edges: &[Option<Edge>],
    incident: &[usize],
    node: usize,
    at_px: DVec2,
    reach_px: f64,
) -> Vec<(usize, usize)> {
    if reach_px <= 0.0 {
        return Vec::new();
    }
    // The direction each branch leaves the node in: towards its point `reach_px` along it.
    let outward: Vec<(usize, DVec2)> = incident
        .iter()
        .filter_map(|&k| {
            let e = edges[k].as_ref()?;
            let (a, b) = e.ends?;
            if a == b {
                return None;
            }
            let points = &e.branch.points_px;
            let from_start = a == node;
            let mut travelled = 0.0;
            let mut far = at_px;
            for i in 1..points.len() {
                let (p, q) = if from_start {
                    (points[i - 1], points[i])
                } else {
                    (points[points.len() - i], points[points.len() - 1 - i])
                };
                travelled += p.distance(q);
                far = q;
                if travelled >= reach_px {
                    break;
                }
            }
            let d = (far - at_px).normalize_or_zero();
            (d != DVec2::ZERO).then_some((k, d))
        })
        .collect();
    let straight = -CONTINUE_ANGLE_DEG.to_radians().cos();
    let mut candidates: Vec<(f64, usize, usize)> = Vec::new();
    for (i, &(k1, d1)) in outward.iter().enumerate() {
        for &(k2, d2) in &outward[i + 1..] {
            let cos = d1.dot(d2);
            if cos <= straight {
                candidates.push((cos, k1, k2));
            }
        }
    }
    candidates.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut taken: HashSet<usize> = HashSet::new();
    let mut pairs = Vec::new();
    for (_, k1, k2) in candidates {
        if !taken.contains(&k1) && !taken.contains(&k2) {
            taken.extend([k1, k2]);
            pairs.push((k1, k2));
        }
    }
    pairs
}

/// Joins branches `k1` and `k2` at `node` into `k1` (or closes `k1` when they are one loop),
/// repointing `k2`'s other end to it.
fn merge_at(edges: &mut [Option<Edge>], at: &mut [Vec<usize>], node: usize, k1: usize, k2: usize) {
    if k1 == k2 {
        if let Some(e) = edges[k1].as_mut() {
            e.ends = None;
            e.branch.closed = true;
            e.branch.points_px.pop();
        }
        return;
    }
    let (Some(mut e1), Some(mut e2)) = (edges[k1].take(), edges[k2].take()) else { return };
    let (Some((a1, b1)), Some((a2, b2))) = (e1.ends, e2.ends) else { return };
    // e1 ends at `node`, e2 starts there.
    let start = if b1 == node {
        a1
    } else {
        e1.branch.points_px.reverse();
        b1
    };
    let end = if a2 == node {
        b2
    } else {
        e2.branch.points_px.reverse();
        a2
    };
    e1.branch.points_px.extend(e2.branch.points_px.into_iter().skip(1));
    e1.ends = Some((start, end));
    for k in at[end].iter_mut().filter(|k| **k == k2) {
        *k = k1;
    }
    edges[k1] = Some(e1);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane(width: usize, height: usize, f: impl Fn(usize, usize) -> bool) -> Plane {
        super::super::test_plane(width, height, |x, y| u8::from(f(x, y)))
    }

    #[test]
    fn a_t_junction_gives_three_branches_meeting_there() {
        // A bar along y = 10 from x = 5 to 35 and a stem down from (20, 10) to (20, 30).
        let skeleton = plane(40, 40, |x, y| {
            (y == 10 && (5..=35).contains(&x)) || (x == 20 && (10..=30).contains(&y))
        });
        let branches = trace(&skeleton, 2.0, 0.0, &CancelFlag::never()).unwrap();
        assert_eq!(branches.len(), 3, "{branches:?}");
        let junction = DVec2::new(20.5, 10.5);
        for b in &branches {
            assert!(!b.closed);
            let ends = [b.points_px[0], *b.points_px.last().unwrap()];
            assert!(ends.iter().any(|p| p.distance(junction) < 1.0), "{ends:?}");
        }
        let total: f64 = branches.iter().map(|b| length_px(&b.points_px)).sum();
        assert!((total - 50.0).abs() < 1.0, "{total}");
    }

    #[test]
    fn a_t_junction_keeps_its_bar_whole_and_a_crossing_both_lines() {
        let t = plane(40, 40, |x, y| {
            (y == 10 && (5..=35).contains(&x)) || (x == 20 && (10..=30).contains(&y))
        });
        let mut lengths: Vec<f64> = trace(&t, 2.0, 6.0, &CancelFlag::never())
            .unwrap()
            .iter()
            .map(|b| length_px(&b.points_px))
            .collect();
        lengths.sort_by(f64::total_cmp);
        assert_eq!(lengths.len(), 2, "{lengths:?}");
        assert!((lengths[0] - 20.0).abs() < 1.0 && (lengths[1] - 30.0).abs() < 1.0);
        let x = plane(40, 40, |x, y| {
            (y == 20 && (5..=35).contains(&x)) || (x == 20 && (5..=35).contains(&y))
        });
        let lines = trace(&x, 2.0, 6.0, &CancelFlag::never()).unwrap();
        assert_eq!(lines.len(), 2, "{lines:?}");
        for line in &lines {
            let (a, b) = (line.points_px[0], *line.points_px.last().unwrap());
            assert!(a.x == b.x || a.y == b.y, "a straight line through: {a} → {b}");
        }
        // A corner at a junction is no continuation: a Y splits into three.
        let y = plane(40, 40, |x, y| {
            (x == 20 && (20..=35).contains(&y))
                || (y < 20 && (x as i64 - 20).abs() == 20 - y as i64 && y >= 8)
        });
        assert_eq!(trace(&y, 2.0, 6.0, &CancelFlag::never()).unwrap().len(), 3);
    }

    #[test]
    fn a_circle_gives_one_closed_branch() {
        let ring = |x: usize, y: usize| {
            let r = ((x as f64 - 30.0).powi(2) + (y as f64 - 30.0).powi(2)).sqrt();
            (17.0..23.0).contains(&r)
        };
        let mut skeleton = plane(60, 60, ring);
        super::super::thin::thin(&mut skeleton, &CancelFlag::never()).unwrap();
        let branches = trace(&skeleton, 3.0, 6.0, &CancelFlag::never()).unwrap();
        assert_eq!(branches.len(), 1, "{branches:?}");
        assert!(branches[0].closed);
        let r: Vec<f64> =
            branches[0].points_px.iter().map(|p| p.distance(DVec2::new(30.5, 30.5))).collect();
        assert!(r.iter().all(|r| (18.0..22.0).contains(r)), "{r:?}");
    }

    #[test]
    fn a_short_spur_is_removed_and_its_line_stays_whole() {
        let skeleton = plane(40, 20, |x, y| {
            (y == 10 && (2..=37).contains(&x)) || (x == 20 && (11..=12).contains(&y))
        });
        let branches = trace(&skeleton, 4.0, 6.0, &CancelFlag::never()).unwrap();
        assert_eq!(branches.len(), 1, "{branches:?}");
        assert!((length_px(&branches[0].points_px) - 35.0).abs() < 0.5);
    }
}
