//! OBJ meshes: parsing (through `tobj`), cleanup, and the normalized object space.
//!
//! What leaves this module is a clean triangle soup with shared vertices: polygons
//! triangulated, duplicate positions welded (the teapot's seams would otherwise show up as
//! boundaries), degenerate faces dropped, every coordinate finite. Topology (adjacency,
//! sharp edges, normals) is the geometry layer's business.

use std::collections::HashMap;
use std::path::Path;

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Limits that keep a hostile or accidental upload from exhausting memory.
#[derive(Debug, Clone, Copy)]
pub struct MeshLimits {
    /// Largest accepted file, in bytes.
    pub max_bytes: u64,
    /// Largest accepted number of triangles after triangulation.
    pub max_faces: usize,
}

impl Default for MeshLimits {
    fn default() -> Self {
        Self { max_bytes: 512 * 1024 * 1024, max_faces: 2_000_000 }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error("cannot read mesh file {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("mesh is {bytes} bytes, more than the limit of {limit} bytes")]
    TooLarge { bytes: u64, limit: u64 },
    #[error("mesh is not valid UTF-8/ASCII OBJ text")]
    NotText,
    #[error("malformed OBJ{}: {reason}", line.map(|l| format!(" at line {l}")).unwrap_or_default())]
    Malformed { line: Option<usize>, reason: String },
    #[error("mesh has {faces} triangles, more than the limit of {limit}")]
    TooManyFaces { faces: usize, limit: usize },
    #[error("mesh has no faces{}", if *.dropped > 0 { format!(" ({} degenerate faces were dropped)", .dropped) } else { String::new() })]
    NoFaces { dropped: usize },
    #[error("vertex {index} has a non-finite coordinate")]
    NonFinite { index: usize },
    #[error("face {face} refers to vertex {index}, but the mesh has {count} vertices")]
    IndexOutOfRange { face: usize, index: usize, count: usize },
    #[error("mesh is flat or a single point (bounding box extent {extent:e})")]
    Degenerate { extent: f64 },
}

/// The map from the mesh file's world coordinates to normalized object space, where the
/// bounding-box centre is the origin and the largest half-extent is 1 (SPEC §3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Normalization {
    /// Bounding-box centre, world coordinates.
    pub center: [f64; 3],
    /// Multiplier from world units to normalized units (1 / largest half-extent).
    pub scale: f64,
}

impl Normalization {
    pub fn of_points(points: &[DVec3]) -> Option<Self> {
        let (lo, hi) = bounds(points)?;
        let half = (hi - lo) * 0.5;
        let extent = half.max_element();
        if !(extent > 0.0) || !extent.is_finite() {
            return None;
        }
        Some(Self { center: ((lo + hi) * 0.5).to_array(), scale: 1.0 / extent })
    }

    pub fn center(&self) -> DVec3 {
        DVec3::from_array(self.center)
    }

    pub fn to_normalized(&self, world: DVec3) -> DVec3 {
        (world - self.center()) * self.scale
    }

    pub fn to_world(&self, normalized: DVec3) -> DVec3 {
        normalized / self.scale + self.center()
    }
}

/// A cleaned triangle mesh in world coordinates.
#[derive(Debug, Clone)]
pub struct Mesh {
    pub positions: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
    pub normalization: Normalization,
    /// What cleanup did, for logs and tests.
    pub report: CleanupReport,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct CleanupReport {
    pub input_vertices: usize,
    pub input_triangles: usize,
    pub welded_vertices: usize,
    pub degenerate_faces: usize,
}

impl Mesh {
    /// Axis-aligned bounds in world coordinates.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        // A Mesh always has at least one face, so bounds exist.
        bounds(&self.positions).unwrap_or((DVec3::ZERO, DVec3::ZERO))
    }

    /// Length of the bounding-box diagonal, world units.
    pub fn bbox_diagonal(&self) -> f64 {
        let (lo, hi) = self.bounds();
        (hi - lo).length()
    }

