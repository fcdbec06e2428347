//! Bounded LRU caches for renders: loaded models (weights, their embedded mesh prepared, the
//! artist's sketch) and prepared meshes (`Surface`), so a render of a warm model only
//! extracts contours and runs the network; and the rendered outputs themselves (the response
//! bodies, by their `ETag`), so a view asked for again is only looked up. Each is bounded by
//! the bytes its entries hold (a prepared mesh about 300 per face: a 1M-face mesh is 300 MB)
//! as well as by a count; an entry larger than its whole bound is used, not kept.

use std::io::Write as _;
use std::sync::{Arc, Mutex, OnceLock};

use axum::body::Bytes;
use lru::LruCache;

use super::resources::{MeshId, ModelId};
use super::store::Stored;
use crate::api::{DeviationModel, LoadedModel, Surface};
use crate::io::camera::Camera;
use crate::io::mesh::{Normalization, UpAxis};
use crate::io::sketch::Sketch;

/// A stored model ready to render.
pub struct RenderableModel {
    /// Only read (no-grad forward passes) once loaded. Behind a mutex because `tch`'s
    /// tensors are not `Sync`; the forward pass is a small part of a render.
    pub model: Mutex<DeviationModel>,
    /// The camera renders are relative to by default.
    pub training_camera: Camera,
    /// The training mesh's normalization: where renders place other meshes.
    pub training: Normalization,
    /// The training mesh's up axis: what views turn the object about.
    pub training_up: UpAxis,
    /// The training mesh the file carries, prepared.
    pub surface: Option<Arc<Surface>>,
    /// The artist's sketch, in the training camera's image.
    pub sketch: Option<Sketch>,
}

impl RenderableModel {
    /// The memory the model holds, bytes: its weights (f32), its prepared mesh and its
    /// sketch's points. What the model cache counts it as.
    pub fn heap_bytes(&self) -> usize {
        let model = self.model.lock().unwrap_or_else(|p| p.into_inner());
        let weights = 4 * model.config.parameter_count();
        let points: usize =
            self.sketch.as_ref().map_or(0, |s| s.strokes.iter().map(|t| t.points_px.len()).sum());
        weights
            + self.surface.as_ref().map_or(0, |s| s.heap_bytes())
            + points * size_of::<glam::DVec2>()
            + size_of::<Self>()
    }

    /// A loaded model file and the sketch stored with it.
    pub fn new(loaded: LoadedModel, sketch: Option<Sketch>) -> Self {
        Self {
            model: Mutex::new(loaded.model),
            training_camera: loaded.training_camera,
            training: loaded.metadata.normalization,
            training_up: loaded.metadata.up_axis,
            surface: loaded.surface.map(Arc::new),
            sketch,
        }
    }
}

/// A content coding a rendered output is also kept in, as the router's compression layer
/// would write it (the same levels), so a compressed hit is a lookup as well.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Coding {
    /// `gzip`, the default level.
    Gzip,
    /// `br`, quality 4 (the layer's: brotli's default, 11, is far too slow on the fly).
    Brotli,
}

impl Coding {
    /// The `Content-Encoding` name.
    pub fn name(self) -> &'static str {
        match self {
            Coding::Gzip => "gzip",
            Coding::Brotli => "br",
        }
    }

    fn encode(self, body: &[u8]) -> std::io::Result<Vec<u8>> {
        let mut out = Vec::with_capacity(body.len() / 4);
        match self {
            Coding::Gzip => {
                let mut gz = flate2::write::GzEncoder::new(out, flate2::Compression::default());
                gz.write_all(body)?;
                out = gz.finish()?;
            }
            Coding::Brotli => {
                let params = brotli::enc::BrotliEncoderParams { quality: 4, ..Default::default() };
                brotli::BrotliCompress(&mut &body[..], &mut out, &params)?;
            }
        }
        Ok(out)
    }
}

/// A render's response body as served, by the `ETag` that names it: a strong validator from
/// the model id and everything that shapes the response, so the same tag means the same bytes.
pub struct RenderedOutput {
    /// `image/svg+xml`, `application/json` or `image/png`.
    pub content_type: &'static str,
    /// The response body.
    pub body: Bytes,
    /// The model drawn: its deletion drops the output.
    pub model: ModelId,
    /// The uploaded mesh drawn (`mesh_id`), if any: its deletion drops the output.
    pub mesh: Option<MeshId>,
    /// The body in each [`Coding`], made when a client first asks for it.
    coded: [OnceLock<Bytes>; 2],
}

impl RenderedOutput {
    /// A response body drawn of `model` (and the uploaded `mesh`).
    pub fn new(
        content_type: &'static str,
        body: Bytes,
        model: ModelId,
        mesh: Option<MeshId>,
    ) -> Self {
        Self { content_type, body, model, mesh, coded: Default::default() }
    }

