//! Drawing metrics (SPEC §9), and the measures of a clean analytic drawing: how many of
//! its curves are fragments, and how much of the object's outline it covers.

use glam::DVec2;
use rstar::{RTree, primitives::GeomWithData};

use super::contours::Contours;
use super::resample::resample_polyline;
use crate::io::camera::Camera;
use crate::io::mesh::Mesh;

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

/// Share of the drawing's curves shorter than `intervals` sample spacings `l`: the fragments
/// no artist draws (issue 13 measures it at 5·l).
pub fn short_curve_share(contours: &Contours, intervals: f64) -> f64 {
    if contours.curves.is_empty() {
        return 0.0;
    }
    let limit = intervals * contours.spacing_px;
    let short = contours
        .curves
        .iter()
        .filter(|c| super::resample::ArcLength::new(&c.points_px).total() < limit)
        .count();
    short as f64 / contours.curves.len() as f64
}

/// Share of the object's outline that the drawing covers: the boundary pixels of the mesh's
/// rasterized mask (every pixel of the mask with a 4-neighbour outside it, the image edge
/// counting as outside) that lie within `tolerance_px` of a drawn curve. An independent
/// check of the silhouette: it needs no contour extraction, only the triangles' images.
/// `None` when the mesh covers no pixel.
pub fn silhouette_coverage(
    mesh: &Mesh,
    camera: &Camera,
    contours: &Contours,
    tolerance_px: f64,
) -> Option<f64> {
    let (w, h) = (camera.image.width as usize, camera.image.height as usize);
    let mask = object_mask(mesh, camera);
    let inside = |x: i64, y: i64| {
        x >= 0
            && y >= 0
            && (x as usize) < w
            && (y as usize) < h
            && mask[y as usize * w + x as usize]
    };
    let tree = RTree::bulk_load(
        contours
            .curves
            .iter()
            .flat_map(|c| resample_polyline(&c.points_px, 0.5 * tolerance_px.max(0.5)))
            .map(|p| [p.x, p.y])
            .collect::<Vec<_>>(),
    );
    let (mut boundary, mut covered) = (0usize, 0usize);
    for y in 0..h as i64 {
        for x in 0..w as i64 {
            if !inside(x, y) {
                continue;
            }
            let edge =
                [(1, 0), (-1, 0), (0, 1), (0, -1)].iter().any(|(dx, dy)| !inside(x + dx, y + dy));
            if !edge {
                continue;
            }
            boundary += 1;
            let centre = [x as f64 + 0.5, y as f64 + 0.5];
            // Sampled at half the tolerance: a point of the curve is within it if a sample is
            // within 1.25 of it.
            if tree.nearest_neighbor(centre).is_some_and(|n| {
                DVec2::from_array(*n).distance(DVec2::from_array(centre)) <= 1.25 * tolerance_px
            }) {
                covered += 1;
            }
        }
    }
    (boundary > 0).then(|| covered as f64 / boundary as f64)
}

/// The pixels (row-major, pixel centres) covered by some triangle of `mesh` seen by `camera`;
/// triangles with a corner at or behind the eye are left out.
fn object_mask(mesh: &Mesh, camera: &Camera) -> Vec<bool> {
    let (w, h) = (camera.image.width as usize, camera.image.height as usize);
    let mut mask = vec![false; w * h];
    let projected: Vec<Option<DVec2>> = mesh.positions.iter().map(|&p| camera.project(p)).collect();
    for t in &mesh.triangles {
        let [Some(a), Some(b), Some(c)] = t.map(|i| projected[i as usize]) else {
            continue;
        };
        let area = (b - a).perp_dot(c - a);
        if area.abs() < 1e-12 {
            continue;
        }
        let lo = a.min(b).min(c).floor().max(DVec2::ZERO);
        let hi = a.max(b).max(c).ceil().min(DVec2::new(w as f64, h as f64));
        for y in lo.y as usize..hi.y as usize {
            for x in lo.x as usize..hi.x as usize {
                let p = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
                let (u, v) = ((b - p).perp_dot(c - p) / area, (c - p).perp_dot(a - p) / area);
                if u >= 0.0 && v >= 0.0 && u + v <= 1.0 {
                    mask[y * w + x] = true;
                }
            }
        }
    }
    mask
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
