//! The search: global framing of many views on cheap distance-field scores, then
//! Nelder–Mead on the exact objective (see the module above for the plan).

use std::cell::{Cell, RefCell};
use std::f64::consts::{PI, TAU};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use argmin::core::{CostFunction, Executor};
use argmin::solver::neldermead::NelderMead;
use glam::{DQuat, DVec2, DVec3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rstar::primitives::Line;
use rstar::{PointDistance, RTree};

use super::field::DistanceField;
use super::pose::{Lens, Pose, Subject, looking_from, rolled, rotation_angle_deg};
use super::{CameraFit, FitAlternative, FitError, FitParams, FovDetermination, InitialView};
use crate::cancel::{CancelFlag, Cancelled};
use crate::geometry::contours::{ContourError, ContourParams, extract_contours};
use crate::geometry::resample::resample_polyline;
use crate::geometry::surface::Surface;
use crate::io::camera::{Camera, ImageSize, ProjectionKind};
use crate::io::sketch::Sketch;
use crate::warning::Warning;

/// Side of the square image the global search draws each direction in, pixels.
const CANONICAL_SIDE_PX: u32 = 256;
/// The object's radius in that image, pixels.
const CANONICAL_RADIUS_PX: f64 = 96.0;
/// Distances in a canonical drawing's field are capped here, canonical pixels.
const CANONICAL_CAP_PX: f64 = 80.0;
/// Samples of each drawing scored per framing in the global search.
const GLOBAL_SAMPLES: usize = 400;
/// Stroke samples scored per exact evaluation.
const REFINE_SAMPLES: usize = 1500;
/// Framings (direction, roll) kept for the 2D refinement.
const FRAMINGS_REFINED_2D: usize = 24;
/// Two views closer than this are the same view, degrees.
const DISTINCT_DEG: f64 = 20.0;
/// Distinct candidates given the finer refinement rounds.
const POLISHED: usize = 2;
/// Most alternatives reported.
const MAX_ALTERNATIVES: usize = 3;
/// Nelder–Mead iterations of a style fit (three coordinates, no re-extraction).
const STYLE_ITERATIONS: u64 = 80;
/// Where the field-of-view profile's share of a fit's progress starts (it costs about a
/// fifth of the fit's contour drawings).
const PROFILE_PROGRESS_FROM: f64 = 0.85;

/// Why an optimization stopped early.
enum Stop {
    Cancelled(Cancelled),
    Evaluations,
    Time,
}

/// The exact objective, shared by every stage that re-extracts contours.
struct Objective<'a> {
    surface: &'a Surface,
    /// What the global search draws: a dense mesh's proxy ([`super::proxy`]), or `surface`.
    global: &'a Surface,
    /// The same objective on the proxy, for the first, coarse refinement round (none when
    /// the mesh is its own proxy).
    coarse: Option<Box<Objective<'a>>>,
    subject: Subject,
    image: ImageSize,
    strokes: DistanceField,
    samples: Vec<DVec2>,
    tau_px: f64,
    contours: ContourParams,
    cancel: &'a CancelFlag,
    evaluations: AtomicUsize,
}

impl<'a> Objective<'a> {
    fn new(
        surface: &'a Surface,
        global: &'a Surface,
        sketch: &Sketch,
        image: ImageSize,
        params: &FitParams,
        cancel: &'a CancelFlag,
    ) -> Self {
        let diag = image.diag_px();
        let tau_px = params.truncation_norm * diag;
        let polylines: Vec<Vec<DVec2>> =
            sketch.strokes.iter().map(|s| s.points_px.clone()).collect();
        let corner = DVec2::new(image.width as f64, image.height as f64);
        let strokes =
            DistanceField::of_polylines(&polylines, DVec2::ZERO, corner, diag / 700.0, tau_px);
        let spacing = params.sample_spacing_norm * diag;
        let all: Vec<DVec2> = polylines
            .iter()
            .flat_map(|l| if l.len() > 1 { resample_polyline(l, spacing) } else { l.clone() })
            .collect();
        let contours = ContourParams {
            sample_spacing_norm: params.sample_spacing_norm,
            ..ContourParams::default()
        };
        Self {
            surface,
            global,
            coarse: (!std::ptr::eq(surface, global)).then(|| {
                // Poses are about the mesh's own centre and radius, whatever draws them.
                let mut coarse = Objective::new(global, global, sketch, image, params, cancel);
                coarse.subject = Subject::of(surface);
                Box::new(coarse)
            }),
            subject: Subject::of(surface),
            image,
            strokes,
            samples: evenly(&all, REFINE_SAMPLES),
            tau_px,
            contours,
            cancel,
            evaluations: AtomicUsize::new(0),
        }
    }

    /// The visible contour curves of `camera` drawn with `params`, in pixels (none when over
    /// the sample budget: such a view matches nothing), counted as an evaluation.
    fn contour_curves(
        &self,
        camera: &Camera,
        params: &ContourParams,
    ) -> Result<Vec<Vec<DVec2>>, Cancelled> {
        self.curves_of(self.surface, camera, params)
    }

    /// [`Objective::contour_curves`] of `surface` (the mesh, or the global search's proxy).
    fn curves_of(
        &self,
        surface: &Surface,
        camera: &Camera,
        params: &ContourParams,
    ) -> Result<Vec<Vec<DVec2>>, Cancelled> {
        self.evaluations.fetch_add(1, Ordering::Relaxed);
        match extract_contours(surface, camera, params, self.cancel) {
            Ok(c) => Ok(c.curves.into_iter().map(|c| c.points_px).collect()),
            Err(ContourError::TooManySamples { .. }) => Ok(Vec::new()),
            Err(ContourError::Cancelled(c)) => Err(c),
        }
    }

    /// The residual of a drawing: symmetric truncated chamfer / diagonal. Contour samples
    /// look up the strokes' distance field; stroke samples measure to the contour curves'
    /// segments (not their samples, so the objective does not jump as samples slide along
    /// a curve while the camera moves).
    fn residual_of(&self, curves: &[Vec<DVec2>]) -> f64 {
        let tau = self.tau_px;
        let samples: usize = curves.iter().map(Vec::len).sum();
        if samples == 0 {
            return tau / self.image.diag_px();
        }
        let to_strokes = curves.iter().flatten().map(|p| self.strokes.at(*p).min(tau)).sum::<f64>()
            / samples as f64;
        let segments: Vec<Line<[f64; 2]>> = curves
            .iter()
            .flat_map(|c| {
                let lone = (c.len() == 1).then(|| Line::new([c[0].x, c[0].y], [c[0].x, c[0].y]));
                c.windows(2).map(|w| Line::new([w[0].x, w[0].y], [w[1].x, w[1].y])).chain(lone)
            })
            .collect();
        let tree = RTree::bulk_load(segments);
        let to_contours = self
            .samples
            .iter()
            .map(|s| {
                let q = [s.x, s.y];
                tree.nearest_neighbor(q).map_or(tau, |line| line.distance_2(&q).sqrt().min(tau))
            })
            .sum::<f64>()
            / self.samples.len().max(1) as f64;
        0.5 * (to_strokes + to_contours) / self.image.diag_px()
    }

    /// The residual of a camera.
    fn residual(&self, camera: &Camera) -> Result<f64, Cancelled> {
        Ok(self.residual_of(&self.contour_curves(camera, &self.contours)?))
    }

