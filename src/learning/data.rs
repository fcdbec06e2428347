//! Training data: contour samples with their targets, turned into tensors once.
//!
//! A *pair* is one view of one mesh with, per contour sample, where the artist put it
//! (a matched stroke sample and its confidence, or — for self-augmentation — a known
//! deviated position with full confidence). Many pairs train one model.

use std::ops::Range;

use glam::{DVec2, DVec3, DVec4};
use tch::{Device, Kind, Tensor};

use super::losses::{EPS, Edges, TermCounts, Triplets};
use crate::geometry::contours::Contours;
use crate::io::camera::{Camera, ImageSize};
use crate::io::mesh::Normalization;
use crate::matching::Matching;

/// One training pair on the host, in f64.
#[derive(Debug, Clone)]
pub struct PairSamples {
    /// The pair's camera image.
    pub image: ImageSize,
    /// `p̂`: normalized object coordinates of each sample.
    pub points_norm: Vec<DVec3>,
    /// `x = C·[p; 1]`: clip coordinates in the pair's camera.
    pub clip: Vec<DVec4>,
    /// The analytic drawing's position of each sample, pixels.
    pub analytic_px: Vec<DVec2>,
    /// Target position and confidence; `alpha = 0` where the sample has none.
    pub target_px: Vec<DVec2>,
    /// Confidence `α` of each target, in [0, 1].
    pub alpha: Vec<f64>,
    /// Multiplies this pair's confidences in the data term (not in the shape term's
    /// `1 − α`): how much the pair counts as evidence.
    pub data_weight: f64,
    /// Sample ranges of the curves (shape and slope terms live within a curve).
    pub curves: Vec<Range<usize>>,
}

impl PairSamples {
    fn base(contours: &Contours, camera: &Camera, normalization: &Normalization) -> Self {
        let mut s = Self {
            image: camera.image,
            points_norm: Vec::new(),
            clip: Vec::new(),
            analytic_px: Vec::new(),
            target_px: Vec::new(),
            alpha: Vec::new(),
            data_weight: 1.0,
            curves: Vec::new(),
        };
        for c in &contours.curves {
            let start = s.points_norm.len();
            for (p3, p2) in c.points3d.iter().zip(&c.points_px) {
                s.points_norm.push(normalization.to_normalized(*p3));
                s.clip.push(camera.clip(*p3));
                s.analytic_px.push(*p2);
            }
            s.curves.push(start..s.points_norm.len());
        }
        s.target_px = s.analytic_px.clone();
        s.alpha = vec![0.0; s.analytic_px.len()];
        s
    }

    /// A sketch pair: targets are the matched stroke samples, weighted by confidence.
    pub fn from_matching(
        contours: &Contours,
        camera: &Camera,
        normalization: &Normalization,
        matching: &Matching,
    ) -> Self {
        let mut s = Self::base(contours, camera, normalization);
        let mut k = 0;
        for matches in &matching.curves {
            for m in matches {
                if let Some(m) = m {
                    s.target_px[k] = DVec2::from_array(m.point_px);
                    s.alpha[k] = m.confidence.max(1e-3);
                }
                k += 1;
            }
        }
        s
    }

    /// An augmentation pair: per curve, the range of samples that have a known target and
    /// those targets (a regularized render), with confidence `confidence`; other samples
    /// have none.
    pub fn from_targets(
        contours: &Contours,
        camera: &Camera,
        normalization: &Normalization,
        targets: &[(Range<usize>, Vec<DVec2>)],
        confidence: f64,
    ) -> Self {
        let mut s = Self::base(contours, camera, normalization);
        for (curve, (kept, points)) in s.curves.clone().iter().zip(targets) {
            for (i, p) in kept.clone().zip(points) {
                if i < curve.len() {
                    s.target_px[curve.start + i] = *p;
                    s.alpha[curve.start + i] = confidence;
                }
            }
        }
        s
    }

    /// The samples of `contours` without targets (for inference).
    pub fn untargeted(contours: &Contours, camera: &Camera, normalization: &Normalization) -> Self {
        Self::base(contours, camera, normalization)
    }

    /// Samples in the pair.
    pub fn len(&self) -> usize {
        self.points_norm.len()
    }

    /// Whether the pair has no samples.
    pub fn is_empty(&self) -> bool {
        self.points_norm.is_empty()
    }
}

