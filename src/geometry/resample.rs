//! Uniform arc-length resampling of 2D polylines, shared by contours and (later) strokes.
//!
//! The rule: samples sit at arc length `0, l, 2l, …` from the start and the polyline's end is
//! always the last sample. Every interval is exactly `l` along the curve except the last,
//! which is in `[l/2, 3l/2)` (a remainder shorter than `l/2` is merged into the previous
//! interval rather than leaving a near-duplicate point).

use glam::DVec2;

/// Cumulative arc length of a polyline, for locating arc-length positions.
#[derive(Debug, Clone)]
pub struct ArcLength {
    cumulative: Vec<f64>,
}

impl ArcLength {
    /// The cumulative lengths of `points`.
    pub fn new(points: &[DVec2]) -> Self {
        let mut cumulative = Vec::with_capacity(points.len());
        let mut total = 0.0;
        for (i, p) in points.iter().enumerate() {
            if i > 0 {
                total += p.distance(points[i - 1]);
            }
            cumulative.push(total);
        }
        Self { cumulative }
    }

    /// The polyline's length.
    pub fn total(&self) -> f64 {
        self.cumulative.last().copied().unwrap_or(0.0)
    }

    /// The segment `i` (from point `i` to `i+1`) containing arc length `s`, and the fraction
    /// `t ∈ [0,1]` along it. `s` is clamped to the polyline.
    pub fn locate(&self, s: f64) -> (usize, f64) {
        let n = self.cumulative.len();
        if n < 2 {
            return (0, 0.0);
        }
        let s = s.clamp(0.0, self.total());
        // First index whose cumulative length exceeds s, minus one.
        let i = self.cumulative.partition_point(|&c| c <= s).clamp(1, n - 1) - 1;
        let len = self.cumulative[i + 1] - self.cumulative[i];
        let t = if len > 0.0 { ((s - self.cumulative[i]) / len).clamp(0.0, 1.0) } else { 0.0 };
        (i, t)
    }
}

/// How many samples [`sample_positions`] gives a curve of length `total` at spacing
/// `spacing`, computed without listing them, so that callers can bound the work first.
/// Saturates at `u64::MAX` (an infinite length).
pub fn sample_count(total: f64, spacing: f64) -> u64 {
    if !(total > 0.0) || !(spacing > 0.0) {
        return 0;
    }
    if !(total / spacing < (1u64 << 62) as f64) {
        return u64::MAX;
    }
    interior_samples(total, spacing) as u64 + 2
}

/// Samples strictly between the first (at 0) and the last (at `total`): the spacing rule.
fn interior_samples(total: f64, spacing: f64) -> usize {
    let n = (total / spacing).floor() as usize;
    let remainder = total - n as f64 * spacing;
    if n > 0 && remainder < 0.5 * spacing { n - 1 } else { n }
}

/// Arc-length positions of the samples on a curve of length `total` at spacing `spacing`
/// (see the module docs for the rule). Returns an empty list for an empty curve. The caller
/// bounds the count first ([`sample_count`]).
pub fn sample_positions(total: f64, spacing: f64) -> Vec<f64> {
    if !(total > 0.0) || !(spacing > 0.0) {
        return Vec::new();
    }
    let interior = interior_samples(total, spacing);
    let mut out: Vec<f64> = (0..=interior).map(|k| k as f64 * spacing).collect();
    out.push(total);
    out
}

/// Resamples a 2D polyline uniformly (module rule). Repeated points are harmless.
pub fn resample_polyline(points: &[DVec2], spacing: f64) -> Vec<DVec2> {
    let arc = ArcLength::new(points);
    sample_positions(arc.total(), spacing)
        .into_iter()
        .map(|s| {
            let (i, t) = arc.locate(s);
            points[i].lerp(points[(i + 1).min(points.len() - 1)], t)
        })
        .collect()
}

/// Unit tangents by central differences (one-sided at the ends).
pub fn tangents(points: &[DVec2]) -> Vec<DVec2> {
    let n = points.len();
    (0..n)
        .map(|i| {
            let a = points[i.saturating_sub(1)];
            let b = points[(i + 1).min(n - 1)];
            (b - a).normalize_or_zero()
        })
        .collect()
}

/// Signed turning angle (radians, counter-clockwise positive in image coordinates) at each
/// interior sample; 0 at the ends. On uniformly sampled curves it approximates curvature·l.
pub fn turning_angles(points: &[DVec2]) -> Vec<f64> {
    let n = points.len();
    (0..n)
        .map(|i| {
            if i == 0 || i + 1 >= n {
                return 0.0;
            }
            let (u, v) = (points[i] - points[i - 1], points[i + 1] - points[i]);
            if u.length_squared() == 0.0 || v.length_squared() == 0.0 {
                return 0.0;
            }
            u.perp_dot(v).atan2(u.dot(v))
        })
        .collect()
}
