//! Drawing metrics (SPEC §9).

use glam::DVec2;
use rstar::{RTree, primitives::GeomWithData};

use super::resample::resample_polyline;

/// Symmetric chamfer distance between two drawings: both resampled at `spacing_px`, the
/// mean nearest-neighbour distance each way, the two means averaged, divided by `diag_px`.
/// Returns `None` if either drawing is empty.
pub fn chamfer(a: &[Vec<DVec2>], b: &[Vec<DVec2>], spacing_px: f64, diag_px: f64) -> Option<f64> {
    let sample = |curves: &[Vec<DVec2>]| -> Vec<DVec2> {
        curves
            .iter()
            .filter(|c| !c.is_empty())
            .flat_map(|c| if c.len() == 1 { c.clone() } else { resample_polyline(c, spacing_px) })
            .collect()
    };
    let (pa, pb) = (sample(a), sample(b));
    if pa.is_empty() || pb.is_empty() {
        return None;
    }
    let one_way = |from: &[DVec2], to: &[DVec2]| -> f64 {
        let tree = RTree::bulk_load(
            to.iter().enumerate().map(|(i, p)| GeomWithData::new([p.x, p.y], i)).collect(),
        );
        from.iter()
            .map(|p| {
                tree.nearest_neighbor([p.x, p.y])
                    .map_or(0.0, |n| DVec2::from_array(*n.geom()).distance(*p))
            })
            .sum::<f64>()
            / from.len() as f64
    };
    Some(0.5 * (one_way(&pa, &pb) + one_way(&pb, &pa)) / diag_px)
}

/// Mean squared second difference of the curves' samples (a roughness measure).
pub fn roughness(curves: &[Vec<DVec2>]) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for c in curves {
        for w in c.windows(3) {
            sum += (w[0] - 2.0 * w[1] + w[2]).length_squared();
            n += 1;
        }
    }
    if n == 0 { 0.0 } else { sum / n as f64 }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(y: f64) -> Vec<DVec2> {
        vec![DVec2::new(0.0, y), DVec2::new(100.0, y)]
    }

    #[test]
    fn chamfer_is_zero_for_identical_drawings_and_the_offset_for_parallel_lines() {
        let a = vec![line(10.0)];
        assert_eq!(chamfer(&a, &a, 1.0, 100.0), Some(0.0));
        let b = vec![line(13.0)];
        let c = chamfer(&a, &b, 1.0, 100.0).unwrap();
        assert!((c - 0.03).abs() < 1e-9, "{c}");
        assert_eq!(chamfer(&a, &[], 1.0, 100.0), None);
    }

    #[test]
    fn roughness_is_zero_on_a_line_and_positive_on_a_zig_zag() {
        let straight: Vec<DVec2> = (0..10).map(|i| DVec2::new(i as f64, 0.0)).collect();
        assert_eq!(roughness(&[straight]), 0.0);
        let zig: Vec<DVec2> = (0..10).map(|i| DVec2::new(i as f64, (i % 2) as f64)).collect();
        assert!(roughness(&[zig]) > 1.0);
    }
}
