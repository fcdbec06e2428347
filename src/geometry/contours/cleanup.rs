//! The last step of the analytic drawing (issue 13): curves that continue each other across
//! a tiny gap become one, and isolated fragments that no artist would draw are dropped.
//!
//! Both work on the resampled visible curves of one view, in the image: a gap is measured in
//! pixels, and a fragment is short where it is seen. Curves are never moved or resampled, so
//! every sample keeps its exact surface point and visibility.

use glam::{DVec2, DVec3};
use rstar::{RTree, primitives::GeomWithData};

use super::types::{ContourCurve, ContourParams, CurveKind, VisibleCurve};
use crate::geometry::resample::ArcLength;

/// Joins curves that continue each other ([`ContourParams::join_gap_intervals`],
/// [`ContourParams::join_angle_deg`]), then drops the isolated short ones
/// ([`ContourParams::min_isolated_intervals`]).
pub(super) fn clean_curves(
    curves: Vec<VisibleCurve>,
    params: &ContourParams,
    spacing_px: f64,
    on_outline: impl Fn(&ContourCurve) -> bool,
) -> Vec<ContourCurve> {
    let joined = if params.join_gap_intervals > 0.0 {
        join_continuing(curves, params.join_gap_intervals * spacing_px, params.join_angle_deg)
    } else {
        curves
    };
    let kept = if params.min_isolated_intervals > 0.0 {
        let touch_px = params.join_gap_intervals.max(1.0) * spacing_px;
        drop_isolated(joined, params.min_isolated_intervals * spacing_px, touch_px, on_outline)
    } else {
        joined
    };
    kept.into_iter().map(|v| v.curve).collect()
}

/// One end of an open curve: which curve, whether it is the last sample, where it is and the
/// direction the curve leaves it in (outward).
#[derive(Debug, Clone, Copy)]
struct End {
    curve: usize,
    last: bool,
    at: DVec2,
    outward: DVec2,
    /// The outward direction on the surface.
    outward3d: DVec3,
}

fn ends_of(curves: &[VisibleCurve]) -> Vec<End> {
    let mut ends = Vec::new();
    for (i, v) in curves.iter().enumerate() {
        let (p, q) = (&v.curve.points_px, &v.curve.points3d);
        if v.curve.closed || p.len() < 2 || q.len() != p.len() {
            continue;
        }
        let n = p.len();
        let end = |last: bool, (a, b): (usize, usize)| End {
            curve: i,
            last,
            at: p[a],
            outward: (p[a] - p[b]).normalize_or_zero(),
            outward3d: (q[a] - q[b]).normalize_or_zero(),
        };
        ends.push(end(false, (0, 1)));
        ends.push(end(true, (n - 1, n - 2)));
    }
    ends
}

/// Links pairs of ends closer than `gap_px` whose curves continue each other: the two
/// outward directions nearly opposite, and the step across the gap turning by at most
/// `angle_deg` from either. Closest pairs are linked first; each end takes one link.
fn join_continuing(curves: Vec<VisibleCurve>, gap_px: f64, angle_deg: f64) -> Vec<VisibleCurve> {
    let ends = ends_of(&curves);
    let tree = RTree::bulk_load(
        ends.iter().enumerate().map(|(k, e)| GeomWithData::new([e.at.x, e.at.y], k)).collect(),
    );
    let cos_max = angle_deg.to_radians().cos();
    // Ends at one point are a node where the chaining of segments stopped: where the
    // curve turns there on the surface (a cube's corner) or in the image, that decision
    // stands; where it stopped because a third branch met it, now hidden, the two visible
    // branches are one curve again. Across a real gap, both curves must head over it.
    let continues = |a: &End, b: &End| -> bool {
        if a.outward.dot(-b.outward) < cos_max {
            return false;
        }
        let step = b.at - a.at;
        if step.length() < 1e-9 {
            return a.outward3d.dot(-b.outward3d) >= cos_max;
        }
        let along = step.normalize();
        a.outward.dot(along) >= cos_max && (-b.outward).dot(along) >= cos_max
    };
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (k, a) in ends.iter().enumerate() {
        for near in tree.locate_within_distance([a.at.x, a.at.y], gap_px * gap_px) {
            let m = near.data;
            if m <= k {
                continue; // each unordered pair once, and never an end with itself
            }
            let b = &ends[m];
            if curves[a.curve].curve.kind != curves[b.curve].curve.kind {
                continue; // a curve depicts one thing
            }
            // A curve's own two ends may close it into a loop, if it is more than a hook.
            let too_short_a_loop = b.curve == a.curve && curves[a.curve].curve.points_px.len() < 4;
            if !too_short_a_loop && continues(a, b) {
                pairs.push((a.at.distance(b.at), k, m));
            }
        }
    }
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut link: Vec<Option<usize>> = vec![None; ends.len()];
    for (_, k, m) in pairs {
        if link[k].is_none() && link[m].is_none() {
            link[k] = Some(m);
            link[m] = Some(k);
        }
    }
    assemble(&curves, &ends, &link)
}

