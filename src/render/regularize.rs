//! Regularization of a deviated drawing (SPEC §8, paper §4.4).
//!
//! Inference moves every contour sample by the learned deviation, and two curves that meet in
//! the analytic drawing are moved differently: where a contour disappears behind an occluding
//! contour (a T-junction) its end comes off the occluder or overshoots it, which reads as a
//! different shape. This module finds the junctions of the analytic drawing and restores them
//! in the deviated one: each junction end is moved onto the deviated other curve at the
//! junction's parameter, the correction fading out smoothly over the end of the curve, and an
//! end that still crosses the other curve is cut at the crossing. Everything away from
//! junction ends keeps the deviation exactly — it is the artist's style.
//!
//! Decisions the spec left open (measurements: the ignored tests `measure_end_distances` and
//! `measure_blend` in `tests/integration/regularize.rs`, six real meshes in four views each):
//! - **Tolerance** 0.75·l. Of the open-curve ends where the curve runs on hidden behind
//!   something in front (occlusion ends, the T-junctions of the drawing) and that lie within
//!   2·l of another curve, 69% lie within 0.1·l of it (visibility is bisected to l/256, then
//!   the polylines' chord error), 84% within 0.5·l, 89% within 0.75·l, 94% within l — the
//!   tail is coarse meshes (cow, teapot), where the occluder is drawn as the interpolated
//!   contour but the ray hits the polygonal surface, a fraction of a face apart. Ends that
//!   are not occlusion ends lie at every distance (about 150 of 3,470 ends per 0.25·l), so
//!   every widening also takes curves that merely pass near an end. 0.75·l is 2.25 stroke
//!   widths (`stroke_width_for`): an analytic gap below it reads as touching, one above it
//!   as a gap, so the tolerance is where the analytic drawing's look changes.
//! - **Which curves.** Only open curves have ends; an end may lie on a closed curve anywhere.
//!   A curve's end on its own interior is not a junction: 5 of the 3,470 ends measured lie
//!   within the tolerance of their own curve (10 samples away or more), and re-attaching a
//!   curve to itself would move its own target.
//! - **End meeting end.** An end prefers a candidate whose nearest point is away from that
//!   curve's ends (a true T). Failing one, an end within the tolerance of another curve's
//!   end is a junction too (`at_other_end`): the corners and continuations of the analytic
//!   drawing are its topology as much as the T's. When two ends choose each other, only the
//!   higher-indexed curve attaches (to the lower), or the two would chase each other.
//!   Ends that share their 3D point (crease corners: most of fandisk's junctions) deviate
//!   identically and hold without help.
//! - **Order.** A curve is attached only after every curve it attaches to is final
//!   (topological order, smallest index first among the ready ones); in a cycle the
//!   smallest unprocessed index goes next, its unfinished targets taken as they are.
//! - **Blend** 8 samples. Under the synthetic `mixed` field the end corrections are small
//!   (median 0.04·l, 99th percentile 1.4·l, largest 2.7·l); the turning the blend adds stays
//!   below 0.34 rad at the 99.9th percentile with 8 samples, 0.42 with 4, 0.29 with 16 —
//!   longer blends buy little smoothness and spread the departure from the learned
//!   deviation over more of the curve. A curve shorter than the blend is blended over its
//!   whole length, each end's correction vanishing at the other end.
//! - **Trimming** looks within the last `2·blend_samples + 2` segments of the end (half the
//!   curve if both ends are junctions): the re-attachment moves at most the blend region, so
//!   an overshoot left after it starts just beyond; a far-side stretch reaching farther back
//!   is not an end defect, and cutting it would delete drawing. The near side is where the
//!   analytic curve comes from; the curve is cut at the crossing just outside its farthest
//!   far-side sample, and the nearest sample moves onto the crossing (so the last interval
//!   stays in `[l/2, 3l/2)` for uniform input). A curve whose analytic end stays within the
//!   tolerance of the other all along the window runs along it (the overlapping rim
//!   silhouettes of the teapot) and is never cut: its crossings are not overshoots.
//!   [`Regularized::kept`] says which input samples survive, for callers that carry
//!   `points3d` along.
//!
//! One entry point, [`regularize`] (parameters and a [`CancelFlag`]); [`find_junctions`]
//! and [`count_held_junctions`] are its first stage and its measure, for the reports;
//! [`regularize_with_kept_ranges`] is the form training's self-augmentation takes.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::ops::Range;