/// All pairs as tensors. Image positions are in units of each pair's image diagonal.
pub struct TrainingTensors {
    /// `[N, 3]` `p̂` of each sample (float).
    pub points: Tensor,
    /// `[N, 4]` clip coordinates of each sample.
    pub clip: Tensor,
    /// `[N, 2]` image width and height, pixels, of each sample's pair.
    pub size_px: Tensor,
    /// `[N, 1]` image diagonal per sample.
    pub diag: Tensor,
    /// `[N, 2]` analytic positions, image diagonals.
    pub analytic: Tensor,
    /// `[N]` analytic depth, for `L_depth`'s order.
    pub analytic_depth: Tensor,
    /// `[N, 2]` target positions, image diagonals.
    pub target: Tensor,
    /// `[N]` data-term confidence: `α` times the pair's `data_weight` (and the batch's scale).
    pub alpha: Tensor,
    /// What the data, shape and slope terms are means over (the whole stage's counts).
    pub counts: TermCounts,
    /// The shape term's triplets.
    pub triplets: Triplets,
    /// The slope term's edges.
    pub edges: Edges,
    /// `N`, samples in all pairs.
    pub len: i64,
}

fn floats(values: impl IntoIterator<Item = f32>, shape: &[i64]) -> Tensor {
    let v: Vec<f32> = values.into_iter().collect();
    Tensor::from_slice(&v).view(shape).to_device(Device::Cpu)
}

/// A pair's edge `(k, k + 1)` of a curve: the analytic edge (image diagonals).
struct CurveEdge {
    k: usize,
    edge: DVec2,
}

/// A pair's triplet `(k − 1, k, k + 1)` of a curve: the analytic edges to both neighbours.
struct CurveTriplet {
    k: usize,
    to_previous: DVec2,
    to_next: DVec2,
}

/// Visits the edges and triplets of a pair's curves that the slope and shape terms use
/// (degenerate ones, with a zero-length edge, are left out), in sample order.
fn for_each_edge_and_triplet(
    p: &PairSamples,
    mut on_edge: impl FnMut(CurveEdge),
    mut on_triplet: impl FnMut(CurveTriplet),
) {
    let d = p.image.diag_px();
    for range in &p.curves {
        for k in range.clone() {
            if k + 1 < range.end {
                let edge = (p.analytic_px[k + 1] - p.analytic_px[k]) / d;
                if edge.length() > 1e-9 {
                    on_edge(CurveEdge { k, edge });
                }
            }
            if k > range.start && k + 1 < range.end {
                let to_previous = (p.analytic_px[k - 1] - p.analytic_px[k]) / d;
                let to_next = (p.analytic_px[k + 1] - p.analytic_px[k]) / d;
                if to_previous.length() > 1e-9 && to_next.length() > 1e-9 {
                    on_triplet(CurveTriplet { k, to_previous, to_next });
                }
            }
        }
    }
}

/// The [`TermCounts`] of `pairs` (every view of a stage).
pub fn term_counts(pairs: &[PairSamples]) -> TermCounts {
    let (mut matched, mut distance, mut triplets, mut edges) = (0usize, 0.0, 0usize, 0usize);
    for p in pairs {
        let d = p.image.diag_px();
        for k in 0..p.len() {
            if p.alpha[k] > 0.0 {
                matched += 1;
                let gap = (p.analytic_px[k] - p.target_px[k]) / d;
                distance += gap.x.abs() + gap.y.abs();
            }
        }
        for_each_edge_and_triplet(p, |_| edges += 1, |_| triplets += 1);
    }
    let at_least_one = |n: usize| n.max(1) as f64;
    TermCounts {
        matched: at_least_one(matched),
        analytic_distance: distance / at_least_one(matched) + EPS,
        triplets: at_least_one(triplets),
        edges: at_least_one(edges),
    }
}

impl TrainingTensors {
    /// Stacks the pairs' samples, their curves' triplets and edges (indices offset per pair):
    /// the full batch of a stage.
    pub fn new(pairs: &[PairSamples]) -> Self {
        let scaled: Vec<(&PairSamples, f64)> = pairs.iter().map(|p| (p, 1.0)).collect();
        Self::batch(&scaled, term_counts(pairs))
    }

