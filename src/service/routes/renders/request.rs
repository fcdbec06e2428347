//! The render routes' parameters (`GET`'s query, `POST`'s body, the turntable's query),
//! each converted once into the one checked request every render draws, [`RenderSpec`].

use serde::Deserialize;
use utoipa::ToSchema;

use super::super::format::{Format, PlacementName, TurntableFormat, parse_scale};
use crate::api::{self, ApiError, Placement, sha256_hex};
use crate::io::camera::Camera;
use crate::service::error::ServiceError;
use crate::service::resources::{MeshId, ModelId, ResourceId};

/// `GET`'s view parameters.
#[derive(Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct RenderQuery {
    /// Turn the object about its own up axis through its centre (a turntable), degrees.
    #[param(minimum = -360, maximum = 360, default = 0)]
    azimuth_deg: Option<f64>,
    /// Then tip it about the horizontal axis across the line of sight, degrees.
    #[param(minimum = -360, maximum = 360, default = 0)]
    elevation_deg: Option<f64>,
    /// Draw this uploaded mesh instead of the training mesh (placed where it was, see
    /// `placement`).
    #[param(pattern = "^[0-9a-f]{64}$")]
    mesh_id: Option<String>,
    /// `training` (default): the mesh's normalized frame put where the training mesh's was
    /// (its bounding-box centre and largest half-extent), turned by `turn_deg`; `file`: the
    /// file's own coordinates.
    #[param(value_type = Option<PlacementName>, default = "training")]
    placement: Option<String>,
    /// With `placement=training`: turn the mesh by `yaw` (about y) or `yaw,pitch` (then
    /// about x) degrees, for a file that faces another way.
    #[param(example = "90")]
    turn_deg: Option<String>,
    /// Comma-separated subset of `deviated` (black), `analytic` (orange), `sketch` (grey;
    /// models trained here, training camera only).
    #[param(default = "deviated")]
    layers: Option<String>,
    /// svg, json or png.
    #[param(value_type = Option<Format>, default = "svg")]
    format: Option<String>,
    /// With `format=png` (only; a 400 with svg or json): the picture's size relative to the
    /// camera's image.
    #[param(minimum = 0.25, maximum = 4, default = 1)]
    scale: Option<f64>,
}

/// `POST`'s body: the view parameters and a camera.
#[derive(Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RenderBody {
    /// Camera JSON (SPEC §3).
    #[schema(value_type = Object, required = true)]
    camera: Option<serde_json::Value>,
    /// Turn the object about its own up axis through its centre (a turntable), degrees.
    #[schema(minimum = -360, maximum = 360, default = 0)]
    azimuth_deg: Option<f64>,
    /// Then tip it about the horizontal axis across the line of sight, degrees.
    #[schema(minimum = -360, maximum = 360, default = 0)]
    elevation_deg: Option<f64>,
    /// Draw this uploaded mesh instead of the training mesh.
    #[schema(pattern = "^[0-9a-f]{64}$")]
    mesh_id: Option<String>,
    /// `training` (default) or `file`, as in the GET.
    #[schema(value_type = Option<PlacementName>, default = "training")]
    placement: Option<String>,
    /// With `placement=training`: `yaw` or `yaw,pitch` degrees, as in the GET.
    turn_deg: Option<String>,
    /// Comma-separated subset of `deviated`, `analytic`, `sketch`.
    #[schema(default = "deviated")]
    layers: Option<String>,
    /// svg, json or png.
    #[schema(value_type = Option<Format>, default = "svg")]
    format: Option<String>,
    /// With `format=png` (only; a 400 with svg or json): the picture's size relative to the
    /// camera's image.
    #[schema(minimum = 0.25, maximum = 4, default = 1)]
    scale: Option<f64>,
}

/// The views a request draws: one, or a turntable's.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Views {
    /// One view, turned by this azimuth.
    One(f64),
    /// A turntable: these azimuths, in order, as JSON of their SVGs or as an animation.
    Turntable {
        /// The views' azimuths.
        azimuths: Vec<f64>,
        /// As an animated PNG, each frame shown this many milliseconds; `None`: JSON.
        frame_ms: Option<u16>,
    },
}

impl Views {
    pub(super) fn azimuths(&self) -> &[f64] {
        match self {
            Views::One(azimuth) => std::slice::from_ref(azimuth),
            Views::Turntable { azimuths, .. } => azimuths,
        }
    }
}