use glam::DVec2;
use rstar::RTree;
use rstar::primitives::{GeomWithData, Line};
use serde::{Deserialize, Serialize};

use crate::cancel::{CancelFlag, Cancelled};
use crate::geometry::contours::Contours;

/// Parameters of regularization (SPEC §8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RegularizeParams {
    /// A curve end within this distance (fraction of the image diagonal) of another curve in
    /// the analytic drawing is a junction. Default 0.00225 = 0.75·l (module docs: measured).
    pub junction_tolerance_norm: f64,
    /// The correction that re-attaches an end fades out (smoothstep) over this many samples
    /// of the curve's end; samples farther from the end keep their deviated position.
    /// Default 8 (8·l = 2.4% of the diagonal; module docs: measured).
    pub blend_samples: usize,
}

impl Default for RegularizeParams {
    fn default() -> Self {
        Self { junction_tolerance_norm: 0.00225, blend_samples: 8 }
    }
}

impl RegularizeParams {
    /// The junction tolerance in pixels for a drawing of `contours`' image.
    pub fn junction_tolerance_px(&self, contours: &Contours) -> f64 {
        self.junction_tolerance_norm * contours.image.diag_px()
    }
}

/// Which end of a curve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum End {
    /// The first sample.
    Start,
    /// The last sample.
    End,
}

impl End {
    /// Index of the sample `k` steps in from this end of the samples in `range`
    /// (`range` non-empty, `k < range.len()`).
    fn step_in(self, range: &Range<usize>, k: usize) -> usize {
        match self {
            End::Start => range.start + k,
            End::End => range.end - 1 - k,
        }
    }
}

/// An end of an open curve lying on another curve in the analytic drawing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Junction {
    /// The curve whose end it is.
    pub curve: usize,
    /// Which end of `curve`.
    pub end: End,
    /// The curve the end lies on (never `curve` itself).
    pub other: usize,
    /// Where on `other`: between its samples `segment` and `segment + 1`…
    pub segment: usize,
    /// …at this fraction of that segment, in [0, 1].
    pub t: f64,
    /// The point is within the tolerance of one of `other`'s own ends: the curves meet end
    /// to end (a corner or continuation) rather than in a T.
    pub at_other_end: bool,
}

/// A regularized drawing with the bookkeeping to carry per-sample data along.
#[derive(Debug, Clone, PartialEq)]
pub struct Regularized {
    /// The regularized deviated curves.
    pub curves: Vec<Vec<DVec2>>,
    /// Per curve, the input samples that survive trimming: `curves[c][i]` is input sample
    /// `kept[c].start + i` (a cut end's new last sample moved onto the crossing).
    pub kept: Vec<Range<usize>>,
    /// The analytic junctions that were enforced (those whose two curves had a deviated
    /// array of the right length).
    pub junctions: Vec<Junction>,
}

impl Regularized {
    /// `deviated` as it is: every sample kept, no junction enforced.
    pub fn unchanged(deviated: &[Vec<DVec2>]) -> Self {
        let kept = deviated.iter().map(|c| 0..c.len()).collect();
        Self { curves: deviated.to_vec(), kept, junctions: Vec::new() }
    }

    /// Per curve, the surviving sample range and the regularized positions: the form renders
    /// need to keep `points3d` aligned.
    pub fn kept_curves(self) -> Vec<KeptCurve> {
        self.kept.into_iter().zip(self.curves).collect()
    }
}

