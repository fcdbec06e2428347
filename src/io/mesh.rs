//! OBJ meshes: parsing (through `tobj`), cleanup, and the normalized object space.
//!
//! What leaves this module is a clean triangle soup with shared vertices: polygons
//! triangulated, duplicate positions welded (the teapot's seams would otherwise show up as
//! boundaries), degenerate and duplicate faces dropped, every coordinate finite. Topology (adjacency,
//! sharp edges, normals) is the geometry layer's business.

use std::borrow::Cow;
use std::collections::{HashMap, HashSet};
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

/// Why a mesh was rejected, naming the line, vertex or face at fault (indices from 0 in
/// input order, lines from 1).
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be opened or read.
    #[error("cannot read mesh file {path}: {source}")]
    Read {
        /// The file, as given.
        path: String,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The input is larger than [`MeshLimits::max_bytes`].
    #[error("mesh is {bytes} bytes, more than the limit of {limit} bytes")]
    TooLarge {
        /// The input's size, bytes.
        bytes: u64,
        /// The limit, bytes.
        limit: u64,
    },
    /// Not UTF-8, or binary.
    #[error("mesh is not OBJ text: byte {offset} is not UTF-8 text (binary file?)")]
    NotText {
        /// The first byte that is not text.
        offset: usize,
    },
    /// OBJ syntax `tobj` rejects.
    #[error(
        "malformed OBJ{}: {reason}",
        line.map(|l| format!(" at line {l}")).unwrap_or_default()
    )]
    Malformed {
        /// The OBJ line, when known.
        line: Option<usize>,
        /// What is wrong.
        reason: String,
    },
    /// More triangles (after triangulation) than [`MeshLimits::max_faces`].
    #[error("mesh has {faces} triangles, more than the limit of {limit}")]
    TooManyFaces {
        /// Triangles in the input.
        faces: usize,
        /// The limit.
        limit: usize,
    },
    /// No triangle survives cleanup.
    #[error(
        "mesh has no faces{}",
        if *.dropped > 0 { format!(" ({} degenerate faces were dropped)", .dropped) } else { String::new() }
    )]
    NoFaces {
        /// Degenerate triangles dropped.
        dropped: usize,
    },
    /// A vertex coordinate that is NaN or infinite.
    #[error(
        "vertex {index} has a non-finite coordinate{}",
        line.map(|l| format!(" at line {l}")).unwrap_or_default()
    )]
    NonFinite {
        /// The vertex.
        index: usize,
        /// Its OBJ line, when parsed from a file.
        line: Option<usize>,
    },
    /// A face refers to a vertex that does not exist.
    #[error("face {face} refers to vertex {index}, but the mesh has {count} vertices")]
    IndexOutOfRange {
        /// The face.
        face: usize,
        /// The vertex index it names.
        index: usize,
        /// Vertices in the mesh.
        count: usize,
    },
    /// Finite coordinates whose bounding box cannot be measured in f64 (it overflows).
    #[error("mesh bounding box cannot be measured (extent {extent:e}): coordinates are too large")]
    Degenerate {
        /// The extent that overflowed, world units.
        extent: f64,
    },
}

/// The map from the mesh file's world coordinates to normalized object space, where the
/// bounding-box centre is the origin and the largest half-extent is 1 (SPEC §3).
///
/// Normalized coordinates are `(world − center) / half_extent`, computed so that, in
/// floating point, every point of the set lies in `[-1,1]^3` and the extreme point on the
/// longest axis lands exactly on ±1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Normalization {
    /// Bounding-box centre, world coordinates.
    pub center: [f64; 3],
    /// Largest half-extent of the bounding box, world units: the world length that becomes 1.
    pub half_extent: f64,
}