    /// The residual of a pose (a pose that makes no valid camera matches nothing).
    fn pose_residual(&self, pose: &Pose) -> Result<f64, Cancelled> {
        match pose.camera(self.image, &self.subject) {
            Ok(camera) => self.residual(&camera),
            Err(_) => Ok(self.tau_px / self.image.diag_px()),
        }
    }

    /// The contour curves of a pose with each sample's normalized position `p̂` (none for
    /// a pose that makes no valid camera), counted as an evaluation.
    fn drawn(&self, pose: &Pose) -> Result<Vec<Vec<(DVec2, DVec3)>>, Cancelled> {
        let Ok(camera) = pose.camera(self.image, &self.subject) else { return Ok(Vec::new()) };
        self.evaluations.fetch_add(1, Ordering::Relaxed);
        let normalization = self.surface.mesh.normalization;
        match extract_contours(self.surface, &camera, &self.contours, self.cancel) {
            Ok(c) => Ok(c
                .curves
                .into_iter()
                .map(|c| {
                    let hats = c.points3d.iter().map(|p| normalization.to_normalized(*p));
                    c.points_px.into_iter().zip(hats).collect()
                })
                .collect()),
            Err(ContourError::TooManySamples { .. }) => Ok(Vec::new()),
            Err(ContourError::Cancelled(c)) => Err(c),
        }
    }

    /// The residual of drawn curves seen through `style`.
    fn styled_residual(&self, drawn: &[Vec<(DVec2, DVec3)>], style: Style) -> f64 {
        let centre = DVec2::new(self.image.width as f64, self.image.height as f64) * 0.5;
        let curves: Vec<Vec<DVec2>> = drawn
            .iter()
            .map(|c| {
                c.iter().map(|(px, hat)| centre + (*px - centre) * style.scale(*hat)).collect()
            })
            .collect();
        self.residual_of(&curves)
    }

    /// The residual of a pose drawn through `style` (the plain residual for none).
    fn pose_residual_styled(&self, pose: &Pose, style: Style) -> Result<f64, Cancelled> {
        if style == Style::NONE {
            return self.pose_residual(pose);
        }
        Ok(self.styled_residual(&self.drawn(pose)?, style))
    }
}

/// A low-order deviation fitted with the cameras ([`FitParams::fit_style`], issue 25): every
/// point drawn `1 + g·p̂` times as far from the image centre (`p̂` normalized object
/// coordinates), a scale that grows along `g` — the part of an artist's deviation that a
/// camera would otherwise absorb as a turn or a field of view. It belongs to the object, so
/// several views share it; the fitted cameras are reported without it (training learns the
/// whole deviation).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Style(DVec3);

impl Style {
    const NONE: Style = Style(DVec3::ZERO);

    /// The scale at `p̂`, kept positive.
    fn scale(&self, hat: DVec3) -> f64 {
        (1.0 + self.0.dot(hat)).max(0.2)
    }
}

/// At most `n` of `points`, evenly spread over the list (deterministic).
fn evenly(points: &[DVec2], n: usize) -> Vec<DVec2> {
    if points.len() <= n {
        return points.to_vec();
    }
    (0..n).map(|i| points[i * points.len() / n]).collect()
}

/// Centroid and root-mean-square distance from it.
fn moments(points: &[DVec2]) -> (DVec2, f64) {
    let n = points.len().max(1) as f64;
    let centroid = points.iter().copied().sum::<DVec2>() / n;
    let rms = (points.iter().map(|p| p.distance_squared(centroid)).sum::<f64>() / n).sqrt();
    (centroid, rms)
}

/// One direction's canonical drawing: the camera rotation, the contour samples as offsets
/// from the image of the object's centre, and their distance field.
struct View {
    rotation: DQuat,
    offsets: Vec<DVec2>,
    field: DistanceField,
    centroid: DVec2,
    rms: f64,
}

/// A framing of a view's drawing on the sketch: turned by `roll` (image radians), scaled
/// by `scale`, the object's centre at `center` (sketch pixels).
#[derive(Debug, Clone, Copy)]
struct Framing {
    view: usize,
    roll: f64,
    scale: f64,
    center: DVec2,
    score: f64,
}

/// The global search's cheap score of a framing (both ways, truncated, / diagonal).
fn framing_score(
    view: &View,
    strokes: &DistanceField,
    samples: &[DVec2],
    tau: f64,
    diag: f64,
    p: &Framing,
) -> f64 {
    if !(p.scale > 1e-9 && p.scale.is_finite()) || view.offsets.is_empty() {
        return tau / diag;
    }
    let (sin, cos) = p.roll.sin_cos();
    let turn = |v: DVec2| DVec2::new(cos * v.x - sin * v.y, sin * v.x + cos * v.y);
    let back = |v: DVec2| DVec2::new(cos * v.x + sin * v.y, -sin * v.x + cos * v.y);
    let a = view.offsets.iter().map(|u| strokes.at(p.center + turn(*u) * p.scale)).sum::<f64>()
        / view.offsets.len() as f64;
    let b = samples
        .iter()
        .map(|x| (p.scale * view.field.at(back(*x - p.center) / p.scale)).min(tau))
        .sum::<f64>()
        / samples.len().max(1) as f64;
    0.5 * (a + b) / diag
}

/// Unit directions spread evenly (a Fibonacci spiral) over the cap within `cone_deg` of
/// `axis` (the whole sphere at 180°), turned by `spin`.
fn directions(count: usize, axis: DVec3, cone_deg: f64, spin: DQuat) -> Vec<DVec3> {
    let to_axis = DQuat::from_rotation_arc(DVec3::Z, axis.normalize());
    let min_z = cone_deg.to_radians().cos();
    let golden = PI * (3.0 - 5f64.sqrt());
    (0..count)
        .map(|i| {
            let z = 1.0 - (1.0 - min_z) * (i as f64 + 0.5) / count as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = golden * i as f64;
            let local = DVec3::new(r * phi.cos(), r * phi.sin(), z);
            let local = if cone_deg >= 180.0 { spin * local } else { local };
            to_axis * local
        })
        .collect()
}

/// A uniformly random rotation (Shoemake).
fn random_rotation(rng: &mut ChaCha8Rng) -> DQuat {
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    DQuat::from_xyzw(
        a * (TAU * u2).sin(),
        a * (TAU * u2).cos(),
        b * (TAU * u3).sin(),
        b * (TAU * u3).cos(),
    )
    .normalize()
}

/// `job(0..n)` on `threads` scoped threads (item `i` on thread `i % threads`), the results
/// in index order whatever the threads' timing, so the search stays deterministic; `done`
/// hears how many items have finished, from the calling thread. The first error wins.
fn in_parallel<T: Send>(
    threads: usize,
    n: usize,
    job: impl Fn(usize) -> Result<T, Cancelled> + Sync,
    done: &mut dyn FnMut(usize),
) -> Result<Vec<T>, Cancelled> {
    let finished = AtomicUsize::new(0);
    let slots: Vec<Mutex<Option<Result<T, Cancelled>>>> =
        (0..n).map(|_| Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads.clamp(1, n.max(1)))
            .map(|t| {
                let (job, slots, finished) = (&job, &slots, &finished);
                scope.spawn(move || {
                    for i in (t..n).step_by(threads.max(1)) {
                        let result = job(i);
                        if let Ok(mut slot) = slots[i].lock() {
                            *slot = Some(result);
                        }
                        finished.fetch_add(1, Ordering::Relaxed);
                    }
                })
            })
            .collect();
        while workers.iter().any(|w| !w.is_finished()) {
            done(finished.load(Ordering::Relaxed));
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
    });
    done(n);
    slots
        .into_iter()
        .map(|slot| slot.into_inner().ok().flatten().unwrap_or(Err(Cancelled)))
        .collect()
}

