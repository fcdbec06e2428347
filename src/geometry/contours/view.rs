//! Visibility per view: chains projected to the image, their samples ray cast against the
//! surface, and the visible parts resampled uniformly with the surface point of each sample.

use glam::{DMat4, DVec2, DVec3};

use super::chain::Chain;
use super::hysteresis::steady_visibility;
use super::segments::Support;
use super::types::{ContourCurve, ContourParams, VisibleCurve};
use crate::cancel::{CancelFlag, Cancelled};
use crate::geometry::resample::{ArcLength, sample_positions};
use crate::geometry::surface::Surface;
use crate::io::camera::{Camera, Eye};

/// Visibility tolerance for samples on mesh edges, as a fraction of the mesh's bounding-box
/// diagonal.
const EDGE_VISIBILITY_TOLERANCE: f64 = 1e-6;

pub(super) struct ViewContext<'a> {
    pub(super) surface: &'a Surface,
    pub(super) camera: &'a Camera,
    /// `camera.matrix()`, multiplied out once: every sample is taken to clip space.
    pub(super) clip: DMat4,
    pub(super) eye: Eye,
    pub(super) params: &'a ContourParams,
    pub(super) spacing_px: f64,
    pub(super) cancel: &'a CancelFlag,
}

/// How much more tolerance a hidden gap in a visible curve gets before it is filled as
/// flicker ([`ContourParams::visibility_hysteresis_intervals`]).
const FLICKER_SLACK: f64 = 1.4;

/// Samples between two checks of the cancel flag (a ray cast each: well under a millisecond).
const SAMPLES_PER_CANCEL_CHECK: usize = 256;

/// A chain projected to the image, queried by arc length.
pub(super) struct Projected {
    chain: Chain,
    px: Vec<DVec2>,
    /// Clip w per point, for perspective-correct 3D interpolation.
    w: Vec<f64>,
    pub(super) arc: ArcLength,
}

impl Projected {
    /// Image point, surface point and segment at arc length `s`.
    fn at(&self, s: f64) -> (DVec2, DVec3, usize) {
        let (i, t) = self.arc.locate(s);
        let j = (i + 1).min(self.px.len() - 1);
        // Screen-space fraction t ↔ 3D fraction u: u = t·w_i / ((1−t)·w_j + t·w_i).
        let denom = (1.0 - t) * self.w[j] + t * self.w[i];
        let u = if denom.abs() > 0.0 { t * self.w[i] / denom } else { t };
        let p3 = self.chain.points[i].lerp(self.chain.points[j], u);
        (self.px[i].lerp(self.px[j], t), p3, i.min(self.chain.support.len() - 1))
    }
}

