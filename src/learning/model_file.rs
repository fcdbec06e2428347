//! The model file (`.hpm`): what a trained deviation is, in one self-describing file.
//!
//! Layout: the magic line `HPM1\n`, a little-endian `u64` length and that many bytes of
//! JSON metadata, a `u64` length and that many bytes of weights in the safetensors format
//! (f32, named by their VarStore paths), a `u64` length and the training mesh's OBJ bytes
//! (length 0: none), so a model file renders its own mesh, and (since format version 3) a
//! `u64` length and the artist's training sketch as stroke JSON in the training camera's
//! image (length 0: none), so it can draw the sketch it learned from beside its renders.
//! Version 2 files end after the mesh and are read as carrying no sketch. The metadata
//! carries everything needed to use the weights: the architecture, the training mesh's
//! normalization and camera, the source mesh's hash, the training configuration and the
//! metrics. Inside the service models are database rows; the file is the export/import
//! format.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use tch::{Kind, Tensor};

use super::mlp::MlpConfig;
use super::model::DeviationModel;
use crate::io::mesh::{Normalization, UpAxis};
use crate::warning::Warning;

const MAGIC: &[u8] = b"HPM1\n";
/// Version of the file this build writes (its metadata schema and layout); files of a
/// version outside [`OLDEST_FORMAT_VERSION`]`..=FORMAT_VERSION` are refused.
pub const FORMAT_VERSION: u32 = 4;
/// The oldest version this build reads: version 2, the same as 3 but for the training
/// sketch's part, which it lacks. Version 4 (issue 29) adds the architecture's global part
/// and residual fade (`mlp.global_deviation`, `mlp.residual_fade_norm`,
/// `mlp.support_points`, with their weights); an older file has neither, whatever today's
/// defaults are.
pub const OLDEST_FORMAT_VERSION: u32 = 2;
/// Largest accepted metadata block (the weights are bounded by the architecture).
const MAX_METADATA_BYTES: u64 = 16 * 1024 * 1024;

/// Everything about a trained model except its weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelMetadata {
    /// The `.hpm` format version that wrote the file ([`FORMAT_VERSION`]).
    pub format_version: u32,
    /// Version of human-perspective that wrote the file.
    pub crate_version: String,
    /// The network's architecture (needed to read the weights back).
    pub mlp: MlpConfig,
    /// Normalization of the training mesh (a render of another mesh uses that mesh's own).
    pub normalization: Normalization,
    /// The training mesh's up axis: what view offsets turn the object about (issue 25).
    /// Files written before it have none and were Y-up.
    #[serde(default)]
    pub up_axis: UpAxis,
    /// The training camera, as camera JSON (view offsets are relative to it).
    pub training_camera: serde_json::Value,
    /// The training mesh's id: the SHA-256 of its OBJ file, hex (its id in the service).
    /// Files written before the field had one name call it `source_mesh_sha256`.
    #[serde(alias = "source_mesh_sha256")]
    pub mesh_id: String,
    /// The training configuration, as given ([`TrainConfig`](super::pipeline::TrainConfig)).
    #[serde(alias = "train_config")]
    pub config: serde_json::Value,
    /// Metrics measured after training (SPEC §9).
    pub metrics: serde_json::Value,
    /// When the training camera was fitted to the sketch (`train --camera auto`, a job
    /// without a camera): the fit's residual, confidence, alternatives and seconds (SPEC
    /// §14, the camera itself being `training_camera`). Absent when the camera was given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_fit: Option<serde_json::Value>,
    /// The other sketches' views when the model learned from several (issue 25): each
    /// `{camera, camera_fit}` (`camera_fit` null when the camera was given).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub other_views: Vec<serde_json::Value>,
    /// What not to trust blindly about the model: its fits' warnings, and
    /// `no_alignment_gain` when it draws the sketch no closer than plain perspective.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<Warning>,
}

