//! Bounded renders (issue 12): a deviated sample without a sane image position
//! ([`DeviationModel::deviate_bounded`](crate::learning::model::DeviationModel::deviate_bounded)
//! gives `None`) is cut out and its curve split there, so a render never emits coordinates
//! that a client cannot draw.

use glam::DVec2;

use crate::geometry::contours::{ContourCurve, Contours};

/// The drawing without its unbounded samples: every maximal run of bounded samples of a
/// curve becomes a curve of its own (closed only if nothing was cut), runs shorter than two
/// samples are dropped. Returns the analytic curves and the deviated ones, aligned.
pub fn split_unbounded(
    contours: &Contours,
    deviated: &[Vec<Option<DVec2>>],
) -> (Contours, Vec<Vec<DVec2>>) {
    let mut curves = Vec::with_capacity(contours.curves.len());
    let mut drawn = Vec::with_capacity(contours.curves.len());
    for (curve, points) in contours.curves.iter().zip(deviated) {
        if points.len() == curve.points_px.len() && points.iter().all(Option::is_some) {
            curves.push(curve.clone());
            drawn.push(points.iter().flatten().copied().collect());
            continue;
        }
        let mut start = 0;
        while start < points.len() {
            let end = (start..points.len()).find(|&i| points[i].is_none()).unwrap_or(points.len());
            if end - start >= 2 && end <= curve.points_px.len() {
                curves.push(ContourCurve {
                    kind: curve.kind,
                    closed: false,
                    points_px: curve.points_px[start..end].to_vec(),
                    points3d: curve.points3d[start..end].to_vec(),
                });
                drawn.push(points[start..end].iter().flatten().copied().collect());
            }
            start = end + 1;
        }
    }
    (Contours { image: contours.image, spacing_px: contours.spacing_px, curves }, drawn)
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use super::*;
    use crate::geometry::contours::CurveKind;
    use crate::io::camera::ImageSize;

    fn curve(n: usize, closed: bool) -> ContourCurve {
        ContourCurve {
            kind: CurveKind::Silhouette,
            closed,
            points_px: (0..n).map(|i| DVec2::new(i as f64, 0.0)).collect(),
            points3d: (0..n).map(|i| DVec3::new(i as f64, 0.0, 0.0)).collect(),
        }
    }

    #[test]
    fn curves_are_split_where_samples_are_cut_and_short_runs_dropped() {
        let contours = Contours {
            image: ImageSize { width: 10, height: 10 },
            spacing_px: 1.0,
            curves: vec![curve(8, true), curve(3, true)],
        };
        let some = |i: usize| Some(DVec2::new(i as f64, 1.0));
        // Curve 0: samples 2 and 5 cut → runs 0..2, 3..5, 6..8; curve 1 untouched.
        let deviated = vec![
            vec![some(0), some(1), None, some(3), some(4), None, some(6), some(7)],
            vec![some(0), some(1), some(2)],
        ];
        let (split, drawn) = split_unbounded(&contours, &deviated);
        let runs: Vec<(f64, usize, bool)> =
            split.curves.iter().map(|c| (c.points3d[0].x, c.points_px.len(), c.closed)).collect();
        assert_eq!(runs, vec![(0.0, 2, false), (3.0, 2, false), (6.0, 2, false), (0.0, 3, true)]);
        assert_eq!(drawn.iter().map(Vec::len).collect::<Vec<_>>(), vec![2, 2, 2, 3]);
        assert_eq!(drawn[1][0], DVec2::new(3.0, 1.0));
        // A lone bounded sample between cuts is dropped.
        let lonely = vec![vec![None, some(1), None, None, None, None, None, None], vec![None; 3]];
        let (split, drawn) = split_unbounded(&contours, &lonely);
        assert!(split.curves.is_empty() && drawn.is_empty());
    }
}
