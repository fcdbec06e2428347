//! The service's resources as typed values: ids that parse (text that does not parse names
//! nothing: 404), the training job's status, and the JSON views handlers return. The OpenAPI
//! schemas are derived from these views and the store reads them straight from SQL, so each
//! field is declared once.

use std::fmt;

use serde::{Deserialize, Serialize, Serializer};
use utoipa::ToSchema;

use crate::api::{LossTerms, sha256_hex};

/// Where a training job is in its life. Stored as lowercase TEXT, sent as lowercase JSON.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum JobStatus {
    /// Waiting for a worker.
    Queued,
    /// A worker is training it.
    Running,
    /// Trained; its model is stored (`model_id`).
    Succeeded,
    /// Training failed (`error` says why).
    Failed,
    /// Cancelled by `DELETE`.
    Cancelled,
}

impl JobStatus {
    /// Every status, in the order of a job's life.
    pub const ALL: [JobStatus; 5] = [
        JobStatus::Queued,
        JobStatus::Running,
        JobStatus::Succeeded,
        JobStatus::Failed,
        JobStatus::Cancelled,
    ];

    /// The status's name in the API and the database.
    pub fn as_str(self) -> &'static str {
        match self {
            JobStatus::Queued => "queued",
            JobStatus::Running => "running",
            JobStatus::Succeeded => "succeeded",
            JobStatus::Failed => "failed",
            JobStatus::Cancelled => "cancelled",
        }
    }

    /// The status named `text`, if any.
    pub fn parse(text: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.as_str() == text)
    }

    /// True once the job will not change any more (succeeded, failed or cancelled).
    pub fn has_ended(self) -> bool {
        matches!(self, JobStatus::Succeeded | JobStatus::Failed | JobStatus::Cancelled)
    }
}

impl fmt::Display for JobStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

// Stored as its lowercase name in a text column on either engine (sqlx's derive would name a
// PostgreSQL enum type instead).
impl<DB: sqlx::Database> sqlx::Type<DB> for JobStatus
where
    str: sqlx::Type<DB>,
{
    fn type_info() -> DB::TypeInfo {
        <str as sqlx::Type<DB>>::type_info()
    }

    fn compatible(ty: &DB::TypeInfo) -> bool {
        <str as sqlx::Type<DB>>::compatible(ty)
    }
}

impl<'q, DB: sqlx::Database> sqlx::Encode<'q, DB> for JobStatus
where
    &'q str: sqlx::Encode<'q, DB>,
{
    fn encode_by_ref(
        &self,
        buf: &mut <DB as sqlx::Database>::ArgumentBuffer<'q>,
    ) -> Result<sqlx::encode::IsNull, sqlx::error::BoxDynError> {
        <&'q str as sqlx::Encode<'q, DB>>::encode(self.as_str(), buf)
    }
}

impl<'r, DB: sqlx::Database> sqlx::Decode<'r, DB> for JobStatus
where
    &'r str: sqlx::Decode<'r, DB>,
{
    fn decode(
        value: <DB as sqlx::Database>::ValueRef<'r>,
    ) -> Result<Self, sqlx::error::BoxDynError> {
        let text = <&'r str as sqlx::Decode<'r, DB>>::decode(value)?;
        JobStatus::parse(text).ok_or_else(|| format!("no job status `{text}`").into())
    }
}

/// A point in time as the API shows it: RFC 3339 in UTC with milliseconds
/// (`2026-12-17T11:44:41.123Z`). SQLite stores that text; PostgreSQL a `timestamptz`, read
/// into the same text, so both backends answer alike.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, ToSchema)]
#[serde(transparent)]
#[schema(value_type = String, format = DateTime)]
pub struct Timestamp(String);

impl Timestamp {
    /// The RFC 3339 text.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl sqlx::Type<sqlx::Sqlite> for Timestamp {
    fn type_info() -> sqlx::sqlite::SqliteTypeInfo {
        <String as sqlx::Type<sqlx::Sqlite>>::type_info()
    }
}

