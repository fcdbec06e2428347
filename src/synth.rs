//! A synthetic artist (SPEC §12): ground truth for matching and learning.
//!
//! It draws a mesh the way the paper's model says people do — every contour point projected
//! through a *known* smooth deviation `D_true(p̂)` (a 4×4 matrix field over normalized object
//! space, applied in clip space exactly like the learned `D`) — and then degrades the
//! strokes the way real sketches are degraded: curves split into overlapping strokes,
//! over-sketched duplicates, low-frequency wobble, short curves left out, and a few extra
//! strokes that depict nothing. Every stroke point remembers the contour sample it came
//! from, so matching precision/recall and learned-field errors can be measured exactly.
//! Seeded and deterministic.

use glam::{DMat4, DVec2, DVec3, DVec4};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::geometry::contours::{ContourCurve, Contours};
use crate::geometry::resample::ArcLength;
use crate::io::camera::Camera;
use crate::io::mesh::Normalization;
use crate::io::sketch::{Sketch, Stroke};

/// A smooth deviation field, the product of a few families (each off at 0). All terms act
/// on clip coordinates, so they scale/rotate about the image centre, and depend only on
/// the normalized position `p̂` — like the learned `D`, they are properties of the artist
/// and the object, not of the view.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct DeviationField {
    /// Local scale `1 + height_scale·ŷ`: the top drawn larger (> 0) or smaller (< 0).
    pub height_scale: f64,
    /// Scale `1 / (1 + foreshortening·(p̂·axis))`: parts far along `axis` drawn smaller
    /// (> 0: exaggerated foreshortening when `axis` points away from the viewer).
    pub foreshortening: f64,
    /// Unit direction in normalized object space for `foreshortening`.
    pub foreshortening_axis: [f64; 3],
    /// Image rotation by `twist_deg·ŷ` degrees: a gentle twist about the vertical.
    pub twist_deg: f64,
    /// Horizontal lean: image x shifted by `lean·ŷ` in normalized device units.
    pub lean: f64,
    /// Local features (issue 29): six smooth bumps at fixed places of the normalized box,
    /// each scaling the drawing about the image centre by up to `bumps` and shifting it by
    /// up to `bumps / 2` (normalized device units) near its centre. Unlike
    /// the low-order families, what such a field does in one part of space says nothing of
    /// another part: a model must learn it where the sketch shows it and not invent it
    /// elsewhere.
    pub bumps: f64,
}

/// A bump of [`DeviationField::bumps`]: its centre (normalized object space), the sign of
/// its scale and the direction of its shift in the image.
struct Bump {
    center: [f64; 3],
    scale_sign: f64,
    shift: [f64; 2],
}

/// Width (σ) of every bump, normalized object units: about a sixth of the box's width.
const BUMP_SIGMA: f64 = 0.35;

/// The bumps' places, spread through the box so that every shape meets a few.
const BUMPS: [Bump; 6] = [
    Bump { center: [0.5, 0.5, 0.3], scale_sign: 1.0, shift: [0.6, -0.8] },
    Bump { center: [-0.5, 0.2, -0.4], scale_sign: -1.0, shift: [-0.8, 0.6] },
    Bump { center: [0.1, -0.5, 0.5], scale_sign: 1.0, shift: [1.0, 0.0] },
    Bump { center: [-0.4, -0.3, -0.6], scale_sign: -1.0, shift: [0.0, 1.0] },
    Bump { center: [0.6, -0.2, -0.5], scale_sign: -1.0, shift: [-0.6, -0.8] },
    Bump { center: [-0.6, 0.6, 0.4], scale_sign: 1.0, shift: [0.8, 0.6] },
];

