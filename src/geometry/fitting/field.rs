//! Truncated distance fields of 2D drawings: the distance from any image point to the nearest
//! drawn point, on a grid, so that a chamfer term costs one lookup per sample instead of a
//! nearest-neighbour query.

use glam::DVec2;

use crate::geometry::resample::resample_polyline;

/// Most grid cells per side: the caller's cell size is widened to stay within it.
const MAX_SIDE_CELLS: usize = 1024;

/// Distances from a drawing on a regular grid (exact Euclidean distance transform of the
/// drawn cells, Felzenszwalb & Huttenlocher 2012), capped at `cap` and read back bilinearly.
#[derive(Debug, Clone)]
pub struct DistanceField {
    origin: DVec2,
    cell: f64,
    width: usize,
    height: usize,
    cap: f64,
    values: Vec<f32>,
}

impl DistanceField {
    /// The field of `polylines` over the box `min..max` (grown by `cap` on every side), with
    /// cells of about `cell` (wider if the box would need more than 1024 per side).
    /// Polylines are drawn by resampling them at half a cell; single points are drawn as is.
    pub fn of_polylines(
        polylines: &[Vec<DVec2>],
        min: DVec2,
        max: DVec2,
        cell: f64,
        cap: f64,
    ) -> Self {
        let origin = min - DVec2::splat(cap);
        let extent = (max + DVec2::splat(cap) - origin).max(DVec2::splat(1e-9));
        let cell = cell.max(extent.max_element() / MAX_SIDE_CELLS as f64).max(1e-9);
        let width = ((extent.x / cell).ceil() as usize + 1).clamp(2, MAX_SIDE_CELLS + 1);
        let height = ((extent.y / cell).ceil() as usize + 1).clamp(2, MAX_SIDE_CELLS + 1);
        let mut field = Self { origin, cell, width, height, cap, values: Vec::new() };
        let mut squared = vec![f64::INFINITY; width * height];
        let mut seed = |p: DVec2| {
            let g = (p - origin) / cell;
            let (x, y) = (g.x.round(), g.y.round());
            if x >= 0.0 && y >= 0.0 && (x as usize) < width && (y as usize) < height {
                squared[y as usize * width + x as usize] = 0.0;
            }
        };
        for line in polylines {
            if line.len() == 1 {
                seed(line[0]);
            } else if line.len() > 1 {
                resample_polyline(line, 0.5 * cell).into_iter().for_each(&mut seed);
            }
        }
        transform_2d(&mut squared, width, height);
        field.values = squared.iter().map(|d2| (d2.sqrt() * cell).min(cap) as f32).collect();
        field
    }

    /// The distance from `p` to the drawing, at most the cap (also anywhere off the grid).
    pub fn at(&self, p: DVec2) -> f64 {
        let g = (p - self.origin) / self.cell;
        if !(g.x >= 0.0 && g.y >= 0.0) {
            return self.cap;
        }
        let (x0, y0) = (g.x.floor() as usize, g.y.floor() as usize);
        if x0 + 1 >= self.width || y0 + 1 >= self.height {
            return self.cap;
        }
        let (tx, ty) = (g.x - x0 as f64, g.y - y0 as f64);
        let v = |x: usize, y: usize| self.values[y * self.width + x] as f64;
        let top = v(x0, y0) * (1.0 - tx) + v(x0 + 1, y0) * tx;
        let bottom = v(x0, y0 + 1) * (1.0 - tx) + v(x0 + 1, y0 + 1) * tx;
        top * (1.0 - ty) + bottom * ty
    }

    /// The cap: the largest distance the field reports.
    pub fn cap(&self) -> f64 {
        self.cap
    }
}

/// Squared Euclidean distance transform in place (cells of size 1): columns, then rows.
fn transform_2d(grid: &mut [f64], width: usize, height: usize) {
    let n = width.max(height);
    let (mut f, mut out) = (vec![0.0; n], vec![0.0; n]);
    let (mut v, mut z) = (vec![0usize; n], vec![0.0; n + 1]);
    for x in 0..width {
        for y in 0..height {
            f[y] = grid[y * width + x];
        }
        transform_1d(&f[..height], &mut out[..height], &mut v, &mut z);
        for y in 0..height {
            grid[y * width + x] = out[y];
        }
    }
    for y in 0..height {
        f[..width].copy_from_slice(&grid[y * width..(y + 1) * width]);
        transform_1d(&f[..width], &mut out[..width], &mut v, &mut z);
        grid[y * width..(y + 1) * width].copy_from_slice(&out[..width]);
    }
}

/// The lower envelope of the parabolas `(q − p)² + f(p)`: `out[q] = min_p`.
fn transform_1d(f: &[f64], out: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    // Cells not reached by any seed stay infinite; the envelope only runs over finite ones.
    let mut k: usize = 0;
    let mut any = false;
    for q in 0..n {
        if !f[q].is_finite() {
            continue;
        }
        if !any {
            v[0] = q;
            z[0] = f64::NEG_INFINITY;
            z[1] = f64::INFINITY;
            any = true;
            continue;
        }
        loop {
            let p = v[k];
            let s = ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q - p) as f64);
            if s <= z[k] && k > 0 {
                k -= 1;
                continue;
            }
            if s <= z[k] {
                // k == 0 and the new parabola is lower everywhere left of z[0] = −∞: replace.
                v[0] = q;
                z[1] = f64::INFINITY;
                break;
            }
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f64::INFINITY;
            break;
        }
    }
    if !any {
        out.iter_mut().for_each(|o| *o = f64::INFINITY);
        return;
    }
    let mut k = 0;
    for (q, o) in out.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let d = q as f64 - v[k] as f64;
        *o = d * d + f[v[k]];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The field agrees with brute-force distances to the drawn samples within a cell.
    #[test]
    fn distances_match_brute_force_within_a_cell() {
        let lines = vec![
            vec![DVec2::new(10.0, 10.0), DVec2::new(90.0, 30.0), DVec2::new(50.0, 80.0)],
            vec![DVec2::new(70.0, 70.0)],
        ];
        let cap = 25.0;
        let field = DistanceField::of_polylines(&lines, DVec2::ZERO, DVec2::splat(100.0), 1.0, cap);
        let drawn: Vec<DVec2> = lines
            .iter()
            .flat_map(|l| if l.len() > 1 { resample_polyline(l, 0.1) } else { l.clone() })
            .collect();
        for i in 0..40 {
            for j in 0..40 {
                let p = DVec2::new(i as f64 * 3.1 - 10.0, j as f64 * 2.9 - 5.0);
                let truth =
                    drawn.iter().map(|q| q.distance(p)).fold(f64::INFINITY, f64::min).min(cap);
                let got = field.at(p);
                assert!((got - truth).abs() <= 1.0, "at {p}: field {got}, truth {truth}");
            }
        }
        assert_eq!(field.at(DVec2::new(-1e9, 5.0)), cap);
        assert_eq!(field.at(DVec2::new(f64::NAN, 5.0)), cap);
    }

    #[test]
    fn an_empty_drawing_is_the_cap_everywhere() {
        let field = DistanceField::of_polylines(&[], DVec2::ZERO, DVec2::splat(10.0), 1.0, 4.0);
        assert_eq!(field.at(DVec2::splat(5.0)), 4.0);
    }
}
