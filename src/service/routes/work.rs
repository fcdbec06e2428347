//! Heavy work under a render slot, shared by the render, contours and camera-fit routes: the
//! slot and the request's cancellation, the model and uploaded mesh loaded once into the
//! caches, and the checks that what a cache holds is still stored; and uploaded sketches
//! parsed, pictures under the raster share.

use std::sync::Arc;
use std::time::{Duration, Instant};

use super::blocking::blocking;
use axum::body::Bytes;

use crate::api::{self, ApiError, Surface, SurfaceParams};
use crate::cancel::{CancelFlag, CancelOnDrop};
use crate::io::mesh::{UpAxis, parse_obj};
use crate::io::sketch::{Sketch, parse_sketch_sniffed, raster_work_bytes};
use crate::service::cache::{RenderableModel, RenderedOutput};
use crate::service::error::ServiceError;
use crate::service::resources::{MeshId, ModelId};
use crate::service::share::{RasterRefused, ShareRefused, WorkShare};
use crate::service::store::{Stored, is_unavailable};
use crate::service::{AppState, InFlightGuard};

/// A render slot ([`AppState::render_slots`]), shared by the request and each piece of
/// blocking work it starts: the permit returns when the last of them ends, so a request that
/// timed out keeps its slot until its work has actually stopped.
pub(super) type Slot = Arc<tokio::sync::OwnedSemaphorePermit>;

/// One request's work under a slot: the slot, and a cancellation flag raised when this is
/// dropped (a request timeout, a client gone: the future holding it is dropped) or by a
/// shutdown, so the blocking work stops at its next check. Renders and drawings take a
/// render slot ([`SlotWork::start`]); camera fits and other long work a slot of
/// [`AppState::long_work`] ([`SlotWork::start_long`]).
pub(super) struct SlotWork<'a> {
    /// The slot, for each blocking task the request starts.
    pub slot: Slot,
    /// The work's cancellation flag.
    pub cancel: CancelFlag,
    /// The share whose slot this is, told how long the work took when it ends.
    share: Option<(&'a WorkShare, Instant)>,
    _raise_on_drop: CancelOnDrop,
    _tracked: InFlightGuard<'a>,
}

fn shutting_down() -> ServiceError {
    ServiceError::Unavailable("the server is shutting down".into())
}

impl<'a> SlotWork<'a> {
    /// Waits for a render slot; `503` when the server is shutting down.
    pub async fn start(state: &'a AppState) -> Result<Self, ServiceError> {
        let permit =
            state.render_slots.clone().acquire_owned().await.map_err(|_| shutting_down())?;
        SlotWork::under(state, permit, None)
    }

    /// Waits for a slot of the long work; `429` with `Retry-After` when the wait and the work
    /// would take longer than the request timeout, `503` when the server is shutting down.
    pub async fn start_long(state: &'a AppState) -> Result<Self, ServiceError> {
        let share = &state.long_work;
        let deadline = tokio::time::Instant::now() + state.config.request_timeout;
        let permit = share.acquire(deadline).await.map_err(|refused| {
            let share = format!(
                "camera fits, model imports and cost estimates run {} at once",
                state.config.long_work_concurrency
            );
            share_refused(state, refused, &share)
        })?;
        SlotWork::under(state, permit, Some((share, Instant::now())))
    }

    fn under(
        state: &'a AppState,
        permit: tokio::sync::OwnedSemaphorePermit,
        share: Option<(&'a WorkShare, Instant)>,
    ) -> Result<Self, ServiceError> {
        let cancel = CancelFlag::new();
        let work = SlotWork {
            slot: Arc::new(permit),
            share,
            _raise_on_drop: cancel.cancel_on_drop(),
            _tracked: state.renders.register(&cancel),
            cancel,
        };
        if state.is_shutting_down() {
            return Err(shutting_down());
        }
        Ok(work)
    }
}

impl Drop for SlotWork<'_> {
    fn drop(&mut self) {
        if let Some((share, started)) = self.share {
            share.record(started.elapsed());
        }
    }
}

