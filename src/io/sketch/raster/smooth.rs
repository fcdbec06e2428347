//! Stage 5: pixel-stepped branches to strokes. A traced branch zigzags between pixel centres
//! (±0.5 px, the staircase of any slanted line); a few passes of a [1 2 1]/4 filter along
//! the branch (ends fixed: they meet other branches at junctions) take the staircase out,
//! then Ramer–Douglas–Peucker drops the points a straight segment explains, and branches
//! shorter than a few pixels (specks the despeckling kept, spur remains) are dropped.

use glam::DVec2;

use super::trace::Branch;

/// Passes of the [1 2 1]/4 filter: a Gaussian of σ ≈ √(passes/2) ≈ 1.6 samples, enough to
/// flatten a staircase, little enough to keep a corner within half a pixel.
const SMOOTHING_PASSES: usize = 5;

/// Ramer–Douglas–Peucker tolerance, pixels: below a line's own width and the pixel grid.
const SIMPLIFY_TOLERANCE_PX: f64 = 0.35;

/// Smooths and simplifies each branch, dropping those shorter than `min_length_px`. A closed
/// branch comes out with its first point repeated at its end.
pub(super) fn smooth(branches: Vec<Branch>, min_length_px: f64) -> Vec<Vec<DVec2>> {
    branches
        .into_iter()
        .filter_map(|b| {
            let mut points = b.points_px;
            for _ in 0..SMOOTHING_PASSES {
                points = smoothing_pass(&points, b.closed);
            }
            if b.closed
                && let Some(&first) = points.first()
            {
                points.push(first);
            }
            let points = simplify(&points, SIMPLIFY_TOLERANCE_PX);
            (points.len() >= 2 && length_px(&points) >= min_length_px).then_some(points)
        })
        .collect()
}

fn length_px(points: &[DVec2]) -> f64 {
    points.windows(2).map(|w| w[0].distance(w[1])).sum()
}

/// One [1 2 1]/4 pass: open polylines keep their ends, closed ones wrap around.
fn smoothing_pass(points: &[DVec2], closed: bool) -> Vec<DVec2> {
    let n = points.len();
    if n < 3 {
        return points.to_vec();
    }
    (0..n)
        .map(|i| match (i, closed) {
            (0, false) => points[0],
            (i, false) if i == n - 1 => points[n - 1],
            (i, _) => {
                let (prev, next) = (points[(i + n - 1) % n], points[(i + 1) % n]);
                0.25 * prev + 0.5 * points[i] + 0.25 * next
            }
        })
        .collect()
}

/// Ramer–Douglas–Peucker: the fewest of `points` (ends kept) such that no dropped point is
/// farther than `tolerance_px` from the simplified polyline. Iterative (an explicit stack):
/// no recursion depth that input could drive.
pub(super) fn simplify(points: &[DVec2], tolerance_px: f64) -> Vec<DVec2> {
    let n = points.len();
    if n <= 2 {
        return points.to_vec();
    }
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    let mut stack = vec![(0, n - 1)];
    // Each split marks a new point kept: at most n − 2 splits.
    while let Some((a, b)) = stack.pop() {
        let (pa, pb) = (points[a], points[b]);
        let farthest = (a + 1..b)
            .map(|i| (i, segment_distance(points[i], pa, pb)))
            .max_by(|x, y| x.1.total_cmp(&y.1));
        if let Some((i, d)) = farthest
            && d > tolerance_px
        {
            keep[i] = true;
            stack.push((a, i));
            stack.push((i, b));
        }
    }
    points.iter().zip(keep).filter_map(|(&p, k)| k.then_some(p)).collect()
}

fn segment_distance(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let d = b - a;
    let t = if d.length_squared() > 0.0 {
        ((p - a).dot(d) / d.length_squared()).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.distance(a + d * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_staircase_becomes_a_straight_stroke_of_two_points() {
        // A line of slope 1/3 traced on pixels: steps of ±0.5 px around the true line.
        let points: Vec<DVec2> =
            (0..60).map(|x| DVec2::new(x as f64 + 0.5, (x as f64 / 3.0).round() + 0.5)).collect();
        let out = smooth(vec![Branch { points_px: points, closed: false }], 3.0);
        assert_eq!(out.len(), 1);
        assert!(out[0].len() <= 4, "{:?}", out[0]);
        let line = |p: DVec2| (p.y - 0.5 - (p.x - 0.5) / 3.0).abs();
        assert!(out[0].iter().all(|&p| line(p) < 0.6), "{:?}", out[0]);
    }

    #[test]
    fn closed_branches_are_closed_strokes_and_short_ones_go() {
        let circle: Vec<DVec2> = (0..80)
            .map(|k| {
                let t = k as f64 / 80.0 * std::f64::consts::TAU;
                DVec2::new(50.0 + 20.0 * t.cos(), 50.0 + 20.0 * t.sin())
            })
            .collect();
        let short = vec![DVec2::ZERO, DVec2::new(1.0, 1.0)];
        let out = smooth(
            vec![
                Branch { points_px: circle, closed: true },
                Branch { points_px: short, closed: false },
            ],
            3.0,
        );
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].first(), out[0].last());
        assert!(out[0].iter().all(|p| (p.distance(DVec2::splat(50.0)) - 20.0).abs() < 0.5));
    }
}