impl Normalization {
    /// The normalization of a point set's bounding box; `None` when it is empty, flat in
    /// every axis, or too large to measure.
    pub fn of_points(points: &[DVec3]) -> Option<Self> {
        let (lo, hi) = bounds(points)?;
        // Halve before adding so that huge coordinates do not overflow.
        let center = lo * 0.5 + hi * 0.5;
        // The rounded differences themselves, not `(hi − lo) / 2`: dividing by the largest of
        // them maps it to exactly 1 and, rounding being monotonic, nothing past it.
        let half_extent = (hi - center).max(center - lo).max_element();
        let measurable = half_extent > 0.0 && half_extent.is_finite() && center.is_finite();
        measurable.then_some(Self { center: center.to_array(), half_extent })
    }

    /// Bounding-box centre, world coordinates: the normalized origin.
    pub fn center(&self) -> DVec3 {
        DVec3::from_array(self.center)
    }

    /// Multiplier from world lengths to normalized lengths (`1 / half_extent`).
    pub fn scale(&self) -> f64 {
        1.0 / self.half_extent
    }

    /// World → normalized object space (`p̂`, the learned field's input).
    pub fn to_normalized(&self, world: DVec3) -> DVec3 {
        (world - self.center()) / self.half_extent
    }

    /// Normalized object space → world.
    pub fn to_world(&self, normalized: DVec3) -> DVec3 {
        normalized * self.half_extent + self.center()
    }
}

/// The direction that is up for an object, in its file's coordinates (issue 25): what a
/// turntable turns about, and what is stood upright when another mesh is placed where the
/// training mesh was. Y-up files are the default; many CAD and scanned files are Z-up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpAxis(DVec3);

impl Default for UpAxis {
    fn default() -> Self {
        Self(DVec3::Y)
    }
}

impl UpAxis {
    /// The unit vector.
    pub fn vector(&self) -> DVec3 {
        self.0
    }

    /// A unit axis from any finite non-zero vector.
    pub fn from_vector(v: DVec3) -> Option<Self> {
        let length = v.length();
        // A unit vector is kept bit for bit, so that `name` and `parse` round-trip.
        let unit = if (length - 1.0).abs() <= 2.0 * f64::EPSILON { v } else { v / length };
        (v.is_finite() && length > 1e-12).then_some(Self(unit))
    }

    /// Parses `+y`, `-z`, `x` (a signed axis name) or `x,y,z` (any non-zero vector).
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = || format!("`{text}`: must be a signed axis (+y, -z, …) or a vector x,y,z");
        let t = text.trim();
        let named = |name: &str| match name {
            "x" => Some(DVec3::X),
            "y" => Some(DVec3::Y),
            "z" => Some(DVec3::Z),
            _ => None,
        };
        let v = if let Some(rest) = t.strip_prefix('-') {
            named(rest).map(|v| -v)
        } else {
            named(t.strip_prefix('+').unwrap_or(t))
        };
        let v = match v {
            Some(v) => v,
            None => {
                let parts: Vec<f64> = t
                    .split(',')
                    .map(|c| c.trim().parse::<f64>())
                    .collect::<Result<_, _>>()
                    .map_err(|_| bad())?;
                match parts.as_slice() {
                    [x, y, z] => DVec3::new(*x, *y, *z),
                    _ => return Err(bad()),
                }
            }
        };
        Self::from_vector(v).ok_or_else(bad)
    }

    /// The axis as text: `+y`, `-z`, … for an axis, else `x,y,z`.
    pub fn name(&self) -> String {
        for (v, name) in [(DVec3::X, "x"), (DVec3::Y, "y"), (DVec3::Z, "z")] {
            if self.0 == v {
                return format!("+{name}");
            }
            if self.0 == -v {
                return format!("-{name}");
            }
        }
        format!("{},{},{}", self.0.x, self.0.y, self.0.z)
    }
}

impl Serialize for UpAxis {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(&self.name())
    }
}

impl<'de> Deserialize<'de> for UpAxis {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let text = String::deserialize(deserializer)?;
        Self::parse(&text).map_err(serde::de::Error::custom)
    }
}

