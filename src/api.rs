//! The operations the CLI and the HTTP service share, on bytes and parsed values rather than
//! files or requests: check a view's parameters, render a model's view, validate a training
//! configuration, train a model into `.hpm` bytes. One piece of code for each, so the two
//! front ends cannot drift apart. Errors are typed; each front end maps them once (exit
//! codes, HTTP statuses).

use std::ops::ControlFlow;

use glam::DVec2;

use crate::cancel::{CancelFlag, Cancelled};
use crate::learning::cost::estimate_training_cost;

use crate::geometry::contours::{ContourError, ContourParams, Contours, extract_contours};
use crate::geometry::fitting::{CameraFit, FitError, JointFit};
use crate::io::camera::{Camera, CameraError, ImageSize, ProjectionKind};
use crate::io::mesh::{MeshError, MeshLimits, Normalization, UpAxis, parse_obj};
use crate::io::picture::{PictureError, svg_to_png};
use crate::io::sketch::{Sketch, SketchError, SketchLimits, parse_sketch_sniffed};
use crate::learning::camera_refinement::CameraFreedom;
use crate::learning::cost::{TrainingCost, estimate_training_cost_of};
use crate::learning::model_file::{ModelError, read_model, write_model};
use crate::learning::pipeline::{PairInput, TrainedModel, train_from_pairs};
use crate::learning::train::{Progress, TrainError};
// The library's vocabulary the service and the CLI use: they reach the layers below only
// through this module (tests/architecture.rs holds the service to it).
pub use crate::geometry::fitting::{CameraFitJson, FitParams, InitialView};
pub use crate::geometry::surface::{Surface, SurfaceParams};
pub use crate::learning::cost::TrainingBudget;
pub use crate::learning::model::DeviationModel;
pub use crate::learning::model_file::{ModelMetadata, sha256_hex};
pub use crate::learning::pipeline::TrainConfig;
pub use crate::learning::train::LossTerms;
use crate::render::bounds::split_unbounded;
use crate::render::drawing::{
    RenderLayers, contours_json, contours_svg, deviated_json, deviated_svg,
};
use crate::render::regularize::{
    RegularizeParams, curves_only, regularize, regularize_with_kept_ranges,
};
use crate::warning::Warning;

/// Largest accepted view offset, degrees (a full turn either way).
pub const MAX_ANGLE_DEG: f64 = 360.0;

/// Bounds on a training configuration, so one request cannot occupy a worker for days or
/// exhaust memory: Adam iterations in all stages together…
pub const MAX_TOTAL_ITERATIONS: usize = 100_000;
/// …units per hidden layer and hidden layers (the learning layer's bounds, which model
/// files are held to as well)…
pub use crate::learning::mlp::{MAX_HIDDEN_LAYERS, MAX_MLP_WIDTH};
/// …smoothness or depth pairs sampled per iteration…
pub const MAX_SAMPLED_PAIRS: usize = 100_000;
/// …and rotated views in all augmentation rounds together.
pub const MAX_AUGMENTED_VIEWS: usize = 400;

/// What kind of failure an [`ApiError`] is: the one classification the front ends read,
/// the service for its status and the CLI for its exit code. The line between the first
/// two: a parameter says how to do the work, a document (mesh, sketch, camera,
/// configuration, model file) is what the work is done on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// A parameter is out of range or not one of the names it may be: an angle, a layer
    /// list, a projection, a field of view, a placement (the service's 400; exit code 2).
    Request,
    /// A document is invalid or cannot serve: a broken mesh, sketch, camera, configuration
    /// or model file, no stroke that matches, a fit refused, a training over the budget
    /// (422; exit code 2).
    Invalid,
    /// An input over its size limit (413; exit 2).
    TooLarge,
    /// The work was stopped from outside: a shutdown, a cancelled job (503; exit 1).
    Cancelled,
    /// This program or the machine failed (500; exit 1).
    Internal,
}

impl ErrorKind {
    /// True when the caller's input is at fault (not this program or the machine).
    pub fn is_bad_input(self) -> bool {
        matches!(self, Self::Request | Self::Invalid | Self::TooLarge)
    }
}