/// Minimizes `f` by Nelder–Mead from `x0` with a simplex of `steps`, until it converges, or
/// `f` stops it; returns the best point seen and its value.
fn minimize(
    f: &dyn Fn(&[f64]) -> Result<f64, Stop>,
    x0: &[f64],
    steps: &[f64],
    max_iterations: u64,
) -> Result<(Vec<f64>, f64), Cancelled> {
    struct Problem<'a> {
        f: &'a dyn Fn(&[f64]) -> Result<f64, Stop>,
        best: &'a RefCell<(Vec<f64>, f64)>,
        stop: &'a RefCell<Option<Stop>>,
        /// The initial simplex's values, evaluated before the solver starts.
        simplex: &'a [(Vec<f64>, f64)],
    }
    impl CostFunction for Problem<'_> {
        type Param = Vec<f64>;
        type Output = f64;
        fn cost(&self, x: &Vec<f64>) -> Result<f64, argmin::core::Error> {
            if let Some((_, v)) = self.simplex.iter().find(|(p, _)| p == x) {
                return Ok(*v);
            }
            match (self.f)(x) {
                Ok(v) => {
                    let mut best = self.best.borrow_mut();
                    if v < best.1 {
                        *best = (x.clone(), v);
                    }
                    Ok(v)
                }
                Err(stop) => {
                    *self.stop.borrow_mut() = Some(stop);
                    Err(argmin::core::Error::msg("stopped"))
                }
            }
        }
    }
    let best = RefCell::new((x0.to_vec(), f64::INFINITY));
    let stop = RefCell::new(None);
    let mut simplex = vec![x0.to_vec()];
    for (i, step) in steps.iter().enumerate() {
        let mut x = x0.to_vec();
        x[i] += step;
        simplex.push(x);
    }
    // The solver's start unwraps the simplex's costs: a stop there (the time budget, a
    // cancellation) would panic inside it. So the simplex is evaluated here first, and a
    // stop ends the search with the best point seen.
    let mut evaluated = Vec::with_capacity(simplex.len());
    for x in &simplex {
        match f(x) {
            Ok(v) => {
                if v < best.borrow().1 {
                    *best.borrow_mut() = (x.clone(), v);
                }
                evaluated.push((x.clone(), v));
            }
            Err(Stop::Cancelled(c)) => return Err(c),
            Err(_) => return Ok(best.into_inner()),
        }
    }
    let Ok(solver) = NelderMead::new(simplex).with_sd_tolerance(1e-7) else {
        return Ok(best.into_inner());
    };
    let problem = Problem { f, best: &best, stop: &stop, simplex: &evaluated };
    // An error is a stop (kept in `stop`) or a solver complaint; either way the best point
    // seen is the answer.
    let _ = Executor::new(problem, solver).configure(|state| state.max_iters(max_iterations)).run();
    if let Some(Stop::Cancelled(c)) = stop.into_inner() {
        return Err(c);
    }
    Ok(best.into_inner())
}

/// Fits the camera whose contour drawing of `surface` best matches `sketch` (its strokes in
/// the pixels of `image`). `progress` receives the fraction done, 0–1.
pub fn fit_camera(
    surface: &Surface,
    sketch: &Sketch,
    image: ImageSize,
    params: &FitParams,
    progress: &mut dyn FnMut(f64),
    cancel: &CancelFlag,
) -> Result<CameraFit, FitError> {
    params.check()?;
    let started = Instant::now();
    let proxy = super::proxy::proxy_of(surface);
    let global = proxy.as_ref().unwrap_or(surface);
    let objective = Objective::new(surface, global, sketch, image, params, cancel);
    Ok(fit_one(&objective, params, progress, &started)?.fit)
}

/// A fit with what a joint fit needs of it: the best pose, and the poses along the
/// dolly-zoom family (`(u, pose, residual)` with `u = ln tan(fov/2)`).
struct OneFit {
    fit: CameraFit,
    pose: Pose,
    profile: Vec<(f64, Pose, f64)>,
    /// The best distinct other view's residual (the confidence's margin).
    runner_up: Option<f64>,
}

/// [`fit_camera`] on a prepared objective, in stages: canonical drawings of many view
/// directions ([`canonical_views`]), every roll of each framed on the sketch by moments
/// ([`framings_by_moments`]), the best framings refined in the plane on distance fields
/// ([`refine_framings`]), the best distinct poses refined on the exact objective
/// ([`refine_poses`]); then the field-of-view profile, the optional shared style, and the
/// alternatives ([`distinct_alternatives`]).
fn fit_one(
    objective: &Objective,
    params: &FitParams,
    outer_progress: &mut dyn FnMut(f64),
    started: &Instant,
) -> Result<OneFit, FitError> {
    let started = *started;
    // The field-of-view profile, when measured, gets the last share of the progress.
    let profiled = params.fits_fov() && params.fov_profile_points >= 2;
    let search_share = if profiled { PROFILE_PROGRESS_FROM } else { 1.0 };
    let mut progress = |f: f64| outer_progress(search_share * f);
    let image = objective.image;
    let subject = objective.subject;
    let initial_pose = match &params.initial {
        Some(InitialView::Camera(camera)) => Pose::of_camera(camera, &subject),
        _ => None,
    };
    let lens = starting_lens(params, initial_pose);

    let views = canonical_views(objective, params, lens, initial_pose, &mut progress)?;
    let framings = framings_by_moments(objective, &views, params, initial_pose)?;
    progress(0.4);
    let refined_2d = refine_framings(objective, &views, &framings, params)?;
    let starts = distinct_starts(objective, &views, &refined_2d, initial_pose, lens, params);
    progress(0.5);
    let results = refine_poses(objective, &starts, params, &started, &mut progress)?;
    let Some(&(mut best_pose, mut best_residual)) = results.first() else {
        return Err(FitError::NoContours);
    };
    // How well the sketch determines the field of view; the family's best pose wins if it
    // beats the search's.
    let profile = if profiled {
        let mut profile_progress = |f: f64| outer_progress(search_share + (1.0 - search_share) * f);
        let threads = params.worker_threads();
        let profile =
            fov_profile(objective, &best_pose, params, &started, threads, &mut profile_progress)?;
        if let Some((_, pose, residual)) =
            profile.iter().min_by(|a, b| a.2.total_cmp(&b.2)).filter(|p| p.2 < best_residual)
        {
            (best_pose, best_residual) = (*pose, *residual);
        }
        profile
    } else {
        Vec::new()
    };
    // With the field of view fixed, a shared style may take the part of the deviation that
    // the pose would otherwise absorb.
    if params.fit_style && !params.fits_fov() {
        let fine = [(0.3, params.max_evaluations / 4), (0.1, params.max_evaluations / 5)];
        let bests = [best_residual.max(1e-12)];
        let (poses, _, _) =
            refine_with_style(&[objective], &[best_pose], &bests, &fine, params, &started)?;
        best_pose = poses[0];
        best_residual = objective.pose_residual(&best_pose)?;
    }
    let camera = best_pose.camera(image, &subject).map_err(|_| FitError::NoContours)?;
    let alternatives = distinct_alternatives(objective, &results, best_residual, best_pose, params);
    let runner_up = results
        .iter()
        .skip(1)
        .find(|(pose, _)| rotation_angle_deg(pose.rotation, best_pose.rotation) > DISTINCT_DEG)
        .map(|r| r.1);
    outer_progress(1.0);
    let fov = (!profile.is_empty()).then(|| {
        let points: Vec<(f64, f64)> = profile.iter().map(|p| (p.0, p.2)).collect();
        determination(&points, params.fov_tolerance)
    });
    let confidence = confidence(best_residual, runner_up, params.truncation_norm);
    let warnings = fit_warnings(&best_pose, confidence, fov.as_ref(), params);
    Ok(OneFit {
        fit: CameraFit {
            camera,
            residual: best_residual,
            confidence,
            alternatives,
            seconds: started.elapsed().as_secs_f64(),
            evaluations: objective.evaluations.load(Ordering::Relaxed)
                + objective.coarse.as_ref().map_or(0, |c| c.evaluations.load(Ordering::Relaxed)),
            fov,
            warnings,
        },
        pose: best_pose,
        profile,
        runner_up,
    })
}

