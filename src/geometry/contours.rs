//! The analytic line drawing (SPEC §4, paper §4.1): interpolated occluding contours of
//! smooth regions, sharp creases, silhouette creases and boundaries, with visibility,
//! chained into maximal polylines and resampled uniformly in image space.
//!
//! Pipeline per view: classify corners and faces against the eye → emit segments (zero
//! crossings of `g(v) = n_v·(v − eye)` inside faces, feature edges) → chain them through
//! nodes of degree two → cast rays to find the visible arc-length intervals → resample
//! every visible interval at `l` with the 3D surface point of each sample.

use glam::{DMat4, DVec2, DVec3};
use serde::{Deserialize, Serialize};

use super::resample::{ArcLength, sample_count, sample_positions};
use super::surface::{EdgeClass, Surface};
use crate::cancel::{CancelFlag, Cancelled};
use crate::io::camera::{Camera, Eye, ImageSize};

/// Most contour samples one view may take (every chain's first, uniform sampling together,
/// hidden parts included), so that no camera can make a render unbounded: a typical view of
/// a real mesh takes a few thousand; a field of view of 0.01° on Spot would take 3.3 M.
pub const MAX_CONTOUR_SAMPLES: usize = 500_000;

/// Why the contours of a view could not be extracted.
#[derive(Debug, thiserror::Error)]
pub enum ContourError {
    /// The view's chains (visible or not) are longer, in samples, than the budget: the camera
    /// is zoomed in far (a tiny `projection.fov_y_deg` or `projection.half_height`), the object
    /// passes right in front of the eye, or the mesh has tens of thousands of feature lines.
    #[error(
        "the view needs about {estimated} contour samples, more than the budget of {budget} \
         (max_samples): the camera is zoomed in far (widen projection.fov_y_deg or \
         projection.half_height, or move it back), the object passes right in front of the \
         eye, or the mesh has that many feature lines"
    )]
    TooManySamples {
        /// Samples the view's chains would take (saturating; `u64::MAX` for an unbounded one).
        estimated: u64,
        /// The budget, [`ContourParams::max_samples`].
        budget: usize,
    },
    /// The extraction's [`CancelFlag`] was raised.
    #[error("the work was cancelled")]
    Cancelled(#[from] Cancelled),
}

/// Parameters of contour extraction and resampling.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContourParams {
    /// Sample spacing `l` as a fraction of the image diagonal (SPEC §4: 0.003).
    pub sample_spacing_norm: f64,
    /// Curves shorter than this many sample intervals are dropped.
    pub min_curve_intervals: f64,
    /// Feature-edge chains are split where they turn by more than this, in 3D or in the image.
    pub corner_angle_deg: f64,
    /// Hits within this many face sizes in front of an interpolated-contour sample do not
    /// hide it: the line of sight grazes the surface there.
    pub visibility_tolerance_faces: f64,
    /// Runs of samples shorter than this many intervals whose visibility differs from both
    /// neighbouring runs are decided with them (visible dashes in a hidden stretch hidden,
    /// short hidden gaps in a visible curve visible): a coarse mesh's facets make the line of
    /// sight flicker in and out along a contour, which would chop it into dashes. 0 is off.
    pub visibility_hysteresis_intervals: f64,
    /// Curves whose ends lie closer than this many intervals and continue each other (see
    /// [`ContourParams::join_angle_deg`]) are joined into one. 0 is off.
    pub join_gap_intervals: f64,
    /// Most a joined curve may turn at the joint, degrees.
    pub join_angle_deg: f64,
    /// Curves shorter than this many intervals are dropped unless they end at a T-junction
    /// (an end where something starts hiding them lies within
    /// [`ContourParams::join_gap_intervals`], or one interval, of a longer curve: it shows an
    /// occlusion) or are a piece of the object's outline, and do not just run beside a
    /// longer curve (ends and middle within that distance of it: a doubled line). An
    /// isolated fragment depicts nothing. 0 is off.
    pub min_isolated_intervals: f64,
    /// The view's sample budget ([`MAX_CONTOUR_SAMPLES`]); not part of a configuration file,
    /// so an upload cannot raise it.
    #[serde(skip)]
    pub max_samples: usize,
}