impl<'r> sqlx::Decode<'r, sqlx::Sqlite> for Timestamp {
    fn decode(value: sqlx::sqlite::SqliteValueRef<'r>) -> Result<Self, sqlx::error::BoxDynError> {
        Ok(Timestamp(<String as sqlx::Decode<'r, sqlx::Sqlite>>::decode(value)?))
    }
}

impl sqlx::Type<sqlx::Postgres> for Timestamp {
    fn type_info() -> sqlx::postgres::PgTypeInfo {
        <time::OffsetDateTime as sqlx::Type<sqlx::Postgres>>::type_info()
    }
}

impl<'r> sqlx::Decode<'r, sqlx::Postgres> for Timestamp {
    fn decode(value: sqlx::postgres::PgValueRef<'r>) -> Result<Self, sqlx::error::BoxDynError> {
        const RFC3339_MILLIS: &[time::format_description::BorrowedFormatItem<'_>] = time::macros::format_description!(
            "[year]-[month]-[day]T[hour]:[minute]:[second].[subsecond digits:3]Z"
        );
        let at = <time::OffsetDateTime as sqlx::Decode<'r, sqlx::Postgres>>::decode(value)?;
        Ok(Timestamp(at.to_offset(time::UtcOffset::UTC).format(RFC3339_MILLIS)?))
    }
}

/// An id of a resource kind: what it is called in messages, and how text becomes one.
pub trait ResourceId: Sized {
    /// The resource's name in messages (`mesh `…` does not exist`).
    const WHAT: &'static str;
    /// The id `text` spells, in its canonical form; `None` when it is no such id.
    fn parse(text: &str) -> Option<Self>;
}

/// The common parts of an id newtype over its canonical text.
macro_rules! text_id {
    ($name:ident) => {
        impl $name {
            /// The id's canonical text.
            pub fn as_str(&self) -> &str {
                &self.0
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(&self.0)
            }
        }
    };
}

/// A mesh's id: the SHA-256 of its OBJ bytes, 64 lowercase hex digits.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, sqlx::Type, ToSchema)]
#[serde(transparent)]
#[sqlx(transparent)]
#[schema(value_type = String, pattern = "^[0-9a-f]{64}$")]
pub struct MeshId(String);
text_id!(MeshId);

impl MeshId {
    /// The id of these OBJ bytes.
    pub fn of_obj(obj: &[u8]) -> Self {
        MeshId(sha256_hex(obj))
    }
}

impl ResourceId for MeshId {
    const WHAT: &'static str = "mesh";
    /// Hex of either case (normalized to lowercase); anything else (a path, a traversal)
    /// names nothing.
    fn parse(text: &str) -> Option<Self> {
        (text.len() == 64 && text.bytes().all(|b| b.is_ascii_hexdigit()))
            .then(|| MeshId(text.to_ascii_lowercase()))
    }
}

/// The canonical (hyphenated, lowercase) form of a UUID.
fn uuid_text(text: &str) -> Option<String> {
    uuid::Uuid::parse_str(text).ok().map(|u| u.hyphenated().to_string())
}

/// A training job's id: a random UUID.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, sqlx::Type, ToSchema)]
#[serde(transparent)]
#[sqlx(transparent)]
#[schema(value_type = String, format = Uuid)]
pub struct JobId(String);
text_id!(JobId);

impl JobId {
    /// A new random id.
    pub fn new_random() -> Self {
        JobId(uuid::Uuid::new_v4().to_string())
    }
}

impl ResourceId for JobId {
    const WHAT: &'static str = "training job";
    fn parse(text: &str) -> Option<Self> {
        uuid_text(text).map(JobId)
    }
}

/// A model's id: a random UUID (an imported file gets a new one).
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, sqlx::Type, ToSchema)]
#[serde(transparent)]
#[sqlx(transparent)]
#[schema(value_type = String, format = Uuid)]
pub struct ModelId(String);
text_id!(ModelId);

impl ModelId {
    /// A new random id.
    pub fn new_random() -> Self {
        ModelId(uuid::Uuid::new_v4().to_string())
    }
}

impl ResourceId for ModelId {
    const WHAT: &'static str = "model";
    fn parse(text: &str) -> Option<Self> {
        uuid_text(text).map(ModelId)
    }
}

/// `{"status": …}`: liveness and readiness.
#[derive(Debug, Serialize, ToSchema)]
pub struct StatusView {
    /// `ok` (alive) or `ready`.
    pub status: &'static str,
}

/// A page of a list, oldest first.
#[derive(Debug, Serialize, ToSchema)]
pub struct Page<T> {
    /// At most `limit` resources.
    pub items: Vec<T>,
    /// Pass as `cursor` for the next page; null on the last page.
    #[schema(required = true)]
    pub next_cursor: Option<String>,
}

