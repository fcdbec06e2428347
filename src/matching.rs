//! Matching contour samples to stroke samples (SPEC §6, paper §4.2).
//!
//! Correspondences are not one-to-one: a curve may be drawn with several strokes, a stroke
//! may be over-sketched, some strokes depict nothing. Each contour curve is matched on its
//! own with an HMM — per sample a small candidate set of nearby stroke samples, an emission
//! score (*compatibility*: close, similar tangent) and a transition score (*consistency*:
//! consecutive contour samples go to stroke samples that form a parallel segment of
//! similar length) — solved exactly with Viterbi in the log domain. A second round then
//! resolves stroke samples claimed by several curves.

use glam::DVec2;
use rstar::{RTree, primitives::GeomWithData};
use serde::{Deserialize, Serialize};

use crate::geometry::contours::Contours;
use crate::geometry::resample::{resample_polyline, tangents, turning_angles};
use crate::io::sketch::Sketch;

/// Matching parameters; the defaults were chosen on synthetic sketches with known
/// correspondences (see `tests/integration/matching.rs` and the book's matching table, docs/sketches.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MatchParams {
    /// Candidate search radius `r`, fraction of the image diagonal.
    pub radius_norm: f64,
    /// At most this many nearest candidates per contour sample (`K`).
    pub max_candidates: usize,
    /// `σ₁` of the compatibility and consistency scores.
    pub sigma_score: f64,
    /// `σ₂` of the confidence, degrees of turning-angle difference.
    pub sigma_confidence_deg: f64,
    /// The conflict round searches this multiple of `r`.
    pub conflict_radius_factor: f64,
    /// Strokes are resampled at this fraction of the contours' spacing `l`, so a chain can
    /// follow a stroke drawn longer or shorter than its contour without skipping samples.
    pub stroke_spacing_factor: f64,
    /// Consistency mismatch is measured in units of this many `l` (SPEC §6 leaves the
    /// normalization open): smaller is stricter.
    pub consistency_scale_intervals: f64,
    /// Log-score penalty for matching the end of an open contour curve to a sample in the
    /// middle of a stroke. Along a straight curve the tangential offset of a match is only
    /// observable at its ends; artists start and end strokes at curve ends.
    pub end_penalty: f64,
    /// Rounds of "fit a smooth warp to the matches, match the warped contours" (0: the
    /// plain HMM of the paper).
    pub warp_iterations: usize,
    /// Total degree of the polynomial warp.
    pub warp_degree: usize,
}

impl Default for MatchParams {
    fn default() -> Self {
        Self {
            radius_norm: 0.05,
            max_candidates: 32,
            sigma_score: 1.0,
            sigma_confidence_deg: 10.0,
            conflict_radius_factor: 2.0,
            stroke_spacing_factor: 0.5,
            consistency_scale_intervals: 1.5,
            end_penalty: 4.0,
            warp_iterations: 2,
            warp_degree: 2,
        }
    }
}

/// A contour sample's match.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Match {
    /// Stroke index in the sketch.
    pub stroke: u32,
    /// Sample index within the resampled stroke ([`Matching::strokes`]).
    pub sample: u32,
    /// The matched stroke sample's position, pixels.
    pub point_px: [f64; 2],
    /// Compatibility `S^v` of the pair, in (0, 1].
    pub compatibility: f64,
    /// Confidence `α` (turning-angle agreement), in (0, 1].
    pub confidence: f64,
}

/// For every contour curve and sample, its match or `None`.
#[derive(Debug, Clone)]
pub struct Matching {
    /// Per contour curve, per sample: its match, if any.
    pub curves: Vec<Vec<Option<Match>>>,
    /// The strokes as resampled for matching; `Match::sample` indexes these.
    pub strokes: Vec<Vec<DVec2>>,
}

impl Matching {
    /// Contour samples with a match.
    pub fn matched_count(&self) -> usize {
        self.curves.iter().flatten().filter(|m| m.is_some()).count()
    }
}

/// The resampled sketch, flattened for spatial queries.
struct StrokeSamples {
    points: Vec<DVec2>,
    tangents: Vec<DVec2>,
    turning: Vec<f64>,
    /// (stroke, index within stroke) of each flat sample.
    origin: Vec<(u32, u32)>,
    /// Whether each flat sample is a stroke's first or last.
    is_end: Vec<bool>,
    /// The stroke portion of length `l` each flat sample belongs to (for conflicts).
    bucket: Vec<u32>,
    tree: RTree<GeomWithData<[f64; 2], u32>>,
}

