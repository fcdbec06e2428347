//! The worker process: `human-perspective work-job DIR`, started by the server for each run of
//! a training job (never by hand). The server writes the job's inputs into `DIR`; the child
//! trains through the same [`api::train_model`] as the CLI's `train`, reports progress and
//! its end as JSON lines (`Event`) on stdout and leaves its output in `DIR`.
//!
//! The child stops when its stdin closes or receives a line: the server closes it to cancel
//! or shut down, and the kernel closes it when the server dies (even by `kill -9`), so a
//! child never outlives its server. It caps its own address space (`RLIMIT_AS`) before
//! loading anything, so a runaway allocation fails in the child, not on the machine.

use std::io::{BufRead, Write};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::api::{self, ApiError, FitParams, Surface, SurfaceParams, TrainConfig, TrainingCamera};
use crate::cancel::CancelFlag;
use crate::io::camera::ProjectionKind;
use crate::io::mesh::{MeshLimits, UpAxis, parse_obj};
use crate::io::sketch::{SketchLimits, parse_sketch_sniffed};
use crate::service::store::Progress;

/// The run's settings (JSON), written by the server.
pub(super) const SETTINGS_FILE: &str = "settings.json";
/// The mesh's OBJ bytes.
pub(super) const MESH_FILE: &str = "mesh.obj";
/// The sketch file as uploaded.
pub(super) const SKETCH_FILE: &str = "sketch";
/// Camera JSON.
pub(super) const CAMERA_FILE: &str = "camera.json";
/// The files of the job's further sketch `index` (from 0) and its camera JSON.
pub(super) fn other_view_files(index: usize) -> (String, String) {
    (format!("{SKETCH_FILE}-{}", index + 2), format!("camera-{}.json", index + 2))
}
/// Training configuration JSON.
pub(super) const CONFIG_FILE: &str = "config.json";
/// Output: the `.hpm` model file.
pub(super) const MODEL_FILE: &str = "model.hpm";
/// Output: the model's metadata (JSON).
pub(super) const METADATA_FILE: &str = "metadata.json";
/// Output: the training sketch as stroke JSON in the camera's image.
pub(super) const SKETCH_OUT_FILE: &str = "sketch-out.json";

/// The stage of a job whose camera is fitted first.
pub const FITTING_STAGE: &str = "fitting_camera";
/// The share of a job's progress its camera fit takes (a fit takes seconds, training a
/// minute or more).
const FIT_SHARE: f64 = 0.05;

/// How often the child reports progress at most (the server writes it 4 times a second).
const PROGRESS_EVERY: Duration = Duration::from_millis(100);
/// How long a child whose stdin closed waits for its training to stop before exiting anyway
/// (a stage that does not iterate, like matching, does not look at the stop flag).
const SELF_EXIT_GRACE: Duration = Duration::from_secs(3);
/// The exit code of a child that exits because its stdin closed.
const EXIT_STOPPED: i32 = 3;

/// A run's settings: what the server's configuration says about it.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct Settings {
    /// Whether a sketch drawn for another image size is scaled to the camera's.
    pub rescale_sketch: bool,
    /// libtorch intra-op threads (the server's `--torch-threads`).
    pub torch_threads: usize,
    /// The server's mesh limits.
    pub max_mesh_bytes: u64,
    /// The server's mesh limits.
    pub max_mesh_faces: usize,
    /// The server's sketch size limit.
    pub max_sketch_bytes: u64,
    /// The child's `RLIMIT_AS`, bytes (0: none).
    pub address_space_bytes: u64,
    /// The mesh's up axis ([`UpAxis::name`]): the model keeps it.
    pub up_axis: String,
    /// Further sketches of the mesh ([`other_view_files`]).
    #[serde(default)]
    pub other_views: usize,
}