    /// The body in `coding`, and its bytes when this call made it (to be counted:
    /// [`RenderCache::grew`]); `None` if the encoder failed (then send it uncompressed).
    pub fn coded(&self, coding: Coding) -> Option<(Bytes, usize)> {
        let slot = &self.coded[coding as usize];
        if let Some(coded) = slot.get() {
            return Some((coded.clone(), 0));
        }
        let coded = Bytes::from(coding.encode(&self.body).ok()?);
        // Two requests may encode at once; the first one set is kept and counted.
        let made = if slot.set(coded.clone()).is_ok() { coded.len() } else { 0 };
        Some((slot.get().cloned().unwrap_or(coded), made))
    }
}

/// What an output is counted as against the byte bound when cached: its body, its key and
/// the entry (its codings are counted as they are made).
fn output_cost(etag: &str, output: &RenderedOutput) -> usize {
    output.body.len() + etag.len() + size_of::<RenderedOutput>() + 64
}

/// Rendered outputs by `ETag`, each with the bytes it is counted as, least recently used
/// first out once over `max_bytes`.
struct Outputs {
    entries: LruCache<String, (Arc<RenderedOutput>, usize)>,
    bytes: usize,
    max_bytes: usize,
}

impl Outputs {
    fn remove_where(&mut self, drop: impl Fn(&RenderedOutput) -> bool) {
        let gone: Vec<String> =
            self.entries.iter().filter(|(_, (o, _))| drop(o)).map(|(k, _)| k.clone()).collect();
        for etag in gone {
            if let Some((_, cost)) = self.entries.pop(&etag) {
                self.bytes -= cost;
            }
        }
    }

    fn evict_over_bound(&mut self) {
        while self.bytes > self.max_bytes {
            let Some((_, (_, cost))) = self.entries.pop_lru() else { break };
            self.bytes -= cost;
        }
    }
}

/// Values by key, each with the bytes it is counted as, least recently used first out once
/// over `max_bytes` (or `max_entries`).
struct Sized<K: std::hash::Hash + Eq, V> {
    entries: LruCache<K, (V, usize)>,
    bytes: usize,
    max_bytes: usize,
    max_entries: usize,
}

impl<K: std::hash::Hash + Eq, V: Clone> Sized<K, V> {
    fn new(max_entries: usize, max_bytes: usize) -> Self {
        Self {
            entries: LruCache::unbounded(),
            bytes: 0,
            max_bytes,
            max_entries: max_entries.max(1),
        }
    }

    fn get(&mut self, key: &K) -> Option<V> {
        self.entries.get(key).map(|(v, _)| v.clone())
    }

    /// Keeps `value` as `bytes`, evicting the least recently used until all fit; a value
    /// larger than the whole bound is not kept.
    fn put(&mut self, key: K, value: V, bytes: usize) {
        if bytes > self.max_bytes {
            self.pop(&key);
            return;
        }
        if let Some((_, old)) = self.entries.put(key, (value, bytes)) {
            self.bytes -= old;
        }
        self.bytes += bytes;
        while self.bytes > self.max_bytes || self.entries.len() > self.max_entries {
            let Some((_, (_, cost))) = self.entries.pop_lru() else { break };
            self.bytes -= cost;
        }
    }

    fn pop(&mut self, key: &K) {
        if let Some((_, cost)) = self.entries.pop(key) {
            self.bytes -= cost;
        }
    }
}

/// What the caches may hold.
#[derive(Debug, Clone, Copy)]
pub struct CacheBounds {
    /// Loaded models, at most.
    pub models: usize,
    /// Their bytes together ([`RenderableModel::heap_bytes`]).
    pub model_bytes: usize,
    /// Prepared meshes, at most.
    pub meshes: usize,
    /// Their bytes together ([`Surface::heap_bytes`]).
    pub mesh_bytes: usize,
    /// Rendered outputs' bytes together (0: none cached).
    pub output_bytes: usize,
}

/// The caches, shared by concurrent renders.
pub struct RenderCache {
    models: Mutex<Sized<ModelId, Arc<RenderableModel>>>,
    meshes: Mutex<Sized<MeshId, Arc<Surface>>>,
    outputs: Mutex<Outputs>,
    /// When the store last said that a model or mesh (its kind and id) is stored.
    confirmed: Mutex<LruCache<(Stored, String), std::time::Instant>>,
}