/// Why an operation failed; [`ApiError::kind`] says what kind of failure it is.
#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    /// A view offset that is not a finite angle within [`MAX_ANGLE_DEG`].
    #[error("{name} {value:?}: must be a finite angle within ±{MAX_ANGLE_DEG} degrees")]
    Angle {
        /// The parameter, as the caller names it (`azimuth_deg`, `--azimuth`).
        name: String,
        /// The value given, degrees.
        value: f64,
    },
    /// A layer list that does not parse.
    #[error("layers `{text}`: {reason}")]
    Layers {
        /// The list as given.
        text: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The `sketch` layer was asked for, and the render has no sketch.
    #[error(
        "layers: the `sketch` layer needs the artist's sketch, and there is none for this view \
         (only models trained with their sketch have one, in their training camera)"
    )]
    NoSketch,
    /// The mesh was rejected.
    #[error("mesh: {0}")]
    Mesh(#[from] MeshError),
    /// The sketch was rejected (never [`SketchError::Cancelled`]: that is
    /// [`ApiError::Cancelled`]).
    #[error("sketch: {0}")]
    Sketch(SketchError),
    /// The camera was rejected.
    #[error("camera: {0}")]
    Camera(#[from] CameraError),
    /// The training configuration does not parse or is out of bounds.
    #[error("config: {0}")]
    Config(String),
    /// The training's estimated cost is over the budget; the message gives the estimate
    /// and names the fields that drive it.
    #[error("config: {0}")]
    TrainingBudget(String),
    /// A model file could not be read.
    #[error("{0}")]
    Model(#[from] ModelError),
    /// A model file's embedded training mesh does not parse.
    #[error("embedded mesh: {0}")]
    EmbeddedMesh(MeshError),
    /// A model file's training camera does not parse.
    #[error("training camera: {0}")]
    TrainingCamera(CameraError),
    /// A model file's embedded training sketch does not parse, or is not in the training
    /// camera's image.
    #[error("embedded sketch: {0}")]
    EmbeddedSketch(SketchError),
    /// The view would take more contour samples than the budget (a camera zoomed in far, an
    /// object right in front of the eye). Never [`ContourError::Cancelled`]: that is
    /// [`ApiError::Cancelled`].
    #[error("view: {0}")]
    Contours(ContourError),
    /// A camera could not be fitted to the sketch (never [`FitError::Cancelled`]: that is
    /// [`ApiError::Cancelled`]).
    #[error("camera fit: {0}")]
    Fit(FitError),
    /// A camera fit needs the sketch's image size, and neither the sketch nor the request
    /// gives one.
    #[error(
        "the sketch does not say its image size (DifferSketching JSON, an SVG without width, \
         height or viewBox): give it (`--image WIDTHxHEIGHT`, the `image` field)"
    )]
    NoImageSize,
    /// A request parameter is out of range (the message names it).
    #[error("{0}")]
    Parameter(String),
    /// A fitted camera's confidence is below the minimum the caller asked for
    /// (`--min-fit-confidence`, `min_fit_confidence`): refused rather than trained on.
    #[error(
        "the camera fit's confidence {confidence:.2} is below the minimum {minimum:.2} asked for \
         (sketch {sketch}); is this the mesh that was drawn? {warnings}"
    )]
    LowFitConfidence {
        /// The fit's confidence.
        confidence: f64,
        /// The minimum asked for.
        minimum: f64,
        /// Which sketch (1-based).
        sketch: usize,
        /// The fit's warnings, as sentences.
        warnings: String,
    },
    /// Matching found no stroke for any contour sample: nothing to learn from.
    #[error("no stroke matches any contour of the mesh in this camera; is the camera right?")]
    NoTargets,
    /// The work was stopped from outside: training by its progress callback, a render by
    /// its [`CancelFlag`].
    #[error("the work was cancelled")]
    Cancelled,
    /// Training failed (libtorch, divergence).
    #[error("training failed: {0}")]
    Train(TrainError),
    /// Output could not be encoded as JSON.
    #[error("cannot encode the output: {0}")]
    Encode(#[from] serde_json::Error),
    /// A trained model could not be written as `.hpm` bytes.
    #[error("cannot write the model: {0}")]
    ModelWrite(ModelError),
    /// A drawing could not be made a picture (its document or the encoder failed: a
    /// program error; a picture too large is [`ApiError::Parameter`]).
    #[error("PNG render: {0}")]
    Picture(PictureError),
}

impl ApiError {
    /// What kind of failure this is.
    pub fn kind(&self) -> ErrorKind {
        match self {
            ApiError::Mesh(MeshError::TooLarge { .. })
            | ApiError::Sketch(SketchError::TooLarge { .. } | SketchError::RasterTooLarge { .. }) => {
                ErrorKind::TooLarge
            }
            ApiError::Cancelled => ErrorKind::Cancelled,
            ApiError::Train(_)
            | ApiError::Encode(_)
            | ApiError::ModelWrite(_)
            | ApiError::Picture(_) => ErrorKind::Internal,
            ApiError::Angle { .. } | ApiError::Layers { .. } | ApiError::Parameter(_) => {
                ErrorKind::Request
            }
            ApiError::NoSketch
            | ApiError::Mesh(_)
            | ApiError::Sketch(_)
            | ApiError::Camera(_)
            | ApiError::Config(_)
            | ApiError::TrainingBudget(_)
            | ApiError::Model(_)
            | ApiError::EmbeddedMesh(_)
            | ApiError::TrainingCamera(_)
            | ApiError::EmbeddedSketch(_)
            | ApiError::Contours(_)
            | ApiError::Fit(_)
            | ApiError::NoImageSize
            | ApiError::LowFitConfidence { .. }
            | ApiError::NoTargets => ErrorKind::Invalid,
        }
    }
}

impl From<Cancelled> for ApiError {
    fn from(_: Cancelled) -> Self {
        ApiError::Cancelled
    }
}

impl From<SketchError> for ApiError {
    fn from(e: SketchError) -> Self {
        match e {
            SketchError::Cancelled(_) => ApiError::Cancelled,
            other => ApiError::Sketch(other),
        }
    }
}

impl From<ContourError> for ApiError {
    fn from(e: ContourError) -> Self {
        match e {
            ContourError::Cancelled(_) => ApiError::Cancelled,
            other => ApiError::Contours(other),
        }
    }
}

impl From<FitError> for ApiError {
    fn from(e: FitError) -> Self {
        match e {
            FitError::Cancelled(_) => ApiError::Cancelled,
            other => ApiError::Fit(other),
        }
    }
}

impl From<TrainError> for ApiError {
    fn from(e: TrainError) -> Self {
        match e {
            TrainError::NoTargets => ApiError::NoTargets,
            TrainError::Cancelled => ApiError::Cancelled,
            TrainError::Contours(e) => e.into(),
            other => ApiError::Train(other),
        }
    }
}

/// A view offset must be a finite angle within a full turn.
pub fn check_angle(name: &str, value: f64) -> Result<f64, ApiError> {
    if value.is_finite() && value.abs() <= MAX_ANGLE_DEG {
        Ok(value)
    } else {
        Err(ApiError::Angle { name: name.to_string(), value })
    }
}

/// Parses a `layers` list (`deviated,analytic,sketch`).
pub fn parse_layers(text: &str) -> Result<RenderLayers, ApiError> {
    RenderLayers::parse(text).map_err(|reason| ApiError::Layers { text: text.to_string(), reason })
}

/// What a drawing is written as: a render here and in the service, and every drawing the
/// CLI writes (chosen there by the `--out` extension).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RenderFormat {
    /// An SVG document (SPEC §8 colours and layers).
    Svg,
    /// The SPEC §4/§8 JSON: curves with image and 3D points.
    Json,
}

/// The sizes a PNG render is drawn at, relative to the camera's image: the service's `scale`
/// and the CLI's `--scale`.
pub const PNG_SCALES: std::ops::RangeInclusive<f64> = 0.25..=4.0;

