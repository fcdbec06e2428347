//! A mesh prepared for line drawing: consistent orientation, edge adjacency, sharp edges,
//! normals split at sharp edges, and a BVH for visibility. Built once per mesh and shared by
//! every view (the service caches it); nothing here depends on the camera.

use glam::DVec3;

use super::visibility::RayCaster;
use crate::cancel::{CancelFlag, Cancelled};
use crate::io::mesh::Mesh;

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
    /// A mesh with fewer faces than this is Loop-subdivided (`geometry::subdivide`), each
    /// step four faces for one, creases kept, until it has at least this many (at most
    /// [`MAX_SUBDIVISION_STEPS`] steps, never past [`MAX_SUBDIVIDED_FACES`]): on a coarse
    /// mesh the contour runs a facet's width inside the outline. 0 is off.
    pub subdivide_below_faces: usize,
}

/// Most Loop steps a coarse mesh is given (64 times its faces).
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

/// The view-independent part of contour extraction.
pub struct Surface {
    /// The cleaned mesh (world coordinates).
    pub mesh: Mesh,
    /// Triangles after orientation repair (may differ from `mesh.triangles` by flips).
    pub triangles: Vec<[u32; 3]>,
    /// Unit normal of each face in `triangles`.
    pub face_normals: Vec<DVec3>,
    /// Edge `k` of face `f` joins corners `k` and `(k+1)%3`; this maps it to an edge index.
    pub face_edges: Vec<[u32; 3]>,
    /// Every edge once, indexed by `face_edges`.
    pub edges: Vec<Edge>,
    /// The edges that are not [`EdgeClass::Smooth`], ascending: the only ones a view draws
    /// as feature lines (1.5% of the bunny's), so a view need not scan every edge.
    pub feature_edges: Vec<u32>,
    /// One normal per face corner (`3·f + k`), averaged only within a smooth group.
    pub corner_normals: Vec<DVec3>,
    /// Longest edge of each face, used to scale visibility tolerances locally.
    pub face_size: Vec<f64>,
    /// Bounding-box diagonal, world units.
    pub mesh_diagonal: f64,
    /// The BVH over the triangles, for visibility.
    pub ray_caster: RayCaster,
    /// What the surface was prepared with.
    pub params: SurfaceParams,
}

impl Surface {
    /// Prepares `mesh` once for every view: orientation, edges, normals, BVH. Work that may
    /// have to stop early (a render whose request timed out) calls [`Surface::prepare`].
    pub fn new(mesh: Mesh, params: SurfaceParams) -> Self {
        match Self::prepare(mesh, params, &CancelFlag::never()) {
            Ok(surface) => surface,
            Err(Cancelled) => unreachable!("a flag nobody raises was raised"),
        }
    }

    /// [`Surface::new`], stopping with [`Cancelled`] soon after `cancel` is raised. Every step
    /// is near-linear in the faces (sorting, hashing, breadth-first walks, union-find), with
    /// no recursion whose depth follows the input.
    pub fn prepare(
        mut mesh: Mesh,
        params: SurfaceParams,
        cancel: &CancelFlag,
    ) -> Result<Self, Cancelled> {
        for _ in 0..MAX_SUBDIVISION_STEPS {
            let faces = mesh.triangles.len();
            if faces >= params.subdivide_below_faces || 4 * faces > MAX_SUBDIVIDED_FACES {
                break;
            }
            // The coarse mesh's creases (contrast test included) decide what stays sharp.
            let coarse = Topology::of(&mesh, params, cancel)?;
            let (positions, triangles) =
                super::subdivide::loop_step(&mesh.positions, &coarse.triangles, &coarse.edges);
            // The object space stays the input mesh's: a model's points mean the same.
            mesh = Mesh { positions, triangles, ..mesh };
            cancel.check()?;
        }
        let oriented = Oriented::of(&mesh, cancel)?;
        // The BVH (half the preparation of a large mesh) needs only the oriented faces: it is
        // built on a second thread while this one classifies the edges and sums the normals.
        let bvh_faces = oriented.triangles.clone();
        let (ray_caster, prepared) = std::thread::scope(|scope| {
            let bvh = scope.spawn(|| RayCaster::new(&mesh.positions, &bvh_faces));
            let prepared = Topology::classify(oriented, &mesh, params, cancel).map(|topology| {
                let corner_normals = split_normals(
                    &mesh.positions,
                    &topology.triangles,
                    &topology.face_normals,
                    &topology.edges,
                );
                (topology, corner_normals)
            });
            let ray_caster = bvh.join().unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            (ray_caster, prepared)
        });
        let (Topology { triangles, face_normals, face_edges, edges }, corner_normals) = prepared?;
        cancel.check()?;
        let feature_edges = (0..edges.len() as u32)
            .filter(|&e| edges[e as usize].class != EdgeClass::Smooth)
            .collect();
        let face_size = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
                a.distance(b).max(b.distance(c)).max(c.distance(a))
            })
            .collect();
        let mesh_diagonal = mesh.bbox_diagonal();
        Ok(Self {
            mesh,
            triangles,
            face_normals,
            face_edges,
            edges,
            feature_edges,
            corner_normals,
            face_size,
            mesh_diagonal,
            ray_caster,
            params,
        })
    }

    /// Position of vertex `v`, world coordinates.
    pub fn position(&self, v: u32) -> DVec3 {
        self.mesh.positions[v as usize]
    }
}