impl StrokeSamples {
    /// The public form of flat sample `q` as a contour sample's match, with its scores.
    fn match_of(&self, q: u32, compatibility: f64, confidence: f64) -> Match {
        let (stroke, sample) = self.origin[q as usize];
        let p = self.points[q as usize];
        Match { stroke, sample, point_px: [p.x, p.y], compatibility, confidence }
    }

    /// `per_bucket`: how many consecutive samples make one stroke portion of length `l`.
    fn new(strokes: &[Vec<DVec2>], per_bucket: usize) -> Self {
        let (mut points, mut tans, mut turning, mut origin, mut is_end) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let (mut bucket, mut next_bucket) = (Vec::new(), 0u32);
        for (s, stroke) in strokes.iter().enumerate() {
            points.extend_from_slice(stroke);
            tans.extend(tangents(stroke));
            turning.extend(turning_angles(stroke));
            origin.extend((0..stroke.len() as u32).map(|i| (s as u32, i)));
            is_end.extend((0..stroke.len()).map(|i| i == 0 || i + 1 == stroke.len()));
            bucket.extend((0..stroke.len()).map(|i| next_bucket + (i / per_bucket.max(1)) as u32));
            next_bucket += stroke.len().div_ceil(per_bucket.max(1)) as u32;
        }
        let tree = RTree::bulk_load(
            points
                .iter()
                .enumerate()
                .map(|(i, p)| GeomWithData::new([p.x, p.y], i as u32))
                .collect(),
        );
        Self { points, tangents: tans, turning, origin, is_end, bucket, tree }
    }

    fn bucket_count(&self) -> usize {
        self.bucket.last().map_or(0, |&b| b as usize + 1)
    }

    /// Up to `k` nearest samples within `radius` of `p`, nearest first, skipping `excluded`.
    fn candidates(
        &self,
        p: DVec2,
        radius: f64,
        k: usize,
        excluded: impl Fn(u32) -> bool,
    ) -> Vec<u32> {
        let mut found: Vec<(f64, u32)> = self
            .tree
            .locate_within_distance([p.x, p.y], radius * radius)
            .filter(|g| !excluded(g.data))
            .map(|g| (self.points[g.data as usize].distance_squared(p), g.data))
            .collect();
        found.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        found.truncate(k);
        found.into_iter().map(|(_, i)| i).collect()
    }
}

/// A contour curve's per-sample geometry.
struct CurveSamples<'a> {
    points: &'a [DVec2],
    closed: bool,
    tangents: Vec<DVec2>,
    turning: Vec<f64>,
}

struct Scorer<'a> {
    params: &'a MatchParams,
    radius: f64,
    spacing: f64,
    strokes: &'a StrokeSamples,
}