/// Why a `.hpm` file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file does not start with the `HPM1` magic.
    #[error("not a human-perspective model file (missing the HPM1 header)")]
    NotAModel,
    /// The file ends inside the named part.
    #[error("model file is truncated ({0})")]
    Truncated(&'static str),
    /// The metadata is larger than the reader accepts, bytes.
    #[error("model metadata is {0} bytes, more than the limit")]
    MetadataTooLarge(u64),
    /// The metadata is not valid JSON of [`ModelMetadata`].
    #[error("model metadata is invalid: {0}")]
    Metadata(#[from] serde_json::Error),
    /// A format version this build cannot read.
    #[error(
        "model format version {found} is not supported (this build reads versions \
         {OLDEST_FORMAT_VERSION} to {FORMAT_VERSION})"
    )]
    Version {
        /// The version the file says.
        found: u32,
    },
    /// The safetensors weights cannot be decoded.
    #[error("model weights are invalid: {0}")]
    Weights(String),
    /// The weights' names or shapes differ from the architecture's.
    #[error("model weights do not fit the architecture: {0}")]
    Incompatible(String),
    /// Bytes after the last part (a concatenated or corrupt file).
    #[error("{0} trailing bytes after the weights")]
    Trailing(usize),
}

/// Hex SHA-256 of some bytes (meshes are identified by content).
pub fn sha256_hex(data: &[u8]) -> String {
    Sha256::digest(data).iter().map(|b| format!("{b:02x}")).collect()
}