impl DeviationField {
    /// `D_true(p̂)`, with `D[3][3] = 1` as for the learned field.
    pub fn matrix(&self, p: DVec3) -> DMat4 {
        let s = 1.0 + self.height_scale * p.y;
        let axis = DVec3::from_array(self.foreshortening_axis).normalize_or_zero();
        let f = 1.0 / (1.0 + self.foreshortening * p.dot(axis)).max(0.2);
        let scale = DMat4::from_diagonal(DVec4::new(s * f, s * f, 1.0, 1.0));
        let (sin, cos) = (self.twist_deg * p.y).to_radians().sin_cos();
        let twist = DMat4::from_cols(
            DVec4::new(cos, sin, 0.0, 0.0),
            DVec4::new(-sin, cos, 0.0, 0.0),
            DVec4::Z,
            DVec4::W,
        );
        // x_clip += lean·ŷ·w shifts x/w by lean·ŷ.
        let mut lean = DMat4::IDENTITY;
        lean.w_axis.x = self.lean * p.y;
        if self.bumps == 0.0 {
            return lean * twist * scale;
        }
        // Bumps: a local scale and a local shift (x_clip += shift·w), each Gaussian in p̂.
        let (mut bump_scale, mut shift) = (1.0, DVec2::ZERO);
        for bump in &BUMPS {
            let r2 = p.distance_squared(DVec3::from_array(bump.center));
            let g = self.bumps * (-r2 / (2.0 * BUMP_SIGMA * BUMP_SIGMA)).exp();
            bump_scale += bump.scale_sign * g;
            shift += 0.5 * g * DVec2::from_array(bump.shift);
        }
        let mut bumps = DMat4::from_diagonal(DVec4::new(bump_scale, bump_scale, 1.0, 1.0));
        bumps.w_axis.x = shift.x;
        bumps.w_axis.y = shift.y;
        bumps * lean * twist * scale
    }

    /// Image position of world point `p` drawn by this artist.
    pub fn project(
        &self,
        camera: &Camera,
        normalization: &Normalization,
        p: DVec3,
    ) -> Option<DVec2> {
        let d = self.matrix(normalization.to_normalized(p));
        camera.clip_to_px(d * camera.clip(p))
    }

    /// The true-field drawing of `contours` (seen by `camera`): every sample drawn by this
    /// artist, the analytic position where the projection is undefined.
    pub fn drawing(
        &self,
        contours: &Contours,
        camera: &Camera,
        normalization: &Normalization,
    ) -> Vec<Vec<DVec2>> {
        contours.curves.iter().map(|c| self.draw_curve(c, camera, normalization)).collect()
    }

    /// One curve of [`DeviationField::drawing`].
    pub fn draw_curve(
        &self,
        curve: &ContourCurve,
        camera: &Camera,
        normalization: &Normalization,
    ) -> Vec<DVec2> {
        curve
            .points3d
            .iter()
            .zip(&curve.points_px)
            .map(|(p, q)| self.project(camera, normalization, *p).unwrap_or(*q))
            .collect()
    }

    /// This field with every family's strength multiplied by `k` (the axis kept).
    pub fn scaled(&self, k: f64) -> Self {
        Self {
            height_scale: self.height_scale * k,
            foreshortening: self.foreshortening * k,
            foreshortening_axis: self.foreshortening_axis,
            twist_deg: self.twist_deg * k,
            lean: self.lean * k,
            bumps: self.bumps * k,
        }
    }

    /// How far this artist's drawing of `contours` is from the analytic one: their chamfer
    /// distance as a fraction of the image diagonal (the paper's measure, §5.1).
    pub fn deviation_norm(
        &self,
        contours: &Contours,
        camera: &Camera,
        normalization: &Normalization,
    ) -> f64 {
        let drawing = self.drawing(contours, camera, normalization);
        crate::geometry::metrics::chamfer(
            &contours.polylines(),
            &drawing,
            contours.spacing_px,
            camera.diag_px(),
        )
        .unwrap_or(0.0)
    }

    /// This field scaled so that its deviation on `contours` is `target_norm` of the image
    /// diagonal. The presets' strengths are in normalized object units, so the same preset
    /// moves a flat teapot far less than a tall cow; calibrating makes fields comparable
    /// across meshes (the paper's sketches deviate by 7.75e-3 of the diagonal on average).
    /// The identity field is returned unchanged.
    pub fn calibrated(
        &self,
        contours: &Contours,
        camera: &Camera,
        normalization: &Normalization,
        target_norm: f64,
    ) -> Self {
        let mut field = *self;
        // The deviation is close to linear in the strength: a few secant steps converge.
        for _ in 0..4 {
            let current = field.deviation_norm(contours, camera, normalization);
            if current <= 0.0 || !current.is_finite() {
                return field;
            }
            field = field.scaled(target_norm / current);
        }
        field
    }