/// A stored mesh (its OBJ bytes are not sent back).
#[derive(Debug, Clone, Serialize, sqlx::FromRow, ToSchema)]
#[schema(as = Mesh)]
pub struct MeshView {
    /// SHA-256 of the OBJ bytes, hex.
    pub id: MeshId,
    /// Size of the OBJ file.
    pub bytes: i64,
    /// Vertices after welding duplicate positions.
    pub vertices: i64,
    /// Triangles after triangulating polygons.
    pub faces: i64,
    /// The file's name as first uploaded (the multipart part's `filename`; the same bytes
    /// uploaded again keep it); null when none was sent.
    #[schema(required = true, max_length = 120)]
    pub file_name: Option<String>,
    /// Which way is up in the file (`+y`, `+z`, … or `x,y,z`), given at its first upload:
    /// views of it turn about this axis, and it is stood upright on a model's.
    #[schema(example = "+y")]
    pub up_axis: String,
    /// When it was first uploaded (RFC 3339, UTC).
    pub created_at: Timestamp,
}

/// A training job and its progress.
#[derive(Debug, Clone, Serialize, sqlx::FromRow, ToSchema)]
#[schema(as = TrainingJob)]
pub struct TrainingJobView {
    /// The job's id.
    pub id: JobId,
    /// Its label, given when it was posted (the `name` field); its model takes it. Null
    /// when it has none.
    #[schema(required = true, min_length = 1, max_length = 120)]
    pub name: Option<String>,
    /// Where the job is in its life.
    pub status: JobStatus,
    /// The mesh it trains on.
    pub mesh_id: MeshId,
    /// `initial`, `augmentation.rounds[0]`, `augmentation.rounds[1]`, ... (the path of the
    /// stage's settings in the configuration); `done` when succeeded.
    #[schema(required = true)]
    pub stage: Option<String>,
    /// Fraction of the training's iterations done, 0 to 1.
    #[schema(minimum = 0, maximum = 1)]
    pub progress: f64,
    /// Current total loss.
    #[schema(required = true)]
    pub loss: Option<f64>,
    /// The current stage's iteration, from 1 (null before the first one and while the
    /// camera is fitted).
    #[schema(required = true, minimum = 1)]
    pub iteration: Option<i64>,
    /// Iterations the current stage has.
    #[schema(required = true, minimum = 1)]
    pub iterations: Option<i64>,
    /// The unweighted loss terms of that iteration (null before the first one).
    #[serde(serialize_with = "json_text_or_null")]
    #[schema(value_type = Option<LossTermsView>, required = true)]
    pub loss_terms: Option<String>,
    /// Times the job was started (a crash re-queues it).
    pub attempts: i64,
    /// Why it failed.
    #[schema(required = true)]
    pub error: Option<String>,
    /// The trained model, once succeeded.
    #[schema(required = true)]
    pub model_id: Option<ModelId>,
    /// Seconds spent training, over all attempts.
    pub training_seconds: f64,
    /// When it was queued.
    pub created_at: Timestamp,
    /// When its last attempt started.
    #[schema(required = true)]
    pub started_at: Option<Timestamp>,
    /// When it ended.
    #[schema(required = true)]
    pub finished_at: Option<Timestamp>,
    /// When any of its fields last changed.
    pub updated_at: Timestamp,
}

/// A training job's progress: the `data` of its event stream's `progress` events
/// (`GET /v1/training-jobs/{id}/events`): the fields of a `TrainingJob` that move while it
/// trains.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(as = TrainingProgress)]
pub struct TrainingProgressView {
    /// Where the job is in its life.
    pub status: JobStatus,
    /// The stage (as in the job).
    #[schema(required = true)]
    pub stage: Option<String>,
    /// Fraction of the training's iterations done, 0 to 1.
    #[schema(minimum = 0, maximum = 1)]
    pub progress: f64,
    /// The current stage's iteration, from 1.
    #[schema(required = true, minimum = 1)]
    pub iteration: Option<i64>,
    /// Iterations the current stage has.
    #[schema(required = true, minimum = 1)]
    pub iterations: Option<i64>,
    /// Current total loss.
    #[schema(required = true)]
    pub loss: Option<f64>,
    /// The iteration's unweighted loss terms.
    #[serde(serialize_with = "json_text_or_null")]
    #[schema(value_type = Option<LossTermsView>, required = true)]
    pub loss_terms: Option<String>,
}