impl Scorer<'_> {
    /// `(d_a + d_t)` of SPEC §6: distance over `r` plus tangent disagreement, both in [0, 1].
    fn compatibility_distance(&self, curve: &CurveSamples, i: usize, q: u32) -> f64 {
        let d_a = curve.points[i].distance(self.strokes.points[q as usize]) / self.radius;
        let d_t = 1.0 - curve.tangents[i].dot(self.strokes.tangents[q as usize]).abs();
        d_a + d_t
    }

    /// log `S^v` (eq. 3).
    fn log_compatibility(&self, curve: &CurveSamples, i: usize, q: u32) -> f64 {
        let d = self.compatibility_distance(curve, i, q);
        -d * d / (2.0 * self.params.sigma_score.powi(2))
    }

    /// The HMM's emission: compatibility, and the end-of-curve prior.
    fn log_emission(&self, curve: &CurveSamples, i: usize, q: u32) -> f64 {
        let at_end = !curve.closed && (i == 0 || i + 1 == curve.points.len());
        let end =
            if at_end && !self.strokes.is_end[q as usize] { -self.params.end_penalty } else { 0.0 };
        self.log_compatibility(curve, i, q) + end
    }

    /// log `S^e`: consecutive contour samples should map to a stroke segment of the same
    /// length and direction; the mismatch is measured in sample intervals `l` so it lives on
    /// the same scale as the compatibility terms.
    fn log_consistency(&self, curve: &CurveSamples, i: usize, qa: u32, qb: u32) -> f64 {
        let dp = ((curve.points[i + 1] - curve.points[i])
            - (self.strokes.points[qb as usize] - self.strokes.points[qa as usize]))
            .length()
            / (self.params.consistency_scale_intervals * self.spacing);
        -dp * dp / (2.0 * self.params.sigma_score.powi(2))
    }

    /// Confidence `α` (eq. 8): agreement of turning angles, with the stroke's sign flipped
    /// when it runs the opposite way.
    fn confidence(&self, curve: &CurveSamples, i: usize, q: u32) -> f64 {
        let same_direction = curve.tangents[i].dot(self.strokes.tangents[q as usize]) >= 0.0;
        let stroke_turn =
            self.strokes.turning[q as usize] * if same_direction { 1.0 } else { -1.0 };
        let diff = (curve.turning[i] - stroke_turn).to_degrees();
        (-diff * diff / (2.0 * self.params.sigma_confidence_deg.powi(2))).exp()
    }

    /// Viterbi over consecutive samples that have candidates; samples without candidates
    /// split the chain (SPEC §6). Returns the chosen flat stroke sample per contour sample.
    fn viterbi(&self, curve: &CurveSamples, candidates: &[Vec<u32>]) -> Vec<Option<u32>> {
        let n = candidates.len();
        let mut chosen = vec![None; n];
        let mut i = 0;
        while i < n {
            if candidates[i].is_empty() {
                i += 1;
                continue;
            }
            let start = i;
            while i < n && !candidates[i].is_empty() {
                i += 1;
            }
            let end = i; // exclusive
            // score[k][s]: best log score of the chain ending at sample k in state s.
            let mut score: Vec<Vec<f64>> = Vec::with_capacity(end - start);
            let mut back: Vec<Vec<u32>> = Vec::with_capacity(end - start);
            score.push(
                candidates[start].iter().map(|&q| self.log_emission(curve, start, q)).collect(),
            );
            back.push(vec![0; candidates[start].len()]);
            for k in start + 1..end {
                let prev = &score[k - 1 - start];
                let mut row = Vec::with_capacity(candidates[k].len());
                let mut row_back = Vec::with_capacity(candidates[k].len());
                for &q in &candidates[k] {
                    let (best, arg) = candidates[k - 1]
                        .iter()
                        .enumerate()
                        .map(|(s, &qp)| (prev[s] + self.log_consistency(curve, k - 1, qp, q), s))
                        .fold((f64::NEG_INFINITY, 0), |a, b| if b.0 > a.0 { b } else { a });
                    row.push(best + self.log_emission(curve, k, q));
                    row_back.push(arg as u32);
                }
                score.push(row);
                back.push(row_back);
            }
            let last = score.len() - 1;
            let mut state = score[last]
                .iter()
                .enumerate()
                .fold((f64::NEG_INFINITY, 0usize), |a, (s, &v)| if v > a.0 { (v, s) } else { a })
                .1;
            for k in (start..end).rev() {
                chosen[k] = Some(candidates[k][state]);
                state = back[k - start][state] as usize;
            }
        }
        chosen
    }
}

