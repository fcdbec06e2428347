//! Cameras (SPEC §3): the JSON schema shared by the CLI and the API, and the projection
//! math every later stage uses: world → clip (`C = P·M`) → pixels (origin top-left, y down).
//!
//! The JSON is parsed by hand from a `serde_json::Value` rather than derived, so that every
//! rejected field is named by its path (`projection.fov_y_deg`) in the error.

use glam::{DMat4, DVec2, DVec3, DVec4};
use serde_json::{Map, Value, json};

/// Largest accepted image side, pixels.
pub const MAX_IMAGE_SIDE_PX: u32 = 16_384;

/// Smallest accepted vertical field of view, degrees. Contour samples grow as the inverse of
/// the field of view (0.01° on Spot: 3.3 M samples); 1° is a 1400 mm telephoto lens. Other
/// zooms (a tiny orthographic `half_height`, a projection matrix) are bounded by the contour
/// sample budget instead (`geometry::contours::MAX_CONTOUR_SAMPLES`): they have no unit-free
/// minimum.
pub const MIN_FOV_Y_DEG: f64 = 1.0;

/// Why camera JSON was rejected.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// Not JSON (serde_json's message has the line and column).
    #[error("camera is not valid JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// A field that is missing, unknown or out of range.
    #[error("camera field `{field}`: {reason}")]
    Field {
        /// The field's path (`projection.fov_y_deg`).
        field: String,
        /// What is wrong with it.
        reason: String,
    },
}

fn field_err(field: &str, reason: impl Into<String>) -> CameraError {
    CameraError::Field { field: field.to_string(), reason: reason.into() }
}

/// An image's size in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ImageSize {
    /// Columns, pixels.
    pub width: u32,
    /// Rows, pixels.
    pub height: u32,
}

impl ImageSize {
    /// `sqrt(width² + height²)`: every length threshold is a fraction of it (SPEC §3).
    pub fn diag_px(&self) -> f64 {
        (self.width as f64).hypot(self.height as f64)
    }

    /// Parses `WIDTHxHEIGHT` (`1024x768`), each side 1 to [`MAX_IMAGE_SIDE_PX`] pixels: the
    /// CLI's `--image` and the service's `image` field.
    pub fn parse(text: &str) -> Result<Self, CameraError> {
        let side = |s: &str| match s.trim().parse::<u32>() {
            Ok(n) if (1..=MAX_IMAGE_SIDE_PX).contains(&n) => Some(n),
            _ => None,
        };
        let sides = text.split_once(['x', 'X']);
        match sides.and_then(|(w, h)| Some(ImageSize { width: side(w)?, height: side(h)? })) {
            Some(size) => Ok(size),
            None => Err(field_err(
                "image",
                format!(
                    "{text:?} is not WIDTHxHEIGHT with sides of 1 to {MAX_IMAGE_SIDE_PX} pixels"
                ),
            )),
        }
    }
}

/// A camera's projection.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProjectionKind {
    /// A centre of projection (the eye); sizes shrink with depth.
    Perspective,
    /// Parallel rays along one direction.
    Orthographic,
}

/// Where the camera looks from, in the frame the camera's view matrix maps from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Eye {
    /// Centre of projection (perspective).
    Point(DVec3),
    /// Unit viewing direction, from the camera into the scene (orthographic).
    Direction(DVec3),
}

/// A calibrated camera: view (world → camera, OpenGL: looking down −z), projection
/// (camera → clip, OpenGL conventions) and image size.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    /// The image the camera draws, pixels.
    pub image: ImageSize,
    /// World → camera (`M`).
    pub view: DMat4,
    /// Camera → clip (`P`).
    pub projection: DMat4,
    /// Which kind `projection` is.
    pub kind: ProjectionKind,
    /// The JSON this camera was parsed from, kept to write it back unchanged.
    source: Value,
}

impl Camera {
    /// Parses and validates camera JSON.
    pub fn from_json_str(text: &str) -> Result<Self, CameraError> {
        let value: Value = serde_json::from_str(text)
            .map_err(|e| out_of_range_field(text, &e).unwrap_or(e.into()))?;
        Self::from_json(&value)
    }

    /// Validates camera JSON already parsed (a model file's training camera).
    pub fn from_json(value: &Value) -> Result<Self, CameraError> {
        let root = object(value, "camera")?;
        reject_unknown(root, "", &["image", "view", "projection"])?;
        let image = parse_image(get(root, "", "image")?)?;
        let view = parse_view(get(root, "", "view")?)?;
        let (projection, kind) = parse_projection(get(root, "", "projection")?, image)?;
        Ok(Self { image, view, projection, kind, source: value.clone() })
    }