/// The lens the search starts with: orthographic, the initial camera's field of view
/// (clamped to the range), or [`FitParams::initial_fov_deg`].
fn starting_lens(params: &FitParams, initial_pose: Option<Pose>) -> Lens {
    match (params.projection, initial_pose.map(|p| p.lens)) {
        (ProjectionKind::Orthographic, _) => Lens::Orthographic,
        (ProjectionKind::Perspective, Some(Lens::Perspective { fov_y_deg })) => Lens::Perspective {
            fov_y_deg: fov_y_deg.clamp(params.fov_range_deg[0], params.fov_range_deg[1]),
        },
        (ProjectionKind::Perspective, _) => Lens::Perspective { fov_y_deg: params.initial_fov_deg },
    }
}

/// The scale, pixels per object unit, of every canonical drawing.
fn canonical_scale(subject: &Subject) -> f64 {
    CANONICAL_RADIUS_PX / subject.radius
}

/// Stage 1: one canonical drawing (a small square image, the object's centre in its middle)
/// per view direction, over the sphere or within the initial view's cone; the first 40% of
/// the progress.
fn canonical_views(
    objective: &Objective,
    params: &FitParams,
    lens: Lens,
    initial_pose: Option<Pose>,
    progress: &mut dyn FnMut(f64),
) -> Result<Vec<View>, FitError> {
    let subject = objective.subject;
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let spin = random_rotation(&mut rng);
    let (axis, cone, count) = match &params.initial {
        None => (DVec3::Z, 180.0, params.directions),
        Some(initial) => {
            let axis = match initial {
                InitialView::Direction(d) => d.normalize(),
                InitialView::Camera(_) => {
                    initial_pose.map_or(DVec3::Z, |p| p.rotation.inverse() * DVec3::Z)
                }
            };
            let share = (1.0 - params.initial_cone_deg.to_radians().cos()) / 2.0;
            (
                axis,
                params.initial_cone_deg,
                ((params.directions as f64 * share).ceil() as usize).max(24),
            )
        }
    };
    let canonical = ImageSize { width: CANONICAL_SIDE_PX, height: CANONICAL_SIDE_PX };
    let canonical_center = DVec2::splat(CANONICAL_SIDE_PX as f64 * 0.5);
    let canonical_params = ContourParams {
        sample_spacing_norm: 2.0 / canonical.diag_px(),
        ..ContourParams::default()
    };
    let directions = directions(count, axis, cone, spin);
    let canonical_view = |from: DVec3| -> Result<Option<View>, Cancelled> {
        let pose = Pose {
            rotation: looking_from(from),
            center_px: canonical_center,
            scale_px: canonical_scale(&subject),
            lens,
        };
        let Ok(camera) = pose.camera(canonical, &subject) else { return Ok(None) };
        let lines: Vec<Vec<DVec2>> = objective
            .curves_of(objective.global, &camera, &canonical_params)?
            .into_iter()
            .map(|c| c.into_iter().map(|p| p - canonical_center).collect())
            .collect();
        let offsets: Vec<DVec2> = lines.iter().flatten().copied().collect();
        if offsets.len() < 2 {
            return Ok(None);
        }
        let (lo, hi) =
            offsets.iter().fold((offsets[0], offsets[0]), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let field = DistanceField::of_polylines(&lines, lo, hi, 1.0, CANONICAL_CAP_PX);
        let offsets = evenly(&offsets, GLOBAL_SAMPLES);
        let (centroid, rms) = moments(&offsets);
        Ok(Some(View { rotation: pose.rotation, offsets, field, centroid, rms }))
    };
    let threads = params.worker_threads();
    let views: Vec<View> =
        in_parallel(threads, directions.len(), |i| canonical_view(directions[i]), &mut |done| {
            progress(0.4 * done as f64 / count as f64)
        })?
        .into_iter()
        .flatten()
        .collect();
    if views.is_empty() {
        return Err(FitError::NoContours);
    }
    Ok(views)
}

/// Every roll of every view, framed on the sketch by the 2D moments of both drawings
/// (within the initial view's cone when there is one), best score first.
fn framings_by_moments(
    objective: &Objective,
    views: &[View],
    params: &FitParams,
    initial_pose: Option<Pose>,
) -> Result<Vec<Framing>, Cancelled> {
    let (tau, diag) = (objective.tau_px, objective.image.diag_px());
    let global_samples = evenly(&objective.samples, GLOBAL_SAMPLES);
    let (stroke_centroid, stroke_rms) = moments(&global_samples);
    let within_cone = |rotation: DQuat| match initial_pose {
        Some(initial) => rotation_angle_deg(rotation, initial.rotation) <= params.initial_cone_deg,
        None => true,
    };
    let mut framings = Vec::new();
    for (vi, view) in views.iter().enumerate() {
        objective.cancel.check()?;
        let scale = stroke_rms / view.rms.max(1e-9);
        for k in 0..params.rolls {
            let roll = TAU * k as f64 / params.rolls as f64;
            if !within_cone(rolled(view.rotation, -roll)) {
                continue;
            }
            let (sin, cos) = roll.sin_cos();
            let c = view.centroid * scale;
            let center = stroke_centroid - DVec2::new(cos * c.x - sin * c.y, sin * c.x + cos * c.y);
            let mut p = Framing { view: vi, roll, scale, center, score: 0.0 };
            p.score = framing_score(view, &objective.strokes, &global_samples, tau, diag, &p);
            framings.push(p);
        }
    }
    framings.sort_by(|a, b| a.score.total_cmp(&b.score));
    Ok(framings)
}

/// Stage 2: the best framings refined in the plane (roll, scale, centre), on the distance
/// fields; best score first.
fn refine_framings(
    objective: &Objective,
    views: &[View],
    framings: &[Framing],
    params: &FitParams,
) -> Result<Vec<Framing>, Cancelled> {
    let (tau, diag) = (objective.tau_px, objective.image.diag_px());
    let global_samples = evenly(&objective.samples, GLOBAL_SAMPLES);
    let roll_step = TAU / params.rolls as f64;
    let mut refined_2d: Vec<Framing> = Vec::new();
    for p in framings.iter().take(FRAMINGS_REFINED_2D) {
        objective.cancel.check()?;
        let view = &views[p.view];
        let at = |x: &[f64]| Framing {
            roll: p.roll + x[0],
            scale: p.scale * x[1].exp(),
            center: p.center + DVec2::new(x[2], x[3]) * diag,
            ..*p
        };
        let f = |x: &[f64]| {
            Ok(framing_score(view, &objective.strokes, &global_samples, tau, diag, &at(x)))
        };
        let (x, score) = minimize(&f, &[0.0; 4], &[0.5 * roll_step, 0.1, 0.02, 0.02], 80)?;
        refined_2d.push(Framing { score, ..at(&x) });
    }
    refined_2d.sort_by(|a, b| a.score.total_cmp(&b.score));
    Ok(refined_2d)
}

/// The poses stage 3 starts from: the initial camera's (with the search's lens), then the
/// refined framings' in order, each more than [`DISTINCT_DEG`] from those before, at most
/// [`FitParams::refined`].
fn distinct_starts(
    objective: &Objective,
    views: &[View],
    refined_2d: &[Framing],
    initial_pose: Option<Pose>,
    lens: Lens,
    params: &FitParams,
) -> Vec<Pose> {
    let mut starts: Vec<Pose> = Vec::new();
    if let Some(initial) = initial_pose {
        starts.push(Pose { lens, ..initial });
    }
    for p in refined_2d {
        let pose = Pose {
            rotation: rolled(views[p.view].rotation, -p.roll),
            center_px: p.center,
            scale_px: p.scale * canonical_scale(&objective.subject),
            lens,
        };
        if starts.iter().all(|s| rotation_angle_deg(s.rotation, pose.rotation) > DISTINCT_DEG) {
            starts.push(pose);
        }
        if starts.len() >= params.refined {
            break;
        }
    }
    starts
}

/// Stage 3: every start refined on the exact objective in a coarse round (on a dense
/// mesh's proxy), the best [`POLISHED`] distinct ones in two finer rounds; `(pose, residual)`
/// best first, the progress from 50% to 100%.
fn refine_poses(
    objective: &Objective,
    starts: &[Pose],
    params: &FitParams,
    started: &Instant,
    progress: &mut dyn FnMut(f64),
) -> Result<Vec<(Pose, f64)>, Cancelled> {
    let threads = params.worker_threads();
    let budget = params.max_evaluations as f64;
    let coarse = [(1.0, (0.55 * budget) as usize)];
    let coarse_objective = objective.coarse.as_deref().unwrap_or(objective);
    let fine = [(0.3, (0.25 * budget) as usize), (0.1, (0.2 * budget) as usize)];
    let mut results: Vec<(Pose, f64)> = in_parallel(
        threads,
        starts.len(),
        |i| {
            // A dense mesh's coarse round runs on its proxy; every residual compared from here
            // on is the mesh's own.
            let (pose, residual) =
                refine(coarse_objective, &starts[i], &coarse, params, started, params.fits_fov())?;
            match objective.coarse {
                Some(_) => objective.pose_residual(&pose).map(|r| (pose, r)),
                None => Ok((pose, residual)),
            }
        },
        &mut |done| progress(0.5 + 0.35 * done as f64 / starts.len() as f64),
    )?;
    results.sort_by(|a, b| a.1.total_cmp(&b.1));
    let mut polished: Vec<usize> = Vec::new();
    for (i, (pose, _)) in results.iter().enumerate() {
        if polished.len() < POLISHED
            && polished
                .iter()
                .all(|&j| rotation_angle_deg(results[j].0.rotation, pose.rotation) > DISTINCT_DEG)
        {
            polished.push(i);
        }
    }
    let finer = in_parallel(
        threads,
        polished.len(),
        |k| refine(objective, &results[polished[k]].0, &fine, params, started, params.fits_fov()),
        &mut |done| progress(0.85 + 0.15 * done as f64 / polished.len().max(1) as f64),
    )?;
    for (k, result) in finer.into_iter().enumerate() {
        results[polished[k]] = result;
    }
    results.sort_by(|a, b| a.1.total_cmp(&b.1));
    Ok(results)
}

/// The other poses worth showing: within [`FitParams::alternative_factor`] of the best
/// residual, each more than [`DISTINCT_DEG`] from the best and from one another, at most
/// [`MAX_ALTERNATIVES`].
fn distinct_alternatives(
    objective: &Objective,
    results: &[(Pose, f64)],
    best_residual: f64,
    best_pose: Pose,
    params: &FitParams,
) -> Vec<FitAlternative> {
    let mut kept = vec![best_pose];
    let mut alternatives = Vec::new();
    for (pose, residual) in results.iter().skip(1) {
        if alternatives.len() >= MAX_ALTERNATIVES
            || *residual > params.alternative_factor * best_residual
        {
            break;
        }
        if kept.iter().all(|k| rotation_angle_deg(k.rotation, pose.rotation) > DISTINCT_DEG)
            && let Ok(camera) = pose.camera(objective.image, &objective.subject)
        {
            kept.push(*pose);
            alternatives.push(FitAlternative { camera, residual: *residual });
        }
    }
    alternatives
}

/// Several sketches of one object fitted together ([`fit_cameras_jointly`]).
#[derive(Debug, Clone)]
pub struct JointFit {
    /// One fit per sketch, in order, all with the shared field of view.
    pub fits: Vec<CameraFit>,
    /// The shared field of view, degrees (`None`: orthographic).
    pub fov_y_deg: Option<f64>,
    /// How well the sketches together determine it (perspective fits whose field of view
    /// was not fixed): the interval and the summed profile, each sketch's residual divided
    /// by its own best.
    pub fov: Option<FovDetermination>,
    /// Warnings about the shared field of view (each fit carries its own too).
    pub warnings: Vec<Warning>,
}

/// Golden-section steps locating the shared field of view between profile points.
const JOINT_FOV_STEPS: usize = 8;

/// Fits one camera per sketch of `surface` (the same artist drawing the same object from
/// different views) with one shared field of view (issue 25): one sketch cannot tell a
/// drawing whose parts grow with their position from a wider camera, but a deviation that
/// belongs to the object cannot imitate a different perspective in each of several views.
/// Each sketch is fitted on its own first (with its dolly-zoom profile); the shared field
/// of view minimizes the sum of the sketches' profile residuals, each divided by its own
/// best, located by golden section between the profile's points; then every pose is refined
/// at it. With the field of view fixed (or orthographic) the fits are independent.
pub fn fit_cameras_jointly(
    surface: &Surface,
    sketches: &[(&Sketch, ImageSize)],
    params: &FitParams,
    progress: &mut dyn FnMut(f64),
    cancel: &CancelFlag,
) -> Result<JointFit, FitError> {
    params.check()?;
    if sketches.is_empty() {
        return Err(FitError::Param { field: "sketches", reason: "at least one is needed".into() });
    }
    let started = Instant::now();
    let proxy = super::proxy::proxy_of(surface);
    let global = proxy.as_ref().unwrap_or(surface);
    let objectives: Vec<Objective> = sketches
        .iter()
        .map(|(sketch, image)| Objective::new(surface, global, sketch, *image, params, cancel))
        .collect();
    let n = objectives.len() as f64;
    let share = if params.fits_fov() { 0.7 } else { 1.0 };
    let mut ones = Vec::with_capacity(objectives.len());
    for (i, objective) in objectives.iter().enumerate() {
        let mut inner = |f: f64| progress(share * (i as f64 + f) / n);
        ones.push(fit_one(objective, params, &mut inner, &started)?);
    }
    if !params.fits_fov() || ones.iter().any(|o| o.profile.is_empty()) {
        progress(1.0);
        let fov_y_deg = match ones[0].pose.lens {
            Lens::Perspective { fov_y_deg } => Some(fov_y_deg),
            Lens::Orthographic => None,
        };
        let fits = ones.into_iter().map(|o| o.fit).collect();
        return Ok(JointFit { fits, fov_y_deg, fov: None, warnings: Vec::new() });
    }
    // The summed profile, each sketch's residual over its own best.
    let threads = params.worker_threads();
    let grid: Vec<f64> = ones[0].profile.iter().map(|p| p.0).collect();
    let bests: Vec<f64> = ones.iter().map(|o| o.fit.residual.max(1e-12)).collect();
    let summed: Vec<(f64, f64)> = grid
        .iter()
        .enumerate()
        .map(|(k, &u)| (u, ones.iter().zip(&bests).map(|(o, b)| o.profile[k].2 / b).sum()))
        .collect();
    let Some(k) = (0..summed.len()).min_by(|&a, &b| summed[a].1.total_cmp(&summed[b].1)) else {
        return Err(FitError::NoContours);
    };
    let refs: Vec<&Objective> = objectives.iter().collect();
    // The sum at `u`: every sketch's pose re-fitted there, from its nearest profile pose
    // (with a shared style, the poses and the style in turn).
    let at = |u: f64| -> Result<(f64, Vec<(Pose, f64)>), Cancelled> {
        let nearest = (0..grid.len())
            .min_by(|&a, &b| (grid[a] - u).abs().total_cmp(&(grid[b] - u).abs()))
            .unwrap_or(0);
        if params.fit_style {
            let lens = Lens::Perspective { fov_y_deg: u_to_fov(u) };
            let starts: Vec<Pose> =
                ones.iter().map(|o| Pose { lens, ..o.profile[nearest].1 }).collect();
            let rounds = [(0.3, params.fov_profile_evaluations)];
            let (poses, _, sum) =
                refine_with_style(&refs, &starts, &bests, &rounds, params, &started)?;
            return Ok((sum, poses.into_iter().map(|p| (p, f64::NAN)).collect()));
        }
        let fitted = in_parallel(
            threads,
            objectives.len(),
            |i| {
                profile_point(&objectives[i], &ones[i].profile[nearest].1, u, params, &started)
                    .map(|(_, pose, r)| (pose, r))
            },
            &mut |_| {},
        )?;
        let sum = fitted.iter().zip(&bests).map(|((_, r), b)| r / b).sum();
        Ok((sum, fitted))
    };
    // With a style, the profile's sums (drawn without one) are re-measured with it.
    let (summed, k) = if params.fit_style {
        let summed: Vec<(f64, f64)> =
            grid.iter().map(|&u| at(u).map(|(sum, _)| (u, sum))).collect::<Result<_, _>>()?;
        let k = (0..summed.len()).min_by(|&a, &b| summed[a].1.total_cmp(&summed[b].1)).unwrap_or(k);
        (summed, k)
    } else {
        (summed, k)
    };
    let (mut a, mut b) = (grid[k.saturating_sub(1)], grid[(k + 1).min(grid.len() - 1)]);
    let golden = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (b - golden * (b - a), a + golden * (b - a));
    let (mut fc, mut fd) = (at(c)?, at(d)?);
    for step in 0..JOINT_FOV_STEPS {
        progress(share + (1.0 - share) * 0.8 * step as f64 / JOINT_FOV_STEPS as f64);
        if fc.0 <= fd.0 {
            (b, d, fd) = (d, c, fc);
            c = b - golden * (b - a);
            fc = at(c)?;
        } else {
            (a, c, fc) = (c, d, fd);
            d = a + golden * (b - a);
            fd = at(d)?;
        }
    }
    let (u, (sum, fitted)) = if fc.0 <= fd.0 { (c, fc) } else { (d, fd) };
    // A profile point may still be better than the bracket's best (a flat or noisy sum).
    let (u, fitted) = if summed[k].1 < sum {
        let at_k = if params.fit_style { at(grid[k])?.1 } else { Vec::new() };
        let poses = if params.fit_style {
            at_k
        } else {
            ones.iter().map(|o| (o.profile[k].1, o.profile[k].2)).collect()
        };
        (grid[k], poses)
    } else {
        (u, fitted)
    };
    // Every pose polished at the shared field of view (through the style, if fitted; the
    // residuals reported are the cameras' own).
    let fine = [(0.3, params.max_evaluations / 4), (0.1, params.max_evaluations / 5)];
    let (polished, final_sum): (Vec<(Pose, f64)>, f64) = if params.fit_style {
        let starts: Vec<Pose> = fitted.iter().map(|(p, _)| *p).collect();
        let (poses, _, sum) = refine_with_style(&refs, &starts, &bests, &fine, params, &started)?;
        let polished = poses
            .into_iter()
            .zip(&objectives)
            .map(|(p, o)| o.pose_residual(&p).map(|r| (p, r)))
            .collect::<Result<_, _>>()?;
        (polished, sum)
    } else {
        let polished: Vec<(Pose, f64)> = in_parallel(
            threads,
            objectives.len(),
            |i| refine(&objectives[i], &fitted[i].0, &fine, params, &started, false),
            &mut |_| {},
        )?;
        let sum = polished.iter().zip(&bests).map(|((_, r), b)| r / b).sum();
        (polished, sum)
    };
    let mut summed_with = summed.clone();
    summed_with.push((u, final_sum));
    summed_with.sort_by(|x, y| x.0.total_cmp(&y.0));
    // The interval of the sum: within the tolerance of each sketch's, summed.
    let fov = determination(&summed_with, params.fov_tolerance);
    let fov_y_deg = u_to_fov(u);
    let mut fits = Vec::with_capacity(ones.len());
    for (one, (objective, (pose, residual))) in
        ones.into_iter().zip(objectives.iter().zip(polished))
    {
        let camera =
            pose.camera(objective.image, &objective.subject).map_err(|_| FitError::NoContours)?;
        let mut fit = one.fit;
        fit.confidence = confidence(residual, one.runner_up, params.truncation_norm);
        fit.warnings = fit_warnings(&pose, fit.confidence, Some(&fov), params);
        fit.camera = camera;
        fit.residual = residual;
        fit.fov = Some(fov.clone());
        fit.seconds = started.elapsed().as_secs_f64();
        fits.push(fit);
    }
    let warnings = fits
        .first()
        .map(|f| {
            f.warnings.iter().filter(|w| w.code != Warning::LOW_FIT_CONFIDENCE).cloned().collect()
        })
        .unwrap_or_default();
    progress(1.0);
    Ok(JointFit { fits, fov_y_deg: Some(fov_y_deg), fov: Some(fov), warnings })
}

/// `u = ln tan(fov/2)`: the dolly-zoom family's coordinate (a step in `u` multiplies the
/// focal length), and back.
fn fov_to_u(fov_y_deg: f64) -> f64 {
    (0.5 * fov_y_deg.to_radians()).tan().ln()
}

fn u_to_fov(u: f64) -> f64 {
    (2.0 * u.exp().atan()).to_degrees()
}

/// The pose re-fitted at each of [`FitParams::fov_profile_points`] fields of view spread
/// evenly in `u` over the range, from `best` moved along the dolly-zoom family (the
/// object's image centre and scale kept): `(u, pose, residual)` by `u`.
fn fov_profile(
    objective: &Objective,
    best: &Pose,
    params: &FitParams,
    started: &Instant,
    threads: usize,
    progress: &mut dyn FnMut(f64),
) -> Result<Vec<(f64, Pose, f64)>, Cancelled> {
    let [lo, hi] = params.fov_range_deg.map(fov_to_u);
    let n = params.fov_profile_points;
    let grid: Vec<f64> = (0..n).map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64).collect();
    in_parallel(
        threads,
        n,
        |i| profile_point(objective, best, grid[i], params, started),
        &mut |done| progress(done as f64 / n as f64),
    )
}