impl Default for ContourParams {
    fn default() -> Self {
        Self {
            sample_spacing_norm: 0.003,
            min_curve_intervals: 3.0,
            corner_angle_deg: 45.0,
            visibility_tolerance_faces: 2.0,
            visibility_hysteresis_intervals: 3.0,
            join_gap_intervals: 1.0,
            join_angle_deg: 45.0,
            min_isolated_intervals: 5.0,
            max_samples: MAX_CONTOUR_SAMPLES,
        }
    }
}

impl ContourParams {
    /// These parameters with the drawing's cleanup off (no visibility hysteresis, no
    /// joining, no fragment dropped): the drawing as extracted before issue 13.
    pub fn without_cleanup(self) -> Self {
        Self {
            visibility_hysteresis_intervals: 0.0,
            join_gap_intervals: 0.0,
            min_isolated_intervals: 0.0,
            ..self
        }
    }
}

/// What a contour curve depicts (SPEC §4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CurveKind {
    /// Occluding contour: interpolated on smooth regions, or a sharp edge between a front-
    /// and a back-facing face (silhouette crease).
    Silhouette,
    /// Sharp edge between two faces facing the same way (or a non-manifold edge).
    Crease,
    /// Edge with a single incident face.
    Boundary,
}

/// One resampled visible curve.
#[derive(Debug, Clone, PartialEq)]
pub struct ContourCurve {
    /// What the curve depicts.
    pub kind: CurveKind,
    /// True for a closed loop; its last sample repeats the first.
    pub closed: bool,
    /// Image positions, pixels (origin top-left, y down).
    pub points_px: Vec<DVec2>,
    /// The surface point each sample came from, world coordinates of the mesh file.
    pub points3d: Vec<DVec3>,
}

/// A visible curve before cleanup, and which of its ends (first, last sample) are where
/// something in front starts hiding it.
#[derive(Debug, Clone)]
pub(super) struct VisibleCurve {
    pub(super) curve: ContourCurve,
    pub(super) occluded_ends: [bool; 2],
}

/// The analytic drawing of one view.
#[derive(Debug, Clone, PartialEq)]
pub struct Contours {
    /// The image the drawing lives in.
    pub image: ImageSize,
    /// The sample spacing `l`, pixels.
    pub spacing_px: f64,
    /// The visible curves, resampled at `spacing_px`.
    pub curves: Vec<ContourCurve>,
}

impl Contours {
    /// Samples in all curves together.
    pub fn sample_count(&self) -> usize {
        self.curves.iter().map(|c| c.points_px.len()).sum()
    }

    /// The curves' image polylines (the analytic drawing as plain points).
    pub fn polylines(&self) -> Vec<Vec<DVec2>> {
        self.curves.iter().map(|c| c.points_px.clone()).collect()
    }

    /// The same drawing with every `points3d` mapped by `model` (an affine map), e.g. from
    /// a mesh file's coordinates into the world it is placed in.
    pub fn transformed(&self, model: DMat4) -> Contours {
        let mut out = self.clone();
        if model != DMat4::IDENTITY {
            for curve in &mut out.curves {
                curve.points3d.iter_mut().for_each(|p| *p = model.transform_point3(*p));
            }
        }
        out
    }

    /// Total polyline length of all curves, pixels.
    pub fn total_length_px(&self) -> f64 {
        self.curves.iter().map(|c| ArcLength::new(&c.points_px).total()).sum()
    }
}

/// Visibility tolerance for samples on mesh edges, as a fraction of the mesh's bounding-box
/// diagonal.
const EDGE_VISIBILITY_TOLERANCE: f64 = 1e-6;

