//! The edges and parameters the preparation shares with subdivision and with every view.

/// How an edge takes part in the drawing, independent of the view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EdgeClass {
    /// Two faces, dihedral angle at most the sharp threshold: normals are shared across it.
    Smooth,
    /// Two faces meeting at more than the sharp threshold: a crease.
    Sharp,
    /// One face: a surface boundary.
    Boundary,
    /// More than two faces: drawn like a crease, never smoothed across.
    NonManifold,
}

/// A mesh edge with its faces and class (SPEC §4's feature edges).
#[derive(Debug, Clone)]
pub struct Edge {
    /// Endpoints, `v[0] < v[1]`.
    pub v: [u32; 2],
    /// Incident faces (one for a boundary, two for manifold edges; the first two otherwise).
    pub faces: [u32; 2],
    /// Faces incident to the edge (may exceed 2 for non-manifold edges).
    pub face_count: u32,
    /// Smooth, sharp, boundary or non-manifold.
    pub class: EdgeClass,
}

/// Parameters of the view-independent preparation.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SurfaceParams {
    /// Dihedral angle above which an edge may be a sharp feature (SPEC §4 default 30°).
    pub sharp_angle_deg: f64,
    /// An edge over [`SurfaceParams::sharp_angle_deg`] is a crease only if its dihedral
    /// angle is at least this many times the bend of the surface just beside it (for each of
    /// its two faces, the smaller bend of the face's other two edges; the larger of the two):
    /// a real crease is a fold between two smooth sides, while the
    /// faceting of a coarse smooth mesh bends every edge about as much as its neighbours.
    /// 0 keeps every edge over the angle.
    pub crease_contrast: f64,
    /// Sharp edges form feature lines (edges joined at shared vertices); a line shorter
    /// than this share of the mesh's bounding-box diagonal is no crease but a few faceted
    /// edges, and is smoothed over. 0 keeps every line.
    pub min_crease_length_norm: f64,
    /// A mesh with fewer faces than this is subdivided (`surface::subdivide`), each step four
    /// faces for one, creases kept, until it has at least this many (at most
    /// [`MAX_SUBDIVISION_STEPS`] steps, never past [`MAX_SUBDIVIDED_FACES`]): on a coarse
    /// mesh the contour runs a facet's width inside the outline. Loop steps, the first of
    /// several keeping every edge over the angle sharp, with the control points fitted so
    /// that the result lies on the input's facets (not inside them, as Loop's alone). 0 is
    /// off.
    pub subdivide_below_faces: usize,
}

/// Most subdivision steps a coarse mesh is given (64 times its faces).
pub const MAX_SUBDIVISION_STEPS: usize = 3;

/// A step that would make more faces than this is not taken, whatever a configuration asks.
pub const MAX_SUBDIVIDED_FACES: usize = 100_000;

impl Default for SurfaceParams {
    fn default() -> Self {
        Self {
            sharp_angle_deg: 30.0,
            crease_contrast: 3.0,
            min_crease_length_norm: 0.0,
            subdivide_below_faces: 4000,
        }
    }
}

impl SurfaceParams {
    /// These parameters with every edge over the angle a crease (no crease-contrast or
    /// feature-length test) and no subdivision: the surface as prepared before issue 13.
    pub fn every_sharp_edge(self) -> Self {
        Self { crease_contrast: 0.0, min_crease_length_norm: 0.0, subdivide_below_faces: 0, ..self }
    }
}