/// One point of the dolly-zoom family: `best` at the field of view `u`, its pose re-fitted.
fn profile_point(
    objective: &Objective,
    best: &Pose,
    u: f64,
    params: &FitParams,
    started: &Instant,
) -> Result<(f64, Pose, f64), Cancelled> {
    let start = Pose { lens: Lens::Perspective { fov_y_deg: u_to_fov(u) }, ..*best };
    let rounds = [(0.3, params.fov_profile_evaluations)];
    let (pose, residual) = refine(objective, &start, &rounds, params, started, false)?;
    Ok((u, pose, residual))
}

/// The interval of fields of view whose residual is within `tolerance` above the best of
/// `points` (`(u, residual)` by `u`), crossings interpolated linearly in `u`.
fn determination(points: &[(f64, f64)], tolerance: f64) -> FovDetermination {
    let profile = points.iter().map(|&(u, r)| [u_to_fov(u), r]).collect();
    let Some(k) = (0..points.len()).min_by(|&a, &b| points[a].1.total_cmp(&points[b].1)) else {
        return FovDetermination { interval_deg: [f64::NAN; 2], profile };
    };
    let limit = points[k].1 * (1.0 + tolerance);
    let crossing = |inside: (f64, f64), outside: (f64, f64)| {
        let t = ((limit - inside.1) / (outside.1 - inside.1)).clamp(0.0, 1.0);
        inside.0 + t * (outside.0 - inside.0)
    };
    let mut low = points[0].0;
    for i in (0..k).rev() {
        if points[i].1 > limit {
            low = crossing(points[i + 1], points[i]);
            break;
        }
    }
    let mut high = points[points.len() - 1].0;
    for i in k + 1..points.len() {
        if points[i].1 > limit {
            high = crossing(points[i - 1], points[i]);
            break;
        }
    }
    FovDetermination { interval_deg: [u_to_fov(low), u_to_fov(high)], profile }
}