    /// The paper's average analytic-to-sketch chamfer distance (fraction of the diagonal).
    pub const PAPER_DEVIATION_NORM: f64 = 7.75e-3;

    /// A few named fields for tests and the `synth` command.
    pub fn preset(name: &str) -> Option<Self> {
        let base = Self { foreshortening_axis: [0.0, 0.0, -1.0], ..Self::default() };
        Some(match name {
            "identity" => base,
            "height-scale" => Self { height_scale: 0.08, ..base },
            "foreshortening" => Self { foreshortening: 0.12, ..base },
            "twist" => Self { twist_deg: 4.0, ..base },
            "lean" => Self { lean: 0.03, ..base },
            "mixed" => Self {
                height_scale: 0.05,
                foreshortening: 0.06,
                twist_deg: 2.0,
                lean: 0.015,
                ..base
            },
            "bumps" => Self { bumps: 0.05, ..base },
            "mixed-bumps" => Self {
                height_scale: 0.03,
                foreshortening: 0.04,
                twist_deg: 1.0,
                lean: 0.01,
                bumps: 0.03,
                ..base
            },
            _ => return None,
        })
    }

    /// The names [`DeviationField::preset`] knows.
    pub const PRESETS: [&'static str; 8] = [
        "identity",
        "height-scale",
        "foreshortening",
        "twist",
        "lean",
        "mixed",
        "bumps",
        "mixed-bumps",
    ];
}

/// How the synthetic artist degrades strokes. Lengths are fractions of the image diagonal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SynthParams {
    /// Strokes are split into pieces of this length range.
    pub stroke_length_norm: [f64; 2],
    /// Consecutive pieces of one curve overlap by this many sample intervals.
    pub overlap_intervals: [f64; 2],
    /// Probability that a piece is drawn twice (over-sketching), offset sideways.
    pub oversketch_probability: f64,
    /// Sideways offset of an over-sketched duplicate.
    pub oversketch_offset_norm: f64,
    /// Amplitude of the low-frequency wobble along the stroke normal.
    pub wobble_amplitude_norm: f64,
    /// Wavelength range of the wobble.
    pub wobble_wavelength_norm: [f64; 2],
    /// Curves shorter than this may be left out…
    pub short_curve_norm: f64,
    /// …with this probability.
    pub missing_probability: f64,
    /// Number of extra strokes that depict nothing.
    pub extra_strokes: usize,
    /// Smallest distance of an extra stroke from any contour.
    pub extra_clearance_norm: f64,
    /// Length range of extra strokes.
    pub extra_length_norm: [f64; 2],
    /// Probability that a piece is a slip: drawn with a bump away from where the artist's
    /// perspective puts it (a half sine along the piece's normal), an error of the hand
    /// that no smooth deviation explains — what the paper's self-augmentation is for.
    pub slip_probability: f64,
    /// Peak offset of a slip.
    pub slip_amplitude_norm: f64,
}

impl Default for SynthParams {
    fn default() -> Self {
        Self {
            stroke_length_norm: [0.08, 0.25],
            overlap_intervals: [1.0, 3.0],
            oversketch_probability: 0.2,
            oversketch_offset_norm: 0.004,
            wobble_amplitude_norm: 0.0015,
            wobble_wavelength_norm: [0.08, 0.25],
            short_curve_norm: 0.03,
            missing_probability: 0.5,
            extra_strokes: 2,
            extra_clearance_norm: 0.012,
            extra_length_norm: [0.03, 0.08],
            slip_probability: 0.0,
            slip_amplitude_norm: 0.006,
        }
    }
}

/// What a stroke point depicts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct SampleRef {
    /// The contour curve's index in [`Contours::curves`].
    pub curve: u32,
    /// The sample's index in that curve.
    pub sample: u32,
}