/// The largest PNG render, pixels (4096², 64 MiB of pixmap while it is drawn).
pub const MAX_PNG_PIXELS: u64 = 1 << 24;

/// A PNG render's scale (`name` as the caller calls it) must be within [`PNG_SCALES`].
pub fn check_png_scale(name: &str, scale: f64) -> Result<f32, ApiError> {
    if PNG_SCALES.contains(&scale) {
        Ok(scale as f32)
    } else {
        Err(ApiError::Parameter(format!(
            "{name} {scale}: must be within {}–{} (the picture's size relative to the camera's \
             image)",
            PNG_SCALES.start(),
            PNG_SCALES.end()
        )))
    }
}

/// A render's SVG drawn as a PNG picture on white, `scale` ([`check_png_scale`], named
/// `name`) times its size, at most [`MAX_PNG_PIXELS`].
pub fn render_png(svg: &str, scale: f32, name: &str) -> Result<Vec<u8>, ApiError> {
    svg_to_png(svg, scale, MAX_PNG_PIXELS).map_err(|e| match e {
        PictureError::Size { .. } => ApiError::Parameter(format!("{name} {scale}: {e}")),
        other => ApiError::Picture(other),
    })
}

/// Where a render puts the mesh it draws in the model's training world (issue 12): the
/// training camera only frames the training mesh, and another file is modelled at its own
/// scale and origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Placement {
    /// Where the training mesh was (the default): the mesh's normalized frame mapped onto
    /// the training mesh's (bounding-box centre and largest half-extent), turned first by
    /// `yaw_deg` about the vertical (y) and then by `pitch_deg` about x, for files that face
    /// another way.
    Training {
        /// Turn about y, degrees.
        yaw_deg: f64,
        /// Turn about x, degrees.
        pitch_deg: f64,
    },
    /// The file's own coordinates, as they are.
    File,
}

impl Default for Placement {
    fn default() -> Self {
        Placement::Training { yaw_deg: 0.0, pitch_deg: 0.0 }
    }
}

impl Placement {
    /// From a render's `placement` (`training` or `file`) and `turn_deg` (`yaw` or
    /// `yaw,pitch`, only with `training`) parameters, named as the caller names them.
    pub fn parse(
        placement: Option<&str>,
        turn: Option<&str>,
        names: [&str; 2],
    ) -> Result<Self, ApiError> {
        let [placement_name, turn_name] = names;
        let turn = match turn {
            None => None,
            Some(text) => {
                let angles: Vec<f64> = text
                    .split(',')
                    .map(|a| a.trim().parse::<f64>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| {
                        ApiError::Parameter(format!(
                            "{turn_name} `{text}`: must be yaw or yaw,pitch in degrees"
                        ))
                    })?;
                match *angles.as_slice() {
                    [yaw] => Some((check_angle(turn_name, yaw)?, 0.0)),
                    [yaw, pitch] => {
                        Some((check_angle(turn_name, yaw)?, check_angle(turn_name, pitch)?))
                    }
                    _ => {
                        return Err(ApiError::Parameter(format!(
                            "{turn_name} `{text}`: must be yaw or yaw,pitch in degrees"
                        )));
                    }
                }
            }
        };
        match placement.map(str::trim) {
            None | Some("training") => {
                let (yaw_deg, pitch_deg) = turn.unwrap_or((0.0, 0.0));
                Ok(Placement::Training { yaw_deg, pitch_deg })
            }
            Some("file") if turn.is_none() => Ok(Placement::File),
            Some("file") => Err(ApiError::Parameter(format!(
                "{turn_name} turns a mesh placed where the training mesh was; with \
                 {placement_name} file the file's coordinates are kept as they are"
            ))),
            Some(other) => Err(ApiError::Parameter(format!(
                "{placement_name} `{other}`: must be training or file"
            ))),
        }
    }

    /// The map from the drawn mesh's file coordinates (normalized by `drawn`, its up axis
    /// `drawn_up`) to the training world (normalized by `training`, up `training_up`), seen
    /// by `camera`: the drawn mesh stood upright (its up axis turned onto the training
    /// mesh's, by the shortest turn: a Z-up file's −y front faces where a Y-up file's +z
    /// does), then turned by `yaw_deg` about that up axis and tipped by `pitch_deg` about the
    /// horizontal axis perpendicular to the camera's line of sight (positive: its front
    /// down, as a positive elevation tips it).
    pub fn matrix(
        &self,
        drawn: &Normalization,
        drawn_up: UpAxis,
        training: &Normalization,
        training_up: UpAxis,
        camera: &Camera,
    ) -> glam::DMat4 {
        use glam::{DMat4, DQuat, DVec3};
        match *self {
            Placement::File => DMat4::IDENTITY,
            Placement::Training { yaw_deg, pitch_deg } => {
                let up = training_up.vector();
                let upright = DQuat::from_rotation_arc(drawn_up.vector(), up);
                let pitch_axis = camera.horizontal_axis(training.center(), up);
                let turn = DMat4::from_axis_angle(pitch_axis, pitch_deg.to_radians())
                    * DMat4::from_axis_angle(up, yaw_deg.to_radians())
                    * DMat4::from_quat(upright);
                DMat4::from_translation(training.center())
                    * DMat4::from_scale(DVec3::splat(training.half_extent))
                    * turn
                    * DMat4::from_scale(DVec3::splat(1.0 / drawn.half_extent))
                    * DMat4::from_translation(-drawn.center())
            }
        }
    }
}