/// What a fit's numbers say not to trust ([`FitParams::low_confidence`],
/// [`FitParams::fov_spread_warning`]).
fn fit_warnings(
    pose: &Pose,
    confidence: f64,
    fov: Option<&FovDetermination>,
    params: &FitParams,
) -> Vec<Warning> {
    let mut warnings = Vec::new();
    if confidence < params.low_confidence {
        warnings.push(Warning::new(
            Warning::LOW_FIT_CONFIDENCE,
            format!(
                "the camera fit's confidence is {confidence:.2}, below {:.2}: another view fits \
                 nearly as well, or the drawing does not match this mesh",
                params.low_confidence
            ),
        ));
    }
    if let (Lens::Perspective { fov_y_deg }, true) = (pose.lens, params.fits_fov()) {
        let [lo, hi] = params.fov_range_deg;
        if fov_y_deg <= lo + 0.5 || fov_y_deg >= hi - 0.5 {
            warnings.push(Warning::new(
                Warning::FOV_AT_BOUND,
                format!(
                    "the fitted field of view {fov_y_deg:.1}° is at a bound of the range searched \
                     ({lo:.0}°–{hi:.0}°)"
                ),
            ));
        }
        if let Some([a, b]) = fov.map(|f| f.interval_deg) {
            let spread = params.fov_spread_warning;
            if a < fov_y_deg * (1.0 - spread) || b > fov_y_deg * (1.0 + spread) {
                warnings.push(Warning::new(
                    Warning::FOV_POORLY_DETERMINED,
                    format!(
                        "the sketch fits nearly as well with a field of view anywhere from \
                         {a:.0}° to {b:.0}° (fitted {fov_y_deg:.1}°), so it does not tell how \
                         strong the perspective is: give the field of view, or a second sketch \
                         from another view"
                    ),
                ));
            }
        }
    }
    warnings
}