/// How a synthetic stroke came about, so tests can single out the degraded ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StrokeOrigin {
    /// A piece of one contour curve.
    Contour,
    /// A sideways-offset repeat of a contour piece.
    Oversketch,
    /// Depicts nothing.
    Extra,
}

/// A synthetic sketch with its ground truth.
#[derive(Debug, Clone)]
pub struct SyntheticSketch {
    /// The sketch, in the camera's image.
    pub sketch: Sketch,
    /// Per stroke, per point: the contour sample it depicts (`None` for extra strokes).
    pub sources: Vec<Vec<Option<SampleRef>>>,
    /// Per stroke: how it came about.
    pub origins: Vec<StrokeOrigin>,
    /// Per contour curve, per sample: its position drawn through the true field before
    /// stroke degradation (`None` if the curve was left out).
    pub deviated: Vec<Option<Vec<DVec2>>>,
    /// The true field it was drawn with.
    pub field: DeviationField,
    /// The degradations it was drawn with.
    pub params: SynthParams,
    /// The seed it was drawn with.
    pub seed: u64,
}

impl SyntheticSketch {
    /// Per contour curve, per sample: every stroke point drawn for it (several where strokes
    /// overlap or are over-sketched, none where the curve was left out).
    pub fn targets(&self, contours: &Contours) -> Vec<Vec<Vec<DVec2>>> {
        let mut targets: Vec<Vec<Vec<DVec2>>> =
            contours.curves.iter().map(|c| vec![Vec::new(); c.points_px.len()]).collect();
        for (stroke, sources) in self.sketch.strokes.iter().zip(&self.sources) {
            for (p, r) in stroke.points_px.iter().zip(sources) {
                if let Some(r) = r {
                    targets[r.curve as usize][r.sample as usize].push(*p);
                }
            }
        }
        targets
    }

    /// The sidecar JSON: field, parameters, seed, and per stroke point its source sample.
    pub fn truth_json(&self) -> serde_json::Value {
        serde_json::json!({
            "seed": self.seed,
            "field": self.field,
            "params": self.params,
            "strokes": self.sources.iter().zip(&self.origins).map(|(s, o)| serde_json::json!({
                "origin": o,
                "sources": s.iter().map(|r| r.map(|r| [r.curve, r.sample])).collect::<Vec<_>>(),
            })).collect::<Vec<_>>(),
        })
    }
}

/// Draws `contours` (the analytic drawing in `camera`) as the synthetic artist would: each
/// curve (some short ones left out) through the true field, wobbled, split into overlapping
/// pieces (some slipped, some over-sketched), then a few extra strokes that depict nothing.
pub fn synthesize(
    contours: &Contours,
    camera: &Camera,
    normalization: &Normalization,
    field: &DeviationField,
    params: &SynthParams,
    seed: u64,
) -> SyntheticSketch {
    let mut pen = Pen {
        rng: ChaCha8Rng::seed_from_u64(seed),
        params,
        diag: camera.diag_px(),
        spacing: contours.spacing_px,
        strokes: Vec::new(),
        sources: Vec::new(),
        origins: Vec::new(),
    };
    let mut deviated = Vec::with_capacity(contours.curves.len());
    for (ci, curve) in contours.curves.iter().enumerate() {
        if pen.leaves_out(curve) {
            deviated.push(None);
            continue;
        }
        let points = field.draw_curve(curve, camera, normalization);
        let wobbled = wobble(&points, params, pen.diag, &mut pen.rng);
        deviated.push(Some(points));
        pen.draw_in_pieces(ci as u32, &wobbled);
    }
    pen.draw_extra_strokes(&deviated.iter().flatten().flatten().copied().collect::<Vec<_>>());
    SyntheticSketch {
        sketch: Sketch { image: Some(camera.image), strokes: pen.strokes },
        sources: pen.sources,
        origins: pen.origins,
        deviated,
        field: *field,
        params: *params,
        seed,
    }
}

/// The synthetic artist's hand: one seeded generator drawing every random choice in a fixed
/// order (the same seed gives the same sketch), and the strokes drawn so far.
struct Pen<'a> {
    rng: ChaCha8Rng,
    params: &'a SynthParams,
    /// Image diagonal and contour sample spacing, pixels.
    diag: f64,
    spacing: f64,
    strokes: Vec<Stroke>,
    sources: Vec<Vec<Option<SampleRef>>>,
    origins: Vec<StrokeOrigin>,
}