    /// A perspective look-at camera (examples and tests build cameras this way).
    pub fn look_at(
        image: ImageSize,
        eye: DVec3,
        target: DVec3,
        up: DVec3,
        fov_y_deg: f64,
    ) -> Result<Self, CameraError> {
        Self::from_json(&json!({
            "image": { "width": image.width, "height": image.height },
            "view": { "eye": eye.to_array(), "target": target.to_array(), "up": up.to_array() },
            "projection": { "type": "perspective", "fov_y_deg": fov_y_deg, "near": 0.01, "far": 1000.0 }
        }))
    }

    /// A perspective camera that frames a bounding sphere (`center`, `radius`) seen from the
    /// unit direction `from` (pointing from the object to the eye), y up, with a margin.
    /// Tests, benchmarks and the gallery frame the real meshes this way.
    pub fn framing(
        image: ImageSize,
        center: DVec3,
        radius: f64,
        from: DVec3,
        fov_y_deg: f64,
    ) -> Result<Self, CameraError> {
        let half = (0.5 * fov_y_deg.to_radians()).tan().atan();
        let aspect = (image.width as f64 / image.height as f64).min(1.0);
        // Distance at which the sphere fills 85% of the smaller image side.
        let distance = radius / (0.85 * (half.tan() * aspect).atan()).sin();
        let up = if from.normalize().cross(DVec3::Y).length() < 1e-3 { DVec3::Z } else { DVec3::Y };
        Self::look_at(image, center + from.normalize() * distance, center, up, fov_y_deg)
    }

    /// The camera as JSON (as given, if it was parsed; view offsets are baked into `view`).
    pub fn to_json(&self) -> Value {
        self.source.clone()
    }

    /// `C = P · M`, world → clip: "the camera matrix" of the paper.
    pub fn matrix(&self) -> DMat4 {
        self.projection * self.view
    }

    /// World → clip coordinates.
    pub fn clip(&self, world: DVec3) -> DVec4 {
        self.matrix() * world.extend(1.0)
    }

    /// Clip → pixels (perspective divide and viewport). `None` behind the camera.
    pub fn clip_to_px(&self, clip: DVec4) -> Option<DVec2> {
        if !(clip.w > 1e-12) {
            return None;
        }
        Some(self.ndc_to_px(DVec2::new(clip.x / clip.w, clip.y / clip.w)))
    }

    /// Normalized device coordinates → pixels: origin top-left, y down.
    pub fn ndc_to_px(&self, ndc: DVec2) -> DVec2 {
        DVec2::new(
            (ndc.x + 1.0) * 0.5 * self.image.width as f64,
            (1.0 - ndc.y) * 0.5 * self.image.height as f64,
        )
    }

    /// World → pixels. `None` behind the camera.
    pub fn project(&self, world: DVec3) -> Option<DVec2> {
        self.clip_to_px(self.clip(world))
    }

    /// The image diagonal, pixels ([`ImageSize::diag_px`]).
    pub fn diag_px(&self) -> f64 {
        self.image.diag_px()
    }

    /// The eye in world coordinates (or the viewing direction for orthographic cameras).
    ///
    /// Computed as the null vector of the rows of `C` that produce x, y and w, so it is right
    /// for any projection matrix, off-axis ones included, not only for look-at cameras.
    pub fn eye(&self) -> Eye {
        let c = self.matrix();
        let (r0, r1, r3) = (c.row(0), c.row(1), c.row(3));
        let minor = |skip: usize| {
            let pick = |r: DVec4| {
                let a = r.to_array();
                let v: Vec<f64> = (0..4).filter(|&i| i != skip).map(|i| a[i]).collect();
                DVec3::new(v[0], v[1], v[2])
            };
            glam::DMat3::from_cols(pick(r0), pick(r1), pick(r3)).determinant()
        };
        let e = DVec4::new(-minor(0), minor(1), -minor(2), minor(3));
        match self.kind {
            ProjectionKind::Perspective => Eye::Point(e.truncate() / e.w),
            ProjectionKind::Orthographic => {
                let d = e.truncate().normalize();
                // Into the scene is where clip depth grows (OpenGL: near → −1, far → +1).
                Eye::Direction(if c.row(2).truncate().dot(d) >= 0.0 { d } else { -d })
            }
        }
    }