/// Matches every contour curve to the sketch's strokes (SPEC §6).
///
/// The per-curve HMM sees where a stroke runs but not how far along it a contour sample
/// should land: along a straight or evenly curved stretch every tangential shift scores the
/// same, and the emission pulls each sample to its nearest stroke point. The sketch's
/// deviation is smooth over the whole drawing, though, and curves of different directions
/// pin down different components of it. So the matching alternates (`warp_iterations`
/// times) between the HMM and fitting a smooth polynomial warp of the image to the matches
/// (point-to-line least squares, as in ICP), and the next HMM round matches the *warped*
/// contours.
pub fn match_contours(contours: &Contours, sketch: &Sketch, params: &MatchParams) -> Matching {
    let spacing = contours.spacing_px;
    let diag = contours.image.diag_px();
    let strokes: Vec<Vec<DVec2>> = sketch
        .strokes
        .iter()
        .map(|s| resample_polyline(&s.points_px, spacing * params.stroke_spacing_factor))
        .collect();
    let samples =
        StrokeSamples::new(&strokes, (1.0 / params.stroke_spacing_factor).round() as usize);
    let scorer = Scorer { params, radius: params.radius_norm * diag, spacing, strokes: &samples };
    let mut predicted: Vec<Vec<DVec2>> =
        contours.curves.iter().map(|c| c.points_px.clone()).collect();
    let mut iteration = 0;
    loop {
        let curves: Vec<CurveSamples> = predicted
            .iter()
            .zip(&contours.curves)
            .map(|(points, c)| CurveSamples {
                points,
                closed: c.closed,
                tangents: tangents(points),
                turning: turning_angles(points),
            })
            .collect();
        let result = hmm_round(&curves, &scorer);
        if iteration == params.warp_iterations {
            return Matching { curves: describe(&curves, &result, &scorer), strokes };
        }
        iteration += 1;
        let warp = Warp::fit(contours, &result, &samples, params.warp_degree, spacing);
        predicted = contours
            .curves
            .iter()
            .map(|c| c.points_px.iter().map(|&p| warp.apply(p)).collect())
            .collect();
    }
}

/// One HMM matching of (possibly warped) curves, conflicts resolved; flat stroke sample
/// indices per curve sample.
fn hmm_round(curves: &[CurveSamples], scorer: &Scorer) -> Vec<Vec<Option<u32>>> {
    let samples = scorer.strokes;
    let params = scorer.params;
    // Round one: every curve on its own.
    let first: Vec<Vec<Option<u32>>> = curves
        .iter()
        .map(|c| {
            let candidates: Vec<Vec<u32>> = c
                .points
                .iter()
                .map(|&p| samples.candidates(p, scorer.radius, params.max_candidates, |_| false))
                .collect();
            scorer.viterbi(c, &candidates)
        })
        .collect();

    // Stroke samples claimed by more than one curve.
    // Ownership is per stroke portion of length `l` (a "bucket" of finer stroke samples):
    // two curves using neighbouring samples of one stroke share it just the same.
    let buckets = samples.bucket_count();
    let bucket = |q: u32| samples.bucket[q as usize] as usize;
    let mut claimed_by: Vec<Option<u32>> = vec![None; buckets];
    let mut contested = vec![false; buckets];
    for (ci, chosen) in first.iter().enumerate() {
        for &q in chosen.iter().flatten() {
            match claimed_by[bucket(q)] {
                None => claimed_by[bucket(q)] = Some(ci as u32),
                Some(other) if other != ci as u32 => contested[bucket(q)] = true,
                _ => {}
            }
        }
    }

    // Round two: conflicted samples search twice the radius, without the stroke samples
    // claimed in round one, and keep whichever of their two matches is more compatible.
    let mut result: Vec<Vec<Option<u32>>> = first.clone();
    let mut fallback: Vec<Vec<Option<u32>>> = first.iter().map(|c| vec![None; c.len()]).collect();
    for (ci, c) in curves.iter().enumerate() {
        let conflicted: Vec<bool> =
            first[ci].iter().map(|m| m.is_some_and(|q| contested[bucket(q)])).collect();
        if !conflicted.iter().any(|&b| b) {
            continue;
        }
        let candidates: Vec<Vec<u32>> = c
            .points
            .iter()
            .enumerate()
            .map(|(i, &p)| {
                if !conflicted[i] {
                    return Vec::new();
                }
                samples.candidates(
                    p,
                    scorer.radius * params.conflict_radius_factor,
                    params.max_candidates,
                    |q| claimed_by[bucket(q)].is_some(),
                )
            })
            .collect();
        let second = scorer.viterbi(c, &candidates);
        for i in 0..c.points.len() {
            if let (true, Some(q1)) = (conflicted[i], first[ci][i]) {
                match second[i] {
                    Some(q2)
                        if scorer.compatibility_distance(c, i, q2)
                            < scorer.compatibility_distance(c, i, q1) =>
                    {
                        result[ci][i] = Some(q2)
                    }
                    Some(q2) => fallback[ci][i] = Some(q2),
                    None => {}
                }
            }
        }
    }

    // Whatever is still shared goes to the most compatible claimant; the others fall back to
    // their second-round match if it is free, or stay unmatched. Afterwards no stroke
    // sample serves two curves.
    let mut owner: Vec<Option<(f64, u32)>> = vec![None; buckets];
    for (ci, chosen) in result.iter().enumerate() {
        for (i, q) in chosen.iter().enumerate() {
            if let Some(q) = q {
                let d = scorer.compatibility_distance(&curves[ci], i, *q);
                let slot = &mut owner[bucket(*q)];
                if slot.is_none_or(|(best, who)| d < best || (d == best && (ci as u32) < who)) {
                    *slot = Some((d, ci as u32));
                }
            }
        }
    }
    for ci in 0..result.len() {
        for i in 0..result[ci].len() {
            let Some(q) = result[ci][i] else { continue };
            if owner[bucket(q)].is_some_and(|(_, who)| who == ci as u32) {
                continue;
            }
            result[ci][i] = fallback[ci][i]
                .filter(|&f| owner[bucket(f)].is_none_or(|(_, who)| who == ci as u32));
            if let Some(f) = result[ci][i] {
                owner[bucket(f)] = Some((0.0, ci as u32));
            }
        }
    }

    result
}