/// One view of a mesh drawn by a model: the camera (view offsets relative to it), which
/// layers, and which format.
pub struct ViewRequest<'a> {
    /// The camera the view offsets turn the object in.
    pub camera: &'a Camera,
    /// Turn of the object about its up axis, degrees ([`check_angle`];
    /// [`Camera::with_view_offset`]).
    pub azimuth_deg: f64,
    /// Tip of the object about the horizontal axis across the line of sight, degrees.
    pub elevation_deg: f64,
    /// Which layers an SVG draws.
    pub layers: RenderLayers,
    /// SVG or JSON.
    pub format: RenderFormat,
    /// The artist's strokes, for the `sketch` layer (in the camera's image).
    pub sketch: Option<&'a Sketch>,
    /// Where the drawn mesh is put in the training world.
    pub placement: Placement,
    /// The training mesh's normalization (the model's metadata): the frame `D(p̂)` lives in.
    pub training: &'a Normalization,
    /// The training mesh's up axis (the model's metadata): what the view turns about. The
    /// drawn mesh's own is its `Mesh::up`.
    pub training_up: UpAxis,
}

/// Renders `surface`, placed in the training world ([`Placement`]) and seen by the
/// request's camera (rotated by its offsets about the placed mesh's centre), with `model`'s
/// deviation, cut where it leaves the picture ([`crate::render::bounds`]) and regularized:
/// SVG or the SPEC §8 JSON, `points3d` in the drawn file's coordinates.
pub fn render_view(
    model: &DeviationModel,
    surface: &Surface,
    view: &ViewRequest,
    cancel: &CancelFlag,
) -> Result<String, ApiError> {
    render_view_with(surface, view, cancel, |contours, camera, normalization| {
        model.deviate_bounded(contours, camera, normalization)
    })
}

/// [`render_view`] with the deviation given as a function (`DeviationModel::deviate`), so a
/// caller sharing one model between threads can lock it for just that call. Stops with
/// [`ApiError::Cancelled`] soon after `cancel` is raised.
pub fn render_view_with(
    surface: &Surface,
    view: &ViewRequest,
    cancel: &CancelFlag,
    deviate: impl FnOnce(&Contours, &Camera, &Normalization) -> Vec<Vec<Option<DVec2>>>,
) -> Result<String, ApiError> {
    check_angle("azimuth_deg", view.azimuth_deg)?;
    check_angle("elevation_deg", view.elevation_deg)?;
    let strokes: Option<Vec<Vec<DVec2>>> = match (view.sketch, view.layers.sketch) {
        (Some(sketch), true) => Some(sketch.strokes.iter().map(|s| s.points_px.clone()).collect()),
        (None, true) => return Err(ApiError::NoSketch),
        (_, false) => None,
    };
    // The training world: the camera turns about the placed mesh's centre, and `D` is
    // evaluated where the mesh sits in the training mesh's frame.
    let placement = view.placement.matrix(
        &surface.mesh.normalization,
        surface.mesh.up,
        view.training,
        view.training_up,
        view.camera,
    );
    let pivot = placement.transform_point3(surface.mesh.normalization.center());
    // A mesh placed where the training mesh was stands on its up axis; one kept in its
    // file's coordinates turns about its own.
    let up = match view.placement {
        Placement::Training { .. } => view.training_up,
        Placement::File => surface.mesh.up,
    };
    let camera =
        view.camera.with_view_offset(view.azimuth_deg, view.elevation_deg, pivot, up.vector());
    let drawing_camera = camera.with_model_transform(placement);
    let contours: Contours =
        extract_contours(surface, &drawing_camera, &ContourParams::default(), cancel)?;
    cancel.check()?;
    let placed = contours.transformed(placement);
    let (contours, bounded) = split_unbounded(&contours, &deviate(&placed, &camera, view.training));
    cancel.check()?;
    // `render::regularize::render_deviated` with the deviation as a function, so the
    // service can hold a model's lock for the forward pass only.
    let deviated =
        regularize(&contours, &bounded, &RegularizeParams::default(), cancel)?.kept_curves();
    cancel.check()?;
    Ok(match view.format {
        RenderFormat::Svg => {
            deviated_svg(&contours, &curves_only(deviated), strokes.as_deref(), &view.layers)
        }
        RenderFormat::Json => serde_json::to_string_pretty(&deviated_json(&contours, &deviated))?,
    })
}

/// The analytic drawing of `surface` in `camera` with the default contour parameters:
/// [`contours_text`] of its contours. Stops with [`ApiError::Cancelled`] soon after `cancel`
/// is raised.
pub fn analytic_drawing(
    surface: &Surface,
    camera: &Camera,
    format: RenderFormat,
    cancel: &CancelFlag,
) -> Result<String, ApiError> {
    let contours = extract_contours(surface, camera, &ContourParams::default(), cancel)?;
    contours_text(&contours, format)
}

/// An analytic drawing as the CLI's `contours` writes it: SVG, or the SPEC §4 JSON.
pub fn contours_text(contours: &Contours, format: RenderFormat) -> Result<String, ApiError> {
    Ok(match format {
        RenderFormat::Svg => contours_svg(contours),
        RenderFormat::Json => serde_json::to_string_pretty(&contours_json(contours))?,
    })
}

/// Fits the camera that aligns `surface`'s contours with `sketch` ([`crate::geometry::fitting`]):
/// the sketch is placed in `image` when given (scaled to it if its own size differs, as
/// `--rescale-sketch` does), else in its own image; returns the fit and the sketch as it was
/// fitted (in the fitted camera's image, ready to train on).
pub fn fit_camera(
    surface: &Surface,
    sketch: Sketch,
    image: Option<ImageSize>,
    params: &FitParams,
    progress: &mut dyn FnMut(f64),
    cancel: &CancelFlag,
) -> Result<(CameraFit, Sketch), ApiError> {
    let (sketch, image) = sketch_in_image(sketch, image, true)?;
    let fit =
        crate::geometry::fitting::fit_camera(surface, &sketch, image, params, progress, cancel)?;
    Ok((fit, sketch))
}