    /// The vertical field of view of a perspective camera, degrees (`None`: orthographic).
    pub fn fov_y_deg(&self) -> Option<f64> {
        (self.kind == ProjectionKind::Perspective)
            .then(|| (2.0 * (1.0 / self.projection.y_axis.y).atan()).to_degrees())
    }

    /// The camera's up and right axes in world coordinates.
    pub fn up_right(&self) -> (DVec3, DVec3) {
        let inv = self.view.inverse();
        (inv.transform_vector3(DVec3::Y).normalize(), inv.transform_vector3(DVec3::X).normalize())
    }

    /// The horizontal axis perpendicular to the line of sight from this camera to `pivot`,
    /// for an object whose up axis is `up` (unit, world coordinates): what elevation tips the
    /// object about. Seen from a level camera it is the camera's right axis; looking along
    /// `up` (straight down or up) there is no horizontal direction, and the right axis is
    /// used.
    pub fn horizontal_axis(&self, pivot: DVec3, up: DVec3) -> DVec3 {
        let sight = match self.eye() {
            Eye::Point(eye) => pivot - eye,
            Eye::Direction(d) => d,
        };
        let horizontal = sight.normalize_or_zero().cross(up);
        if horizontal.length() > 1e-6 { horizontal.normalize() } else { self.up_right().1 }
    }

    /// The same camera looking at the object after turning it in its own frame (issue 25):
    /// first by `azimuth_deg` about its up axis `up` (unit, world coordinates) through
    /// `pivot` (the object's normalized origin), as a turntable turns it, then by
    /// `elevation_deg` about the horizontal axis perpendicular to the line of sight
    /// ([`Camera::horizontal_axis`]), through the same point. Positive azimuth turns the
    /// object counter-clockwise seen from above; positive elevation tips its front down,
    /// showing more of its top. A camera that looks down on the object sees it turn on its
    /// turntable, not about the camera's tilted up axis.
    ///
    /// The rotation is folded into the view matrix, so geometry stays in the mesh's own
    /// coordinates and `eye()` is reported in that frame.
    pub fn with_view_offset(
        &self,
        azimuth_deg: f64,
        elevation_deg: f64,
        pivot: DVec3,
        up: DVec3,
    ) -> Self {
        if azimuth_deg == 0.0 && elevation_deg == 0.0 {
            return self.clone();
        }
        let up = up.try_normalize().unwrap_or(DVec3::Y);
        let horizontal = self.horizontal_axis(pivot, up);
        let rotation = DMat4::from_axis_angle(horizontal, elevation_deg.to_radians())
            * DMat4::from_axis_angle(up, azimuth_deg.to_radians());
        let object = DMat4::from_translation(pivot) * rotation * DMat4::from_translation(-pivot);
        self.with_model_transform(object)
    }

    /// This camera seeing a mesh placed in its world by `model` (mesh file → this camera's
    /// world, an invertible affine map): the map is folded into the view matrix, so geometry
    /// stays in the file's coordinates, as [`Camera::with_view_offset`] keeps it.
    pub fn with_model_transform(&self, model: DMat4) -> Self {
        if model == DMat4::IDENTITY {
            return self.clone();
        }
        let view = self.view * model;
        let mut source = self.source.clone();
        if let Some(obj) = source.as_object_mut() {
            obj.insert("view".into(), json!({ "matrix": rows(&view) }));
        }
        Self { view, source, ..self.clone() }
    }

    /// The camera with another projection of the same kind (a perspective one with another
    /// focal length: the field of view refined by training), written as its matrix.
    pub fn with_projection(&self, projection: DMat4) -> Self {
        let mut source = self.source.clone();
        if let Some(obj) = source.as_object_mut() {
            obj.insert("projection".into(), json!({ "matrix": rows(&projection) }));
        }
        Self { projection, source, ..self.clone() }
    }
}