/// A render request, checked: what every render route draws, one view or several.
pub(super) struct RenderSpec {
    pub camera: Option<Camera>,
    camera_key: String,
    pub views: Views,
    pub elevation_deg: f64,
    pub mesh_id: Option<MeshId>,
    pub placement: Placement,
    pub layers_text: String,
    pub format: Format,
    pub scale: f32,
}

impl RenderSpec {
    /// `GET /render`'s request: the training camera turned by the offsets.
    pub(super) fn of_query(q: RenderQuery) -> Result<Self, ServiceError> {
        Self::new(q, None)
    }

    /// `POST /render`'s request: its camera turned by the offsets.
    pub(super) fn of_body(b: RenderBody) -> Result<Self, ServiceError> {
        let camera = b.camera.ok_or_else(|| {
            ServiceError::BadRequest("missing field `camera` (camera JSON)".into())
        })?;
        let q = RenderQuery {
            azimuth_deg: b.azimuth_deg,
            elevation_deg: b.elevation_deg,
            mesh_id: b.mesh_id,
            placement: b.placement,
            turn_deg: b.turn_deg,
            layers: b.layers,
            format: b.format,
            scale: b.scale,
        };
        Self::new(q, Some(camera))
    }

    /// The turntable's request: the training camera turned by each of its azimuths.
    pub(super) fn of_turntable(q: TurntableQuery) -> Result<Self, ServiceError> {
        let azimuths = q.azimuths()?;
        let animated = match q.format.as_deref().unwrap_or("json") {
            "json" => false,
            "png" => true,
            other => {
                return Err(ServiceError::BadRequest(format!(
                    "format `{other}`: a turntable is json (every view's SVG) or png (an \
                     animated PNG of the views)"
                )));
            }
        };
        let frame_ms = match (q.frame_ms, animated) {
            (Some(ms), false) => {
                return Err(ServiceError::BadRequest(format!(
                    "frame_ms {ms}: goes with format=png (an animation)"
                )));
            }
            (Some(ms), true) if !FRAME_MS.contains(&ms) => {
                return Err(ServiceError::BadRequest(format!(
                    "frame_ms {ms}: must be within {}–{} milliseconds",
                    FRAME_MS.start(),
                    FRAME_MS.end()
                )));
            }
            (ms, true) => Some(ms.unwrap_or(DEFAULT_FRAME_MS)),
            (None, false) => None,
        };
        let scale = parse_scale(if animated { Format::Png } else { Format::Json }, q.scale)?;
        let view = RenderQuery {
            azimuth_deg: None,
            elevation_deg: q.elevation_deg,
            mesh_id: q.mesh_id,
            placement: q.placement,
            turn_deg: q.turn_deg,
            layers: q.layers,
            format: None,
            scale: None,
        };
        Ok(Self { views: Views::Turntable { azimuths, frame_ms }, scale, ..Self::new(view, None)? })
    }

    fn new(q: RenderQuery, camera: Option<serde_json::Value>) -> Result<Self, ServiceError> {
        let azimuth_deg = api::check_angle("azimuth_deg", q.azimuth_deg.unwrap_or(0.0))?;
        let elevation_deg = api::check_angle("elevation_deg", q.elevation_deg.unwrap_or(0.0))?;
        let layers_text = q.layers.unwrap_or_else(|| "deviated".into());
        api::parse_layers(&layers_text)?;
        let format = Format::parse(q.format.as_deref())?;
        let scale = parse_scale(format, q.scale)?;
        let mesh_id = q
            .mesh_id
            .map(|m| MeshId::parse(&m).ok_or_else(|| ServiceError::not_found::<MeshId>(m)))
            .transpose()?;
        let placement = Placement::parse(
            q.placement.as_deref(),
            q.turn_deg.as_deref(),
            ["placement", "turn_deg"],
        )?;
        let camera_key = camera.as_ref().map(|c| c.to_string()).unwrap_or_default();
        let camera = camera.map(|c| Camera::from_json(&c).map_err(ApiError::Camera)).transpose()?;
        Ok(Self {
            camera,
            camera_key,
            views: Views::One(azimuth_deg),
            elevation_deg,
            mesh_id,
            placement,
            layers_text,
            format,
            scale,
        })
    }