    /// Builds a mesh from raw positions and triangles, applying the same validation and
    /// cleanup as a parsed file. Used by procedural meshes (examples, tests).
    pub fn from_triangles(
        positions: Vec<DVec3>,
        triangles: Vec<[u32; 3]>,
        limits: &MeshLimits,
    ) -> Result<Self, MeshError> {
        if triangles.len() > limits.max_faces {
            return Err(MeshError::TooManyFaces { faces: triangles.len(), limit: limits.max_faces });
        }
        if let Some(index) = positions.iter().position(|p| !p.is_finite()) {
            return Err(MeshError::NonFinite { index });
        }
        for (face, tri) in triangles.iter().enumerate() {
            if let Some(&bad) = tri.iter().find(|&&i| i as usize >= positions.len()) {
                return Err(MeshError::IndexOutOfRange {
                    face,
                    index: bad as usize,
                    count: positions.len(),
                });
            }
        }
        clean(positions, triangles)
    }
}

/// Reads and cleans an OBJ file.
pub fn load_obj(path: &Path, limits: &MeshLimits) -> Result<Mesh, MeshError> {
    let read_err = |source| MeshError::Read { path: path.display().to_string(), source };
    let bytes = std::fs::metadata(path).map_err(read_err)?.len();
    if bytes > limits.max_bytes {
        return Err(MeshError::TooLarge { bytes, limit: limits.max_bytes });
    }
    let data = std::fs::read(path).map_err(read_err)?;
    parse_obj(&data, limits)
}

/// Parses and cleans OBJ text held in memory (uploads arrive this way).
pub fn parse_obj(data: &[u8], limits: &MeshLimits) -> Result<Mesh, MeshError> {
    if data.len() as u64 > limits.max_bytes {
        return Err(MeshError::TooLarge { bytes: data.len() as u64, limit: limits.max_bytes });
    }
    let text = std::str::from_utf8(data).map_err(|_| MeshError::NotText)?;
    // Cheap upper bound before tobj allocates: every triangle needs an `f` line.
    let face_lines = text.lines().filter(|l| l.trim_start().starts_with("f ")).count();
    if face_lines > limits.max_faces {
        return Err(MeshError::TooManyFaces { faces: face_lines, limit: limits.max_faces });
    }
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let mut reader = std::io::BufReader::new(data);
    let (models, _materials) = tobj::load_obj_buf(&mut reader, &options, |_| {
        // Materials are irrelevant to line drawings, and a mesh must never make us open
        // another file.
        Err(tobj::LoadError::OpenFileFailed)
    })
    .map_err(|e| MeshError::Malformed { line: locate_error_line(text, &e), reason: e.to_string() })?;

    // Concatenate all objects/groups into one mesh (Suzanne's eyes are separate parts).
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for model in &models {
        let m = &model.mesh;
        let base = positions.len();
        if m.positions.len() % 3 != 0 || m.indices.len() % 3 != 0 {
            return Err(MeshError::Malformed { line: None, reason: "incomplete vertex or face".into() });
        }
        positions.extend(
            m.positions.chunks_exact(3).map(|c| DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64)),
        );
        for (k, tri) in m.indices.chunks_exact(3).enumerate() {
            let local = [tri[0] as usize, tri[1] as usize, tri[2] as usize];
            if let Some(&bad) = local.iter().find(|&&i| i >= m.positions.len() / 3) {
                return Err(MeshError::IndexOutOfRange {
                    face: triangles.len() + k,
                    index: bad,
                    count: m.positions.len() / 3,
                });
            }
            triangles.push(local.map(|i| (base + i) as u32));
        }
        if triangles.len() > limits.max_faces {
            return Err(MeshError::TooManyFaces { faces: triangles.len(), limit: limits.max_faces });
        }
    }
    if positions.len() > u32::MAX as usize {
        return Err(MeshError::Malformed { line: None, reason: "too many vertices".into() });
    }
    Mesh::from_triangles(positions, triangles, limits)
}