/// An uploaded sketch, parsed on the blocking pool. A picture (PNG, JPEG) is vectorized under
/// a permit of [`AppState::raster_work`], a slot and its memory bound held until the work has
/// stopped: `429` with `Retry-After` when no slot is free in time or the budget has too
/// little free now, `413` when the picture alone needs more than one may. The vectorizing
/// stops soon after `cancel` is raised (the request ended).
pub(super) async fn parsed_sketch(
    state: &AppState,
    bytes: Bytes,
    cancel: &CancelFlag,
) -> Result<Sketch, ServiceError> {
    let limits = state.config.sketch_limits();
    let permit = match raster_work_bytes(&bytes, &limits) {
        // Over the bound one picture may need, the parse refuses it before decoding.
        Some(needed) if needed <= limits.max_raster_work_bytes => {
            let deadline = tokio::time::Instant::now() + state.config.request_timeout;
            Some(
                state
                    .raster_work
                    .acquire(needed, deadline)
                    .await
                    .map_err(|r| raster_refused(state, r))?,
            )
        }
        _ => None,
    };
    let cancel = cancel.clone();
    let parsed = blocking("sketch parsing", move || {
        let _permit = permit;
        parse_sketch_sniffed(&bytes, &limits, &cancel)
    })
    .await?;
    parsed.map_err(|e| ApiError::from(e).into())
}

/// A share's refusal: `429` with `Retry-After` when the wait and the work would pass the
/// request timeout (`share` says what runs how many at once), `503` at a shutdown.
fn share_refused(state: &AppState, refused: ShareRefused, share: &str) -> ServiceError {
    match refused {
        ShareRefused::TooLong { wait_secs, run_secs } => ServiceError::TooManyRequests {
            detail: format!(
                "{share}; this one would wait about {wait_secs:.0} s and take about \
                 {run_secs:.0} s, more than the request timeout ({} s)",
                state.config.request_timeout.as_secs()
            ),
            retry_after_secs: wait_secs.ceil().max(1.0) as u64,
        },
        ShareRefused::Closed => shutting_down(),
    }
}

fn raster_refused(state: &AppState, refused: RasterRefused) -> ServiceError {
    let (concurrency, budget_mib) =
        (state.config.raster_concurrency, state.config.raster_memory_bytes >> 20);
    match refused {
        RasterRefused::Share(refused) => share_refused(
            state,
            refused,
            &format!("raster sketches are vectorized {concurrency} at once"),
        ),
        RasterRefused::Memory { needed_mib, free_mib, run_secs } => ServiceError::TooManyRequests {
            detail: format!(
                "vectorizing this picture needs up to {needed_mib} MiB; the raster budget \
                 (--raster-memory-bytes, {budget_mib} MiB) has {free_mib} MiB free now"
            ),
            retry_after_secs: run_secs.ceil().max(1.0) as u64,
        },
    }
}

/// Whether the model (and the uploaded mesh) a cached output drew are still stored; the
/// caches forget what is not.
pub(super) async fn still_stored(
    state: &AppState,
    output: &RenderedOutput,
) -> Result<bool, ServiceError> {
    Ok(model_still_stored(state, &output.model).await?
        && match &output.mesh {
            Some(mesh) => mesh_still_stored(state, mesh).await?,
            None => true,
        })
}

/// How long the store's last word that a cached model or mesh is stored stands in for a new
/// one while the database does not answer: what the caches hold is served through an outage
/// of that length (nothing can be deleted meanwhile: deletions go through the database).
const STILL_STORED_GRACE: Duration = Duration::from_secs(60);

/// Whether `id` (of `kind`) is stored, now; through an outage, what the store said within
/// [`STILL_STORED_GRACE`].
async fn stored_now(state: &AppState, kind: Stored, id: &str) -> Result<bool, ServiceError> {
    match state.store.exists(kind, id).await {
        Ok(stored) => {
            if stored {
                state.cache.confirm(kind, id);
            }
            Ok(stored)
        }
        Err(e)
            if is_unavailable(&e) && state.cache.confirmed_within(kind, id, STILL_STORED_GRACE) =>
        {
            tracing::warn!(error = %e, ?kind, id, "the database does not answer; serving what the cache holds");
            Ok(true)
        }
        Err(e) => Err(e.into()),
    }
}