/// A mesh's oriented faces and classified edges: what a subdivision step needs, and the
/// start of a [`Surface`].
struct Topology {
    triangles: Vec<[u32; 3]>,
    face_normals: Vec<DVec3>,
    face_edges: Vec<[u32; 3]>,
    edges: Vec<Edge>,
}

/// A mesh's faces oriented consistently, with their edges: the first step of a
/// [`Topology`], and all the BVH needs.
struct Oriented {
    triangles: Vec<[u32; 3]>,
    edges_raw: Vec<RawEdge>,
    face_edges: Vec<[u32; 3]>,
}

impl Oriented {
    fn of(mesh: &Mesh, cancel: &CancelFlag) -> Result<Self, Cancelled> {
        let mut triangles = mesh.triangles.clone();
        let (edges_raw, face_edges) = build_edges(&triangles);
        cancel.check()?;
        orient_consistently(&mut triangles, &edges_raw, &face_edges);
        cancel.check()?;
        Ok(Self { triangles, edges_raw, face_edges })
    }
}

impl Topology {
    fn of(mesh: &Mesh, params: SurfaceParams, cancel: &CancelFlag) -> Result<Self, Cancelled> {
        Self::classify(Oriented::of(mesh, cancel)?, mesh, params, cancel)
    }

    /// Face normals and every edge's class (smooth, sharp, boundary, non-manifold).
    fn classify(
        oriented: Oriented,
        mesh: &Mesh,
        params: SurfaceParams,
        cancel: &CancelFlag,
    ) -> Result<Self, Cancelled> {
        let Oriented { triangles, edges_raw, face_edges } = oriented;
        let face_normals: Vec<DVec3> = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
                (b - a).cross(c - a).normalize_or_zero()
            })
            .collect();
        let sharp = params.sharp_angle_deg.to_radians();
        // An edge whose cosine is clearly above the angle's is smooth without its arccosine,
        // which most edges of a smooth mesh then never need.
        let clearly_smooth = (sharp >= 0.0).then(|| sharp.cos() + 1e-9);
        let cosines = dihedral_cosines(&triangles, &face_normals, &edges_raw);
        let mut edges: Vec<Edge> = edges_raw
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let class = match e.count {
                    1 => EdgeClass::Boundary,
                    2 => match cosines[i] {
                        None => EdgeClass::Sharp, // the two faces disagree in orientation
                        Some(cos) if clearly_smooth.is_some_and(|c| cos > c) => EdgeClass::Smooth,
                        Some(cos) if cos.acos() <= sharp => EdgeClass::Smooth,
                        Some(cos) => {
                            let bend = cos.acos();
                            let beside = bend_beside(&face_edges, &edges_raw, &cosines, i);
                            if params.crease_contrast > 0.0
                                && bend < params.crease_contrast * beside
                            {
                                EdgeClass::Smooth
                            } else {
                                EdgeClass::Sharp
                            }
                        }
                    },
                    _ => EdgeClass::NonManifold,
                };
                Edge { v: e.v, faces: e.faces, face_count: e.count, class }
            })
            .collect();
        if params.min_crease_length_norm > 0.0 {
            let min_length = params.min_crease_length_norm * mesh.bbox_diagonal();
            smooth_short_creases(&mut edges, &mesh.positions, min_length);
        }
        cancel.check()?;
        Ok(Self { triangles, face_normals, face_edges, edges })
    }
}