/// Node where segments meet, for chaining. Interpolated contour points on a smooth edge are
/// shared by both faces; on a sharp edge or boundary each face ends its own curve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
enum Node {
    Vertex(u32),
    EdgePoint(u32),
    /// `3·face + k`: the crossing of face edge `k` when that edge is not smooth.
    FaceEdgePoint(u32),
}

/// What a segment lies on, for visibility: its own faces never hide it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Support {
    /// Inside one face: an interpolated contour.
    Face(u32),
    /// On a mesh edge (crease, boundary): its incident faces (the same twice at a boundary).
    Edge([u32; 2]),
}

#[derive(Debug, Clone, Copy)]
struct Segment {
    nodes: [Node; 2],
    points: [DVec3; 2],
    kind: CurveKind,
    support: Support,
}

/// A chained 3D polyline before projection: `points[i]..points[i+1]` lies on `support[i]`.
struct Chain {
    kind: CurveKind,
    closed: bool,
    points: Vec<DVec3>,
    support: Vec<Support>,
}

/// [`extract_contours`] with the default [`ContourParams`] and no cancellation: the drawing the
/// CLI, the examples and the benches make of one view.
pub fn extract_default_contours(
    surface: &Surface,
    camera: &Camera,
) -> Result<Contours, ContourError> {
    extract_contours(surface, camera, &ContourParams::default(), &CancelFlag::never())
}

/// Extracts the visible contours of `surface` seen by `camera`.
///
/// The work is bounded before it is done: the chains are projected, their samples counted
/// ([`ContourError::TooManySamples`] over [`ContourParams::max_samples`]), and only then
/// sampled and ray cast. `cancel` is checked per chain and every few hundred samples.
pub fn extract_contours(
    surface: &Surface,
    camera: &Camera,
    params: &ContourParams,
    cancel: &CancelFlag,
) -> Result<Contours, ContourError> {
    let eye = camera.eye();
    let spacing_px = params.sample_spacing_norm * camera.diag_px();
    let segments = emit_segments(surface, eye);
    cancel.check()?;
    let chains = chain_segments(&segments, camera, params.corner_angle_deg.to_radians());
    cancel.check()?;
    let clip = camera.matrix();
    let view = ViewContext { surface, camera, clip, eye, params, spacing_px, cancel };
    let mut projected = Vec::new();
    let mut estimated = 0u64;
    for chain in chains {
        for piece in split_outside_depth_range(chain, clip) {
            let proj = view.project(piece);
            let total = proj.arc.total();
            if total < params.min_curve_intervals * spacing_px {
                continue; // never sampled
            }
            estimated = estimated.saturating_add(sample_count(total, spacing_px));
            if estimated > params.max_samples as u64 {
                return Err(ContourError::TooManySamples { estimated, budget: params.max_samples });
            }
            projected.push(proj);
        }
        cancel.check()?;
    }
    let mut visible = Vec::new();
    for proj in &projected {
        view.visible_curves(proj, &mut visible)?;
    }
    let curves =
        super::cleanup::clean_curves(visible, params, spacing_px, |curve| view.on_outline(curve));
    Ok(Contours { image: camera.image, spacing_px, curves })
}

/// Where the linear function with values `ga` at `pa` and `gb` at `pb` vanishes, if it
/// changes sign (`g ≥ 0` counts as positive). Always evaluated in the edge's canonical
/// direction, so every caller gets bit-identical points for the same edge.
fn crossing(ga: f64, gb: f64, pa: DVec3, pb: DVec3) -> Option<(f64, DVec3)> {
    if (ga >= 0.0) == (gb >= 0.0) {
        return None;
    }
    let t = ga / (ga - gb);
    Some((t, pa + (pb - pa) * t))
}