impl From<&TrainingJobView> for TrainingProgressView {
    fn from(job: &TrainingJobView) -> Self {
        TrainingProgressView {
            status: job.status,
            stage: job.stage.clone(),
            progress: job.progress,
            iteration: job.iteration,
            iterations: job.iterations,
            loss: job.loss,
            loss_terms: job.loss_terms.clone(),
        }
    }
}

/// One start of a training job (`GET /v1/training-jobs/{id}/attempts`): which replica ran
/// it, when, and how it ended. Consecutive attempts never overlap: a job is taken over only
/// once the previous attempt's lease expired.
#[derive(Debug, Clone, Serialize, sqlx::FromRow, ToSchema)]
#[schema(as = TrainingJobAttempt)]
pub struct JobAttemptView {
    /// Which start, from 1. Every start counts here, one a shutdown interrupted too (the
    /// job's `attempts` counts those that used up an attempt).
    pub attempt: i64,
    /// The replica that ran it: `host:pidns:pid:nonce` (its host name, pid namespace, process
    /// id and a random nonce).
    pub replica: String,
    /// When the replica claimed the job.
    pub started_at: Timestamp,
    /// When it ended; for a replica that died, when its lease expired. Null while it runs.
    #[schema(required = true)]
    pub ended_at: Option<Timestamp>,
    /// `succeeded`, `failed`, `cancelled`, `requeued` (a shutdown put the job back),
    /// `lease_lost` (the replica could not renew its lease in time and stopped),
    /// `lease_expired` (the replica stopped renewing: it died; another took the job over),
    /// `silent` (the worker process reported no progress for `--worker-silence-secs`, was
    /// killed, and the job went back to the queue), `storage_full` (trained, but the disk or
    /// the database had no room for the model: the job went back to the queue). Null while it
    /// runs.
    #[schema(required = true)]
    pub outcome: Option<String>,
}

/// A training job's attempts, oldest first.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(as = TrainingJobAttempts)]
pub struct JobAttemptsView {
    /// Every start of the job.
    pub items: Vec<JobAttemptView>,
}

/// The five loss terms of one training iteration, unweighted (`learning::train::LossTerms`;
/// their weighted sum is the job's `loss`). A term that is not finite is null.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ToSchema)]
#[schema(as = LossTerms)]
pub struct LossTermsView {
    /// `L_data`: the deviated drawing's distance to the matched strokes.
    #[schema(required = true)]
    pub data: Option<f64>,
    /// `L_shape`: local shape preservation.
    #[schema(required = true)]
    pub shape: Option<f64>,
    /// `L_slope`: edges keeping their analytic direction.
    #[schema(required = true)]
    pub slope: Option<f64>,
    /// `L_S`: smoothness of the deviation over the object (0 for the 2D ablation).
    #[schema(required = true)]
    pub smoothness: Option<f64>,
    /// `L_depth`: depth order of sample pairs (0 for the 2D ablation).
    #[schema(required = true)]
    pub depth: Option<f64>,
}

impl From<LossTerms> for LossTermsView {
    fn from(t: LossTerms) -> Self {
        let finite = |v: f64| v.is_finite().then_some(v);
        LossTermsView {
            data: finite(t.data),
            shape: finite(t.shape),
            slope: finite(t.slope),
            smoothness: finite(t.smoothness),
            depth: finite(t.depth),
        }
    }
}

/// A stored model's metadata and metrics (the file itself: `/v1/models/{id}/file`): a
/// list item, [`ModelSummaryView`], and the training configuration.
#[derive(Debug, Clone, Serialize, sqlx::FromRow, ToSchema)]
#[schema(as = Model)]
pub struct ModelView {
    /// Everything a list shows.
    #[serde(flatten)]
    #[sqlx(flatten)]
    pub summary: ModelSummaryView,
    /// The training configuration, every field filled in (only here: lists leave it out).
    #[serde(serialize_with = "json_text")]
    #[schema(value_type = Object)]
    pub config: String,
}