/// The cosine of the dihedral angle of every manifold edge whose two faces are consistently
/// oriented (1 for coplanar faces, clamped to [-1, 1]); `None` for the others.
fn dihedral_cosines(
    triangles: &[[u32; 3]],
    face_normals: &[DVec3],
    edges: &[RawEdge],
) -> Vec<Option<f64>> {
    edges
        .iter()
        .map(|e| {
            if e.count != 2 {
                return None;
            }
            let [f0, f1] = e.faces;
            let consistent =
                traverses(&triangles[f0 as usize], e.v) != traverses(&triangles[f1 as usize], e.v);
            let cos = face_normals[f0 as usize].dot(face_normals[f1 as usize]).clamp(-1.0, 1.0);
            consistent.then_some(cos)
        })
        .collect()
}

/// How much the surface bends just beside edge `e`: for each of its two faces the smaller
/// bend of the face's two other edges (a face at a crease corner has two crease edges, but
/// its third edge lies in a smooth side), the larger of the two faces' values. A fold between
/// smooth sides has a small value beside it; faceting has values like the edge's own.
fn bend_beside(
    face_edges: &[[u32; 3]],
    edges: &[RawEdge],
    cosines: &[Option<f64>],
    edge: usize,
) -> f64 {
    // A boundary beside the edge says nothing of the bend; an unoriented or non-manifold
    // neighbour counts as bent all the way.
    let side = |f: u32| -> f64 {
        let min = face_edges[f as usize]
            .iter()
            .filter(|&&other| other as usize != edge && edges[other as usize].count != 1)
            .map(|&other| cosines[other as usize].map_or(std::f64::consts::PI, f64::acos))
            .fold(f64::INFINITY, f64::min);
        if min.is_finite() { min } else { 0.0 }
    };
    edges[edge].faces.iter().map(|&f| side(f)).fold(0.0, f64::max)
}

/// The root of `x` in a union-find forest, halving the path on the way.
fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        parent[x as usize] = parent[parent[x as usize] as usize];
        x = parent[x as usize];
    }
    x
}

/// Reclassifies as smooth the sharp edges of every feature line (sharp edges connected
/// through shared vertices) shorter than `min_length`, world units.
fn smooth_short_creases(edges: &mut [Edge], positions: &[DVec3], min_length: f64) {
    let mut parent: Vec<u32> = (0..positions.len() as u32).collect();
    let sharp = |e: &Edge| e.class == EdgeClass::Sharp;
    for e in edges.iter().filter(|e| sharp(e)) {
        let (a, b) = (find(&mut parent, e.v[0]), find(&mut parent, e.v[1]));
        if a != b {
            parent[a as usize] = b;
        }
    }
    let mut length = vec![0.0; positions.len()];
    for e in edges.iter().filter(|e| sharp(e)) {
        let root = find(&mut parent, e.v[0]) as usize;
        length[root] += positions[e.v[0] as usize].distance(positions[e.v[1] as usize]);
    }
    for e in edges.iter_mut().filter(|e| e.class == EdgeClass::Sharp) {
        if length[find(&mut parent, e.v[0]) as usize] < min_length {
            e.class = EdgeClass::Smooth;
        }
    }
}

struct RawEdge {
    v: [u32; 2],
    /// The first two incident faces, ascending; the first twice at a boundary.
    faces: [u32; 2],
    /// How many faces share the edge.
    count: u32,
}

/// Does the triangle traverse the (sorted) edge `v` in the direction v[0] → v[1]?
fn traverses(tri: &[u32; 3], v: [u32; 2]) -> bool {
    (0..3).any(|k| tri[k] == v[0] && tri[(k + 1) % 3] == v[1])
}

fn build_edges(triangles: &[[u32; 3]]) -> (Vec<RawEdge>, Vec<[u32; 3]>) {
    // Half-edges bucketed by their smaller vertex (a counting sort), each bucket then sorted
    // by the larger one: equal edges become adjacent, in (min, max) order and with their
    // faces ascending (a bucket is filled face by face and its sort is stable). Faster and
    // leaner than a hash map or one sort of every half-edge on large meshes.
    let vertices = triangles.iter().flatten().max().map_or(0, |&v| v as usize + 1);
    let mut start = vec![0u32; vertices + 1];
    for t in triangles {
        for k in 0..3 {
            start[t[k].min(t[(k + 1) % 3]) as usize + 1] += 1;
        }
    }
    for v in 0..vertices {
        start[v + 1] += start[v];
    }
    // (max, face, corner k) in each bucket.
    let mut half = vec![(0u32, 0u32, 0u8); triangles.len() * 3];
    let mut next = start.clone();
    for (f, t) in triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let slot = &mut next[a.min(b) as usize];
            half[*slot as usize] = (a.max(b), f as u32, k as u8);
            *slot += 1;
        }
    }
    let mut edges: Vec<RawEdge> = Vec::with_capacity(half.len() / 2 + 1);
    let mut face_edges = vec![[0u32; 3]; triangles.len()];
    for a in 0..vertices {
        let bucket = &mut half[start[a] as usize..start[a + 1] as usize];
        bucket.sort_by_key(|&(b, _, _)| b);
        for &(b, f, k) in bucket.iter() {
            let v = [a as u32, b];
            match edges.last_mut() {
                Some(e) if e.v == v => {
                    if e.count == 1 {
                        e.faces[1] = f;
                    }
                    e.count += 1;
                }
                _ => edges.push(RawEdge { v, faces: [f, f], count: 1 }),
            }
            face_edges[f as usize][k as usize] = (edges.len() - 1) as u32;
        }
    }
    (edges, face_edges)
}