type SegmentRef = GeomWithData<Line<[f64; 2]>, (usize, usize)>;

/// T-junctions of the analytic drawing: ends of open curves lying within the tolerance of
/// another curve (module docs for the choices). Segments go into an R-tree, so the cost is
/// O(N log N) in the number of samples.
/// Stops with [`Cancelled`] soon after `cancel` is raised.
pub fn find_junctions(
    contours: &Contours,
    params: &RegularizeParams,
    cancel: &CancelFlag,
) -> Result<Vec<Junction>, Cancelled> {
    let tolerance_px = params.junction_tolerance_px(contours);
    if !(tolerance_px >= 0.0) || !tolerance_px.is_finite() {
        return Ok(Vec::new());
    }
    let curves: Vec<&[DVec2]> = contours.curves.iter().map(|c| c.points_px.as_slice()).collect();
    let segments: Vec<SegmentRef> = curves
        .iter()
        .enumerate()
        .flat_map(|(c, points)| {
            points.windows(2).enumerate().filter(|(_, w)| w[0].is_finite() && w[1].is_finite()).map(
                move |(s, w)| {
                    GeomWithData::new(Line::new(w[0].to_array(), w[1].to_array()), (c, s))
                },
            )
        })
        .collect();
    cancel.check()?;
    let tree = RTree::bulk_load(segments);
    cancel.check()?;

    let mut found: Vec<Junction> = Vec::new();
    for (c, curve) in contours.curves.iter().enumerate() {
        cancel.check()?;
        let points = &curve.points_px;
        if curve.closed || points.len() < 2 {
            continue;
        }
        let all = 0..points.len();
        for end in [End::Start, End::End] {
            let p = points[end.step_in(&all, 0)];
            if !p.is_finite() {
                continue;
            }
            // The nearest point of each other curve within the tolerance: (curve, segment, t, distance).
            let mut nearest: Vec<(usize, usize, f64, f64)> = Vec::new();
            for seg in tree.locate_within_distance(p.to_array(), tolerance_px * tolerance_px) {
                let (o, s) = seg.data;
                if o == c {
                    continue;
                }
                let (t, q) = closest_on_segment(p, curves[o][s], curves[o][s + 1]);
                let d = q.distance(p);
                match nearest.iter_mut().find(|n| n.0 == o) {
                    Some(n) if d < n.3 => *n = (o, s, t, d),
                    Some(_) => {}
                    None => nearest.push((o, s, t, d)),
                }
            }
            let best = nearest
                .into_iter()
                .map(|(o, s, t, d)| {
                    let q = curves[o][s].lerp(curves[o][s + 1], t);
                    let other = &contours.curves[o];
                    let near =
                        |end: Option<&DVec2>| end.is_some_and(|&e| e.distance(q) <= tolerance_px);
                    let at_other_end = !other.closed
                        && (near(other.points_px.first()) || near(other.points_px.last()));
                    (at_other_end, d, o, s, t)
                })
                .min_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)));
            if let Some((at_other_end, _, other, segment, t)) = best {
                found.push(Junction { curve: c, end, other, segment, t, at_other_end });
            }
        }
    }
    Ok(drop_mutual_end_meetings(found, contours))
}

/// Of two ends that chose each other end to end, keeps the higher-indexed curve's junction.
fn drop_mutual_end_meetings(found: Vec<Junction>, contours: &Contours) -> Vec<Junction> {
    let slot = |curve: usize, end: End| 2 * curve + usize::from(end == End::End);
    let mut at_end: Vec<Option<usize>> = vec![None; 2 * contours.curves.len()];
    for (i, j) in found.iter().enumerate() {
        at_end[slot(j.curve, j.end)] = Some(i);
    }
    // Which end of `j.other` the junction's point is nearer to.
    let nearest_end = |j: &Junction| -> End {
        let points = &contours.curves[j.other].points_px;
        let q = points[j.segment].lerp(points[(j.segment + 1).min(points.len() - 1)], j.t);
        match (points.first(), points.last()) {
            (Some(a), Some(b)) if q.distance(*b) < q.distance(*a) => End::End,
            _ => End::Start,
        }
    };
    found
        .iter()
        .filter(|j| {
            if !j.at_other_end || j.curve > j.other {
                return true;
            }
            let mutual = at_end[slot(j.other, nearest_end(j))]
                .map(|i| &found[i])
                .is_some_and(|k| k.other == j.curve && k.at_other_end && nearest_end(k) == j.end);
            !mutual
        })
        .copied()
        .collect()
}