/// A cleaned triangle mesh in world coordinates.
#[derive(Debug, Clone)]
pub struct Mesh {
    /// Vertex positions, world coordinates (welded: no two equal).
    pub positions: Vec<DVec3>,
    /// Triangles as indices into `positions`, none degenerate.
    pub triangles: Vec<[u32; 3]>,
    /// The map to normalized object space.
    pub normalization: Normalization,
    /// Which way is up in the file ([`UpAxis`]: `+y` unless the user says otherwise; a file
    /// does not say it).
    pub up: UpAxis,
    /// What cleanup did, for logs and tests.
    pub report: CleanupReport,
}

/// What mesh cleanup did, for logs and tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct CleanupReport {
    /// Vertices given to cleanup (for a file: the vertices its faces use).
    pub input_vertices: usize,
    /// Triangles given to cleanup (for a file: after triangulating its polygons).
    pub input_triangles: usize,
    /// Vertices merged into another one at the same position.
    pub welded_vertices: usize,
    /// Triangles dropped because two corners coincide or all three are collinear.
    pub degenerate_faces: usize,
    /// Triangles dropped because another one has the same three corners (in any order or
    /// orientation): a duplicate adds nothing to a drawing, and thousands of copies of one
    /// face would make a single edge non-manifold thousands of times over.
    pub duplicate_faces: usize,
}

impl Mesh {
    /// The same mesh with `up` as its up axis.
    pub fn with_up(self, up: UpAxis) -> Self {
        Self { up, ..self }
    }

    /// Axis-aligned bounds in world coordinates.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        // A Mesh always has at least one face, so bounds exist.
        bounds(&self.positions).unwrap_or((DVec3::ZERO, DVec3::ZERO))
    }

    /// Centre and radius of the sphere around the bounding box, world units (cameras
    /// frame meshes by it).
    pub fn bounding_sphere(&self) -> (DVec3, f64) {
        let (lo, hi) = self.bounds();
        ((lo + hi) * 0.5, (hi - lo).length() * 0.5)
    }

    /// Length of the bounding-box diagonal, world units.
    pub fn bbox_diagonal(&self) -> f64 {
        let (lo, hi) = self.bounds();
        diagonal(lo, hi)
    }

    /// Builds a mesh from raw positions and triangles, applying the same validation and
    /// cleanup as a parsed file. Used by procedural meshes (examples, tests).
    pub fn from_triangles(
        positions: Vec<DVec3>,
        triangles: Vec<[u32; 3]>,
        limits: &MeshLimits,
    ) -> Result<Self, MeshError> {
        if triangles.len() > limits.max_faces {
            return Err(MeshError::TooManyFaces {
                faces: triangles.len(),
                limit: limits.max_faces,
            });
        }
        if let Some(index) = positions.iter().position(|p| !p.is_finite()) {
            return Err(MeshError::NonFinite { index, line: None });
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
    let text = obj_text(data)?;
    // Validate every line tobj would act on before it allocates anything: tobj's own errors
    // say neither where nor what, it lets a 2-index `f` line through as a line, it keeps
    // non-finite vertices that no face uses, it reads `l` polylines of 3+ points as faces,
    // and it fails on a bare `usemtl`. This pass also gives the exact triangle count for the
    // face limit.
    let checked = check_obj_lines(text)?;
    if checked.triangles > limits.max_faces {
        return Err(MeshError::TooManyFaces { faces: checked.triangles, limit: limits.max_faces });
    }
    let text: Cow<'_, str> = if checked.has_ignored {
        // Blank what tobj must not see, keeping the line numbers.
        let kept = text
            .lines()
            .map(|l| if keyword(l).is_some_and(|k| IGNORED.contains(&k)) { "" } else { l });
        Cow::Owned(kept.collect::<Vec<_>>().join("\n"))
    } else {
        Cow::Borrowed(text)
    };
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let mut reader = std::io::BufReader::new(text.as_bytes());
    let (models, _materials) = tobj::load_obj_buf(&mut reader, &options, |_| {
        // Materials are irrelevant to line drawings, and a mesh must never make us open
        // another file.
        Err(tobj::LoadError::OpenFileFailed)
    })
    // Unreachable for input that passed `check_obj_lines`, kept as a clean error.
    .map_err(|e| MeshError::Malformed { line: None, reason: e.to_string() })?;

    // Concatenate all objects/groups into one mesh (Suzanne's eyes are separate parts).
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for model in &models {
        let m = &model.mesh;
        let base = positions.len();
        if m.positions.len() % 3 != 0 || m.indices.len() % 3 != 0 {
            return Err(MeshError::Malformed {
                line: None,
                reason: "incomplete vertex or face".into(),
            });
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
            return Err(MeshError::TooManyFaces {
                faces: triangles.len(),
                limit: limits.max_faces,
            });
        }
    }
    if positions.len() > u32::MAX as usize {
        return Err(MeshError::Malformed { line: None, reason: "too many vertices".into() });
    }
    Mesh::from_triangles(positions, triangles, limits)
}