fn emit_segments(surface: &Surface, eye: Eye) -> Vec<Segment> {
    let positions = &surface.mesh.positions;
    // g at every face corner, with that corner's (split) normal. One loop per kind of eye
    // rather than a closure per corner: this runs over every corner of the mesh per view.
    let mut g: Vec<f64> = Vec::with_capacity(3 * surface.triangles.len());
    let corners = surface.triangles.iter().flatten().zip(&surface.corner_normals);
    match eye {
        Eye::Point(e) => g.extend(corners.map(|(&v, n)| n.dot(positions[v as usize] - e))),
        Eye::Direction(d) => g.extend(corners.map(|(_, n)| n.dot(d))),
    }
    // g of face `f` at both ends of its edge `k`, in the edge's canonical order.
    let edge_g = |f: usize, k: usize| -> (f64, f64) {
        let (ga, gb) = (g[3 * f + k], g[3 * f + (k + 1) % 3]);
        let e = &surface.edges[surface.face_edges[f][k] as usize];
        if surface.triangles[f][k] == e.v[0] { (ga, gb) } else { (gb, ga) }
    };
    let mut segments = Vec::new();

    // Interpolated occluding contours: the zero set of g inside each face.
    for (f, corner_g) in g.chunks_exact(3).enumerate() {
        // A face whose corners agree in sign has no crossing (most faces, in any view); one
        // whose corners disagree has exactly two.
        let front = corner_g.iter().filter(|&&x| x >= 0.0).count();
        if front == 0 || front == 3 {
            continue;
        }
        let mut ends = [(Node::Vertex(0), DVec3::ZERO); 2];
        let mut found = 0;
        for k in 0..3 {
            let e = surface.face_edges[f][k];
            let edge = &surface.edges[e as usize];
            let (ga, gb) = edge_g(f, k);
            if let Some((_, point)) =
                crossing(ga, gb, surface.position(edge.v[0]), surface.position(edge.v[1]))
            {
                let node = if edge.class == EdgeClass::Smooth {
                    Node::EdgePoint(e)
                } else {
                    Node::FaceEdgePoint((3 * f + k) as u32)
                };
                ends[found] = (node, point);
                found += 1;
            }
        }
        let [(n0, p0), (n1, p1)] = ends;
        segments.push(Segment {
            nodes: [n0, n1],
            points: [p0, p1],
            kind: CurveKind::Silhouette,
            support: Support::Face(f as u32),
        });
    }

    // Feature edges. A sharp edge is a silhouette where its two sides disagree in the sign
    // of g (one front-, one back-facing) and a crease elsewhere; it is split at each side's
    // zero crossing, the very node where that side's interpolated contour ends, so the
    // occluding contour runs on along the crease instead of breaking into fragments.
    for &e in &surface.feature_edges {
        let e = e as usize;
        let edge = &surface.edges[e];
        let (pa, pb) = (surface.position(edge.v[0]), surface.position(edge.v[1]));
        let whole = |kind| Segment {
            nodes: [Node::Vertex(edge.v[0]), Node::Vertex(edge.v[1])],
            points: [pa, pb],
            kind,
            support: Support::Edge(edge.faces),
        };
        match edge.class {
            EdgeClass::Smooth => {}
            EdgeClass::Boundary => segments.push(whole(CurveKind::Boundary)),
            EdgeClass::NonManifold => segments.push(whole(CurveKind::Crease)),
            EdgeClass::Sharp => {
                let sides: [(usize, usize); 2] = edge.faces.map(|f| {
                    let f = f as usize;
                    (f, (0..3).find(|&k| surface.face_edges[f][k] as usize == e).unwrap_or(0))
                });
                let side_g = sides.map(|(f, k)| edge_g(f, k));
                let mut breaks: Vec<(f64, Node, DVec3)> = vec![(0.0, Node::Vertex(edge.v[0]), pa)];
                for (&(f, k), &(ga, gb)) in sides.iter().zip(&side_g) {
                    if let Some((t, point)) = crossing(ga, gb, pa, pb) {
                        breaks.push((t, Node::FaceEdgePoint((3 * f + k) as u32), point));
                    }
                }
                breaks.push((1.0, Node::Vertex(edge.v[1]), pb));
                breaks.sort_by(|a, b| a.0.total_cmp(&b.0));
                for w in breaks.windows(2) {
                    let (t0, n0, p0) = w[0];
                    let (t1, n1, p1) = w[1];
                    let tm = 0.5 * (t0 + t1);
                    let sign = |(ga, gb): (f64, f64)| ga + (gb - ga) * tm >= 0.0;
                    let kind = if sign(side_g[0]) != sign(side_g[1]) {
                        CurveKind::Silhouette
                    } else {
                        CurveKind::Crease
                    };
                    segments.push(Segment {
                        nodes: [n0, n1],
                        points: [p0, p1],
                        kind,
                        support: Support::Edge(edge.faces),
                    });
                }
            }
        }
    }
    segments
}