/// How many `junctions` still hold in `curves`: the junction curve's end lies within
/// `tolerance_px` of the other curve's polyline. Junctions naming missing or empty curves do
/// not hold.
pub fn count_held_junctions(
    junctions: &[Junction],
    curves: &[Vec<DVec2>],
    tolerance_px: f64,
) -> usize {
    junctions
        .iter()
        .filter(|j| {
            let (Some(curve), Some(other)) = (curves.get(j.curve), curves.get(j.other)) else {
                return false;
            };
            let end = match j.end {
                End::Start => curve.first(),
                End::End => curve.last(),
            };
            end.is_some_and(|&p| distance_to_polyline(p, other) <= tolerance_px)
        })
        .count()
}

/// Regularized deviated curves (module docs): every junction of the analytic drawing
/// re-attached at its parameter on the deviated other curve with a smoothstep blend over
/// the last `blend_samples` samples, then overshoots trimmed at the crossing. Curves without
/// junctions are returned unchanged, as is everything if `deviated` does not have one array
/// per curve; a curve whose array has the wrong length is unchanged and takes part in no
/// junction. Says which input samples survive and which junctions were enforced; stops with
/// [`Cancelled`] soon after `cancel` is raised (a render past its timeout).
pub fn regularize(
    contours: &Contours,
    deviated: &[Vec<DVec2>],
    params: &RegularizeParams,
    cancel: &CancelFlag,
) -> Result<Regularized, Cancelled> {
    if deviated.len() != contours.curves.len() {
        return Ok(Regularized::unchanged(deviated));
    }
    let Regularized { curves: mut points, mut kept, .. } = Regularized::unchanged(deviated);
    let fits = |c: usize| deviated[c].len() == contours.curves[c].points_px.len();
    let junctions: Vec<Junction> = find_junctions(contours, params, cancel)?
        .into_iter()
        .filter(|j| fits(j.curve) && fits(j.other))
        .collect();
    let mut by_curve: Vec<Vec<usize>> = vec![Vec::new(); points.len()];
    for (i, j) in junctions.iter().enumerate() {
        by_curve[j.curve].push(i);
    }

    for c in processing_order(&junctions, points.len()) {
        cancel.check()?;
        let mine: Vec<Junction> = by_curve[c].iter().map(|&i| junctions[i]).collect();
        if mine.is_empty() || points[c].len() < 2 {
            continue;
        }
        // Both ends' corrections come from the other curves, so compute them before moving
        // anything; each blend is zero at the curve's opposite end, so both ends land exactly.
        let range = kept[c].clone();
        let blend = params.blend_samples.min(range.len() - 1);
        let corrections: Vec<(End, DVec2)> = mine
            .iter()
            .filter_map(|j| {
                let target = point_at(&points[j.other], &kept[j.other], j.segment, j.t)?;
                let delta = target - points[c][j.end.step_in(&range, 0)];
                delta.is_finite().then_some((j.end, delta))
            })
            .collect();
        for &(end, delta) in &corrections {
            for k in 0..=blend {
                points[c][end.step_in(&range, k)] += delta * blend_weight(k, blend);
            }
        }
        let window_segments = if mine.len() > 1 { (range.len() - 1) / 2 } else { range.len() - 1 }
            .min(params.blend_samples.saturating_mul(2).saturating_add(2));
        let tolerance_px = params.junction_tolerance_px(contours);
        for j in &mine {
            if j.other == c {
                continue;
            }
            let (before, after) = points.split_at_mut(c.max(j.other));
            let (curve, other) = if c < j.other {
                (&mut before[c], &after[0])
            } else {
                (&mut after[0], &before[j.other])
            };
            let other_range = kept[j.other].clone();
            let window = EndWindow {
                end: j.end,
                segments: window_segments,
                tolerance_px,
                analytic: &contours.curves[c].points_px,
                analytic_other: &contours.curves[j.other].points_px,
            };
            trim_overshoot(curve, &mut kept[c], other, &other_range, &window);
        }
    }

    let curves = points.iter().zip(&kept).map(|(p, r)| p[r.clone()].to_vec()).collect();
    Ok(Regularized { curves, kept, junctions })
}