/// The bytes as OBJ text: UTF-8 without binary control characters, byte-order mark removed.
fn obj_text(data: &[u8]) -> Result<&str, MeshError> {
    let text =
        std::str::from_utf8(data).map_err(|e| MeshError::NotText { offset: e.valid_up_to() })?;
    // NUL and the other C0 controls never occur in text files; tab, line feed, vertical tab,
    // form feed and carriage return do.
    if let Some(offset) =
        data.iter().position(|&b| b < 0x20 && !matches!(b, b'\t' | b'\n' | 0x0b | 0x0c | b'\r'))
    {
        return Err(MeshError::NotText { offset });
    }
    Ok(text.strip_prefix('\u{feff}').unwrap_or(text))
}

/// What [`check_obj_lines`] learned about a file that passed it.
struct CheckedObj {
    /// Triangles after fan-triangulating every face.
    triangles: usize,
    /// Whether the file has [`IGNORED`] statements.
    has_ignored: bool,
}

/// Statements hidden from tobj: polylines (tobj reads those of 3+ points as faces) and
/// materials (irrelevant to line drawings; tobj fails on a `usemtl` without a name).
const IGNORED: [&str; 3] = ["l", "usemtl", "mtllib"];

fn keyword(line: &str) -> Option<&str> {
    line.split_whitespace().next()
}

/// A number the way tobj parses it (`f32`, or `f64` with its `use_f64` feature), as `f64`.
fn tobj_float(word: &str) -> Option<f64> {
    fn parse_as<T: std::str::FromStr + Into<f64>>(_: &[T], word: &str) -> Option<f64> {
        word.parse::<T>().ok().map(Into::into)
    }
    parse_as(&tobj::Mesh::default().positions, word)
}