/// A model as lists show it: its metadata and metrics without the training configuration
/// (`GET /v1/models/{id}` has it), which is most of a model's JSON.
#[derive(Debug, Clone, Serialize, sqlx::FromRow, ToSchema)]
#[schema(as = ModelSummary)]
pub struct ModelSummaryView {
    /// The model's id.
    pub id: ModelId,
    /// Its label (`PATCH /v1/models/{id}`); null when it has none.
    #[schema(required = true, min_length = 1, max_length = 120)]
    pub name: Option<String>,
    /// The deviation's architecture (`mlp.kind` of the configuration).
    pub kind: String,
    /// SHA-256 of the training mesh (its mesh id when uploaded here).
    pub mesh_id: MeshId,
    /// The training mesh's up axis: what views of the model turn the object about.
    #[schema(example = "+y")]
    pub up_axis: String,
    /// The training camera (camera JSON, SPEC §3).
    #[serde(serialize_with = "json_text")]
    #[schema(value_type = Object)]
    pub training_camera: String,
    /// When the training camera was fitted to the sketch (a job without a camera, `train
    /// --camera auto`): the fit, `{camera, residual, confidence, alternatives, seconds}`;
    /// null when the camera was given.
    #[serde(serialize_with = "json_text_or_null")]
    #[schema(value_type = Option<Object>, required = true)]
    pub camera_fit: Option<String>,
    /// What not to trust blindly about the model: its fits' warnings, and
    /// `no_alignment_gain` when it draws the sketch no closer than plain perspective.
    #[serde(serialize_with = "json_text")]
    #[schema(value_type = Vec<WarningView>)]
    pub warnings: String,
    /// SPEC §9 metrics: `training_view` (chamfer_analytic, chamfer_deviated,
    /// alignment_ratio, smoothness_ratio, ...) and `pairs`.
    #[serde(serialize_with = "json_text")]
    #[schema(value_type = Object)]
    pub metrics: String,
    /// The job that trained it (null when imported).
    #[schema(required = true)]
    pub job_id: Option<JobId>,
    /// Whether the artist's sketch is stored with it (models trained here), for renders'
    /// `sketch` layer.
    pub has_sketch: bool,
    /// Size of the `.hpm` file.
    pub bytes: i64,
    /// When it was stored.
    pub created_at: Timestamp,
}

/// The longest model name, characters.
pub const MAX_MODEL_NAME_CHARS: usize = 120;

/// A model's name as a client gives it: NFC-normalized and trimmed, 1 to
/// [`MAX_MODEL_NAME_CHARS`] characters, with no control characters, no bidirectional
/// controls (which reorder the text shown around the name, e.g. in a list: U+202E makes
/// `evil\u{202E}gpj.exe` read as `evilexe.jpg`), no noncharacters, and something visible (not
/// only zero-width characters). The name is shown in lists and titles. The error says what
/// is wrong.
pub fn check_model_name(given: &str) -> Result<String, String> {
    use unicode_normalization::UnicodeNormalization;
    let name: String = given.trim().nfc().collect();
    let chars = name.chars().count();
    if chars == 0 {
        return Err("name: empty after trimming (null removes a name)".into());
    }
    if chars > MAX_MODEL_NAME_CHARS {
        return Err(format!("name: {chars} characters, more than {MAX_MODEL_NAME_CHARS}"));
    }
    if let Some(c) = name.chars().find(|c| c.is_control()) {
        return Err(format!("name: holds the control character U+{:04X}", u32::from(c)));
    }
    if let Some(c) = name.chars().find(|&c| is_bidi_control(c)) {
        return Err(format!(
            "name: holds the bidirectional control U+{:04X} (it reorders the text around it)",
            u32::from(c)
        ));
    }
    if let Some(c) = name.chars().find(|&c| is_noncharacter(c)) {
        return Err(format!("name: holds the noncharacter U+{:04X}", u32::from(c)));
    }
    if name.chars().all(|c| c.is_whitespace() || is_invisible(c)) {
        return Err("name: only invisible characters (zero-width spaces, joiners)".into());
    }
    Ok(name)
}

/// The characters that override or embed a text direction (Unicode's bidi controls).
fn is_bidi_control(c: char) -> bool {
    matches!(c, '\u{061C}' | '\u{200E}' | '\u{200F}' | '\u{202A}'..='\u{202E}' | '\u{2066}'..='\u{2069}')
}

/// Unicode's noncharacters: U+FDD0–U+FDEF and the last two code points of every plane.
fn is_noncharacter(c: char) -> bool {
    let code = u32::from(c);
    (0xFDD0..=0xFDEF).contains(&code) || code & 0xFFFE == 0xFFFE
}