/// Walks the links into joined curves, every curve in exactly one; a walk that comes back to
/// where it started is a closed curve.
fn assemble(curves: &[VisibleCurve], ends: &[End], link: &[Option<usize>]) -> Vec<VisibleCurve> {
    let mut end_index = vec![[usize::MAX; 2]; curves.len()];
    for (k, e) in ends.iter().enumerate() {
        end_index[e.curve][e.last as usize] = k;
    }
    // The end linked to `curve`'s first (`last == false`) or last sample.
    let linked = |curve: usize, last: bool| -> Option<&End> {
        let k = end_index[curve][last as usize];
        if k == usize::MAX { None } else { link[k].map(|m| &ends[m]) }
    };
    let mut used = vec![false; curves.len()];
    let mut out = Vec::with_capacity(curves.len());
    for start in 0..curves.len() {
        if used[start] {
            continue;
        }
        // Walk back from `start`'s first sample to the first piece of its run of linked
        // curves, or around a loop back to `start`; `back_last`: which end of `curve` the
        // run comes in by. Every step visits another curve: at most `curves.len()` steps.
        let (mut curve, mut back_last, mut is_loop) = (start, false, false);
        for _ in 0..curves.len() {
            let Some(end) = linked(curve, back_last) else { break };
            if end.curve == start {
                is_loop = true;
                break;
            }
            (curve, back_last) = (end.curve, !end.last);
        }
        if is_loop {
            (curve, back_last) = (start, false);
        }
        // Walk forward: a piece entered by its last sample is walked reversed.
        let mut pieces: Vec<(usize, bool)> = Vec::new();
        let (mut current, mut entered_last) = (curve, back_last);
        for _ in 0..curves.len() {
            if used[current] {
                break;
            }
            used[current] = true;
            pieces.push((current, entered_last));
            let Some(end) = linked(current, !entered_last) else { break };
            (current, entered_last) = (end.curve, end.last);
        }
        out.push(if pieces.len() == 1 && !is_loop {
            curves[pieces[0].0].clone()
        } else {
            concatenate(curves, &pieces, is_loop)
        });
    }
    out
}

/// One curve of `pieces` (each `(curve, reversed)`, all of one kind).
fn concatenate(curves: &[VisibleCurve], pieces: &[(usize, bool)], closed: bool) -> VisibleCurve {
    let mut joined = ContourCurve {
        kind: curves[pieces[0].0].curve.kind,
        closed,
        points_px: Vec::new(),
        points3d: Vec::new(),
    };
    for &(c, reversed) in pieces {
        let curve = &curves[c].curve;
        let n = curve.points_px.len();
        let order = (0..n).map(|j| if reversed { n - 1 - j } else { j });
        let samples: Vec<(DVec2, DVec3)> =
            order.map(|i| (curve.points_px[i], curve.points3d[i])).collect();
        extend(&mut joined, &samples);
    }
    if closed && let (Some(&p), Some(&q)) = (joined.points_px.first(), joined.points3d.first()) {
        extend(&mut joined, &[(p, q)]);
    }
    let end_of = |(c, reversed): (usize, bool), first: bool| {
        curves[c].occluded_ends[(first == reversed) as usize]
    };
    let occluded_ends = match (pieces.first(), pieces.last()) {
        (Some(&a), Some(&b)) if !closed => [end_of(a, true), end_of(b, false)],
        _ => [false; 2],
    };
    VisibleCurve { curve: joined, occluded_ends }
}

/// Appends the samples of one piece to `curve`, a sample shared with the curve's last one
/// once. Nothing is resampled: every sample keeps the surface point it was found at, so a
/// joined curve keeps its pieces' spacing, a piece's last interval (up to 1.5·l) and the gap
/// (at most the join distance) included.
fn extend(curve: &mut ContourCurve, samples: &[(DVec2, DVec3)]) {
    for &(p, q) in samples {
        if curve.points_px.last().is_some_and(|last| last.distance(p) < 1e-9) {
            continue;
        }
        curve.points_px.push(p);
        curve.points3d.push(q);
    }
}