/// Curves in an order where each comes after the curves its junctions attach to; in a cycle,
/// the smallest unprocessed index goes next.
fn processing_order(junctions: &[Junction], n: usize) -> Vec<usize> {
    let mut waiting = vec![0usize; n];
    let mut dependents: Vec<Vec<usize>> = vec![Vec::new(); n];
    for j in junctions.iter().filter(|j| j.other != j.curve && j.curve < n && j.other < n) {
        waiting[j.curve] += 1;
        dependents[j.other].push(j.curve);
    }
    let mut ready: BinaryHeap<Reverse<usize>> =
        (0..n).filter(|&c| waiting[c] == 0).map(Reverse).collect();
    let mut done = vec![false; n];
    let mut order = Vec::with_capacity(n);
    let mut next_unprocessed = 0;
    while order.len() < n {
        let c = match ready.pop() {
            Some(Reverse(c)) => c,
            None => {
                while done[next_unprocessed] {
                    next_unprocessed += 1;
                }
                next_unprocessed
            }
        };
        if done[c] {
            continue;
        }
        done[c] = true;
        order.push(c);
        for &d in &dependents[c] {
            waiting[d] = waiting[d].saturating_sub(1);
            if waiting[d] == 0 && !done[d] {
                ready.push(Reverse(d));
            }
        }
    }
    order
}

/// Weight of the end correction at the sample `k` steps from the end, over `blend` samples:
/// smoothstep from 1 at the end to 0 at `k = blend`, flat at both, so neither the end's
/// direction nor the join with the untouched part gets a kink.
fn blend_weight(k: usize, blend: usize) -> f64 {
    if blend == 0 {
        return if k == 0 { 1.0 } else { 0.0 };
    }
    let x = (1.0 - k as f64 / blend as f64).clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// The point at `segment`, `t` of a curve whose surviving samples are `range`; a parameter
/// in a trimmed-off part gives the new end there.
fn point_at(points: &[DVec2], range: &Range<usize>, segment: usize, t: f64) -> Option<DVec2> {
    if range.is_empty() || range.end > points.len() {
        return None;
    }
    let p = if segment < range.start {
        points[range.start]
    } else if segment + 1 < range.end {
        points[segment].lerp(points[segment + 1], t)
    } else {
        points[range.end - 1]
    };
    p.is_finite().then_some(p)
}

/// What [`trim_overshoot`] needs to know about one junction end.
struct EndWindow<'a> {
    end: End,
    /// Segments from the end searched for an overshoot.
    segments: usize,
    tolerance_px: f64,
    /// The analytic curve and the analytic other curve, for which side of the other the
    /// curve comes from.
    analytic: &'a [DVec2],
    analytic_other: &'a [DVec2],
}