/// 0–1: how low the residual is against the truncation (a residual of half the truncation
/// is no fit at all), times how clearly it beats the best distinct other view (a mirror view
/// within 5% leaves little confidence in either).
fn confidence(residual: f64, runner_up: Option<f64>, truncation_norm: f64) -> f64 {
    let quality = (1.0 - residual / (0.5 * truncation_norm)).clamp(0.0, 1.0);
    let margin = match runner_up {
        Some(r) if residual > 0.0 => 1.0 - (-(r / residual - 1.0).max(0.0) / 0.15).exp(),
        _ => 1.0,
    };
    quality * margin
}

/// Nelder–Mead on the exact objective from `start`: rotation (3, camera frame), the centre's
/// image position and the scale, and the field of view (perspective), in `rounds` (each
/// from the previous one's best, its steps scaled by the round's factor, with at most its
/// number of evaluations).
fn refine(
    objective: &Objective,
    start: &Pose,
    rounds: &[(f64, usize)],
    params: &FitParams,
    started: &Instant,
    fit_fov: bool,
) -> Result<(Pose, f64), Cancelled> {
    refine_styled(objective, start, rounds, params, started, fit_fov, Style::NONE)
}

/// [`refine`] with the pose drawn through `style`.
fn refine_styled(
    objective: &Objective,
    start: &Pose,
    rounds: &[(f64, usize)],
    params: &FitParams,
    started: &Instant,
    fit_fov: bool,
    style: Style,
) -> Result<(Pose, f64), Cancelled> {
    let diag = objective.image.diag_px();
    let [fov_lo, fov_hi] = params.fov_range_deg;
    let pose_at = |base: &Pose, x: &[f64]| -> (Pose, f64) {
        let turn = DQuat::from_scaled_axis(DVec3::new(x[0], x[1], x[2]));
        let mut pose = Pose {
            rotation: (turn * base.rotation).normalize(),
            center_px: base.center_px + DVec2::new(x[3], x[4]) * diag,
            scale_px: base.scale_px * x[5].exp(),
            lens: base.lens,
        };
        let mut penalty = 0.0;
        if let (Lens::Perspective { fov_y_deg }, Some(&t)) = (base.lens, x.get(6)) {
            let half = (0.5 * fov_y_deg.to_radians()).tan().ln() + t;
            let wanted = (2.0 * half.exp().atan()).to_degrees();
            let fov = wanted.clamp(fov_lo, fov_hi);
            penalty = 1e-3 * (wanted / fov).ln().abs();
            pose.lens = Lens::Perspective { fov_y_deg: fov };
        }
        (pose, penalty)
    };
    let dims = match start.lens {
        Lens::Perspective { .. } if fit_fov => 7,
        _ => 6,
    };
    let used = Cell::new(0usize);
    let mut base = *start;
    let mut best = objective.pose_residual_styled(&base, style)?;
    for &(factor, evaluations) in rounds {
        let limit = used.get() + evaluations;
        let f = |x: &[f64]| -> Result<f64, Stop> {
            if used.get() >= limit {
                return Err(Stop::Evaluations);
            }
            if started.elapsed().as_secs_f64() > params.max_seconds {
                return Err(Stop::Time);
            }
            used.set(used.get() + 1);
            let (pose, penalty) = pose_at(&base, x);
            objective
                .pose_residual_styled(&pose, style)
                .map(|r| r + penalty)
                .map_err(Stop::Cancelled)
        };
        let steps = [0.05, 0.05, 0.05, 0.01, 0.01, 0.05, 0.3].map(|s| s * factor);
        let (x, value) = minimize(&f, &vec![0.0; dims], &steps[..dims], 10_000)?;
        if value < best {
            best = value;
            base = pose_at(&base, &x).0;
        }
    }
    Ok((base, objective.pose_residual_styled(&base, style)?))
}