/// Most short curves whose neighbourhoods [`drop_isolated`] finds by scanning every sample of
/// the long ones rather than through an R-tree of them.
const SHORT_CURVES_WITHOUT_TREE: usize = 8;

/// Drops curves shorter than `min_length_px` unless they show an occlusion (an end where
/// something starts hiding the curve, within `touch_px` of a curve at least that long: a
/// T-junction) or are a piece of the object's outline (`on_outline`): a short dash of the
/// outline is a piece of the shape every artist draws. Neither keeps a curve that lies all
/// along a longer one: it only doubles that line.
fn drop_isolated(
    curves: Vec<VisibleCurve>,
    min_length_px: f64,
    touch_px: f64,
    on_outline: impl Fn(&ContourCurve) -> bool,
) -> Vec<VisibleCurve> {
    let long: Vec<bool> = curves
        .iter()
        .map(|v| ArcLength::new(&v.curve.points_px).total() >= min_length_px)
        .collect();
    let samples: Vec<[f64; 2]> = curves
        .iter()
        .zip(&long)
        .filter(|(_, long)| **long)
        .flat_map(|(v, _)| v.curve.points_px.iter().map(|p| [p.x, p.y]))
        .collect();
    // Only the short curves ask what lies near them, three points each. A view has a
    // handful: looking at every sample answers them sooner than building the tree would.
    let short = long.iter().filter(|&&long| !long).count();
    let tree = (short > SHORT_CURVES_WITHOUT_TREE).then(|| RTree::bulk_load(samples.clone()));
    // Samples are at most `l` apart: a point within `touch_px` of a curve is within this
    // of one of its samples.
    let reach = touch_px + 0.5 * touch_px.min(min_length_px);
    let touches = |p: &DVec2| match &tree {
        Some(tree) => tree.locate_within_distance([p.x, p.y], reach * reach).next().is_some(),
        // The tree's squared distance, term for term.
        None => samples.iter().any(|q| {
            let (dx, dy) = (q[0] - p.x, q[1] - p.y);
            dx * dx + dy * dy <= reach * reach
        }),
    };
    curves
        .into_iter()
        .zip(long)
        .filter(|(v, long)| {
            let c = &v.curve;
            let beside = |p: Option<&DVec2>| p.is_some_and(touches);
            let shows = |end: usize, p: Option<&DVec2>| v.occluded_ends[end] && beside(p);
            let junction =
                !c.closed && (shows(0, c.points_px.first()) || shows(1, c.points_px.last()));
            let outline = c.kind == CurveKind::Silhouette && on_outline(c);
            // Ends and middle all beside a longer curve: the piece runs alongside it and
            // doubles a line already drawn (a noisy contour folding back beside the
            // outline); it ends at that curve nowhere a T-junction would.
            let doubles = beside(c.points_px.first())
                && beside(c.points_px.get(c.points_px.len() / 2))
                && beside(c.points_px.last());
            *long || (!doubles && (junction || outline))
        })
        .map(|(v, _)| v)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::contours::CurveKind;

    /// A straight curve from `a` to `b` sampled every pixel.
    fn line(
        a: (f64, f64),
        b: (f64, f64),
        kind: CurveKind,
        occluded_ends: [bool; 2],
    ) -> VisibleCurve {
        let (a, b) = (DVec2::new(a.0, a.1), DVec2::new(b.0, b.1));
        let n = a.distance(b).round() as usize;
        let points_px: Vec<DVec2> = (0..=n).map(|i| a.lerp(b, i as f64 / n as f64)).collect();
        let points3d = points_px.iter().map(|p| p.extend(0.0)).collect::<Vec<DVec3>>();
        VisibleCurve {
            curve: ContourCurve { kind, closed: false, points_px, points3d },
            occluded_ends,
        }
    }

    const L: f64 = 4.0;

    fn clean(curves: Vec<VisibleCurve>) -> Vec<ContourCurve> {
        clean_curves(curves, &ContourParams::default(), L, |_| false)
    }

    #[test]
    fn curves_continuing_each_other_across_a_tiny_gap_become_one() {
        let s = CurveKind::Silhouette;
        // The second runs backwards: its last sample is the one next to the first's end.
        let out = clean(vec![
            line((0.0, 0.0), (40.0, 0.0), s, [false; 2]),
            line((80.0, 0.0), (42.0, 0.0), s, [false; 2]),
        ]);
        assert_eq!(out.len(), 1, "{out:?}");
        let joined = &out[0];
        assert_eq!(joined.points_px.first(), Some(&DVec2::new(0.0, 0.0)));
        assert_eq!(joined.points_px.last(), Some(&DVec2::new(80.0, 0.0)));
        assert_eq!(joined.points_px.len(), joined.points3d.len());
        assert!(joined.points_px.windows(2).all(|w| w[1].x > w[0].x), "in order along the line");
    }

    #[test]
    fn corners_wide_gaps_and_other_kinds_are_not_joined() {
        let s = CurveKind::Silhouette;
        let corner = clean(vec![
            line((0.0, 0.0), (40.0, 0.0), s, [false; 2]),
            line((41.0, 1.0), (41.0, 60.0), s, [false; 2]),
        ]);
        assert_eq!(corner.len(), 2, "a right-angle corner stays two curves");
        let gap = clean(vec![
            line((0.0, 0.0), (40.0, 0.0), s, [false; 2]),
            line((40.0 + 2.0 * L, 0.0), (90.0, 0.0), s, [false; 2]),
        ]);
        assert_eq!(gap.len(), 2, "a gap of two intervals is a gap");
        let kinds = clean(vec![
            line((0.0, 0.0), (40.0, 0.0), s, [false; 2]),
            line((41.0, 0.0), (90.0, 0.0), CurveKind::Crease, [false; 2]),
        ]);
        assert_eq!(kinds.len(), 2, "a silhouette and a crease depict different things");
    }

    #[test]
    fn a_curve_whose_ends_meet_closes_into_a_loop() {
        let s = CurveKind::Silhouette;
        let out = clean(vec![
            line((0.0, 0.0), (40.0, 0.0), s, [false; 2]),
            line((40.0, 0.0), (40.0, 40.0), s, [false; 2]),
        ]);
        // A square's corners stay corners: two curves.
        assert_eq!(out.len(), 2);
        // A circle drawn as two arcs with tiny gaps closes.
        let arc = |from: f64, to: f64| {
            let points_px: Vec<DVec2> = (0..=40)
                .map(|i| {
                    let t = (from + (to - from) * i as f64 / 40.0).to_radians();
                    DVec2::new(100.0 + 50.0 * t.cos(), 100.0 + 50.0 * t.sin())
                })
                .collect();
            let points3d = points_px.iter().map(|p| p.extend(0.0)).collect();
            VisibleCurve {
                curve: ContourCurve { kind: s, closed: false, points_px, points3d },
                occluded_ends: [false; 2],
            }
        };
        let circle = clean(vec![arc(0.0, 178.0), arc(180.0, 358.0)]);
        assert_eq!(circle.len(), 1);
        assert!(circle[0].closed);
        assert_eq!(circle[0].points_px.first(), circle[0].points_px.last());
    }

    #[test]
    fn isolated_fragments_go_and_occlusion_stubs_and_outline_pieces_stay() {
        let s = CurveKind::Silhouette;
        let long = line((0.0, 0.0), (200.0, 0.0), s, [false; 2]);
        // A stub of 3·l ending on the long curve where it goes behind it: a T-junction.
        let stub = line((100.0, 12.0), (100.0, 1.0), s, [false, true]);
        // The same stub ending there by itself (no occlusion), and a fragment far away.
        let touching = line((50.0, 12.0), (50.0, 1.0), s, [false; 2]);
        let far = line((100.0, 80.0), (112.0, 80.0), s, [true; 2]);
        let out = clean(vec![long.clone(), stub.clone(), touching.clone(), far.clone()]);
        assert_eq!(out.len(), 2, "{out:?}");
        assert!(out.contains(&stub.curve));
        let outline =
            clean_curves(vec![long.clone(), far.clone()], &ContourParams::default(), L, |c| {
                c == &far.curve
            });
        assert_eq!(outline.len(), 2, "a piece of the outline stays");
        // A piece hidden at both ends running 3 px beside the long curve doubles it.
        let double = line((60.0, 3.0), (76.0, 3.0), s, [true; 2]);
        assert_eq!(clean(vec![long.clone(), double.clone()]), vec![long.curve.clone()]);
        let beside_outline =
            clean_curves(vec![long.clone(), double], &ContourParams::default(), L, |_| true);
        assert_eq!(beside_outline.len(), 1, "not even on the outline");
        let off = ContourParams { min_isolated_intervals: 0.0, ..ContourParams::default() };
        assert_eq!(clean_curves(vec![touching, far], &off, L, |_| false).len(), 2);
    }
}