/// Fits one camera per sketch of `surface` with a shared field of view
/// ([`crate::geometry::fitting::fit_cameras_jointly`]; one sketch is a plain fit), each
/// sketch placed in `image` as [`fit_camera`] places it; refuses a fit whose confidence is
/// below `min_confidence` ([`ApiError::LowFitConfidence`]). Returns the fits and the
/// sketches as fitted.
pub fn fit_cameras(
    surface: &Surface,
    sketches: Vec<Sketch>,
    image: Option<ImageSize>,
    params: &FitParams,
    min_confidence: Option<f64>,
    progress: &mut dyn FnMut(f64),
    cancel: &CancelFlag,
) -> Result<(JointFit, Vec<Sketch>), ApiError> {
    let placed: Vec<(Sketch, ImageSize)> =
        sketches.into_iter().map(|s| sketch_in_image(s, image, true)).collect::<Result<_, _>>()?;
    let refs: Vec<(&Sketch, ImageSize)> = placed.iter().map(|(s, i)| (s, *i)).collect();
    let joint =
        crate::geometry::fitting::fit_cameras_jointly(surface, &refs, params, progress, cancel)?;
    if let Some(minimum) = min_confidence {
        check_fit_confidence(&joint.fits, minimum)?;
    }
    Ok((joint, placed.into_iter().map(|(s, _)| s).collect()))
}

/// [`ApiError::LowFitConfidence`] for the first of `fits` whose confidence is below
/// `minimum`.
pub fn check_fit_confidence(fits: &[CameraFit], minimum: f64) -> Result<(), ApiError> {
    match fits.iter().enumerate().find(|(_, f)| f.confidence < minimum) {
        Some((i, fit)) => Err(ApiError::LowFitConfidence {
            confidence: fit.confidence,
            minimum,
            sketch: i + 1,
            warnings: fit
                .warnings
                .iter()
                .map(|w| w.message.as_str())
                .collect::<Vec<_>>()
                .join("; "),
        }),
        None => Ok(()),
    }
}

/// A field of view given to a fit (`--fov`, `fov_y_deg`), checked: degrees in the range a
/// fit searches and a camera file takes.
pub fn check_fov(name: &str, fov_y_deg: f64) -> Result<f64, ApiError> {
    let [lo, hi] = FitParams::default().fov_range_deg;
    if fov_y_deg.is_finite() && (1.0..=170.0).contains(&fov_y_deg) {
        Ok(fov_y_deg)
    } else {
        Err(ApiError::Parameter(format!(
            "{name} {fov_y_deg}: must be a vertical field of view in degrees, 1–170 (a fit \
             searches {lo:.0}–{hi:.0} when none is given)"
        )))
    }
}

/// A minimum fit confidence (`--min-fit-confidence`, `min_fit_confidence`), checked: 0–1.
pub fn check_min_confidence(name: &str, value: f64) -> Result<f64, ApiError> {
    if (0.0..=1.0).contains(&value) {
        Ok(value)
    } else {
        Err(ApiError::Parameter(format!("{name} {value}: must be a confidence from 0 to 1")))
    }
}

/// The sketch in `image` when given (else in its own image; [`ApiError::NoImageSize`] when
/// it has none): [`Sketch::fit_to_image`], `rescale` as there. Returns it and that image.
pub fn sketch_in_image(
    sketch: Sketch,
    image: Option<ImageSize>,
    rescale: bool,
) -> Result<(Sketch, ImageSize), ApiError> {
    let image = image.or(sketch.image).ok_or(ApiError::NoImageSize)?;
    Ok((sketch.fit_to_image(image, rescale)?, image))
}

/// Parses an image size parameter, `WIDTHxHEIGHT` (`--image`, the `image` field).
pub fn parse_image_size(text: &str) -> Result<ImageSize, ApiError> {
    ImageSize::parse(text).map_err(|e| ApiError::Parameter(e.to_string()))
}

/// Parses a projection's name: `perspective` or `orthographic`.
pub fn parse_projection(name: &str, text: &str) -> Result<ProjectionKind, ApiError> {
    match text.trim() {
        "perspective" => Ok(ProjectionKind::Perspective),
        "orthographic" => Ok(ProjectionKind::Orthographic),
        other => Err(ApiError::Parameter(format!(
            "{name} `{other}`: must be perspective or orthographic"
        ))),
    }
}

/// A training job's camera: given, or fitted to the sketch before training (SPEC §14: a
/// job whose `camera` is absent or `auto`). The store keeps [`TrainingCamera::to_stored`]
/// in the job's camera column; the worker reads it back with [`TrainingCamera::parse`].
#[derive(Debug, Clone)]
pub enum TrainingCamera {
    /// The client's camera JSON.
    Given(Box<Camera>),
    /// Fit one first, so.
    Fitted(CameraFitRequest),
}

/// How a job's camera is to be fitted.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraFitRequest {
    /// The sketch's image (default: the size the sketch gives).
    pub image: Option<ImageSize>,
    /// `perspective` or `orthographic`.
    pub projection: String,
    /// The search's seed.
    pub seed: u64,
    /// The field of view, degrees, when it is known: fixed instead of fitted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fov_y_deg: Option<f64>,
    /// Refuse a fit whose confidence is below this instead of training on it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_fit_confidence: Option<f64>,
}

impl CameraFitRequest {
    /// The search's parameters (the projection and the field of view checked), with a time
    /// budget.
    pub fn params(&self, max_seconds: f64) -> Result<FitParams, ApiError> {
        let projection = parse_projection("projection", &self.projection)?;
        let params = FitParams { projection, seed: self.seed, max_seconds, ..FitParams::default() };
        if let Some(c) = self.min_fit_confidence {
            check_min_confidence("min_fit_confidence", c)?;
        }
        match (self.fov_y_deg, projection) {
            (None, _) => Ok(params),
            (Some(fov), ProjectionKind::Perspective) => {
                Ok(params.with_fixed_fov(check_fov("fov_y_deg", fov)?))
            }
            (Some(fov), ProjectionKind::Orthographic) => Err(ApiError::Parameter(format!(
                "fov_y_deg {fov}: an orthographic camera has no field of view"
            ))),
        }
    }
}