/// serde_json rejects a number too large for f64 (`1e999`) as a syntax error that names only a
/// line and column; SPEC §3 wants the field. Finds the number the error points at and the
/// path of the value it is (`view.eye[0]`), or `None` for any other error.
fn out_of_range_field(text: &str, err: &serde_json::Error) -> Option<CameraError> {
    if !err.to_string().starts_with("number out of range") {
        return None;
    }
    // serde_json counts lines from 1 and columns in bytes.
    let line_start: usize =
        text.split_inclusive('\n').take(err.line().saturating_sub(1)).map(str::len).sum();
    let bytes = text.as_bytes();
    let is_number_byte =
        |b: u8| b.is_ascii_digit() || matches!(b, b'+' | b'-' | b'.' | b'e' | b'E');
    // The error sits on the number's last byte or just past it.
    let mut end = (line_start + err.column()).min(bytes.len());
    for _ in 0..2 {
        if end > 0 && !is_number_byte(bytes[end - 1]) {
            end -= 1;
        }
    }
    let mut start = end;
    while start > 0 && is_number_byte(bytes[start - 1]) {
        start -= 1;
    }
    let literal = text.get(start..end)?;
    if !literal.parse::<f64>().is_ok_and(f64::is_infinite) {
        return None;
    }
    let field = json_path_at(&text[..start]);
    let field = if field.is_empty() { "camera".to_string() } else { field };
    Some(field_err(&field, format!("{literal} is out of range: must be a finite number")))
}

/// The path (`projection.matrix[2][3]`) of the value that starts right after `prefix`, a
/// prefix of a JSON document that serde_json has already read without error.
fn json_path_at(prefix: &str) -> String {
    enum Frame {
        Object { key: Option<String>, expecting_key: bool },
        Array(usize),
    }
    let mut stack: Vec<Frame> = Vec::new();
    let bytes = prefix.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'"' => {
                let start = i;
                i += 1;
                while i < bytes.len() && bytes[i] != b'"' {
                    i += if bytes[i] == b'\\' { 2 } else { 1 };
                }
                if let Some(Frame::Object { key, expecting_key: expecting @ true }) =
                    stack.last_mut()
                {
                    *key = prefix.get(start..=i).and_then(|s| serde_json::from_str(s).ok());
                    *expecting = false;
                }
            }
            b'{' => stack.push(Frame::Object { key: None, expecting_key: true }),
            b'[' => stack.push(Frame::Array(0)),
            b'}' | b']' => {
                stack.pop();
            }
            b',' => match stack.last_mut() {
                Some(Frame::Array(n)) => *n += 1,
                Some(Frame::Object { expecting_key, .. }) => *expecting_key = true,
                None => {}
            },
            _ => {}
        }
        i += 1;
    }
    let mut path = String::new();
    for frame in &stack {
        match frame {
            Frame::Object { key: Some(key), .. } => {
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(key);
            }
            Frame::Object { key: None, .. } => {}
            Frame::Array(n) => path.push_str(&format!("[{n}]")),
        }
    }
    path
}

fn rows(m: &DMat4) -> Vec<[f64; 4]> {
    (0..4).map(|r| m.row(r).to_array()).collect()
}

fn object<'a>(value: &'a Value, field: &str) -> Result<&'a Map<String, Value>, CameraError> {
    value.as_object().ok_or_else(|| field_err(field, "must be a JSON object"))
}

fn path(parent: &str, key: &str) -> String {
    if parent.is_empty() { key.to_string() } else { format!("{parent}.{key}") }
}

fn get<'a>(obj: &'a Map<String, Value>, parent: &str, key: &str) -> Result<&'a Value, CameraError> {
    obj.get(key).ok_or_else(|| field_err(&path(parent, key), "is required"))
}

fn reject_unknown(
    obj: &Map<String, Value>,
    parent: &str,
    allowed: &[&str],
) -> Result<(), CameraError> {
    match obj.keys().find(|k| !allowed.contains(&k.as_str())) {
        Some(k) => Err(field_err(
            &path(parent, k),
            format!("unknown field (expected one of: {})", allowed.join(", ")),
        )),
        None => Ok(()),
    }
}

fn number(value: &Value, field: &str) -> Result<f64, CameraError> {
    // serde_json never produces NaN/Inf from text, but values built in code might.
    match value.as_f64() {
        Some(x) if x.is_finite() => Ok(x),
        Some(_) => Err(field_err(field, "must be a finite number")),
        None => Err(field_err(field, "must be a number")),
    }
}

fn optional_number(
    obj: &Map<String, Value>,
    parent: &str,
    key: &str,
    default: f64,
) -> Result<f64, CameraError> {
    obj.get(key).map_or(Ok(default), |v| number(v, &path(parent, key)))
}