/// Flips faces so that neighbours across manifold edges traverse the shared edge in
/// opposite directions (a breadth-first walk per connected component). The g-function of
/// interpolated contours and the front/back test of creases both need this.
fn orient_consistently(triangles: &mut [[u32; 3]], edges: &[RawEdge], face_edges: &[[u32; 3]]) {
    let mut visited = vec![false; triangles.len()];
    let mut queue = std::collections::VecDeque::new();
    for seed in 0..triangles.len() {
        if visited[seed] {
            continue;
        }
        visited[seed] = true;
        queue.push_back(seed);
        while let Some(f) = queue.pop_front() {
            for &e in &face_edges[f] {
                let edge = &edges[e as usize];
                if edge.count != 2 {
                    continue;
                }
                let g = if edge.faces[0] as usize == f { edge.faces[1] } else { edge.faces[0] }
                    as usize;
                if visited[g] {
                    continue;
                }
                visited[g] = true;
                if traverses(&triangles[f], edge.v) == traverses(&triangles[g], edge.v) {
                    triangles[g].swap(1, 2);
                }
                queue.push_back(g);
            }
        }
    }
}

/// Corner normals: corners of one vertex are grouped across smooth edges (union-find), and
/// each group gets the angle-weighted mean of its faces' normals. Normals are therefore
/// never averaged across a sharp edge or a boundary.
fn split_normals(
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    face_normals: &[DVec3],
    edges: &[Edge],
) -> Vec<DVec3> {
    let n = triangles.len() * 3;
    let mut parent: Vec<u32> = (0..n as u32).collect();
    let corner_of = |f: u32, v: u32| -> u32 {
        let t = triangles[f as usize];
        3 * f + (0..3).find(|&k| t[k] == v).unwrap_or(0) as u32
    };
    for edge in edges.iter().filter(|e| e.class == EdgeClass::Smooth) {
        for &v in &edge.v {
            let (a, b) = (
                find(&mut parent, corner_of(edge.faces[0], v)),
                find(&mut parent, corner_of(edge.faces[1], v)),
            );
            if a != b {
                parent[a as usize] = b;
            }
        }
    }
    // Each group numbered in order of its first corner, whichever corner the unions made its
    // root: its sum then lives in an array of groups (about one per vertex) rather than of
    // corners, which stays in cache.
    const NONE: u32 = u32::MAX;
    let mut group_of_root = vec![NONE; n];
    let mut group = Vec::with_capacity(n);
    let mut groups = 0;
    for c in 0..n as u32 {
        let slot = &mut group_of_root[find(&mut parent, c) as usize];
        if *slot == NONE {
            *slot = groups;
            groups += 1;
        }
        group.push(*slot);
    }
    let mut sums = vec![DVec3::ZERO; groups as usize];
    for (f, t) in triangles.iter().enumerate() {
        for k in 0..3 {
            let p = positions[t[k] as usize];
            let (u, w) =
                (positions[t[(k + 1) % 3] as usize] - p, positions[t[(k + 2) % 3] as usize] - p);
            let angle = u.angle_between(w);
            sums[group[3 * f + k] as usize] +=
                face_normals[f] * if angle.is_finite() { angle } else { 0.0 };
        }
    }
    let normals: Vec<Option<DVec3>> =
        sums.iter().map(|s| (s.length_squared() > 0.0).then(|| s.normalize())).collect();
    group
        .iter()
        .enumerate()
        .map(|(c, &g)| normals[g as usize].unwrap_or(face_normals[c / 3]))
        .collect()
}