/// Cuts `curve` where it crosses over to the far side of `other` near its end.
///
/// The near side is where the analytic curve comes from: the side of the analytic other curve
/// its window sample farthest from that curve lies on. A curve whose analytic window stays
/// within the tolerance of the other runs along it (overlapping silhouettes, as at the
/// teapot's rim), and its crossings are no overshoot — it is left alone. Otherwise the cut is
/// at the crossing just outside the window's farthest far-side sample, so nothing on the far
/// side survives; a far-side stretch reaching past the window is not a local end defect.
fn trim_overshoot(
    curve: &mut [DVec2],
    range: &mut Range<usize>,
    other: &[DVec2],
    other_range: &Range<usize>,
    window: &EndWindow,
) {
    if range.len() < 3
        || other_range.len() < 2
        || other_range.end > other.len()
        || window.analytic.len() != curve.len()
    {
        return;
    }
    let end = window.end;
    let segments = window.segments.min(range.len() - 1);
    let full = 0..curve.len();
    let near = (1..=segments.min(full.len() - 1))
        .map(|k| side_of(window.analytic[end.step_in(&full, k)], window.analytic_other))
        .max_by(|a, b| a.0.total_cmp(&b.0));
    let Some((near_distance, near_side)) = near else {
        return;
    };
    if !(near_distance > window.tolerance_px) {
        return;
    }
    let other = &other[other_range.clone()];
    let end_point = curve[end.step_in(range, 0)];
    // Closer than this to `other` is on it (the end itself, after re-attachment).
    let on_px = 1e-6 * (1.0 + end_point.abs().max_element());
    let far_sample = (1..=segments).rev().find(|&k| {
        let (distance, side) = side_of(curve[end.step_in(range, k)], other);
        distance.is_finite() && distance > on_px && side != near_side
    });
    let Some(far_sample) = far_sample else {
        return;
    };
    // The first crossing outward from that sample, `u` measured from sample k toward k+1.
    let mut cut: Option<(usize, f64, DVec2)> = None;
    for k in far_sample..segments {
        let (a, b) = (curve[end.step_in(range, k)], curve[end.step_in(range, k + 1)]);
        let (lo, hi) = (a.min(b), a.max(b));
        for w in other.windows(2) {
            let (p, q) = (w[0], w[1]);
            if p.max(q).cmplt(lo).any() || p.min(q).cmpgt(hi).any() {
                continue;
            }
            if let Some((u, x)) = segment_crossing(a, b, p, q)
                && cut.is_none_or(|(_, u0, _)| u < u0)
            {
                cut = Some((k, u, x));
            }
        }
        if cut.is_some() {
            break;
        }
    }
    let Some((k, u, x)) = cut else {
        return;
    };
    // The crossing lies between the samples k and k+1 steps from the end; the nearer of
    // them becomes the new end, placed on the crossing.
    let drop = if u <= 0.5 { k } else { k + 1 };
    if range.len() - drop < 2 {
        return;
    }
    curve[end.step_in(range, drop)] = x;
    match end {
        End::Start => range.start += drop,
        End::End => range.end -= drop,
    }
}

/// Distance from `x` to a polyline and the side it is on (+1 left of the nearest segment's
/// direction, -1 right, 0 on it).
fn side_of(x: DVec2, polyline: &[DVec2]) -> (f64, i8) {
    let mut best = (f64::INFINITY, 0i8);
    for w in polyline.windows(2) {
        let (_, c) = closest_on_segment(x, w[0], w[1]);
        let d = c.distance(x);
        if d < best.0 {
            let cross = (w[1] - w[0]).perp_dot(x - c);
            best = (
                d,
                if cross > 0.0 {
                    1
                } else if cross < 0.0 {
                    -1
                } else {
                    0
                },
            );
        }
    }
    best
}

/// Where segments `a→b` and `p→q` cross: the fraction along `a→b` and the point. Parallel
/// segments never cross (an overlap is not an overshoot).
fn segment_crossing(a: DVec2, b: DVec2, p: DVec2, q: DVec2) -> Option<(f64, DVec2)> {
    let (r, s) = (b - a, q - p);
    let denom = r.perp_dot(s);
    if !(denom.abs() > 1e-12 * r.length() * s.length()) {
        return None;
    }
    let ap = p - a;
    let u = ap.perp_dot(s) / denom;
    let v = ap.perp_dot(r) / denom;
    ((0.0..=1.0).contains(&u) && (0.0..=1.0).contains(&v)).then(|| (u, a + r * u))
}