/// Chains segments into maximal polylines. A curve passes through a node only when exactly
/// two segments of its kind meet there and (at mesh vertices) it turns by less than
/// `corner_angle`, in 3D and in the image; otherwise the node is a junction, an end or a corner. A crease
/// ending on a silhouette therefore stops there while the silhouette runs on.
fn chain_segments(segments: &[Segment], camera: &Camera, corner_angle: f64) -> Vec<Chain> {
    // Sorted by node, then kind, the segment ends of one kind at a node are adjacent. A chain
    // passes only a node where exactly two of them meet, so each end keeps the other segment
    // of such a pair: one lookup per step, and a node where thousands of segments meet costs
    // no more than any other.
    const NONE: u32 = u32::MAX;
    let key = |node: Node, kind: CurveKind| -> u64 {
        let (tag, id) = match node {
            Node::Vertex(v) => (0, v),
            Node::EdgePoint(e) => (1, e),
            Node::FaceEdgePoint(c) => (2, c),
        };
        (tag << 34) | (u64::from(id) << 2) | kind as u64
    };
    let mut incidence: Vec<(u64, u32)> = segments
        .iter()
        .enumerate()
        .flat_map(|(i, s)| s.nodes.map(|node| (key(node, s.kind), i as u32)))
        .collect();
    incidence.sort_unstable();
    let mut partner = vec![[NONE; 2]; segments.len()];
    for group in incidence.chunk_by(|a, b| a.0 == b.0) {
        if let &[(k, s0), (_, s1)] = group {
            for (s, other) in [(s0, s1), (s1, s0)] {
                let seg = &segments[s as usize];
                let end = usize::from(key(seg.nodes[0], seg.kind) != k);
                partner[s as usize][end] = other;
            }
        }
    }
    let cos_corner = corner_angle.cos();
    // The other segment through `node` if the chain may continue there from `from`.
    let continue_through = |node: Node, from: u32| -> Option<u32> {
        let end = usize::from(segments[from as usize].nodes[0] != node);
        let next = partner[from as usize][end];
        if next == NONE || next == from {
            return None; // a junction or an end, or a one-segment loop
        }
        let (a, b) = (&segments[from as usize], &segments[next as usize]);
        if let Node::Vertex(_) = node {
            // A corner of the shape (cube edges meeting) or of its projection ends a curve.
            let far = |s: &Segment| if s.nodes[0] == node { s.points[1] } else { s.points[0] };
            let here = if a.nodes[0] == node { a.points[0] } else { a.points[1] };
            let turns = |p0: DVec3, p1: DVec3, p2: DVec3| {
                (p1 - p0).normalize_or_zero().dot((p2 - p1).normalize_or_zero()) < cos_corner
            };
            if turns(far(a), here, far(b)) {
                return None;
            }
            if let (Some(p0), Some(p1), Some(p2)) =
                (camera.project(far(a)), camera.project(here), camera.project(far(b)))
                && turns(p0.extend(0.0), p1.extend(0.0), p2.extend(0.0))
            {
                return None;
            }
        }
        Some(next)
    };

    let mut used = vec![false; segments.len()];
    let mut chains = Vec::new();
    for start in 0..segments.len() {
        if used[start] {
            continue;
        }
        used[start] = true;
        let s = &segments[start];
        // Walks from `node`, leaving segment `start`: the points reached, each with the
        // support of the segment reaching it, and whether the walk came back to `start`.
        let mut walk = |mut node: Node| -> (Vec<(DVec3, Support)>, bool) {
            let (mut reached, mut from) = (Vec::new(), start as u32);
            while let Some(next) = continue_through(node, from) {
                if next as usize == start {
                    return (reached, true);
                }
                if used[next as usize] {
                    break;
                }
                used[next as usize] = true;
                let seg = &segments[next as usize];
                let (far_node, far_point) = if seg.nodes[0] == node {
                    (seg.nodes[1], seg.points[1])
                } else {
                    (seg.nodes[0], seg.points[0])
                };
                reached.push((far_point, seg.support));
                node = far_node;
                from = next;
            }
            (reached, false)
        };
        let (forward, closed) = walk(s.nodes[1]);
        let backward = if closed { Vec::new() } else { walk(s.nodes[0]).0 };
        // Assemble: reversed backward walk, the start segment, the forward walk.
        let mut points = Vec::with_capacity(backward.len() + forward.len() + 2);
        let mut support = Vec::with_capacity(backward.len() + forward.len() + 1);
        // Each backward entry's segment runs from its point toward the start.
        for &(p, sup) in backward.iter().rev() {
            points.push(p);
            support.push(sup);
        }
        points.push(s.points[0]);
        support.push(s.support);
        points.push(s.points[1]);
        for &(p, sup) in &forward {
            points.push(p);
            support.push(sup);
        }
        // A closed walk's last point is already back at the start node.
        chains.push(Chain { kind: s.kind, closed, points, support });
    }
    chains
}

