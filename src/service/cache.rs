//! Bounded LRU caches for renders: loaded models (weights, their embedded mesh prepared, the
//! artist's sketch) and prepared meshes (`Surface`), so a render of a warm model only
//! extracts contours and runs the network.

use std::num::NonZeroUsize;
use std::sync::{Arc, Mutex};

use lru::LruCache;

use super::resources::{MeshId, ModelId};
use crate::api::LoadedModel;
use crate::geometry::surface::Surface;
use crate::io::camera::Camera;
use crate::io::mesh::Normalization;
use crate::io::sketch::Sketch;
use crate::learning::model::DeviationModel;

/// A stored model ready to render.
pub struct RenderableModel {
    /// Only read (no-grad forward passes) once loaded. Behind a mutex because `tch`'s
    /// tensors are not `Sync`; the forward pass is a small part of a render.
    pub model: Mutex<DeviationModel>,
    /// The camera renders are relative to by default.
    pub training_camera: Camera,
    /// The training mesh's normalization: where renders place other meshes.
    pub training: Normalization,
    /// The training mesh the file carries, prepared.
    pub surface: Option<Arc<Surface>>,
    /// The artist's sketch, in the training camera's image.
    pub sketch: Option<Sketch>,
}

impl RenderableModel {
    /// A loaded model file and the sketch stored with it.
    pub fn new(loaded: LoadedModel, sketch: Option<Sketch>) -> Self {
        Self {
            model: Mutex::new(loaded.model),
            training_camera: loaded.training_camera,
            training: loaded.metadata.normalization,
            surface: loaded.surface.map(Arc::new),
            sketch,
        }
    }
}

/// The caches, shared by concurrent renders.
pub struct RenderCache {
    models: Mutex<LruCache<ModelId, Arc<RenderableModel>>>,
    meshes: Mutex<LruCache<MeshId, Arc<Surface>>>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    // The caches hold only immutable values; a poisoned lock is still consistent.
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl RenderCache {
    /// Caches holding at most `models` models and `meshes` meshes (at least one each).
    pub fn new(models: usize, meshes: usize) -> Self {
        let cap = |n: usize| NonZeroUsize::new(n).unwrap_or(NonZeroUsize::MIN);
        Self {
            models: Mutex::new(LruCache::new(cap(models))),
            meshes: Mutex::new(LruCache::new(cap(meshes))),
        }
    }

    /// A cached model (now the most recently used).
    pub fn model(&self, id: &ModelId) -> Option<Arc<RenderableModel>> {
        lock(&self.models).get(id).cloned()
    }

    /// Caches a model, evicting the least recently used one when full.
    pub fn put_model(&self, id: &ModelId, model: Arc<RenderableModel>) {
        lock(&self.models).put(id.clone(), model);
    }

    /// Drops a deleted model.
    pub fn forget_model(&self, id: &ModelId) {
        lock(&self.models).pop(id);
    }

    /// A cached prepared mesh (now the most recently used).
    pub fn mesh(&self, id: &MeshId) -> Option<Arc<Surface>> {
        lock(&self.meshes).get(id).cloned()
    }

    /// Caches a prepared mesh, evicting the least recently used one when full.
    pub fn put_mesh(&self, id: &MeshId, surface: Arc<Surface>) {
        lock(&self.meshes).put(id.clone(), surface);
    }

    /// Drops a deleted mesh.
    pub fn forget_mesh(&self, id: &MeshId) {
        lock(&self.meshes).pop(id);
    }

    /// (models, meshes) cached now, for `/metrics`.
    pub fn sizes(&self) -> (usize, usize) {
        (lock(&self.models).len(), lock(&self.meshes).len())
    }
}