/// The public form of a round's result: stroke indices, positions and scores.
fn describe(
    curves: &[CurveSamples],
    result: &[Vec<Option<u32>>],
    scorer: &Scorer,
) -> Vec<Vec<Option<Match>>> {
    let samples = scorer.strokes;
    result
        .iter()
        .enumerate()
        .map(|(ci, chosen)| {
            chosen
                .iter()
                .enumerate()
                .map(|(i, q)| {
                    q.map(|q| {
                        samples.match_of(
                            q,
                            scorer.log_compatibility(&curves[ci], i, q).exp(),
                            scorer.confidence(&curves[ci], i, q),
                        )
                    })
                })
                .collect()
        })
        .collect()
}

/// The baseline the HMM is compared with: each contour sample takes its nearest stroke
/// sample within `r`, with no consistency and no conflict resolution.
pub fn nearest_neighbour_matches(
    contours: &Contours,
    sketch: &Sketch,
    params: &MatchParams,
) -> Matching {
    let spacing = contours.spacing_px;
    let radius = params.radius_norm * contours.image.diag_px();
    let strokes: Vec<Vec<DVec2>> = sketch
        .strokes
        .iter()
        .map(|s| resample_polyline(&s.points_px, spacing * params.stroke_spacing_factor))
        .collect();
    let samples = StrokeSamples::new(&strokes, 1);
    let curves = contours
        .curves
        .iter()
        .map(|c| {
            c.points_px
                .iter()
                .map(|&p| {
                    samples
                        .candidates(p, radius, 1, |_| false)
                        .first()
                        .map(|&q| samples.match_of(q, 1.0, 1.0))
                })
                .collect()
        })
        .collect();
    Matching { curves, strokes }
}

/// Precision and recall of a matching against known correspondences.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MatchScore {
    /// Matched contour samples whose stroke sample is within the tolerance of a true
    /// correspondent, over all matched samples.
    pub precision: f64,
    /// Matched samples that have a true correspondent, over all that have one.
    pub recall: f64,
    /// Matched contour samples.
    pub matched: usize,
    /// Contour samples that have a true correspondent.
    pub matchable: usize,
}

/// Scores `matching` against `targets` (per curve, per sample, the positions of its true
/// correspondents; empty where the sample depicts nothing): a match is correct when it
/// lies within `tolerance_px` of one of them (the issue's `1.5·l`).
pub fn score_matching(
    matching: &Matching,
    targets: &[Vec<Vec<DVec2>>],
    tolerance_px: f64,
) -> MatchScore {
    let (mut matched, mut correct, mut matchable, mut found) = (0usize, 0usize, 0usize, 0usize);
    for (curve, truth) in matching.curves.iter().zip(targets) {
        for (m, t) in curve.iter().zip(truth) {
            if !t.is_empty() {
                matchable += 1;
                found += usize::from(m.is_some());
            }
            if let Some(m) = m {
                matched += 1;
                let q = DVec2::from_array(m.point_px);
                correct += usize::from(t.iter().any(|p| p.distance(q) <= tolerance_px));
            }
        }
    }
    let ratio = |a: usize, b: usize| if b == 0 { 1.0 } else { a as f64 / b as f64 };
    MatchScore {
        precision: ratio(correct, matched),
        recall: ratio(found, matchable),
        matched,
        matchable,
    }
}