    /// A strong validator from the model id and everything that shapes the response, quoted
    /// (`"…"`): the `ETag`, and the key of the response in the output cache.
    pub(super) fn etag(&self, model_id: &ModelId) -> String {
        let key = format!(
            "{model_id}|{:?}|{:?}|{}|{:?}|{}|{}|{:?}|{}",
            self.mesh_id.as_ref().map(MeshId::as_str),
            self.placement,
            self.camera_key,
            self.views,
            self.elevation_deg,
            self.layers_text,
            self.format,
            self.scale
        );
        format!("\"{}\"", &sha256_hex(key.as_bytes())[..32])
    }
}

/// The most views a turntable draws (1° steps all around, both ends); an animated one is
/// bounded by its pixels too (`MAX_ANIMATION_PIXELS`).
pub const MAX_TURNTABLE_VIEWS: usize = 361;
/// How long an animated turntable shows each frame, milliseconds: the range and default.
const FRAME_MS: std::ops::RangeInclusive<u16> = 20..=2000;
const DEFAULT_FRAME_MS: u16 = 100;

/// `GET /v1/models/{id}/turntable`'s parameters: the azimuths, and the single render's view
/// parameters.
#[derive(Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct TurntableQuery {
    /// The first view's turn of the object about its own up axis, degrees.
    #[param(minimum = -360, maximum = 360, default = -60)]
    azimuth_from_deg: Option<f64>,
    /// The last view's turn at most (drawn when the steps reach it), degrees; not below
    /// `azimuth_from_deg`.
    #[param(minimum = -360, maximum = 360, default = 60)]
    azimuth_to_deg: Option<f64>,
    /// Degrees between views; more than 0, and at most 361 views in all.
    #[param(exclusive_minimum = 0, default = 15)]
    azimuth_step_deg: Option<f64>,
    /// Every view's tip about the horizontal axis across the line of sight, degrees.
    #[param(minimum = -360, maximum = 360, default = 0)]
    elevation_deg: Option<f64>,
    /// As in the single render.
    #[param(pattern = "^[0-9a-f]{64}$")]
    mesh_id: Option<String>,
    /// As in the single render.
    #[param(value_type = Option<PlacementName>, default = "training")]
    placement: Option<String>,
    /// As in the single render.
    #[param(example = "90")]
    turn_deg: Option<String>,
    /// As in the single render.
    #[param(default = "deviated")]
    layers: Option<String>,
    /// `json` (every view's SVG, the default) or `png` (an animated PNG, APNG: the views as
    /// frames, looping; every browser plays it in an `<img>`, other viewers show the first
    /// frame).
    #[param(value_type = Option<TurntableFormat>, default = "json")]
    format: Option<String>,
    /// With `format=png`: each frame's size relative to the camera's image (all frames
    /// together at most 2^26 pixels).
    #[param(minimum = 0.25, maximum = 4, default = 1)]
    scale: Option<f64>,
    /// With `format=png`: how long each frame is shown, milliseconds.
    #[param(minimum = 20, maximum = 2000, default = 100)]
    frame_ms: Option<u16>,
}

impl TurntableQuery {
    /// The azimuths `from, from + step, …` up to `to`, checked (400, naming the count when
    /// it is more than [`MAX_TURNTABLE_VIEWS`]).
    fn azimuths(&self) -> Result<Vec<f64>, ServiceError> {
        let from = api::check_angle("azimuth_from_deg", self.azimuth_from_deg.unwrap_or(-60.0))?;
        let to = api::check_angle("azimuth_to_deg", self.azimuth_to_deg.unwrap_or(60.0))?;
        let step = self.azimuth_step_deg.unwrap_or(15.0);
        if !(step.is_finite() && step > 0.0) {
            return Err(ServiceError::BadRequest(format!(
                "azimuth_step_deg {step}: must be a positive number of degrees"
            )));
        }
        if from > to {
            return Err(ServiceError::BadRequest(format!(
                "azimuth_from_deg {from} is above azimuth_to_deg {to}"
            )));
        }
        // The last step may fall a rounding error short of `to`: it is drawn.
        let count = ((to - from) / step + 1e-9).floor() + 1.0;
        if count > MAX_TURNTABLE_VIEWS as f64 {
            return Err(ServiceError::BadRequest(format!(
                "azimuth_step_deg {step} from {from} to {to} makes {count} views: at most \
                 {MAX_TURNTABLE_VIEWS}"
            )));
        }
        Ok((0..count as usize).map(|k| from + k as f64 * step).collect())
    }
}