/// tobj reports what went wrong but not where; find the first line that shows it.
fn locate_error_line(text: &str, err: &tobj::LoadError) -> Option<usize> {
    let tag = match err {
        tobj::LoadError::PositionParseError | tobj::LoadError::ScalingByZeroError => "v",
        tobj::LoadError::NormalParseError => "vn",
        tobj::LoadError::TexcoordParseError => "vt",
        tobj::LoadError::FaceParseError
        | tobj::LoadError::InvalidPolygon
        | tobj::LoadError::FaceVertexOutOfBounds
        | tobj::LoadError::FaceTexCoordOutOfBounds
        | tobj::LoadError::FaceNormalOutOfBounds => "f",
        _ => return None,
    };
    let mut seen_vertices = 0usize;
    for (n, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        let Some(first) = words.next() else { continue };
        if first != tag {
            if first == "v" {
                seen_vertices += 1;
            }
            continue;
        }
        let rest: Vec<&str> = words.collect();
        let bad = match tag {
            "v" => {
                seen_vertices += 1;
                rest.len() < 3 || rest.iter().take(4).any(|w| w.parse::<f32>().is_err())
            }
            "vn" => rest.len() < 3 || rest.iter().any(|w| w.parse::<f32>().is_err()),
            "vt" => rest.is_empty() || rest.iter().any(|w| w.parse::<f32>().is_err()),
            _ => {
                rest.len() < 3
                    || rest.iter().any(|w| {
                        let idx = w.split('/').next().unwrap_or("");
                        match idx.parse::<i64>() {
                            Ok(0) | Err(_) => true,
                            Ok(i) if i > 0 => i as usize > seen_vertices,
                            Ok(i) => i.unsigned_abs() as usize > seen_vertices,
                        }
                    })
            }
        };
        if bad {
            return Some(n + 1);
        }
    }
    None
}

fn bounds(points: &[DVec3]) -> Option<(DVec3, DVec3)> {
    let first = *points.first()?;
    Some(points.iter().fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))))
}

/// Welds duplicate positions, drops degenerate faces and unused vertices, computes the
/// normalization.
fn clean(positions: Vec<DVec3>, triangles: Vec<[u32; 3]>) -> Result<Mesh, MeshError> {
    let input_vertices = positions.len();
    let input_triangles = triangles.len();
    let Some((lo, hi)) = bounds(&positions) else {
        return Err(MeshError::NoFaces { dropped: 0 });
    };
    let diag = (hi - lo).length();
    // Weld positions that agree to ~1e-7 of the model size: exporters write seams with the
    // same decimal digits, so equality after this quantization is the right notion.
    let quantum = (diag * 1e-7).max(f64::MIN_POSITIVE);
    let mut weld_id: HashMap<(i64, i64, i64), u32> = HashMap::with_capacity(positions.len());
    let mut welded: Vec<DVec3> = Vec::with_capacity(positions.len());
    let remap: Vec<u32> = positions
        .iter()
        .map(|&p| {
            let q = ((p - lo) / quantum).round();
            *weld_id.entry((q.x as i64, q.y as i64, q.z as i64)).or_insert_with(|| {
                welded.push(p);
                (welded.len() - 1) as u32
            })
        })
        .collect();

    let area_eps = (diag * 1e-9).powi(2);
    let mut degenerate = 0;
    let mut compact_id = vec![u32::MAX; welded.len()];
    let mut kept_positions = Vec::with_capacity(welded.len());
    let mut kept = Vec::with_capacity(triangles.len());
    for tri in &triangles {
        let t = tri.map(|i| remap[i as usize]);
        let [a, b, c] = t.map(|i| welded[i as usize]);
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || (b - a).cross(c - a).length_squared() <= area_eps {
            degenerate += 1;
            continue;
        }
        kept.push(t.map(|i| {
            let slot = &mut compact_id[i as usize];
            if *slot == u32::MAX {
                kept_positions.push(welded[i as usize]);
                *slot = (kept_positions.len() - 1) as u32;
            }
            *slot
        }));
    }
    if kept.is_empty() {
        return Err(MeshError::NoFaces { dropped: degenerate });
    }
    let normalization =
        Normalization::of_points(&kept_positions).ok_or(MeshError::Degenerate { extent: diag })?;
    Ok(Mesh {
        positions: kept_positions,
        triangles: kept,
        normalization,
        report: CleanupReport {
            input_vertices,
            input_triangles,
            welded_vertices: input_vertices - welded.len(),
            degenerate_faces: degenerate,
        },
    })
}

/// Writes a mesh as OBJ text (examples and tests make their inputs with this).
pub fn write_obj(
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    out: &mut impl std::io::Write,
) -> std::io::Result<()> {
    for p in positions {
        writeln!(out, "v {} {} {}", p.x, p.y, p.z)?;
    }
    for t in triangles {
        writeln!(out, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1)?;
    }
    Ok(())
}