/// One line of the child's stdout.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub(super) enum Event {
    /// Training progress (its fields flattened into the line: `{"event": "progress",
    /// "stage": …}`).
    Progress(Progress),
    /// Trained: the output files are in the directory.
    Trained,
    /// The job cannot succeed, for this reason (bad stored input, a training error).
    Failed {
        /// Shown to the client.
        reason: String,
    },
    /// Stopped because stdin closed or said so.
    Stopped,
    /// Trained, but the disk had no room for the output (a passing fault of the environment,
    /// not of the job): the job runs again.
    NoSpace {
        /// What the filesystem said.
        reason: String,
    },
}

/// Why `work-job` could not run (its directory is not a job's).
#[derive(Debug, thiserror::Error)]
pub enum WorkJobError {
    /// A file of the directory cannot be read or written.
    #[error("{path}: {source}")]
    File {
        /// The file.
        path: PathBuf,
        /// The filesystem's error.
        source: std::io::Error,
    },
    /// The settings file is not the server's.
    #[error("settings.json: {0}")]
    Settings(serde_json::Error),
    /// The address-space limit cannot be set.
    #[error("cannot limit the address space: {0}")]
    Limit(std::io::Error),
}

fn read(dir: &Path, name: &str) -> Result<Vec<u8>, WorkJobError> {
    let path = dir.join(name);
    std::fs::read(&path).map_err(|source| WorkJobError::File { path, source })
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> Result<(), WorkJobError> {
    let path = dir.join(name);
    std::fs::write(&path, bytes).map_err(|source| WorkJobError::File { path, source })
}

/// Whether a write failed for want of space (a full disk, a quota), not for its path.
fn is_storage_full(e: &std::io::Error) -> bool {
    matches!(e.kind(), std::io::ErrorKind::StorageFull | std::io::ErrorKind::QuotaExceeded)
}

/// Writes one event line on stdout; false when nobody reads it any more.
fn emit(event: &Event) -> bool {
    let Ok(line) = serde_json::to_string(event) else { return false };
    let mut out = std::io::stdout().lock();
    writeln!(out, "{line}").and_then(|()| out.flush()).is_ok()
}

/// Runs the job in `dir` (the `work-job` verb). Training's own failures are reported as an
/// `Event::Failed` line, not as an error: an error means `dir` is not a job's directory.
pub fn work_job(dir: &Path) -> Result<(), WorkJobError> {
    let settings: Settings =
        serde_json::from_slice(&read(dir, SETTINGS_FILE)?).map_err(WorkJobError::Settings)?;
    if settings.address_space_bytes > 0 {
        let limit = settings.address_space_bytes;
        rlimit::setrlimit(rlimit::Resource::AS, limit, limit).map_err(WorkJobError::Limit)?;
    }
    let stop = Arc::new(AtomicBool::new(false));
    watch_stdin(stop.clone());
    let mesh_obj = read(dir, MESH_FILE)?;
    let mut views = vec![(read(dir, SKETCH_FILE)?, read(dir, CAMERA_FILE)?)];
    for i in 0..settings.other_views.min(api::MAX_TRAINING_SKETCHES) {
        let (sketch, camera) = other_view_files(i);
        views.push((read(dir, &sketch)?, read(dir, &camera)?));
    }
    let config = read(dir, CONFIG_FILE)?;
    let trained = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        train(&settings, &mesh_obj, &views, &config, &stop)
    }));
    let event = match trained {
        Ok(Ok(output)) => {
            let written = write(dir, MODEL_FILE, &output.hpm)
                .and_then(|()| write(dir, METADATA_FILE, &output.metadata))
                .and_then(|()| write(dir, SKETCH_OUT_FILE, &output.sketch));
            match written {
                Ok(()) => Event::Trained,
                Err(WorkJobError::File { path, source }) if is_storage_full(&source) => {
                    Event::NoSpace { reason: format!("{}: {source}", path.display()) }
                }
                Err(e) => return Err(e),
            }
        }
        Ok(Err(ApiError::Cancelled)) => Event::Stopped,
        Ok(Err(e)) => Event::Failed { reason: e.to_string() },
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            Event::Failed { reason: format!("internal error: training panicked: {what}") }
        }
    };
    emit(&event);
    Ok(())
}