    /// A batch of some of a stage's pairs, each with the factor its data, shape and slope
    /// items count with, its means taken over `counts` (the whole stage's).
    pub fn batch(pairs: &[(&PairSamples, f64)], counts: TermCounts) -> Self {
        let n: usize = pairs.iter().map(|(p, _)| p.len()).sum();
        let ni = n as i64;
        let all = || pairs.iter().flat_map(|&(p, scale)| (0..p.len()).map(move |k| (p, scale, k)));
        let diag = |p: &PairSamples| p.image.diag_px();
        let points = floats(
            all().flat_map(|(p, _, k)| p.points_norm[k].to_array().map(|x| x as f32)),
            &[ni, 3],
        );
        let clip =
            floats(all().flat_map(|(p, _, k)| p.clip[k].to_array().map(|x| x as f32)), &[ni, 4]);
        let size_px = floats(
            all().flat_map(|(p, _, _)| [p.image.width as f32, p.image.height as f32]),
            &[ni, 2],
        );
        let diag_t = floats(all().map(|(p, _, _)| diag(p) as f32), &[ni, 1]);
        let analytic = floats(
            all().flat_map(|(p, _, k)| (p.analytic_px[k] / diag(p)).to_array().map(|x| x as f32)),
            &[ni, 2],
        );
        let analytic_depth =
            floats(all().map(|(p, _, k)| (p.clip[k].z / p.clip[k].w) as f32), &[ni]);
        let target = floats(
            all().flat_map(|(p, _, k)| (p.target_px[k] / diag(p)).to_array().map(|x| x as f32)),
            &[ni, 2],
        );
        let alpha =
            floats(all().map(|(p, scale, k)| (p.alpha[k] * p.data_weight * scale) as f32), &[ni]);

        // Curve structure, in global sample indices.
        let (mut tj, mut ti, mut tk, mut cos, mut sin, mut ratio, mut length, mut weight) =
            (vec![], vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
        let (mut ea, mut eb, mut normal, mut elen, mut eweight) =
            (vec![], vec![], vec![], vec![], vec![]);
        let mut offset = 0usize;
        for &(p, scale) in pairs {
            for_each_edge_and_triplet(
                p,
                |CurveEdge { k, edge }| {
                    let len = edge.length();
                    ea.push((offset + k) as i64);
                    eb.push((offset + k + 1) as i64);
                    normal.extend((edge.perp() / len).to_array().map(|x| x as f32));
                    elen.push(len as f32);
                    eweight.push(scale as f32);
                },
                |CurveTriplet { k, to_previous: a, to_next: b }| {
                    let angle = a.angle_to(b);
                    tj.push((offset + k - 1) as i64);
                    ti.push((offset + k) as i64);
                    tk.push((offset + k + 1) as i64);
                    cos.push(angle.cos() as f32);
                    sin.push(angle.sin() as f32);
                    ratio.push((b.length() / a.length()) as f32);
                    length.push(a.length() as f32);
                    let alpha_min = p.alpha[k - 1].min(p.alpha[k]).min(p.alpha[k + 1]);
                    weight.push(((1.0 - alpha_min + 1e-3) * scale) as f32);
                },
            );
            offset += p.len();
        }
        let t = tj.len() as i64;
        let e = ea.len() as i64;
        let triplets = Triplets {
            j: Tensor::from_slice(&tj),
            i: Tensor::from_slice(&ti),
            k: Tensor::from_slice(&tk),
            cos: floats(cos, &[t]),
            sin: floats(sin, &[t]),
            ratio: floats(ratio, &[t]),
            length: floats(length, &[t]),
            weight: floats(weight, &[t]),
            count: counts.triplets,
        };
        let edges = Edges {
            a: Tensor::from_slice(&ea),
            b: Tensor::from_slice(&eb),
            normal: floats(normal, &[e, 2]),
            length: floats(elen, &[e]),
            weight: floats(eweight, &[e]),
            count: counts.edges,
        };
        Self {
            points,
            clip,
            size_px,
            diag: diag_t,
            analytic,
            analytic_depth,
            target,
            alpha,
            counts,
            triplets,
            edges,
            len: ni,
        }
    }
}

/// Kind of every float tensor here.
pub const FLOAT: (Kind, Device) = (Kind::Float, Device::Cpu);
