//! Property tests of uniform arc-length resampling (shared by contours and strokes).

use glam::DVec2;
use human_perspective::geometry::resample::{ArcLength, resample_polyline, sample_positions};
use proptest::prelude::*;

fn polyline() -> impl Strategy<Value = Vec<DVec2>> {
    prop::collection::vec((-500.0..500.0f64, -500.0..500.0f64), 2..40)
        .prop_map(|v| v.into_iter().map(|(x, y)| DVec2::new(x, y)).collect())
}

proptest! {
    /// Positions are exactly `l` apart except the last interval, which lies in [l/2, 3l/2),
    /// and the curve's two ends are always samples.
    #[test]
    fn sample_positions_are_l_apart(total in 0.01..5000.0f64, l in 0.5..50.0f64) {
        let s = sample_positions(total, l);
        prop_assert!(s.len() >= 2);
        prop_assert_eq!(s[0], 0.0);
        prop_assert_eq!(*s.last().unwrap(), total);
        for w in s.windows(2).take(s.len() - 2) {
            prop_assert!((w[1] - w[0] - l).abs() < 1e-9 * l.max(total));
        }
        let last = s[s.len() - 1] - s[s.len() - 2];
        if total >= l {
            prop_assert!(last >= 0.5 * l - 1e-9 && last < 1.5 * l + 1e-9, "last interval {} for l {}", last, l);
        }
    }

    /// Resampled points lie on the polyline at the arc lengths they were asked for.
    #[test]
    fn resampled_points_lie_on_the_polyline_at_their_arc_length(points in polyline(), l in 1.0..40.0f64) {
        let arc = ArcLength::new(&points);
        prop_assume!(arc.total() > 0.0);
        let samples = resample_polyline(&points, l);
        let positions = sample_positions(arc.total(), l);
        prop_assert_eq!(samples.len(), positions.len());
        for (p, s) in samples.iter().zip(&positions) {
            let (i, t) = arc.locate(*s);
            let expected = points[i].lerp(points[(i + 1).min(points.len() - 1)], t);
            prop_assert!(p.distance(expected) < 1e-9);
            // And that point is at arc length s: distance along segment i from its start.
            let along = arc_length_to(&points, i) + points[i].distance(*p);
            prop_assert!((along - s).abs() < 1e-6, "arc {} vs {}", along, s);
        }
    }

    /// Chords never exceed `l` (a chord is never longer than its arc).
    #[test]
    fn chords_never_exceed_l(points in polyline(), l in 1.0..40.0f64) {
        let samples = resample_polyline(&points, l);
        for w in samples.windows(2).take(samples.len().saturating_sub(2)) {
            prop_assert!(w[0].distance(w[1]) <= l * (1.0 + 1e-9));
        }
    }
}

fn arc_length_to(points: &[DVec2], i: usize) -> f64 {
    points.windows(2).take(i).map(|w| w[0].distance(w[1])).sum()
}