/// Cuts a chain where it leaves the camera's depth range (in front of the near plane, behind
/// the eye, past the far plane). No sample there is visible, and a point just in front of the
/// eye projects arbitrarily far: the chain's length in the image would mean nothing.
fn split_outside_depth_range(chain: Chain, clip: DMat4) -> Vec<Chain> {
    let in_range: Vec<bool> = chain
        .points
        .iter()
        .map(|&p| {
            let clip = clip * p.extend(1.0);
            clip.w > 1e-9 && clip.z.abs() <= clip.w
        })
        .collect();
    if in_range.iter().all(|&b| b) {
        return vec![chain];
    }
    let mut pieces = Vec::new();
    let empty =
        || Chain { kind: chain.kind, closed: false, points: Vec::new(), support: Vec::new() };
    let mut current = empty();
    for (i, &p) in chain.points.iter().enumerate() {
        if in_range[i] {
            if !current.points.is_empty() {
                current.support.push(chain.support[i - 1]);
            }
            current.points.push(p);
        } else if !current.points.is_empty() {
            pieces.push(std::mem::replace(&mut current, empty()));
        }
    }
    if !current.points.is_empty() {
        pieces.push(current);
    }
    pieces.retain(|c| c.points.len() >= 2);
    pieces
}

/// Flips every run of equal visibility shorter than `min_run` samples that lies between two
/// runs of the other kind (around the seam too, for a closed chain), so that a flickering
/// stretch is decided by its longer neighbours. Hidden gaps are filled before visible
/// dashes are removed: of a dash-gap-dash pattern the drawing keeps the line. Flipping runs
/// of one value never shortens another run of that value, so one sweep per value suffices.
/// The ends of an open chain are left as they are (a curve may end in a short hidden run).
fn steady_visibility(
    visible: &mut [bool],
    min_run: usize,
    closed: bool,
    may_fill: impl Fn(usize) -> bool,
) {
    let n = visible.len();
    for flipped in [false, true] {
        let runs = runs_of(visible, closed);
        if runs.len() < if closed { 2 } else { 3 } {
            continue;
        }
        for (k, &(start, len, value)) in runs.iter().enumerate() {
            let interior = closed || (k > 0 && k + 1 < runs.len());
            let allowed = value || (0..len).all(|i| may_fill((start + i) % n));
            if interior && value == flipped && len < min_run && allowed {
                for i in 0..len {
                    visible[(start + i) % n] = !value;
                }
            }
        }
    }
}