/// Characters that take no space where they are shown: zero-width spaces and joiners, word
/// joiners and invisible operators, the byte-order mark, the soft hyphen, variation
/// selectors and the combining grapheme joiner.
fn is_invisible(c: char) -> bool {
    matches!(
        c,
        '\u{00AD}' | '\u{034F}' | '\u{180E}' | '\u{200B}'..='\u{200D}' | '\u{2060}'..='\u{2064}'
            | '\u{FE00}'..='\u{FE0F}' | '\u{FEFF}'
    )
}

/// JSON the store keeps as text, sent as JSON (text that is not JSON becomes null).
fn json_text<S: Serializer>(text: &str, serializer: S) -> Result<S::Ok, S::Error> {
    serde_json::from_str::<serde_json::Value>(text)
        .unwrap_or(serde_json::Value::Null)
        .serialize(serializer)
}

/// [`json_text`] of a nullable column: null stays null.
fn json_text_or_null<S: Serializer>(
    text: &Option<String>,
    serializer: S,
) -> Result<S::Ok, S::Error> {
    match text {
        Some(text) => json_text(text, serializer),
        None => serializer.serialize_none(),
    }
}

/// A turntable (`GET /v1/models/{id}/turntable`): one render per azimuth, in order.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(as = Turntable)]
pub struct TurntableView {
    /// The views, in azimuth order.
    pub views: Vec<TurntableFrame>,
}

/// One view of a turntable.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(as = TurntableFrame)]
pub struct TurntableFrame {
    /// Its turn of the object about its own up axis, degrees.
    pub azimuth_deg: f64,
    /// Its tip about the horizontal axis across the line of sight, degrees.
    pub elevation_deg: f64,
    /// The drawing, as the single render draws it (`image/svg+xml` text).
    pub svg: String,
}

/// A fitted camera (`POST /v1/camera-fits`; SPEC §14).
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(as = CameraFit)]
pub struct CameraFitView {
    /// The fitted camera (camera JSON, SPEC §3).
    #[schema(value_type = Object)]
    pub camera: serde_json::Value,
    /// Symmetric truncated chamfer between its contours and the strokes / image diagonal.
    pub residual: f64,
    /// 0–1: high when the residual is low and no distinct view comes close.
    pub confidence: f64,
    /// Up to 3 distinct views whose residual is within 1.5× the best, best first.
    pub alternatives: Vec<CameraFitAlternativeView>,
    /// Wall time of the fit, seconds.
    pub seconds: f64,
    /// The fields of view that fit as well as the fitted one, degrees `[low, high]`
    /// (perspective fits whose field of view was not given): how well the sketch
    /// determines the perspective's strength.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fov_interval_deg: Option<[f64; 2]>,
    /// The residual along the dolly-zoom family, `[fov_y_deg, residual]` pairs.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub fov_profile: Vec<[f64; 2]>,
    /// What not to trust blindly about the fit.
    pub warnings: Vec<WarningView>,
}

/// A result delivered with a reservation: a stable code and a sentence.
#[derive(Debug, Clone, Serialize, Deserialize, ToSchema)]
#[schema(as = Warning)]
pub struct WarningView {
    /// `low_fit_confidence`, `fov_at_bound`, `fov_poorly_determined` or
    /// `no_alignment_gain`.
    pub code: String,
    /// What it means, for a person.
    pub message: String,
}

impl From<crate::warning::Warning> for WarningView {
    fn from(w: crate::warning::Warning) -> Self {
        Self { code: w.code, message: w.message }
    }
}

/// Another view that fits nearly as well.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(as = CameraFitAlternative)]
pub struct CameraFitAlternativeView {
    /// The camera (camera JSON, SPEC §3).
    #[schema(value_type = Object)]
    pub camera: serde_json::Value,
    /// Its residual.
    pub residual: f64,
}

impl From<crate::api::CameraFitJson> for CameraFitView {
    fn from(fit: crate::api::CameraFitJson) -> Self {
        CameraFitView {
            camera: fit.camera,
            residual: fit.residual,
            confidence: fit.confidence,
            alternatives: fit
                .alternatives
                .into_iter()
                .map(|a| CameraFitAlternativeView { camera: a.camera, residual: a.residual })
                .collect(),
            seconds: fit.seconds,
            fov_interval_deg: fit.fov_interval_deg,
            fov_profile: fit.fov_profile,
            warnings: fit.warnings.into_iter().map(WarningView::from).collect(),
        }
    }
}
