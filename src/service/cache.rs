//! Bounded LRU caches for renders: loaded models (weights, metadata, their embedded mesh
//! prepared) and prepared meshes (`Surface`), so a render of a warm model only extracts
//! contours and runs the network.

use std::num::NonZeroUsize;
use std::sync::{Arc, Mutex};

use lru::LruCache;

use crate::geometry::surface::Surface;
use crate::io::camera::Camera;
use crate::io::sketch::Sketch;
use crate::learning::model::DeviationModel;
use crate::learning::model_file::ModelMetadata;

/// A model ready to render.
pub struct LoadedModel {
    /// Only read (no-grad forward passes) once loaded. Behind a mutex because `tch`'s
    /// tensors are not `Sync`; the forward pass is a small part of a render.
    pub model: Mutex<DeviationModel>,
    pub metadata: ModelMetadata,
    pub training_camera: Camera,
    /// The training mesh the file carries, prepared.
    pub surface: Option<Arc<Surface>>,
    /// The artist's sketch, in the training camera's image.
    pub sketch: Option<Sketch>,
}

pub struct RenderCache {
    models: Mutex<LruCache<String, Arc<LoadedModel>>>,
    meshes: Mutex<LruCache<String, Arc<Surface>>>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    // The caches hold only immutable values; a poisoned lock is still consistent.
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl RenderCache {
    pub fn new(models: usize, meshes: usize) -> Self {
        let cap = |n: usize| NonZeroUsize::new(n).unwrap_or(NonZeroUsize::MIN);
        Self {
            models: Mutex::new(LruCache::new(cap(models))),
            meshes: Mutex::new(LruCache::new(cap(meshes))),
        }
    }

    pub fn model(&self, id: &str) -> Option<Arc<LoadedModel>> {
        lock(&self.models).get(id).cloned()
    }

    pub fn put_model(&self, id: &str, model: Arc<LoadedModel>) {
        lock(&self.models).put(id.to_string(), model);
    }

    pub fn forget_model(&self, id: &str) {
        lock(&self.models).pop(id);
    }

    pub fn mesh(&self, id: &str) -> Option<Arc<Surface>> {
        lock(&self.meshes).get(id).cloned()
    }

    pub fn put_mesh(&self, id: &str, surface: Arc<Surface>) {
        lock(&self.meshes).put(id.to_string(), surface);
    }

    pub fn forget_mesh(&self, id: &str) {
        lock(&self.meshes).pop(id);
    }

    pub fn sizes(&self) -> (usize, usize) {
        (lock(&self.models).len(), lock(&self.meshes).len())
    }
}