/// Serializes a model and its metadata in the layout of [`FORMAT_VERSION`], with the
/// training mesh's OBJ bytes and the training sketch's stroke JSON when given.
pub fn write_model(
    model: &DeviationModel,
    metadata: &ModelMetadata,
    mesh_obj: Option<&[u8]>,
    sketch_json: Option<&[u8]>,
) -> Result<Vec<u8>, ModelError> {
    let meta = serde_json::to_vec(metadata)?;
    let mut named: Vec<(String, Vec<u8>, Vec<usize>)> = Vec::new();
    for (name, tensor) in model.vs.variables() {
        let t = tensor.to_kind(Kind::Float).contiguous();
        let shape: Vec<usize> = t.size().iter().map(|&s| s as usize).collect();
        let values: Vec<f32> = t
            .view([-1])
            .try_into()
            .map_err(|e: tch::TchError| ModelError::Weights(e.to_string()))?;
        named.push((name, values.iter().flat_map(|v| v.to_le_bytes()).collect(), shape));
    }
    named.sort_by(|a, b| a.0.cmp(&b.0));
    let views = named
        .iter()
        .map(|(name, bytes, shape)| {
            safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape.clone(), bytes)
                .map(|v| (name.clone(), v))
                .map_err(|e| ModelError::Weights(format!("{e:?}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let weights = safetensors::tensor::serialize(views, &None)
        .map_err(|e| ModelError::Weights(format!("{e:?}")))?;
    let mut out = Vec::with_capacity(MAGIC.len() + 16 + meta.len() + weights.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&(meta.len() as u64).to_le_bytes());
    out.extend_from_slice(&meta);
    out.extend_from_slice(&(weights.len() as u64).to_le_bytes());
    out.extend_from_slice(&weights);
    for part in [mesh_obj, sketch_json] {
        let part = part.unwrap_or_default();
        out.extend_from_slice(&(part.len() as u64).to_le_bytes());
        out.extend_from_slice(part);
    }
    Ok(out)
}

fn take<'a>(data: &mut &'a [u8], n: u64, what: &'static str) -> Result<&'a [u8], ModelError> {
    let n = usize::try_from(n).map_err(|_| ModelError::Truncated(what))?;
    if data.len() < n {
        return Err(ModelError::Truncated(what));
    }
    let (head, rest) = data.split_at(n);
    *data = rest;
    Ok(head)
}

fn take_len(data: &mut &[u8], what: &'static str) -> Result<u64, ModelError> {
    let bytes = take(data, 8, what)?;
    let mut a = [0u8; 8];
    a.copy_from_slice(bytes);
    Ok(u64::from_le_bytes(a))
}

/// A model file's contents.
pub struct ModelFile {
    /// The model, weights loaded.
    pub model: DeviationModel,
    /// What the file says about it.
    pub metadata: ModelMetadata,
    /// The training mesh's OBJ bytes, if the file carries them.
    pub mesh_obj: Option<Vec<u8>>,
    /// The training sketch as stroke JSON in the training camera's image, if the file
    /// carries it (version 3 files written by a training; never version 2 ones).
    pub sketch_json: Option<Vec<u8>>,
}

/// Reads a model file; every way it can be wrong is a [`ModelError`], never a panic.
pub fn read_model(data: &[u8]) -> Result<ModelFile, ModelError> {
    let mut rest = data;
    if take(&mut rest, MAGIC.len() as u64, "header").ok() != Some(MAGIC) {
        return Err(ModelError::NotAModel);
    }
    let meta_len = take_len(&mut rest, "metadata length")?;
    if meta_len > MAX_METADATA_BYTES {
        return Err(ModelError::MetadataTooLarge(meta_len));
    }
    let meta_bytes = take(&mut rest, meta_len, "metadata")?;
    // Check the version before the full schema, so old/new files get the right message.
    let version = serde_json::from_slice::<serde_json::Value>(meta_bytes)?
        .get("format_version")
        .and_then(|v| v.as_u64())
        .unwrap_or(0) as u32;
    if !(OLDEST_FORMAT_VERSION..=FORMAT_VERSION).contains(&version) {
        return Err(ModelError::Version { found: version });
    }
    let mut metadata: ModelMetadata = serde_json::from_slice(meta_bytes)?;
    if version < 4 {
        metadata.mlp = metadata.mlp.without_extrapolation();
    }
    let weights_len = take_len(&mut rest, "weights length")?;
    let weights = take(&mut rest, weights_len, "weights")?;
    let mesh_len = take_len(&mut rest, "mesh length")?;
    let mesh = take(&mut rest, mesh_len, "mesh")?;
    let mesh_obj = (!mesh.is_empty()).then(|| mesh.to_vec());
    let sketch = if version >= 3 {
        let sketch_len = take_len(&mut rest, "sketch length")?;
        take(&mut rest, sketch_len, "sketch")?
    } else {
        &[]
    };
    let sketch_json = (!sketch.is_empty()).then(|| sketch.to_vec());
    if !rest.is_empty() {
        return Err(ModelError::Trailing(rest.len()));
    }
    // Everything about the weights is checked against the metadata before any tensor or
    // network is allocated: a few hundred bytes of metadata must not cost gigabytes.
    metadata
        .mlp
        .check()
        .map_err(|reason| ModelError::Incompatible(format!("architecture: mlp.{reason}")))?;
    let n = &metadata.normalization;
    if !(n.half_extent > 0.0 && n.half_extent.is_finite() && n.center.iter().all(|c| c.is_finite()))
    {
        return Err(ModelError::Incompatible(
            "the training normalization is not finite and positive".into(),
        ));
    }
    let tensors = safetensors::SafeTensors::deserialize(weights)
        .map_err(|e| ModelError::Weights(format!("{e:?}")))?;
    let stored: HashMap<String, _> = tensors.tensors().into_iter().collect();
    let expected = metadata.mlp.parameter_shapes();
    if stored.len() != expected.len() {
        return Err(ModelError::Incompatible(format!(
            "{} weight tensors, the architecture has {}",
            stored.len(),
            expected.len()
        )));
    }
    let mut values: HashMap<&str, Vec<f32>> = HashMap::with_capacity(expected.len());
    for (name, shape) in &expected {
        let view = stored
            .get(name)
            .ok_or_else(|| ModelError::Incompatible(format!("weight `{name}` is missing")))?;
        let count: usize = shape.iter().product();
        if view.shape() != shape.as_slice()
            || view.dtype() != safetensors::Dtype::F32
            || view.data().len() != 4 * count
        {
            return Err(ModelError::Incompatible(format!(
                "weight `{name}` has shape {:?} ({:?}, {} bytes), expected {shape:?} (F32, {} bytes)",
                view.shape(),
                view.dtype(),
                view.data().len(),
                4 * count
            )));
        }
        let floats: Vec<f32> = view
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        if floats.iter().any(|v| !v.is_finite()) {
            return Err(ModelError::Weights(format!("weight `{name}` has non-finite values")));
        }
        values.insert(name, floats);
    }
    let model = DeviationModel::new(metadata.mlp, 0);
    for (name, mut var) in model.vs.variables() {
        let (Some(floats), shape) = (values.get(name.as_str()), var.size()) else {
            return Err(ModelError::Incompatible(format!("weight `{name}` is not in the file")));
        };
        tch::no_grad(|| var.copy_(&Tensor::from_slice(floats).view(shape.as_slice())));
    }
    Ok(ModelFile { model, metadata, mesh_obj, sketch_json })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn metadata() -> ModelMetadata {
        ModelMetadata {
            format_version: FORMAT_VERSION,
            crate_version: env!("CARGO_PKG_VERSION").into(),
            mlp: MlpConfig { hidden_layers: 2, width: 16, ..MlpConfig::default() },
            normalization: Normalization { center: [0.0, 1.0, 0.0], half_extent: 2.0 },
            up_axis: Default::default(),
            training_camera: serde_json::json!({"image": {"width": 8, "height": 8}}),
            mesh_id: sha256_hex(b"mesh"),
            config: serde_json::json!({}),
            metrics: serde_json::json!({"alignment_ratio": 0.5}),
            camera_fit: None,
            other_views: Vec::new(),
            warnings: Vec::new(),
        }
    }

    fn trained() -> DeviationModel {
        trained_as(MlpConfig { hidden_layers: 2, width: 16, ..MlpConfig::default() })
    }

    fn trained_as(mlp: MlpConfig) -> DeviationModel {
        let model = DeviationModel::new(mlp, 7);
        // Perturb every weight so the round trip is not trivially zeros.
        for (_, mut v) in model.vs.variables() {
            tch::no_grad(|| {
                let noise = Tensor::randn(v.size(), (Kind::Float, tch::Device::Cpu)) * 0.1;
                v.copy_(&(&v + noise))
            });
        }
        model
    }

    #[test]
    fn a_model_round_trips_through_its_file() {
        let model = trained();
        let sketch = br#"{"strokes": [{"points": [[1, 2], [3, 4]]}]}"#;
        let bytes = write_model(&model, &metadata(), Some(b"v 0 0 0"), Some(sketch)).unwrap();
        let file = read_model(&bytes).unwrap();
        assert_eq!(file.metadata, metadata());
        assert_eq!(file.mesh_obj.as_deref(), Some(&b"v 0 0 0"[..]));
        assert_eq!(file.sketch_json.as_deref(), Some(&sketch[..]));
        let back = file.model;
        let p = Tensor::rand([20, 3], (Kind::Float, tch::Device::Cpu));
        let diff = (model.matrices(&p) - back.matrices(&p)).abs().max().double_value(&[]);
        assert_eq!(diff, 0.0);
    }

    #[test]
    fn a_model_with_a_global_part_and_a_support_round_trips() {
        let mlp = MlpConfig {
            hidden_layers: 1,
            width: 8,
            global_deviation: super::super::mlp::GlobalDeviation::Affine,
            residual_fade_norm: 0.2,
            support_points: 5,
            ..MlpConfig::default()
        };
        let mut model = DeviationModel::new(mlp, 3);
        let support: Vec<glam::DVec3> =
            (0..9).map(|i| glam::DVec3::new(i as f64 * 0.1, 0.2, -0.3)).collect();
        model.set_support(&support);
        for (name, mut v) in model.vs.variables() {
            if name != "support" {
                tch::no_grad(|| {
                    v.copy_(&(Tensor::ones(v.size(), (Kind::Float, tch::Device::Cpu)) * 0.01))
                });
            }
        }
        let meta = ModelMetadata { mlp, ..metadata() };
        let back = read_model(&write_model(&model, &meta, None, None).unwrap()).unwrap().model;
        let p = Tensor::rand([20, 3], (Kind::Float, tch::Device::Cpu)) * 4.0 - 2.0;
        let diff = (model.matrices(&p) - back.matrices(&p)).abs().max().double_value(&[]);
        assert_eq!(diff, 0.0);
        // Far from the support the residual has faded: only the global part is left.
        let far = Tensor::from_slice(&[9.0f32, 9.0, 9.0]).view([1, 3]);
        let mut global_only = DeviationModel::new(mlp, 3);
        global_only.set_support(&support);
        for (name, mut v) in global_only.vs.variables() {
            if name.starts_with("global") {
                tch::no_grad(|| {
                    v.copy_(&(Tensor::ones(v.size(), (Kind::Float, tch::Device::Cpu)) * 0.01))
                });
            }
        }
        let diff = (back.matrices(&far) - global_only.matrices(&far)).abs().max().double_value(&[]);
        assert!(diff < 1e-6, "{diff}");
        // Near it, the residual counts.
        let near = Tensor::from_slice(&[0.2f32, 0.2, -0.3]).view([1, 3]);
        let diff =
            (back.matrices(&near) - global_only.matrices(&near)).abs().max().double_value(&[]);
        assert!(diff > 1e-3, "{diff}");
    }

    #[test]
    fn files_before_version_4_read_without_a_global_part_or_fade() {
        let mut old = metadata();
        old.format_version = 3;
        old.mlp = old.mlp.without_extrapolation();
        let model = DeviationModel::new(old.mlp, 7);
        let mut json = serde_json::to_value(&old).unwrap();
        // A version 3 file's architecture has no such fields: today's defaults must not apply.
        let mlp = json["mlp"].as_object_mut().unwrap();
        for field in ["global_deviation", "residual_fade_norm", "support_points"] {
            mlp.remove(field);
        }
        let parsed: ModelMetadata = serde_json::from_value(json).unwrap();
        let bytes = write_model(&model, &parsed, None, None).unwrap();
        let file = read_model(&bytes).unwrap();
        assert_eq!(file.metadata.mlp, old.mlp);
    }

    #[test]
    fn version_2_files_still_read_as_carrying_no_sketch() {
        let mut old = ModelMetadata { format_version: 2, ..metadata() };
        old.mlp = old.mlp.without_extrapolation();
        let bytes = write_model(&trained_as(old.mlp), &old, Some(b"v 0 0 0"), None).unwrap();
        // Version 2 ended after the mesh: without the (empty) sketch part's length.
        let (v2, sketch_len) = bytes.split_at(bytes.len() - 8);
        assert_eq!(sketch_len, [0u8; 8]);
        let file = read_model(v2).unwrap();
        assert_eq!((file.metadata.format_version, file.sketch_json), (2, None));
        assert_eq!(file.mesh_obj.as_deref(), Some(&b"v 0 0 0"[..]));
        // A version 3 file must have the part, even empty.
        let current = write_model(&trained(), &metadata(), None, None).unwrap();
        let cut = &current[..current.len() - 8];
        assert!(matches!(read_model(cut), Err(ModelError::Truncated("sketch length"))));
        let mut ancient = metadata();
        ancient.format_version = 1;
        let err = read_model(&write_model(&trained(), &ancient, None, None).unwrap()).err();
        assert!(matches!(err, Some(ModelError::Version { found: 1 })), "{err:?}");
    }

    #[test]
    fn metadata_written_with_the_old_field_names_still_reads() {
        let mut old = serde_json::to_value(metadata()).unwrap();
        let fields = old.as_object_mut().unwrap();
        let mesh_id = fields.remove("mesh_id").unwrap();
        let config = fields.remove("config").unwrap();
        fields.insert("source_mesh_sha256".into(), mesh_id);
        fields.insert("train_config".into(), config);
        let read: ModelMetadata = serde_json::from_value(old).unwrap();
        assert_eq!(read, metadata());
    }

    #[test]
    fn corrupted_or_incompatible_files_fail_cleanly() {
        let bytes = write_model(&trained(), &metadata(), None, None).unwrap();
        assert!(read_model(&bytes).is_ok_and(|f| f.mesh_obj.is_none() && f.sketch_json.is_none()));
        assert!(matches!(read_model(b"hello"), Err(ModelError::NotAModel)));
        for cut in [6, 20, bytes.len() / 2, bytes.len() - 1] {
            assert!(read_model(&bytes[..cut]).is_err(), "truncated at {cut}");
        }
        let mut trailing = bytes.clone();
        trailing.push(0);
        assert!(matches!(read_model(&trailing), Err(ModelError::Trailing(1))));
        // Flip bytes in the weights region: either the safetensors header breaks or values
        // change — never a panic.
        for at in [bytes.len() - 5, bytes.len() / 2 + 40] {
            let mut flipped = bytes.clone();
            flipped[at] ^= 0xff;
            let _ = read_model(&flipped);
        }
        // A different architecture in the metadata than in the weights.
        let mut meta = metadata();
        meta.mlp.width = 32;
        let mismatched = write_model(&trained(), &meta, None, None).unwrap();
        assert!(matches!(read_model(&mismatched), Err(ModelError::Incompatible(_))));
        // An architecture out of the training bounds is refused by name, and one within
        // them whose weights do not match names the first tensor that differs.
        let mut huge = metadata();
        huge.mlp.width = 4096;
        huge.mlp.hidden_layers = 16;
        let err = read_model(&write_model(&trained(), &huge, None, None).unwrap()).err();
        assert!(
            matches!(&err, Some(ModelError::Incompatible(m)) if m.contains("mlp.width 4096")),
            "{err:?}"
        );
        let mut deep = metadata();
        deep.mlp.hidden_layers = 3;
        let err = read_model(&write_model(&trained(), &deep, None, None).unwrap()).err();
        assert!(
            matches!(&err, Some(ModelError::Incompatible(m)) if m.contains("weight")),
            "{err:?}"
        );
        let mut future = metadata();
        future.format_version = 99;
        assert!(matches!(
            read_model(&write_model(&trained(), &future, None, None).unwrap()),
            Err(ModelError::Version { found: 99 })
        ));
    }
}