/// The style that best explains the sketches' strokes with their poses fixed, from
/// `start`: Nelder–Mead over `g` on the sum of the residuals, each over `bests` (the
/// contours drawn once per pose: a style only moves them in the image).
fn fit_style(
    objectives: &[&Objective],
    poses: &[Pose],
    bests: &[f64],
    start: Style,
) -> Result<(Style, f64), Cancelled> {
    let drawn: Vec<Vec<Vec<(DVec2, DVec3)>>> =
        objectives.iter().zip(poses).map(|(o, p)| o.drawn(p)).collect::<Result<_, _>>()?;
    let f = |x: &[f64]| -> Result<f64, Stop> {
        let g = start.0 + DVec3::new(x[0], x[1], x[2]);
        // Beyond |g| = 1 a scale reaches zero inside the object: no artist draws that.
        let penalty = (g.length() - 1.0).max(0.0);
        let style = Style(g);
        let sum: f64 = objectives
            .iter()
            .zip(&drawn)
            .zip(bests)
            .map(|((o, d), b)| o.styled_residual(d, style) / b)
            .sum();
        Ok(sum + penalty)
    };
    let (x, value) = minimize(&f, &[0.0; 3], &[0.05; 3], STYLE_ITERATIONS)?;
    Ok((Style(start.0 + DVec3::new(x[0], x[1], x[2])), value))
}

/// Poses and a shared style fitted in turn at a fixed field of view (the poses' lens):
/// the style for the poses, the poses through it, the style again. Returns the poses, the
/// style, and the sum of the residuals over `bests`.
fn refine_with_style(
    objectives: &[&Objective],
    poses: &[Pose],
    bests: &[f64],
    rounds: &[(f64, usize)],
    params: &FitParams,
    started: &Instant,
) -> Result<(Vec<Pose>, Style, f64), Cancelled> {
    let (style, _) = fit_style(objectives, poses, bests, Style::NONE)?;
    let threads = params.worker_threads();
    let refined = in_parallel(
        threads,
        objectives.len(),
        |i| refine_styled(objectives[i], &poses[i], rounds, params, started, false, style),
        &mut |_| {},
    )?;
    let poses: Vec<Pose> = refined.into_iter().map(|(p, _)| p).collect();
    let (style, sum) = fit_style(objectives, &poses, bests, style)?;
    Ok((poses, style, sum))
}

/// The fit's residual of `camera` for `sketch` (symmetric truncated chamfer / diagonal, the
/// contours drawn at [`FitParams::sample_spacing_norm`]): what [`fit_camera`] minimizes, so a
/// benchmark can compare a fitted camera with the true one.
pub fn residual(
    surface: &Surface,
    sketch: &Sketch,
    camera: &Camera,
    params: &FitParams,
    cancel: &CancelFlag,
) -> Result<f64, FitError> {
    params.check()?;
    let objective = Objective::new(surface, surface, sketch, camera.image, params, cancel);
    Ok(objective.residual(camera)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A budget that runs out while the first simplex is evaluated ends the search with the
    /// best point seen (the solver's start would have panicked on it); a cancellation there
    /// is a cancellation.
    #[test]
    fn a_stop_during_the_first_simplex_ends_the_search() {
        let calls = Cell::new(0);
        let f = |x: &[f64]| {
            calls.set(calls.get() + 1);
            if calls.get() > 2 { Err(Stop::Time) } else { Ok(x.iter().map(|v| v * v).sum()) }
        };
        let (x, value) = minimize(&f, &[1.0, 1.0], &[0.5, 0.5], 50).unwrap();
        assert_eq!((x, value), (vec![1.0, 1.0], 2.0), "the start and the step: the start wins");
        let cancelled = |_: &[f64]| Err(Stop::Cancelled(Cancelled));
        assert!(minimize(&cancelled, &[0.0], &[1.0], 50).is_err());
        // Unstopped, the solver runs on from the evaluated simplex.
        let bowl = |x: &[f64]| Ok((x[0] - 3.0).powi(2));
        let (x, _) = minimize(&bowl, &[0.0], &[1.0], 200).unwrap();
        assert!((x[0] - 3.0).abs() < 1e-3, "{x:?}");
    }

    /// The interval is where the profile stays within the tolerance of its lowest point,
    /// crossings interpolated in `u`; a profile that never rises reaches the range's bounds.
    #[test]
    fn the_field_of_view_interval_is_where_the_profile_stays_within_the_tolerance() {
        let u: Vec<f64> = [20.0, 30.0, 40.0, 50.0, 60.0].map(fov_to_u).to_vec();
        let residuals = [2.0, 1.04, 1.0, 1.1, 3.0];
        let points: Vec<(f64, f64)> = u.iter().copied().zip(residuals).collect();
        let d = determination(&points, 0.05);
        let [lo, hi] = d.interval_deg;
        // Left: 1.04 is inside, 2.0 out: the crossing at 1.05 is just left of 30°.
        assert!(lo < 30.0 && lo > 29.0, "{lo}");
        // Right: 1.1 is out already: halfway from 40° to 50° in u.
        let expected = u_to_fov(0.5 * (u[2] + u[3]));
        assert!((hi - expected).abs() < 1e-9, "{hi} vs {expected}");
        assert_eq!(d.profile.len(), 5);
        assert!((d.profile[0][0] - 20.0).abs() < 1e-9);
        let flat: Vec<(f64, f64)> = u.iter().map(|&u| (u, 1.0)).collect();
        let d = determination(&flat, 0.05);
        assert!((d.interval_deg[0] - 20.0).abs() < 1e-9 && (d.interval_deg[1] - 60.0).abs() < 1e-9);
    }

    #[test]
    fn u_is_the_log_of_the_half_angle_tangent() {
        for fov in [10.0, 35.0, 80.0] {
            assert!((u_to_fov(fov_to_u(fov)) - fov).abs() < 1e-9);
        }
        // A step in u scales the focal length: the dolly zoom's coordinate.
        let f = |fov: f64| 1.0 / (0.5 * f64::to_radians(fov)).tan();
        let (a, b) = (u_to_fov(-1.0), u_to_fov(-1.0 + 2f64.ln()));
        assert!((f(a) / f(b) - 2.0).abs() < 1e-9);
    }
}