/// Validates the statements tobj reads (`v`, `vt`, `vn`, `f`) the way tobj reads them, and
/// reports the first problem with its line number. Vertices must be defined before a face
/// refers to them (which is also how negative, relative indices count).
fn check_obj_lines(text: &str) -> Result<CheckedObj, MeshError> {
    let mut counts = [0usize; 3]; // v, vt, vn defined so far
    let mut triangles = 0usize;
    let mut has_ignored = false;
    for (n, line) in text.lines().enumerate() {
        let at = |reason: String| MeshError::Malformed { line: Some(n + 1), reason };
        let mut words = line.split_whitespace();
        let Some(first) = words.next() else { continue };
        let rest: Vec<&str> = words.collect();
        let numbers = |what: &str, needed: usize| -> Result<Vec<f64>, MeshError> {
            if rest.len() < needed {
                return Err(at(format!(
                    "{what} has {} numbers; it needs {needed} coordinates",
                    rest.len()
                )));
            }
            rest[..needed]
                .iter()
                .map(|w| {
                    tobj_float(w)
                        .ok_or_else(|| at(format!("{what} coordinate `{w}` is not a number")))
                })
                .collect()
        };
        match first {
            "v" => {
                let mut xyz = numbers("vertex", 3)?;
                match rest.len() {
                    3 | 6 => {} // x y z, or x y z r g b
                    4 => {
                        let w = tobj_float(rest[3]).ok_or_else(|| {
                            at(format!("vertex weight `{}` is not a number", rest[3]))
                        })?;
                        if w == 0.0 {
                            return Err(at("vertex weight w is 0".into()));
                        }
                        xyz.push(w);
                    }
                    k => {
                        return Err(at(format!(
                            "vertex has {k} numbers; expected 3 (x y z), 4 (x y z w) or 6 (x y z r g b)"
                        )));
                    }
                }
                if xyz.iter().any(|x| !x.is_finite()) {
                    return Err(MeshError::NonFinite { index: counts[0], line: Some(n + 1) });
                }
                counts[0] += 1;
            }
            "vt" => {
                numbers("texture coordinate", 2)?;
                counts[1] += 1;
            }
            "vn" => {
                numbers("normal", 3)?;
                counts[2] += 1;
            }
            "f" => {
                if rest.len() < 3 {
                    let s = if rest.len() == 1 { "vertex" } else { "vertices" };
                    return Err(at(format!(
                        "face has {} {s}; a face needs at least 3",
                        rest.len()
                    )));
                }
                for word in &rest {
                    check_face_vertex(word, &counts).map_err(at)?;
                }
                triangles = triangles.saturating_add(rest.len() - 2);
            }
            k if IGNORED.contains(&k) => has_ignored = true,
            _ => {}
        }
    }
    Ok(CheckedObj { triangles, has_ignored })
}

/// Checks one `v`, `v/vt`, `v//vn` or `v/vt/vn` word of a face against the numbers of
/// positions, texture coordinates and normals defined so far.
fn check_face_vertex(word: &str, counts: &[usize; 3]) -> Result<(), String> {
    const WHAT: [(&str, &str); 3] = [
        ("vertex", "vertices"),
        ("texture coordinate", "texture coordinates"),
        ("normal", "normals"),
    ];
    let parts: Vec<&str> = word.split('/').collect();
    if parts.len() > 3 || parts[0].is_empty() {
        return Err(format!("face vertex `{word}` is not of the form v, v/vt, v//vn or v/vt/vn"));
    }
    for (k, part) in parts.iter().enumerate() {
        if part.is_empty() {
            continue;
        }
        let ((what, plural), count) = (WHAT[k], counts[k]);
        let defined =
            if count == 1 { format!("1 {what} is") } else { format!("{count} {plural} are") };
        let defined = format!("{defined} defined before this line");
        let index: i64 = match part.parse() {
            Ok(i) => i,
            Err(_) if part.trim_start_matches(['-', '+']).bytes().all(|b| b.is_ascii_digit()) => {
                return Err(format!("face {what} index {part} is out of range: {defined}"));
            }
            Err(_) => {
                return Err(format!("face {what} index `{part}` in `{word}` is not an integer"));
            }
        };
        if index == 0 {
            return Err(format!(
                "face {what} index 0 in `{word}` is invalid: OBJ indices start at 1"
            ));
        }
        if index.unsigned_abs() > count as u64 {
            return Err(format!("face {what} index {index} is out of range: {defined}"));
        }
    }
    Ok(())
}

/// `|hi − lo|` without squaring tiny extents to 0 or huge ones to infinity.
fn diagonal(lo: DVec3, hi: DVec3) -> f64 {
    let size = hi - lo;
    let largest = size.max_element();
    if largest > 0.0 { largest * (size / largest).length() } else { largest }
}

fn bounds(points: &[DVec3]) -> Option<(DVec3, DVec3)> {
    let first = *points.first()?;
    Some(points.iter().fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))))
}

/// Weld distance, as a fraction of the bounding-box diagonal.
const WELD_RELATIVE: f64 = 1e-7;