impl Pen<'_> {
    fn push(
        &mut self,
        points_px: Vec<DVec2>,
        sources: Vec<Option<SampleRef>>,
        origin: StrokeOrigin,
    ) {
        self.strokes.push(Stroke { points_px });
        self.sources.push(sources);
        self.origins.push(origin);
    }

    /// +1 or −1, at random.
    fn sign(&mut self) -> f64 {
        if self.rng.random::<bool>() { 1.0 } else { -1.0 }
    }

    /// Whether a short curve is left out (a draw only for short curves).
    fn leaves_out(&mut self, curve: &ContourCurve) -> bool {
        ArcLength::new(&curve.points_px).total() < self.params.short_curve_norm * self.diag
            && self.rng.random::<f64>() < self.params.missing_probability
    }

    /// Splits curve `curve`'s drawn samples into strokes that overlap a little.
    fn draw_in_pieces(&mut self, curve: u32, drawn: &[DVec2]) {
        let params = self.params;
        let n = drawn.len();
        let mut start = 0usize;
        while start + 1 < n {
            let piece_len =
                self.rng.random_range(params.stroke_length_norm[0]..=params.stroke_length_norm[1])
                    * self.diag;
            let mut end = (start + (piece_len / self.spacing).round().max(2.0) as usize).min(n - 1);
            if n - 1 - end < 3 {
                end = n - 1; // no stub at the end of the curve
            }
            let refs = (start..=end).map(|i| Some(SampleRef { curve, sample: i as u32 })).collect();
            self.draw_piece(drawn[start..=end].to_vec(), refs);
            if end == n - 1 {
                break;
            }
            let overlap = self
                .rng
                .random_range(params.overlap_intervals[0]..=params.overlap_intervals[1])
                .round() as usize;
            start = end.saturating_sub(overlap).max(start + 1);
        }
    }

    /// One piece of a curve: maybe slipped, maybe drawn twice (over-sketched).
    fn draw_piece(&mut self, mut piece: Vec<DVec2>, refs: Vec<Option<SampleRef>>) {
        let params = self.params;
        // No draw at all when slips are off, so default sketches stay as they were.
        if params.slip_probability > 0.0 && self.rng.random::<f64>() < params.slip_probability {
            let amplitude = params.slip_amplitude_norm * self.diag * self.sign();
            piece = slip(&piece, amplitude);
        }
        let oversketch =
            self.rng.random::<f64>() < params.oversketch_probability && piece.len() >= 4;
        let repeat = oversketch.then(|| {
            let offset = params.oversketch_offset_norm * self.diag * self.sign();
            let repeat = offset_polyline(&piece, offset);
            // A quick re-stroke is sloppier: twice the wobble at a third of the wavelength.
            let sloppy = SynthParams {
                wobble_amplitude_norm: 2.0 * params.wobble_amplitude_norm,
                wobble_wavelength_norm: params.wobble_wavelength_norm.map(|w| w / 3.0),
                ..*params
            };
            wobble(&repeat, &sloppy, self.diag, &mut self.rng)
        });
        self.push(piece, refs.clone(), StrokeOrigin::Contour);
        if let Some(repeat) = repeat {
            self.push(repeat, refs, StrokeOrigin::Oversketch);
        }
    }

    /// Extra strokes: gentle arcs in the drawing's bounding box, like construction lines.
    /// They keep `extra_clearance_norm` from every point of `drawing` (the deviated
    /// contours), so they depict nothing but can still lure a matcher.
    fn draw_extra_strokes(&mut self, drawing: &[DVec2]) {
        let Some((lo, hi)) = bounds(drawing) else { return };
        let params = self.params;
        let diag = self.diag;
        let clearance = params.extra_clearance_norm * diag;
        let mut made = 0;
        for _ in 0..params.extra_strokes * 50 {
            if made == params.extra_strokes {
                break;
            }
            let start =
                DVec2::new(self.rng.random_range(lo.x..=hi.x), self.rng.random_range(lo.y..=hi.y));
            let angle = self.rng.random_range(0.0..std::f64::consts::TAU);
            let length =
                self.rng.random_range(params.extra_length_norm[0]..=params.extra_length_norm[1])
                    * diag;
            let bend = self.rng.random_range(-0.4..0.4);
            let n = (length / self.spacing).ceil().max(3.0) as usize;
            let pts: Vec<DVec2> = (0..=n)
                .map(|k| {
                    let t = k as f64 / n as f64;
                    let a = angle + bend * t;
                    start + DVec2::new(a.cos(), a.sin()) * (t * length)
                })
                .collect();
            let clear = pts.iter().all(|p| drawing.iter().all(|q| q.distance(*p) > clearance));
            if clear {
                let sources = vec![None; pts.len()];
                self.push(pts, sources, StrokeOrigin::Extra);
                made += 1;
            }
        }
    }
}