impl TrainingCamera {
    /// Reads a stored job's camera: camera JSON, or `{"fit": CameraFitRequest}`.
    pub fn parse(text: &str) -> Result<Self, ApiError> {
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| ApiError::Camera(CameraError::Json(e)))?;
        match value.get("fit") {
            Some(fit) => serde_json::from_value(fit.clone())
                .map(TrainingCamera::Fitted)
                .map_err(|e| ApiError::Parameter(format!("camera fit: {e}"))),
            None => Ok(TrainingCamera::Given(Box::new(Camera::from_json(&value)?))),
        }
    }

    /// What the store keeps.
    pub fn to_stored(&self) -> String {
        match self {
            TrainingCamera::Given(camera) => camera.to_json().to_string(),
            TrainingCamera::Fitted(fit) => serde_json::json!({ "fit": fit }).to_string(),
        }
    }
}

/// Parses a training configuration (JSON; every field optional) and checks its bounds.
pub fn parse_train_config(bytes: &[u8]) -> Result<TrainConfig, ApiError> {
    let config: TrainConfig =
        serde_json::from_slice(bytes).map_err(|e| ApiError::Config(e.to_string()))?;
    check_train_config(&config)?;
    Ok(config)
}

/// Rejects configurations that would run for days or exhaust memory.
pub fn check_train_config(config: &TrainConfig) -> Result<(), ApiError> {
    let bad = |reason: String| Err(ApiError::Config(reason));
    config.mlp.check().map_err(|reason| ApiError::Config(format!("mlp.{reason}")))?;
    // Parameters whose extremes make contour extraction or matching explode in size.
    let within = |name: &str, value: f64, lo: f64, hi: f64| {
        if (lo..=hi).contains(&value) {
            Ok(())
        } else {
            Err(ApiError::Config(format!("{name} {value:?}: must be in [{lo}, {hi}]")))
        }
    };
    within("contours.sample_spacing_norm", config.contours.sample_spacing_norm, 5e-4, 0.1)?;
    within("contours.min_curve_intervals", config.contours.min_curve_intervals, 0.0, 1e3)?;
    within("matching.radius_norm", config.matching.radius_norm, 1e-4, 1.0)?;
    within("matching.stroke_spacing_factor", config.matching.stroke_spacing_factor, 0.1, 10.0)?;
    within("matching.max_candidates", config.matching.max_candidates as f64, 1.0, 256.0)?;
    within("matching.warp_iterations", config.matching.warp_iterations as f64, 0.0, 10.0)?;
    within("matching.warp_degree", config.matching.warp_degree as f64, 0.0, 4.0)?;
    let refinement = &config.camera_refinement;
    within("camera_refinement.rounds", refinement.rounds as f64, 0.0, 5.0)?;
    within("camera_refinement.learning_rate", refinement.learning_rate, 0.0, 0.1)?;
    within("camera_refinement.fov_learning_rate", refinement.fov_learning_rate, 0.0, 0.1)?;
    let mut stages = vec![("initial".to_string(), config.initial)];
    if config.mlp.has_trained_global() {
        stages.insert(0, ("global".to_string(), config.global));
    }
    if config.augmentation.enabled {
        let mut views = 0f64;
        for (k, round) in config.augmentation.rounds.iter().enumerate() {
            // Count before listing them: a tiny step would list billions.
            if round.step_deg > 0.0 && round.range_deg > 0.0 {
                views += 2.0 * (round.range_deg / round.step_deg).floor();
            }
            if !(views <= MAX_AUGMENTED_VIEWS as f64) {
                return bad(format!(
                    "augmentation: more than {MAX_AUGMENTED_VIEWS} augmented views \
                     (rounds[{k}]: range_deg {}, step_deg {})",
                    round.range_deg, round.step_deg
                ));
            }
            within(
                &format!("augmentation.rounds[{k}].target_confidence"),
                round.target_confidence,
                1e-3,
                1.0,
            )?;
            if let Some(share) = round.original_share
                && !(share > 0.0 && share < 1.0)
            {
                return bad(format!(
                    "augmentation.rounds[{k}].original_share {share:?}: must be in (0, 1), or null"
                ));
            }
            if round.views_per_iteration == Some(0) {
                return bad(format!(
                    "augmentation.rounds[{k}].views_per_iteration 0: must be at least 1, or null"
                ));
            }
            stages.push((format!("augmentation.rounds[{k}].optim"), round.optim));
        }
        within("augmentation.skip_below_norm", config.augmentation.skip_below_norm, 0.0, 1.0)?;
    }
    let mut total = 0usize;
    for (name, optim) in &stages {
        total = total.saturating_add(optim.iterations);
        for (field, value) in
            [("smoothness_pairs", optim.smoothness_pairs), ("depth_pairs", optim.depth_pairs)]
        {
            if value > MAX_SAMPLED_PAIRS {
                return bad(format!("{name}.{field} {value}: must be at most {MAX_SAMPLED_PAIRS}"));
            }
        }
        if !(optim.learning_rate.is_finite() && optim.learning_rate > 0.0) {
            return bad(format!(
                "{name}.learning_rate {}: must be a positive number",
                optim.learning_rate
            ));
        }
        if !(optim.smoothness_sigma > 0.0 && optim.smoothness_sigma.is_finite()) {
            return bad(format!(
                "{name}.smoothness_sigma {}: must be a positive number",
                optim.smoothness_sigma
            ));
        }
        within(&format!("{name}.smoothness_margin_norm"), optim.smoothness_margin_norm, 0.0, 2.0)?;
    }
    if total > MAX_TOTAL_ITERATIONS {
        // Name every stage's share: the default augmentation rounds count too, so
        // `initial.iterations` alone cannot reach the maximum unless they are lowered or off.
        let shares: Vec<String> = stages
            .iter()
            .map(|(name, optim)| format!("{name}.iterations {}", optim.iterations))
            .collect();
        return bad(format!(
            "{total} iterations in all stages ({}), more than {MAX_TOTAL_ITERATIONS}: lower \
             them, or set augmentation.enabled false",
            shares.join(" + ")
        ));
    }
    Ok(())
}