/// A smooth image warp `p ↦ p + Σ_k a_k φ_k(p)` over monomials of the normalized image
/// coordinates up to a total degree, fitted to matches by point-to-line least squares:
/// each match constrains only the component along its stroke's normal, which is the part
/// a match measures reliably.
struct Warp {
    center: DVec2,
    half: f64,
    degree: usize,
    /// x and y coefficients per monomial.
    coefficients: Vec<DVec2>,
}

impl Warp {
    fn monomials(&self, p: DVec2) -> Vec<f64> {
        let u = (p - self.center) / self.half;
        let mut out = Vec::new();
        for total in 0..=self.degree {
            for i in 0..=total {
                out.push(u.x.powi((total - i) as i32) * u.y.powi(i as i32));
            }
        }
        out
    }

    fn apply(&self, p: DVec2) -> DVec2 {
        self.monomials(p).iter().zip(&self.coefficients).fold(p, |acc, (m, c)| acc + *c * *m)
    }

    fn fit(
        contours: &Contours,
        result: &[Vec<Option<u32>>],
        samples: &StrokeSamples,
        degree: usize,
        spacing: f64,
    ) -> Self {
        let image = DVec2::new(contours.image.width as f64, contours.image.height as f64);
        let mut warp = Warp {
            center: image * 0.5,
            half: 0.5 * image.max_element(),
            degree,
            coefficients: Vec::new(),
        };
        let terms = warp.monomials(DVec2::ZERO).len();
        let unknowns = 2 * terms;
        let mut rows: Vec<(Vec<f64>, f64)> = Vec::new();
        for (curve, chosen) in contours.curves.iter().zip(result) {
            for (p, q) in curve.points_px.iter().zip(chosen) {
                let Some(q) = q else { continue };
                let normal = samples.tangents[*q as usize].perp();
                let target = normal.dot(samples.points[*q as usize] - *p);
                let m = warp.monomials(*p);
                let mut row = vec![0.0; unknowns];
                for k in 0..terms {
                    row[k] = normal.x * m[k];
                    row[terms + k] = normal.y * m[k];
                }
                rows.push((row, target));
            }
        }
        // Two passes: the second drops matches the first fit explains worst (> 3 l).
        let mut solution = vec![0.0; unknowns];
        for pass in 0..2 {
            let mut ata = vec![vec![0.0; unknowns]; unknowns];
            let mut atb = vec![0.0; unknowns];
            for (row, target) in &rows {
                let predicted: f64 = row.iter().zip(&solution).map(|(a, x)| a * x).sum();
                if pass > 0 && (predicted - target).abs() > 3.0 * spacing {
                    continue;
                }
                for i in 0..unknowns {
                    atb[i] += row[i] * target;
                    for j in 0..unknowns {
                        ata[i][j] += row[i] * row[j];
                    }
                }
            }
            // A light ridge keeps unconstrained terms at zero (identity warp).
            let ridge = 1e-6 * (0..unknowns).map(|i| ata[i][i]).fold(0.0, f64::max).max(1e-12);
            for (i, r) in ata.iter_mut().enumerate() {
                r[i] += ridge;
            }
            match solve(ata, atb) {
                Some(x) => solution = x,
                None => break,
            }
        }
        warp.coefficients =
            (0..terms).map(|k| DVec2::new(solution[k], solution[terms + k])).collect();
        warp
    }
}

/// Solves a small symmetric positive-definite system by Gaussian elimination with partial
/// pivoting; `None` if it is singular.
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for col in 0..n {
        let pivot = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if !(a[pivot][col].abs() > 1e-300) {
            return None;
        }
        a.swap(col, pivot);
        b.swap(col, pivot);
        let pivot_row = a[col].clone();
        for row in col + 1..n {
            let f = a[row][col] / pivot_row[col];
            if f != 0.0 {
                for (x, p) in a[row][col..].iter_mut().zip(&pivot_row[col..]) {
                    *x -= f * p;
                }
                b[row] -= f * b[col];
            }
        }
    }
    let mut x = vec![0.0; n];
    for row in (0..n).rev() {
        let s: f64 = (row + 1..n).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}