/// The fraction along `a→b` of the point nearest `p`, and that point.
fn closest_on_segment(p: DVec2, a: DVec2, b: DVec2) -> (f64, DVec2) {
    let d = b - a;
    let len2 = d.length_squared();
    let t = if len2 > 0.0 { ((p - a).dot(d) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (t, a + d * t)
}

fn distance_to_polyline(p: DVec2, points: &[DVec2]) -> f64 {
    match points {
        [] => f64::INFINITY,
        [only] => p.distance(*only),
        _ => points
            .windows(2)
            .map(|w| closest_on_segment(p, w[0], w[1]).1.distance(p))
            .fold(f64::INFINITY, f64::min),
    }
}

/// A model's drawing of `contours` (seen by `camera`, the mesh normalized by
/// `normalization`): every sample deviated, then regularized with the defaults; per curve
/// the surviving sample range and positions (see [`regularize_with_kept_ranges`]).
pub fn render_deviated(
    model: &crate::learning::model::DeviationModel,
    contours: &Contours,
    camera: &crate::io::camera::Camera,
    normalization: &crate::io::mesh::Normalization,
) -> Vec<(Range<usize>, Vec<DVec2>)> {
    regularize_with_kept_ranges(contours, &model.deviate(contours, camera, normalization))
}

/// Just the curves of [`render_deviated`]'s output: one function for every drawing with
/// kept ranges, defined where training first needs it (learning, below this layer).
pub use crate::learning::pipeline::curves_only;

/// Regularization with the default parameters, never cancelled, per curve the surviving
/// sample range and the regularized positions: the form training's self-augmentation takes
/// (`learning::pipeline::Regularizer`).
pub fn regularize_with_kept_ranges(contours: &Contours, deviated: &[Vec<DVec2>]) -> Vec<KeptCurve> {
    let defaults = RegularizeParams::default();
    regularize(contours, deviated, &defaults, &CancelFlag::never())
        // Unreachable: nobody raises `never`'s flag. The unregularized drawing otherwise.
        .unwrap_or_else(|_| Regularized::unchanged(deviated))
        .kept_curves()
}

/// One regularized curve: the range of its samples that survive and their positions.
pub type KeptCurve = (Range<usize>, Vec<DVec2>);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blend_weight_is_one_at_the_end_and_zero_past_the_blend() {
        assert_eq!(blend_weight(0, 8), 1.0);
        assert_eq!(blend_weight(8, 8), 0.0);
        assert_eq!(blend_weight(9, 8), 0.0);
        assert_eq!(blend_weight(0, 0), 1.0);
        assert_eq!(blend_weight(1, 0), 0.0);
        assert!((blend_weight(4, 8) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn crossing_of_perpendicular_segments() {
        let hit = segment_crossing(
            DVec2::new(0.0, -1.0),
            DVec2::new(0.0, 1.0),
            DVec2::new(-1.0, 0.5),
            DVec2::new(1.0, 0.5),
        );
        let (u, x) = hit.expect("the segments cross");
        assert!((u - 0.75).abs() < 1e-12 && x.distance(DVec2::new(0.0, 0.5)) < 1e-12);
        assert!(segment_crossing(DVec2::ZERO, DVec2::X, DVec2::Y, DVec2::new(1.0, 1.0)).is_none());
    }

    #[test]
    fn order_puts_targets_first_and_survives_cycles() {
        let j = |curve, other| Junction {
            curve,
            end: End::End,
            other,
            segment: 0,
            t: 0.0,
            at_other_end: false,
        };
        assert_eq!(processing_order(&[j(0, 1), j(1, 2)], 3), vec![2, 1, 0]);
        assert_eq!(processing_order(&[j(0, 1), j(1, 0), j(2, 0)], 3), vec![0, 1, 2]);
    }
}