/// Estimates what training `config` on `surface` seen by `camera` will cost
/// ([`estimate_training_cost_of`]), counting the training view's contour samples (an
/// extraction costs milliseconds next to the training it bounds). A view over the contour
/// sample budget is an error here already, as training would be.
pub fn training_cost(
    surface: &Surface,
    camera: &Camera,
    views: usize,
    fitted: bool,
    config: &TrainConfig,
) -> Result<TrainingCost, ApiError> {
    let contours = extract_contours(surface, camera, &config.contours, &CancelFlag::never())?;
    let samples = contours.sample_count().saturating_mul(views.max(1));
    Ok(estimate_training_cost_of(config, samples, fitted))
}

/// The cost `config` has whatever the mesh (no contour samples): a lower bound, checked
/// before a mesh is prepared so that a hopeless configuration costs nothing more.
pub fn training_cost_floor(config: &TrainConfig) -> TrainingCost {
    estimate_training_cost(config, 0)
}

/// What a training job will train on, for its cost before it is queued: the mesh as OBJ
/// bytes (parsed against `mesh_limits` and prepared here), the first view's camera when it
/// is given (`None`: still to be fitted), the sketches' image, how many views and whether
/// any camera is fitted.
pub struct JobCostInput<'a> {
    /// The mesh, OBJ.
    pub mesh_obj: &'a [u8],
    /// What the mesh is parsed against.
    pub mesh_limits: &'a MeshLimits,
    /// The first view's camera, when it is given.
    pub camera: Option<&'a Camera>,
    /// The first sketch's image.
    pub image: ImageSize,
    /// The number of views (sketches).
    pub views: usize,
    /// Whether any view's camera is fitted.
    pub fitted: bool,
}

/// A training job's estimated work checked against `budget` (issue 11): its cost, or
/// [`ApiError::TrainingBudget`] with the estimate, naming the fields that drive it. The
/// bound without the mesh ([`training_cost_floor`]) is checked first, so a hopeless
/// configuration costs no mesh preparation; then the training view's contour samples are
/// counted. A camera still to be fitted is estimated by a view framing the mesh in the
/// image: the fitted one frames it too, so its contour samples are of that order.
pub fn check_job_cost(
    job: &JobCostInput,
    config: &TrainConfig,
    budget: &TrainingBudget,
) -> Result<TrainingCost, ApiError> {
    check_training_cost(config, &training_cost_floor(config), budget)?;
    let mesh = parse_obj(job.mesh_obj, job.mesh_limits)?;
    let framed;
    let camera = match job.camera {
        Some(camera) => camera,
        None => {
            let (center, radius) = mesh.bounding_sphere();
            let from = glam::DVec3::new(0.6, 0.4, 1.0);
            framed = Camera::framing(job.image, center, radius, from, 35.0)?;
            &framed
        }
    };
    let surface = Surface::new(mesh, SurfaceParams::default());
    let cost = training_cost(&surface, camera, job.views, job.fitted, config)?;
    check_training_cost(config, &cost, budget)?;
    Ok(cost)
}

/// [`ApiError::TrainingBudget`] when `cost` is over `budget`, naming the fields of
/// `config` that drive it.
pub fn check_training_cost(
    config: &TrainConfig,
    cost: &TrainingCost,
    budget: &TrainingBudget,
) -> Result<(), ApiError> {
    cost.check(config, budget).map_err(ApiError::TrainingBudget)
}

/// A trained model and its `.hpm` bytes (the training mesh embedded).
pub struct TrainOutput {
    /// The model with its metadata and metrics.
    pub trained: TrainedModel,
    /// The model file, ready to store or write.
    pub hpm: Vec<u8>,
}

/// The most sketches one training takes through the service (each is a pair of the
/// paper's "one or more pairs"; the job form's `sketch` repeated).
pub const MAX_TRAINING_SKETCHES: usize = 4;

/// Training's views from sketches each with its camera, given (the sketch already in its
/// image) or to be fitted (`None`): `fit` fits the latter together, with the field of view
/// of the first given perspective camera fixed when there is one (one artist, one lens).
/// Returns (camera, sketch, the fit when fitted) in the order given.
pub fn assemble_views<E>(
    views: Vec<(Sketch, Option<Camera>)>,
    fit: impl FnOnce(Vec<Sketch>, Option<f64>) -> Result<(JointFit, Vec<Sketch>), E>,
) -> Result<Vec<(Camera, Sketch, Option<CameraFit>)>, E> {
    let given_fov = views.iter().find_map(|(_, c)| c.as_ref().and_then(Camera::fov_y_deg));
    let mut out: Vec<Option<(Camera, Sketch, Option<CameraFit>)>> = Vec::new();
    let mut to_fit: Vec<(usize, Sketch)> = Vec::new();
    for (i, (sketch, camera)) in views.into_iter().enumerate() {
        match camera {
            Some(camera) => out.push(Some((camera, sketch, None))),
            None => {
                to_fit.push((i, sketch));
                out.push(None);
            }
        }
    }
    if !to_fit.is_empty() {
        let (indices, sketches): (Vec<usize>, Vec<Sketch>) = to_fit.into_iter().unzip();
        let (joint, sketches) = fit(sketches, given_fov)?;
        for ((i, fit), sketch) in indices.into_iter().zip(joint.fits).zip(sketches) {
            out[i] = Some((fit.camera.clone(), sketch, Some(fit)));
        }
    }
    Ok(out.into_iter().flatten().collect())
}

/// One sketch of the training mesh and the camera it was drawn in (given, or fitted:
/// then `fit` is the fit that found it, which the model file keeps).
pub struct TrainingView<'a> {
    /// The camera the sketch was drawn in.
    pub camera: &'a Camera,
    /// The sketch, in the camera's image (`Sketch::fit_to_image`).
    pub sketch: &'a Sketch,
    /// The fit that found `camera`, when it was fitted.
    pub fit: Option<&'a CameraFit>,
}