/// Welds duplicate positions, drops degenerate and duplicate faces and unused vertices,
/// computes the normalization.
fn clean(positions: Vec<DVec3>, triangles: Vec<[u32; 3]>) -> Result<Mesh, MeshError> {
    let input_vertices = positions.len();
    let input_triangles = triangles.len();
    let Some((lo, hi)) = bounds(&positions) else {
        return Err(MeshError::NoFaces { dropped: 0 });
    };
    let diag = diagonal(lo, hi);
    if !diag.is_finite() {
        // Welding and the degeneracy test below are relative to the size: it must exist.
        return Err(MeshError::Degenerate { extent: diag });
    }
    // Weld positions that agree to ~1e-7 of the model size: exporters write seams with the
    // same decimal digits, so equality after this quantization is the right notion.
    let quantum = (diag * WELD_RELATIVE).max(f64::MIN_POSITIVE);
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

    // A triangle is degenerate when a corner lies within the weld distance of the line
    // through the other two: its height over the longest edge is at most `quantum`. (A bound
    // on |cross| alone compares an area with a length: it depends on the model's units and
    // misses corners that are collinear up to the rounding of their decimal digits.)
    // Edges are measured in units of the diagonal so that squares neither overflow nor
    // underflow, whatever the model's units.
    let is_degenerate = |a: DVec3, b: DVec3, c: DVec3| {
        let (ab, ac, bc) = ((b - a) / diag, (c - a) / diag, (c - b) / diag);
        let longest_sq = ab.length_squared().max(ac.length_squared()).max(bc.length_squared());
        ab.cross(ac).length_squared() <= WELD_RELATIVE * WELD_RELATIVE * longest_sq
    };
    let mut degenerate = 0;
    // Faces seen so far, by their sorted corners: duplicates are found by hashing, in time
    // linear in the faces.
    let mut seen: HashSet<[u32; 3]> = HashSet::with_capacity(triangles.len());
    let mut duplicates = 0;
    let mut compact_id = vec![u32::MAX; welded.len()];
    let mut kept_positions = Vec::with_capacity(welded.len());
    let mut kept = Vec::with_capacity(triangles.len());
    for tri in &triangles {
        let t = tri.map(|i| remap[i as usize]);
        let [a, b, c] = t.map(|i| welded[i as usize]);
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || is_degenerate(a, b, c) {
            degenerate += 1;
            continue;
        }
        let mut corners = t;
        corners.sort_unstable();
        if !seen.insert(corners) {
            duplicates += 1;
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
        up: UpAxis::default(),
        report: CleanupReport {
            input_vertices,
            input_triangles,
            welded_vertices: input_vertices - welded.len(),
            degenerate_faces: degenerate,
            duplicate_faces: duplicates,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn up_axes_parse_as_signed_names_or_vectors_and_print_back() {
        for (text, v, name) in [
            ("+y", DVec3::Y, "+y"),
            ("y", DVec3::Y, "+y"),
            ("-z", DVec3::NEG_Z, "-z"),
            (" +z ", DVec3::Z, "+z"),
            ("-x", DVec3::NEG_X, "-x"),
            ("0,0,2", DVec3::Z, "+z"),
        ] {
            let up = UpAxis::parse(text).unwrap();
            assert_eq!(up.vector(), v, "{text}");
            assert_eq!(up.name(), name);
            assert_eq!(UpAxis::parse(&up.name()).unwrap(), up);
        }
        let tilted = UpAxis::parse("0, 1, 1").unwrap();
        assert!((tilted.vector().length() - 1.0).abs() < 1e-12);
        assert_eq!(UpAxis::parse(&tilted.name()).unwrap(), tilted);
        assert_eq!(UpAxis::default().vector(), DVec3::Y);
    }

    #[test]
    fn up_axes_that_are_no_direction_are_refused_by_name() {
        for text in ["", "up", "+w", "0,0,0", "1,2", "nan,1,0", "inf,0,0", "1,2,3,4", "--y"] {
            let err = UpAxis::parse(text).unwrap_err();
            assert!(err.contains(&format!("`{text}`")) && err.contains("+y"), "{text}: {err}");
        }
    }
}