impl ViewContext<'_> {
    fn visible_at(&self, proj: &Projected, s: f64) -> bool {
        self.visible_within(proj, s, 1.0)
    }

    /// [`ViewContext::visible_at`] with the tolerance scaled by `slack`.
    fn visible_within(&self, proj: &Projected, s: f64, slack: f64) -> bool {
        let (_, p, seg) = proj.at(s);
        let clip = self.clip * p.extend(1.0);
        if !(clip.w > 0.0) || (clip.z / clip.w).abs() > 1.0 {
            return false; // outside the near/far range
        }
        // An interpolated contour point lies inside one face of a curved region, where the
        // tangent line of sight can pierce the polygonal surface within about a face size
        // of the point. A mesh-edge point lies exactly on its (ignored) faces, so only
        // rounding needs absorbing there — a face-sized tolerance would let a big flat face
        // (a cube's) fail to hide the edges behind it.
        let (own, tolerance) = match proj.chain.support[seg] {
            Support::Face(f) => (
                [f, f],
                self.params.visibility_tolerance_faces * self.surface.face_size[f as usize],
            ),
            Support::Edge(faces) => (faces, EDGE_VISIBILITY_TOLERANCE * self.surface.mesh_diagonal),
        };
        !self.surface.ray_caster.occluded(self.eye, p, &own, slack * tolerance)
    }

    /// Whether `curve` is a piece of the object's outline: beside its middle sample, half a
    /// sample interval to one side in the image, the line of sight meets no surface at all.
    pub(super) fn on_outline(&self, curve: &ContourCurve) -> bool {
        let n = curve.points_px.len();
        if n < 2 {
            return false;
        }
        let i = (n / 2).min(n - 2);
        let (p, q) = (curve.points_px[i], curve.points_px[i + 1]);
        let side = (q - p).perp().normalize_or_zero() * (0.5 * self.spacing_px);
        let middle = 0.5 * (p + q);
        [middle + side, middle - side].iter().any(|&beside| self.background_at(beside))
    }

    /// Whether the line of sight through image point `px` misses the surface.
    fn background_at(&self, px: DVec2) -> bool {
        let size = DVec2::new(self.camera.image.width as f64, self.camera.image.height as f64);
        let ndc = DVec2::new(2.0 * px.x / size.x - 1.0, 1.0 - 2.0 * px.y / size.y);
        let inverse = self.clip.inverse();
        let unproject = |z: f64| {
            let h = inverse * glam::DVec4::new(ndc.x, ndc.y, z, 1.0);
            (h.w.abs() > 1e-300).then(|| h.truncate() / h.w)
        };
        // The far end of the line of sight, well behind the object: its far-plane point, or
        // for a distant far plane a point a few mesh sizes past the near plane's.
        let (Some(near), Some(far)) = (unproject(-1.0), unproject(1.0)) else { return false };
        let reach = 4.0 * self.surface.mesh_diagonal
            + near.distance(self.surface.mesh.normalization.center());
        let end = near + (far - near).normalize_or_zero() * reach.min(near.distance(far));
        !self.surface.ray_caster.occluded(self.eye, end, &[], 0.0)
    }

    /// The chain in the image, with its arc length.
    pub(super) fn project(&self, chain: Chain) -> Projected {
        let mut px = Vec::with_capacity(chain.points.len());
        let mut w = Vec::with_capacity(chain.points.len());
        for &p in &chain.points {
            let clip = self.clip * p.extend(1.0);
            // split_outside_depth_range guarantees w > 0 here.
            px.push(self.camera.clip_to_px(clip).unwrap_or(DVec2::ZERO));
            w.push(clip.w);
        }
        let arc = ArcLength::new(&px);
        Projected { chain, px, w, arc }
    }

    /// Visibility of each sample, checking the cancel flag as it goes.
    fn visibility(&self, proj: &Projected, positions: &[f64]) -> Result<Vec<bool>, Cancelled> {
        let mut visible = Vec::with_capacity(positions.len());
        for chunk in positions.chunks(SAMPLES_PER_CANCEL_CHECK) {
            self.cancel.check()?;
            visible.extend(chunk.iter().map(|&s| self.visible_at(proj, s)));
        }
        Ok(visible)
    }

    /// Appends the visible parts of the projected chain, resampled, to `out`.
    pub(super) fn visible_curves(
        &self,
        proj: &Projected,
        out: &mut Vec<VisibleCurve>,
    ) -> Result<(), Cancelled> {
        let chain = &proj.chain;
        let total = proj.arc.total();
        let l = self.spacing_px;
        if total < self.params.min_curve_intervals * l {
            return Ok(());
        }
        let positions = sample_positions(total, l);
        let mut visible = self.visibility(proj, &positions)?;
        self.steady(proj, &positions, &mut visible, chain.closed);
        if visible.iter().all(|&v| v) {
            out.push(VisibleCurve {
                curve: self.resampled(proj, &positions, chain.closed),
                occluded_ends: [false; 2],
            });
            return Ok(());
        }
        // Visible arc-length intervals, with ends refined by bisection between the last
        // visible and the first hidden sample.
        let mut intervals: Vec<(f64, f64)> = Vec::new();
        let mut i = 0;
        while i < positions.len() {
            if !visible[i] {
                i += 1;
                continue;
            }
            let start = i;
            while i < positions.len() && visible[i] {
                i += 1;
            }
            let end = i - 1;
            let s0 = if start == 0 {
                0.0
            } else {
                self.refine(proj, positions[start], positions[start - 1])
            };
            let s1 = if end + 1 == positions.len() {
                total
            } else {
                self.refine(proj, positions[end], positions[end + 1])
            };
            intervals.push((s0, s1));
        }
        // A closed loop's first and last intervals are one curve across the seam.
        if chain.closed && intervals.len() >= 2 && visible[0] && visible[positions.len() - 1] {
            let (first, last) = (intervals[0], intervals[intervals.len() - 1]);
            let count = intervals.len();
            intervals.truncate(count - 1);
            intervals[0] = (last.0, first.1 + total);
        }
        for (s0, s1) in intervals {
            if s1 - s0 < self.params.min_curve_intervals * l {
                continue;
            }
            let wrap = |s: f64| if s > total { s - total } else { s };
            let positions: Vec<f64> =
                sample_positions(s1 - s0, l).into_iter().map(|s| wrap(s0 + s)).collect();
            // Re-check the new samples: a hole narrower than the first sampling may hide one.
            let mut visible = self.visibility(proj, &positions)?;
            self.steady(proj, &positions, &mut visible, false);
            let mut run: Vec<f64> = Vec::new();
            for (s, seen) in positions.into_iter().zip(visible) {
                if seen {
                    run.push(s);
                } else {
                    self.push_run(proj, &mut run, out);
                }
            }
            self.push_run(proj, &mut run, out);
        }
        Ok(())
    }

    /// Applies [`ContourParams::visibility_hysteresis_intervals`] to samples spaced `l` at
    /// `positions`. A hidden gap is filled only where every sample in it is visible with
    /// [`FLICKER_SLACK`] times the tolerance: a line of sight that grazes the facets beside
    /// the contour, not a surface clearly in front of it.
    fn steady(&self, proj: &Projected, positions: &[f64], visible: &mut [bool], closed: bool) {
        let min_run = self.params.visibility_hysteresis_intervals.ceil();
        if min_run >= 1.0 {
            let grazing = |i: usize| self.visible_within(proj, positions[i], FLICKER_SLACK);
            steady_visibility(visible, min_run as usize, closed, grazing);
        }
    }

    fn push_run(&self, proj: &Projected, run: &mut Vec<f64>, out: &mut Vec<VisibleCurve>) {
        let len = (run.len().saturating_sub(1)) as f64 * self.spacing_px;
        if let (true, Some(&first), Some(&last)) = (
            run.len() >= 2 && len >= self.params.min_curve_intervals * self.spacing_px,
            run.first(),
            run.last(),
        ) {
            // Where a run stops short of an open chain's end, something hides the chain.
            let total = proj.arc.total();
            let closed = proj.chain.closed;
            let occluded_ends = [closed || first > 1e-9, closed || last < total - 1e-9];
            out.push(VisibleCurve { curve: self.resampled(proj, run, false), occluded_ends });
        }
        run.clear();
    }

    /// Bisects between a visible and a hidden arc-length position; returns a visible one.
    fn refine(&self, proj: &Projected, mut visible: f64, mut hidden: f64) -> f64 {
        for _ in 0..8 {
            let mid = 0.5 * (visible + hidden);
            if self.visible_at(proj, mid) {
                visible = mid;
            } else {
                hidden = mid;
            }
        }
        visible
    }

    fn resampled(&self, proj: &Projected, positions: &[f64], closed: bool) -> ContourCurve {
        let (points_px, points3d) = positions
            .iter()
            .map(|&s| {
                let (p2, p3, _) = proj.at(s);
                (p2, p3)
            })
            .unzip();
        ContourCurve { kind: proj.chain.kind, closed, points_px, points3d }
    }
}