/// Adds a smooth offset along the polyline's normal: a sum of two sinusoids of random
/// phase and wavelength, so strokes bend gently the way a hand does.
fn wobble(points: &[DVec2], params: &SynthParams, diag: f64, rng: &mut ChaCha8Rng) -> Vec<DVec2> {
    let amplitude = params.wobble_amplitude_norm * diag;
    let waves: Vec<(f64, f64)> = (0..2)
        .map(|_| {
            let wavelength = rng
                .random_range(params.wobble_wavelength_norm[0]..=params.wobble_wavelength_norm[1])
                * diag;
            (std::f64::consts::TAU / wavelength, rng.random_range(0.0..std::f64::consts::TAU))
        })
        .collect();
    let mut s = 0.0;
    points
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            if i > 0 {
                s += p.distance(points[i - 1]);
            }
            let offset =
                amplitude * 0.5 * waves.iter().map(|(k, phase)| (k * s + phase).sin()).sum::<f64>();
            p + normal_at(points, i) * offset
        })
        .collect()
}

/// Offsets a piece along its normal by a half sine of peak `amplitude` (zero at both ends,
/// so the slip stays attached to its neighbours).
fn slip(points: &[DVec2], amplitude: f64) -> Vec<DVec2> {
    let last = (points.len() - 1).max(1) as f64;
    (0..points.len())
        .map(|i| {
            points[i]
                + normal_at(points, i) * amplitude * (std::f64::consts::PI * i as f64 / last).sin()
        })
        .collect()
}

fn normal_at(points: &[DVec2], i: usize) -> DVec2 {
    let n = points.len();
    let a = points[i.saturating_sub(1)];
    let b = points[(i + 1).min(n - 1)];
    (b - a).normalize_or_zero().perp()
}

fn offset_polyline(points: &[DVec2], offset: f64) -> Vec<DVec2> {
    (0..points.len()).map(|i| points[i] + normal_at(points, i) * offset).collect()
}

fn bounds(points: &[DVec2]) -> Option<(DVec2, DVec2)> {
    let first = *points.first()?;
    Some(points.iter().fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bumps_act_near_their_centres_and_scale_with_the_field() {
        let field = DeviationField { bumps: 0.05, ..DeviationField::default() };
        // At the first bump's centre its scale is nearly the whole amplitude (the others
        // are far); far outside the box nothing is left.
        let at = field.matrix(DVec3::from_array(BUMPS[0].center));
        assert!((at.x_axis.x - 1.05).abs() < 0.01, "{}", at.x_axis.x);
        assert!(at.w_axis.x > 0.0 && at.w_axis.y < 0.0, "shifted along the bump's direction");
        let far = field.matrix(DVec3::splat(8.0));
        assert!((far - DMat4::IDENTITY).abs_diff_eq(DMat4::ZERO, 1e-12));
        // `scaled` scales the bumps with the other families (calibration relies on it).
        let half = field.scaled(0.5).matrix(DVec3::from_array(BUMPS[0].center));
        assert!(((half.x_axis.x - 1.0) - 0.5 * (at.x_axis.x - 1.0)).abs() < 1e-12);
    }
}