/// Confirmations kept: far more than the caches hold, a few hundred KiB.
const CONFIRMATIONS: usize = 4096;

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    // The caches hold only immutable values; a poisoned lock is still consistent.
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl RenderCache {
    /// Caches within `bounds`.
    pub fn new(bounds: CacheBounds) -> Self {
        Self {
            models: Mutex::new(Sized::new(bounds.models, bounds.model_bytes)),
            meshes: Mutex::new(Sized::new(bounds.meshes, bounds.mesh_bytes)),
            outputs: Mutex::new(Outputs {
                entries: LruCache::unbounded(),
                bytes: 0,
                max_bytes: bounds.output_bytes,
            }),
            confirmed: Mutex::new(LruCache::new(
                std::num::NonZeroUsize::new(CONFIRMATIONS).unwrap_or(std::num::NonZeroUsize::MIN),
            )),
        }
    }

    /// Records that the store said `id` (of `kind`) is stored, now.
    pub fn confirm(&self, kind: Stored, id: &str) {
        lock(&self.confirmed).put((kind, id.to_string()), std::time::Instant::now());
    }

    /// Whether the store said `id` (of `kind`) is stored within the last `within`.
    pub fn confirmed_within(&self, kind: Stored, id: &str, within: std::time::Duration) -> bool {
        let key = (kind, id.to_string());
        lock(&self.confirmed).peek(&key).is_some_and(|at| at.elapsed() <= within)
    }

    /// A cached model (now the most recently used).
    pub fn model(&self, id: &ModelId) -> Option<Arc<RenderableModel>> {
        lock(&self.models).get(id)
    }

    /// Caches a model just read from the store (which confirms it is stored), evicting the
    /// least recently used ones until it fits.
    pub fn put_model(&self, id: &ModelId, model: Arc<RenderableModel>) {
        self.confirm(Stored::Model, id.as_str());
        let bytes = model.heap_bytes();
        lock(&self.models).put(id.clone(), model, bytes);
    }

    /// Drops a deleted model and its rendered outputs.
    pub fn forget_model(&self, id: &ModelId) {
        lock(&self.models).pop(id);
        lock(&self.confirmed).pop(&(Stored::Model, id.as_str().to_string()));
        lock(&self.outputs).remove_where(|o| &o.model == id);
    }

    /// A cached prepared mesh (now the most recently used).
    pub fn mesh(&self, id: &MeshId) -> Option<Arc<Surface>> {
        lock(&self.meshes).get(id)
    }

    /// Caches a prepared mesh just read from the store, evicting the least recently used ones
    /// until it fits.
    pub fn put_mesh(&self, id: &MeshId, surface: Arc<Surface>) {
        self.confirm(Stored::Mesh, id.as_str());
        let bytes = surface.heap_bytes();
        lock(&self.meshes).put(id.clone(), surface, bytes);
    }

    /// Drops a deleted mesh and the rendered outputs that drew it.
    pub fn forget_mesh(&self, id: &MeshId) {
        lock(&self.meshes).pop(id);
        lock(&self.confirmed).pop(&(Stored::Mesh, id.as_str().to_string()));
        lock(&self.outputs).remove_where(|o| o.mesh.as_ref() == Some(id));
    }

    /// The rendered output named `etag` (now the most recently used).
    pub fn output(&self, etag: &str) -> Option<Arc<RenderedOutput>> {
        lock(&self.outputs).entries.get(etag).map(|(output, _)| output.clone())
    }

    /// Caches a rendered output, evicting the least recently used ones until all fit; one
    /// larger than the whole bound is not kept.
    pub fn put_output(&self, etag: &str, output: Arc<RenderedOutput>) {
        let cost = output_cost(etag, &output);
        let mut outputs = lock(&self.outputs);
        if cost > outputs.max_bytes {
            return;
        }
        if let Some((_, old)) = outputs.entries.put(etag.to_string(), (output, cost)) {
            outputs.bytes -= old;
        }
        outputs.bytes += cost;
        outputs.evict_over_bound();
    }

    /// Counts `bytes` more for the output cached as `etag` (a coding of it was made), if it
    /// is still that one; evicts to fit.
    pub fn grew(&self, etag: &str, output: &Arc<RenderedOutput>, bytes: usize) {
        let mut outputs = lock(&self.outputs);
        let Some((cached, cost)) = outputs.entries.peek_mut(etag) else { return };
        if !Arc::ptr_eq(cached, output) {
            return;
        }
        *cost += bytes;
        outputs.bytes += bytes;
        outputs.evict_over_bound();
    }

    /// (models, meshes) cached now, for `/metrics`.
    pub fn sizes(&self) -> (usize, usize) {
        (lock(&self.models).entries.len(), lock(&self.meshes).entries.len())
    }

    /// (models', meshes') bytes as counted against their bounds now, for `/metrics`.
    pub fn byte_sizes(&self) -> (usize, usize) {
        (lock(&self.models).bytes, lock(&self.meshes).bytes)
    }

    /// (rendered outputs, their bytes as counted against the bound) cached now, for
    /// `/metrics`.
    pub fn output_sizes(&self) -> (usize, usize) {
        let outputs = lock(&self.outputs);
        (outputs.entries.len(), outputs.bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::service::resources::ResourceId;

    fn bounds(output_bytes: usize) -> CacheBounds {
        CacheBounds { models: 1, model_bytes: 1, meshes: 1, mesh_bytes: 1, output_bytes }
    }

    fn output(model: &ModelId, mesh: Option<&MeshId>, bytes: usize) -> Arc<RenderedOutput> {
        Arc::new(RenderedOutput::new(
            "image/svg+xml",
            Bytes::from(vec![b'x'; bytes]),
            model.clone(),
            mesh.cloned(),
        ))
    }

    #[test]
    fn entries_are_bounded_by_bytes_and_count_least_recently_used_first_out() {
        let mut cache: Sized<u32, &str> = Sized::new(3, 100);
        cache.put(1, "a", 40);
        cache.put(2, "b", 40);
        assert_eq!(cache.get(&1), Some("a"), "now the most recently used");
        cache.put(3, "c", 40);
        assert_eq!((cache.get(&2), cache.bytes), (None, 80), "over 100 bytes: the LRU went");
        cache.put(4, "d", 101);
        assert_eq!((cache.get(&4), cache.bytes), (None, 80), "larger than the bound: not kept");
        cache.put(1, "a2", 10);
        assert_eq!((cache.get(&1), cache.bytes), (Some("a2"), 50), "replaced, recounted");
        cache.put(5, "e", 10);
        cache.put(6, "f", 10);
        assert_eq!(cache.entries.len(), 3, "the count bounds it too");
        assert_eq!(cache.bytes, cache.entries.iter().map(|(_, (_, b))| b).sum::<usize>());
        cache.pop(&6);
        assert_eq!(cache.get(&6), None);
    }

    #[test]
    fn outputs_are_bounded_by_bytes_least_recently_used_first_out() {
        let model = ModelId::parse("00000000-0000-4000-8000-000000000001").unwrap();
        let other = ModelId::parse("00000000-0000-4000-8000-000000000002").unwrap();
        let mesh = MeshId::parse(&"a".repeat(64)).unwrap();
        let one = output_cost("\"a\"", &output(&model, None, 1000));
        let cache = RenderCache::new(bounds(2 * one));
        cache.put_output("\"a\"", output(&model, None, 1000));
        cache.put_output("\"b\"", output(&model, Some(&mesh), 1000));
        assert_eq!(cache.output_sizes(), (2, 2 * one));
        assert!(cache.output("\"a\"").is_some(), "now the most recently used");
        cache.put_output("\"c\"", output(&other, None, 1000));
        assert!(cache.output("\"b\"").is_none(), "the least recently used went");
        assert!(cache.output("\"a\"").is_some() && cache.output("\"c\"").is_some());
        cache.put_output("\"d\"", output(&model, None, 2 * one));
        assert!(cache.output("\"d\"").is_none(), "larger than the bound: not kept");
        assert_eq!(cache.output_sizes(), (2, 2 * one));
        cache.forget_model(&model);
        assert_eq!(cache.output_sizes(), (1, one), "the model's outputs are forgotten");
        cache.put_output("\"b\"", output(&other, Some(&mesh), 1000));
        cache.forget_mesh(&mesh);
        assert_eq!(cache.output_sizes(), (1, one), "the mesh's too");
        let c = cache.output("\"c\"").expect("still cached");
        let (gzip, made) = c.coded(Coding::Gzip).expect("gzip encodes");
        assert!(made == gzip.len() && made > 0 && made < 1000);
        cache.grew("\"c\"", &c, made);
        assert_eq!(cache.output_sizes(), (1, one + made), "a coding counts when made");
        assert_eq!(c.coded(Coding::Gzip).expect("kept"), (gzip.clone(), 0), "made once");
        let mut plain = Vec::new();
        std::io::Read::read_to_end(&mut flate2::read::GzDecoder::new(&gzip[..]), &mut plain)
            .expect("gzip decodes");
        assert_eq!(plain, c.body);
        let (br, _) = c.coded(Coding::Brotli).expect("brotli encodes");
        let mut plain = Vec::new();
        brotli::BrotliDecompress(&mut &br[..], &mut plain).expect("brotli decodes");
        assert_eq!(plain, c.body);
        let none = RenderCache::new(bounds(0));
        none.put_output("\"a\"", output(&model, None, 0));
        assert_eq!(none.output_sizes(), (0, 0), "0 bytes: nothing is cached");
    }
}