fn vec3(value: &Value, field: &str) -> Result<DVec3, CameraError> {
    let arr = value
        .as_array()
        .filter(|a| a.len() == 3)
        .ok_or_else(|| field_err(field, "must be an array of 3 numbers"))?;
    let mut out = [0.0; 3];
    for (i, v) in arr.iter().enumerate() {
        out[i] = number(v, &format!("{field}[{i}]"))?;
    }
    Ok(DVec3::from_array(out))
}

fn mat4(value: &Value, field: &str) -> Result<DMat4, CameraError> {
    let rows = value
        .as_array()
        .filter(|a| a.len() == 4)
        .ok_or_else(|| field_err(field, "must be 4 rows of 4 numbers (row-major)"))?;
    let mut m = [[0.0; 4]; 4];
    for (r, row) in rows.iter().enumerate() {
        let row = row
            .as_array()
            .filter(|a| a.len() == 4)
            .ok_or_else(|| field_err(&format!("{field}[{r}]"), "must be a row of 4 numbers"))?;
        for (c, v) in row.iter().enumerate() {
            m[r][c] = number(v, &format!("{field}[{r}][{c}]"))?;
        }
    }
    // glam is column-major: build from rows by transposing.
    Ok(DMat4::from_cols_array_2d(&m).transpose())
}

fn parse_image(value: &Value) -> Result<ImageSize, CameraError> {
    let obj = object(value, "image")?;
    reject_unknown(obj, "image", &["width", "height"])?;
    let side = |key: &str| -> Result<u32, CameraError> {
        let field = path("image", key);
        let v = get(obj, "image", key)?;
        match v.as_u64() {
            Some(0) => Err(field_err(&field, "must be at least 1 pixel")),
            Some(n) if n <= MAX_IMAGE_SIDE_PX as u64 => Ok(n as u32),
            Some(n) => Err(field_err(
                &field,
                format!("{n} exceeds the limit of {MAX_IMAGE_SIDE_PX} pixels"),
            )),
            None => Err(field_err(&field, "must be a positive integer")),
        }
    };
    Ok(ImageSize { width: side("width")?, height: side("height")? })
}

fn parse_view(value: &Value) -> Result<DMat4, CameraError> {
    let obj = object(value, "view")?;
    if obj.contains_key("matrix") {
        reject_unknown(obj, "view", &["matrix"])?;
        let m = mat4(get(obj, "view", "matrix")?, "view.matrix")?;
        let det = m.determinant();
        if !(det.abs() > 1e-12) {
            return Err(field_err("view.matrix", "is singular"));
        }
        if m.row(3).truncate().length() > 1e-9 || (m.row(3).w - 1.0).abs() > 1e-9 {
            return Err(field_err(
                "view.matrix",
                "last row must be [0, 0, 0, 1] (an affine world→camera map)",
            ));
        }
        return Ok(m);
    }
    reject_unknown(obj, "view", &["eye", "target", "up"])?;
    let eye = vec3(get(obj, "view", "eye")?, "view.eye")?;
    let target = vec3(get(obj, "view", "target")?, "view.target")?;
    let up = match obj.get("up") {
        Some(v) => vec3(v, "view.up")?,
        None => DVec3::Y,
    };
    let forward = target - eye;
    if forward.length() <= 1e-12 * (eye.length() + target.length()).max(1.0) {
        return Err(field_err("view.target", "must differ from view.eye"));
    }
    if up.length() <= 1e-12 {
        return Err(field_err("view.up", "must not be the zero vector"));
    }
    if forward.normalize().cross(up.normalize()).length() < 1e-6 {
        return Err(field_err(
            "view.up",
            "must not be parallel to the viewing direction (target − eye)",
        ));
    }
    Ok(look_at(eye, target, up))
}