/// Sets `stop` when stdin gets a line or closes (the server asks, or died), and exits the
/// process if training has not stopped [`SELF_EXIT_GRACE`] later.
fn watch_stdin(stop: Arc<AtomicBool>) {
    let spawned = std::thread::Builder::new().name("stdin-watch".into()).spawn(move || {
        let mut line = String::new();
        // Any line, the end of the stream or an error all mean the same: stop.
        let _ = std::io::stdin().lock().read_line(&mut line);
        stop.store(true, Ordering::SeqCst);
        std::thread::sleep(SELF_EXIT_GRACE);
        std::process::exit(EXIT_STOPPED);
    });
    if spawned.is_err() {
        // Without the watcher the child could outlive its server: do not train.
        std::process::exit(EXIT_STOPPED);
    }
}

/// The output files' contents.
struct Output {
    hpm: Vec<u8>,
    metadata: Vec<u8>,
    sketch: Vec<u8>,
}

/// Total iterations of a configuration's stages, for the 0–1 progress (its cameras
/// `fitted`: refined first).
fn total_iterations(config: &TrainConfig, fitted: bool) -> usize {
    let mut total = config.initial.iterations * (1 + config.refinement_stages(fitted));
    if config.augmentation.enabled {
        total += config.augmentation.rounds.iter().map(|r| r.optim.iterations).sum::<usize>();
    }
    total.max(1)
}