/// Runs of equal values: (first index, length, value). For a closed sequence a run may wrap
/// past the end, and the first run starts where the value changes.
fn runs_of(values: &[bool], closed: bool) -> Vec<(usize, usize, bool)> {
    let n = values.len();
    let offset = if closed {
        match (0..n).find(|&i| values[i] != values[(i + n - 1) % n]) {
            Some(i) => i,
            None => return vec![(0, n, values[0])],
        }
    } else {
        0
    };
    let mut runs: Vec<(usize, usize, bool)> = Vec::new();
    for j in 0..n {
        let i = (offset + j) % n;
        match runs.last_mut() {
            Some(run) if run.2 == values[i] => run.1 += 1,
            _ => runs.push((i, 1, values[i])),
        }
    }
    runs
}

struct ViewContext<'a> {
    surface: &'a Surface,
    camera: &'a Camera,
    /// `camera.matrix()`, multiplied out once: every sample is taken to clip space.
    clip: DMat4,
    eye: Eye,
    params: &'a ContourParams,
    spacing_px: f64,
    cancel: &'a CancelFlag,
}

/// How much more tolerance a hidden gap in a visible curve gets before it is filled as
/// flicker ([`ContourParams::visibility_hysteresis_intervals`]).
const FLICKER_SLACK: f64 = 1.4;

/// Samples between two checks of the cancel flag (a ray cast each: well under a millisecond).
const SAMPLES_PER_CANCEL_CHECK: usize = 256;

/// A chain projected to the image, queried by arc length.
struct Projected {
    chain: Chain,
    px: Vec<DVec2>,
    /// Clip w per point, for perspective-correct 3D interpolation.
    w: Vec<f64>,
    arc: ArcLength,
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
    fn on_outline(&self, curve: &ContourCurve) -> bool {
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
    fn project(&self, chain: Chain) -> Projected {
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
    fn visible_curves(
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

#[cfg(test)]
mod tests {
    use super::*;

    fn pattern(s: &str) -> Vec<bool> {
        s.chars().map(|c| c == '#').collect()
    }

    fn shown(v: &[bool]) -> String {
        v.iter().map(|&b| if b { '#' } else { '.' }).collect()
    }

    #[test]
    fn flicker_is_decided_by_the_longer_neighbours() {
        let cases = [
            // A short hidden gap in a visible curve is filled; a long one stays.
            ("#####..#####", "############"),
            ("####.....####", "####.....####"),
            // A visible dash in a hidden stretch goes, unless it is long.
            ("....##......", "............"),
            ("...#####....", "...#####...."),
            // Dash-gap-dash: the gaps are filled first, so the line stays.
            ("....#.#.#.#####", "....###########"),
            // The ends of an open chain are left alone.
            ("#.....##", "#.....##"),
        ];
        for (input, expected) in cases {
            let mut v = pattern(input);
            steady_visibility(&mut v, 3, false, |_| true);
            assert_eq!(shown(&v), expected, "{input}");
        }
        // Around a closed loop's seam, and a gap that is not grazing stays hidden.
        let mut v = pattern(".#########.");
        steady_visibility(&mut v, 3, true, |_| true);
        assert_eq!(shown(&v), "###########");
        let mut v = pattern("#####..#####");
        steady_visibility(&mut v, 3, false, |_| false);
        assert_eq!(shown(&v), "#####..#####");
    }
}