fn parse_projection(
    value: &Value,
    image: ImageSize,
) -> Result<(DMat4, ProjectionKind), CameraError> {
    let obj = object(value, "projection")?;
    let aspect = image.width as f64 / image.height as f64;
    if obj.contains_key("matrix") {
        reject_unknown(obj, "projection", &["matrix"])?;
        let m = mat4(get(obj, "projection", "matrix")?, "projection.matrix")?;
        let last = m.row(3);
        // Classify by the row that produces w: perspective cameras put −z (scaled) into w,
        // orthographic ones a constant 1. Anything else has no single eye we could cast from.
        let kind = if last.x.abs() < 1e-12
            && last.y.abs() < 1e-12
            && last.z < 0.0
            && last.w.abs() < 1e-12
        {
            ProjectionKind::Perspective
        } else if last.truncate().length() < 1e-12 && last.w > 0.0 {
            ProjectionKind::Orthographic
        } else {
            return Err(field_err(
                "projection.matrix",
                "last row must be [0, 0, −c, 0] (perspective) or [0, 0, 0, c] (orthographic), c > 0",
            ));
        };
        if !(m.determinant().abs() > 1e-18) {
            return Err(field_err("projection.matrix", "is singular"));
        }
        return Ok((m, kind));
    }
    let kind = get(obj, "projection", "type")?.as_str().ok_or_else(|| {
        field_err("projection.type", "must be \"perspective\" or \"orthographic\"")
    })?;
    let near_far = |default_near: f64| -> Result<(f64, f64), CameraError> {
        let near = optional_number(obj, "projection", "near", default_near)?;
        let far = optional_number(obj, "projection", "far", 100.0)?;
        if !(far > near) {
            return Err(field_err("projection.far", "must be greater than projection.near"));
        }
        Ok((near, far))
    };
    match kind {
        "perspective" => {
            reject_unknown(obj, "projection", &["type", "fov_y_deg", "near", "far"])?;
            let fov = number(get(obj, "projection", "fov_y_deg")?, "projection.fov_y_deg")?;
            if !(MIN_FOV_Y_DEG..180.0).contains(&fov) {
                return Err(field_err(
                    "projection.fov_y_deg",
                    format!("{fov} is outside [{MIN_FOV_Y_DEG}, 180) degrees"),
                ));
            }
            let (near, far) = near_far(0.01)?;
            if !(near > 0.0) {
                return Err(field_err(
                    "projection.near",
                    "must be positive for a perspective camera",
                ));
            }
            Ok((perspective_gl(fov.to_radians(), aspect, near, far), ProjectionKind::Perspective))
        }
        "orthographic" => {
            reject_unknown(obj, "projection", &["type", "half_height", "near", "far"])?;
            let half_height =
                number(get(obj, "projection", "half_height")?, "projection.half_height")?;
            if !(half_height > 0.0) {
                return Err(field_err("projection.half_height", "must be positive"));
            }
            let (near, far) = near_far(0.0)?;
            let half_width = half_height * aspect;
            Ok((orthographic_gl(half_width, half_height, near, far), ProjectionKind::Orthographic))
        }
        other => Err(field_err(
            "projection.type",
            format!("\"{other}\" is not \"perspective\" or \"orthographic\""),
        )),
    }
}

// The three OpenGL matrices, written out: they are the product's conventions (right-handed
// camera looking down −z, clip depth −1 at near and +1 at far), so they are spelled here
// rather than borrowed from a math crate's moving camera API.

/// World → camera for a camera at `eye` looking at `target`.
fn look_at(eye: DVec3, target: DVec3, up: DVec3) -> DMat4 {
    let f = (target - eye).normalize();
    let s = f.cross(up).normalize();
    let u = s.cross(f);
    DMat4::from_cols(
        DVec4::new(s.x, u.x, -f.x, 0.0),
        DVec4::new(s.y, u.y, -f.y, 0.0),
        DVec4::new(s.z, u.z, -f.z, 0.0),
        DVec4::new(-s.dot(eye), -u.dot(eye), f.dot(eye), 1.0),
    )
}

/// Camera → clip, perspective (`gluPerspective`).
fn perspective_gl(fov_y: f64, aspect: f64, near: f64, far: f64) -> DMat4 {
    let f = 1.0 / (0.5 * fov_y).tan();
    DMat4::from_cols(
        DVec4::new(f / aspect, 0.0, 0.0, 0.0),
        DVec4::new(0.0, f, 0.0, 0.0),
        DVec4::new(0.0, 0.0, (far + near) / (near - far), -1.0),
        DVec4::new(0.0, 0.0, 2.0 * far * near / (near - far), 0.0),
    )
}

/// Camera → clip, orthographic (`glOrtho` with a centred box).
fn orthographic_gl(half_width: f64, half_height: f64, near: f64, far: f64) -> DMat4 {
    DMat4::from_cols(
        DVec4::new(1.0 / half_width, 0.0, 0.0, 0.0),
        DVec4::new(0.0, 1.0 / half_height, 0.0, 0.0),
        DVec4::new(0.0, 0.0, -2.0 / (far - near), 0.0),
        DVec4::new(0.0, 0.0, -(far + near) / (far - near), 1.0),
    )
}