/// Whether a cached model is still stored: models never change, but another replica may have
/// deleted this one; then every cache forgets it.
async fn model_still_stored(state: &AppState, id: &ModelId) -> Result<bool, ServiceError> {
    let stored = stored_now(state, Stored::Model, id.as_str()).await?;
    if !stored {
        state.cache.forget_model(id);
    }
    Ok(stored)
}

/// [`model_still_stored`] for an uploaded mesh.
async fn mesh_still_stored(state: &AppState, id: &MeshId) -> Result<bool, ServiceError> {
    let stored = stored_now(state, Stored::Mesh, id.as_str()).await?;
    if !stored {
        state.cache.forget_mesh(id);
    }
    Ok(stored)
}

/// The model from the cache, or loaded from the store (and cached) under the render slot.
pub(super) async fn loaded_model(
    state: &AppState,
    id: &ModelId,
    slot: &Slot,
) -> Result<Arc<RenderableModel>, ServiceError> {
    if let Some(m) = state.cache.model(id)
        && model_still_stored(state, id).await?
    {
        return Ok(m);
    }
    let (hpm, sketch) = state
        .store
        .model_blobs(id)
        .await?
        .ok_or_else(|| ServiceError::not_found::<ModelId>(id.as_str()))?;
    let (mesh_limits, sketch_limits) = (state.config.mesh_limits(), state.config.sketch_limits());
    let slot = slot.clone();
    let loaded = blocking("model loading", move || {
        let _slot = slot;
        api::load_model_with_sketch(&hpm, sketch.as_deref(), &mesh_limits, &sketch_limits)
            .map(|(loaded, sketch)| RenderableModel::new(loaded, sketch))
    })
    .await?
    // Imports are checked by the same function; a file stored before it checked everything
    // (or under larger limits) is still the uploader's input: a 4xx naming what is wrong.
    .map_err(|e| match ServiceError::from(e) {
        ServiceError::Invalid(m) => ServiceError::Invalid(format!("stored model `{id}`: {m}")),
        other => other,
    })?;
    let loaded = Arc::new(loaded);
    state.cache.put_model(id, loaded.clone());
    Ok(loaded)
}

/// An uploaded mesh prepared for rendering (parsed, `Surface::new`), from the cache or the
/// store (and cached) under the render slot.
pub(super) async fn prepared_mesh(
    state: &AppState,
    id: &MeshId,
    slot: &Slot,
    cancel: &CancelFlag,
) -> Result<Arc<Surface>, ServiceError> {
    if let Some(s) = state.cache.mesh(id)
        && mesh_still_stored(state, id).await?
    {
        return Ok(s);
    }
    let (obj, up_axis) = state
        .store
        .mesh_obj(id.as_str())
        .await?
        .ok_or_else(|| ServiceError::not_found::<MeshId>(id.as_str()))?;
    let limits = state.config.mesh_limits();
    let (slot, cancel, name) = (slot.clone(), cancel.clone(), id.as_str().to_string());
    let surface = blocking("mesh preparation", move || {
        let _slot = slot;
        let up = UpAxis::parse(&up_axis)
            .map_err(|e| ServiceError::Internal(format!("stored mesh `{name}`'s up axis {e}")))?;
        let mesh = parse_obj(&obj, &limits)
            .map_err(|e| ServiceError::Internal(format!("stored mesh `{name}`: {e}")))?
            .with_up(up);
        // Cancelled: a timed-out request answers nobody; a shutdown answers 503, as `draw`.
        Surface::prepare(mesh, SurfaceParams::default(), &cancel)
            .map(Arc::new)
            .map_err(|_| ServiceError::from(ApiError::Cancelled))
    })
    .await??;
    state.cache.put_mesh(id, surface.clone());
    Ok(surface)
}