/// Trains on one or more sketches of one mesh (the paper's "one or more pairs"; the same
/// artist from different views) with the default regularization; `progress` may cancel.
/// The model's training camera is the first view's; the others are kept in
/// `metadata.other_views`. The model carries [`ModelMetadata::warnings`]: every fit's, and
/// [`Warning::NO_ALIGNMENT_GAIN`] when it draws the sketch no closer than the analytic
/// drawing (typically a mesh that is not what was drawn, or a camera that does not align).
pub fn train_model(
    mesh_obj: &[u8],
    surface: &Surface,
    views: &[TrainingView],
    config: &TrainConfig,
    progress: &mut dyn FnMut(&Progress) -> ControlFlow<()>,
) -> Result<TrainOutput, ApiError> {
    let mesh_sha = sha256_hex(mesh_obj);
    let fits: Vec<Option<&CameraFit>> = views.iter().map(|v| v.fit).collect();
    let pairs: Vec<PairInput> = views
        .iter()
        .zip(CameraFreedom::of_fits(&fits))
        .map(|(v, camera_freedom)| PairInput {
            surface,
            mesh_id: &mesh_sha,
            camera: v.camera,
            sketch: v.sketch,
            camera_freedom,
        })
        .collect();
    let mut trained = train_from_pairs(&pairs, config, &regularize_with_kept_ranges, progress)?;
    let fit_json =
        |fit: Option<&CameraFit>| fit.map(|f| serde_json::to_value(f.to_json())).transpose();
    if let Some(first) = views.first() {
        trained.metadata.camera_fit = fit_json(first.fit)?;
    }
    // The other views' cameras as trained (refined, when they were fitted).
    for (view, camera) in views.iter().zip(&trained.cameras).skip(1) {
        trained.metadata.other_views.push(serde_json::json!({
            "camera": camera.to_json(),
            "camera_fit": fit_json(view.fit)?,
        }));
    }
    let mut warnings: Vec<Warning> = Vec::new();
    for warning in views.iter().filter_map(|v| v.fit).flat_map(|f| &f.warnings) {
        if warnings.iter().all(|w| w.code != warning.code) {
            warnings.push(warning.clone());
        }
    }
    let ratio = trained.metrics.alignment_ratio;
    if !(ratio < 1.0) {
        warnings.push(Warning::new(
            Warning::NO_ALIGNMENT_GAIN,
            format!(
                "the model draws the sketch no closer than plain perspective does (alignment \
                 ratio {ratio:.2} ≥ 1): is this the mesh that was drawn, in this camera?"
            ),
        ));
    }
    trained.metadata.warnings = warnings;
    // The training view's sketch, in its camera's image: what a render's `sketch` layer
    // draws beside the model's drawing, wherever the file goes.
    let sketch_json = views.first().map(|v| v.sketch.to_json().to_string());
    let hpm = write_model(
        &trained.model,
        &trained.metadata,
        Some(mesh_obj),
        sketch_json.as_ref().map(String::as_bytes),
    )
    .map_err(ApiError::ModelWrite)?;
    Ok(TrainOutput { trained, hpm })
}

/// A model file read and made ready to render: what both front ends need from a `.hpm`.
pub struct LoadedModel {
    /// The trained deviation `D(p̂)`.
    pub model: DeviationModel,
    /// Architecture, configuration, the training mesh's normalization and id, metrics.
    pub metadata: ModelMetadata,
    /// The camera the model was trained in (view offsets are relative to it).
    pub training_camera: Camera,
    /// The training mesh the file carries, prepared for contour extraction (none when the
    /// file was written without it).
    pub surface: Option<Surface>,
    /// The artist's training sketch the file carries, in the training camera's image (none
    /// in files written before format version 3, or without it).
    pub sketch: Option<Sketch>,
}

impl LoadedModel {
    /// The training sketch, where a render in `camera` can draw it: it lives in the
    /// training camera's image, so only a camera of that image size shows it (the service's
    /// rule for its stored sketches too).
    pub fn sketch_in(&self, camera: &Camera) -> Option<&Sketch> {
        self.sketch.as_ref().filter(|s| s.image == Some(camera.image))
    }
}

/// Reads a `.hpm` file and checks everything a render of it uses: the weights against the
/// architecture (before allocating them), the training camera, the embedded training
/// mesh (checked against `mesh_limits`) prepared as a [`Surface`], and the embedded training
/// sketch (the default [`SketchLimits`], in the training camera's image). The service's
/// import and its renders, and the CLI's `render` and `eval`, all read model files through
/// it, so a file that imports renders.
pub fn load_model(hpm: &[u8], mesh_limits: &MeshLimits) -> Result<LoadedModel, ApiError> {
    let file = read_model(hpm)?;
    let training_camera =
        Camera::from_json(&file.metadata.training_camera).map_err(ApiError::TrainingCamera)?;
    let surface = file
        .mesh_obj
        .map(|obj| {
            parse_obj(&obj, mesh_limits)
                .map(|m| Surface::new(m.with_up(file.metadata.up_axis), SurfaceParams::default()))
        })
        .transpose()
        .map_err(ApiError::EmbeddedMesh)?;
    let sketch = file
        .sketch_json
        .map(|json| {
            parse_sketch_sniffed(&json, &SketchLimits::default(), &CancelFlag::never())
                .and_then(|s| s.fit_to_image(training_camera.image, false))
        })
        .transpose()
        .map_err(ApiError::EmbeddedSketch)?;
    Ok(LoadedModel { model: file.model, metadata: file.metadata, training_camera, surface, sketch })
}

/// [`load_model`], and the artist's sketch stored with the model (the service keeps it
/// beside the file) parsed against `sketch_limits`: everything a stored model's render
/// reads, checked in one place.
pub fn load_model_with_sketch(
    hpm: &[u8],
    sketch: Option<&[u8]>,
    mesh_limits: &MeshLimits,
    sketch_limits: &SketchLimits,
) -> Result<(LoadedModel, Option<Sketch>), ApiError> {
    let loaded = load_model(hpm, mesh_limits)?;
    let sketch = sketch
        .map(|bytes| parse_sketch_sniffed(bytes, sketch_limits, &CancelFlag::never()))
        .transpose()?;
    Ok((loaded, sketch))
}