/// Parses the inputs (they were validated when the job was posted), trains, returns the
/// output files.
fn train(
    settings: &Settings,
    mesh_obj: &[u8],
    views: &[(Vec<u8>, Vec<u8>)],
    config: &[u8],
    stop: &AtomicBool,
) -> Result<Output, ApiError> {
    let mut config = api::parse_train_config(config)?;
    // The server owns libtorch's thread count; a job's config cannot change it.
    config.threads = settings.torch_threads;
    let mesh_limits =
        MeshLimits { max_bytes: settings.max_mesh_bytes, max_faces: settings.max_mesh_faces };
    let up = UpAxis::parse(&settings.up_axis).map_err(ApiError::Parameter)?;
    let mesh = parse_obj(mesh_obj, &mesh_limits)?.with_up(up);
    let sketch_limits =
        SketchLimits { max_bytes: settings.max_sketch_bytes, ..SketchLimits::default() };
    let surface = Surface::new(mesh, SurfaceParams::default());
    // Every automatic camera is fitted by the same request (the form's fit fields).
    let mut request = None;
    let mut inputs = Vec::with_capacity(views.len());
    for (sketch, camera) in views {
        // Checked (and so vectorized, under the raster share) when the job was posted: it is
        // bounded by the same limits here, and the job's own stop ends the process.
        let sketch = parse_sketch_sniffed(sketch, &sketch_limits, &CancelFlag::never())?;
        match TrainingCamera::parse(&String::from_utf8_lossy(camera))? {
            TrainingCamera::Given(camera) => {
                let sketch = sketch.fit_to_image(camera.image, settings.rescale_sketch)?;
                inputs.push((sketch, Some(*camera)));
            }
            TrainingCamera::Fitted(fit) => {
                request.get_or_insert(fit);
                inputs.push((sketch, None));
            }
        }
    }
    // Cameras to fit come first: stage `fitting_camera`, the first FIT_SHARE of progress.
    let fit_share = if request.is_some() { FIT_SHARE } else { 0.0 };
    let views = api::assemble_views(inputs, |sketches, given_fov| {
        let Some(request) = &request else {
            return Err(ApiError::Parameter("a camera to fit without its fit request".into()));
        };
        let cancel = CancelFlag::new();
        let mut last_report: Option<Instant> = None;
        let mut params = request.params(FitParams::default().max_seconds)?;
        if let (None, Some(fov), ProjectionKind::Perspective) =
            (request.fov_y_deg, given_fov, params.projection)
        {
            params = params.with_fixed_fov(fov);
        }
        api::fit_cameras(
            &surface,
            sketches,
            request.image,
            &params,
            request.min_fit_confidence,
            &mut |fraction| {
                if stop.load(Ordering::SeqCst) {
                    cancel.cancel();
                }
                if last_report.is_none_or(|t| t.elapsed() >= PROGRESS_EVERY) {
                    last_report = Some(Instant::now());
                    let event = Event::Progress(Progress {
                        stage: FITTING_STAGE.into(),
                        fraction: FIT_SHARE * fraction,
                        ..Progress::default()
                    });
                    if !emit(&event) {
                        cancel.cancel();
                    }
                }
            },
            &cancel,
        )
    })?;
    let fitted = views.iter().any(|(_, _, fit)| fit.is_some());
    let total = total_iterations(&config, fitted) as f64;
    let (mut offset, mut stage_name, mut stage_len) = (0usize, String::new(), 0usize);
    let mut last_report: Option<Instant> = None;
    let training: Vec<api::TrainingView> = views
        .iter()
        .map(|(camera, sketch, fit)| api::TrainingView { camera, sketch, fit: fit.as_ref() })
        .collect();
    let output = api::train_model(mesh_obj, &surface, &training, &config, &mut |p| {
        let new_stage = p.stage != stage_name;
        if new_stage {
            offset += stage_len;
            stage_name = p.stage.to_string();
        }
        stage_len = p.iterations;
        if new_stage || last_report.is_none_or(|t| t.elapsed() >= PROGRESS_EVERY) {
            last_report = Some(Instant::now());
            let loss = p.loss.total;
            let event = Event::Progress(Progress {
                stage: p.stage.to_string(),
                fraction: fit_share
                    + (1.0 - fit_share) * ((offset + p.iteration) as f64 / total).min(0.99),
                loss: loss.is_finite().then_some(loss),
                iteration: Some(p.iteration),
                iterations: Some(p.iterations),
                loss_terms: Some(p.loss.into()),
            });
            if !emit(&event) {
                stop.store(true, Ordering::SeqCst);
            }
        }
        if stop.load(Ordering::SeqCst) { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
    })?;
    let metadata = serde_json::to_vec(&output.trained.metadata)?;
    let sketch = views.first().map(|(_, s, _)| s.to_json().to_string()).unwrap_or_default();
    Ok(Output { hpm: output.hpm, metadata, sketch: sketch.into_bytes() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::service::resources::LossTermsView;

    /// The progress line's shape is the run directory protocol: a fitting line without
    /// iterations, a training line with them, and a loss that was not finite (null).
    #[test]
    fn progress_lines_keep_their_shape() {
        let fitting =
            r#"{"event":"progress","stage":"fitting_camera","fraction":0.05,"loss":null}"#;
        let parsed: Event = serde_json::from_str(fitting).unwrap();
        let expected =
            Progress { stage: FITTING_STAGE.into(), fraction: 0.05, ..Progress::default() };
        assert_eq!(parsed, Event::Progress(expected));
        let training = Event::Progress(Progress {
            stage: "initial".into(),
            fraction: 0.5,
            loss: Some(0.25),
            iteration: Some(3),
            iterations: Some(10),
            loss_terms: Some(LossTermsView { data: Some(0.5), ..LossTermsView::default() }),
        });
        let line = serde_json::to_string(&training).unwrap();
        assert!(
            line.starts_with(r#"{"event":"progress","stage":"initial","fraction":0.5,"#),
            "{line}"
        );
        assert!(
            line.contains(r#""iteration":3,"iterations":10,"loss_terms":{"data":0.5,"#),
            "{line}"
        );
        assert_eq!(serde_json::from_str::<Event>(&line).unwrap(), training);
    }
}
