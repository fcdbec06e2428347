//! Topology: faces oriented consistently, every edge once with its faces, each edge's class
//! (smooth, sharp, boundary, non-manifold) and the normals split at the sharp ones.

use glam::DVec3;

use super::types::{Edge, EdgeClass, SurfaceParams};
use crate::cancel::{CancelFlag, Cancelled};
use crate::io::mesh::Mesh;

/// A mesh's oriented faces and classified edges: what a subdivision step needs, and the
/// start of a [`Surface`].
#[derive(Clone)]
pub(super) struct Topology {
    pub(super) triangles: Vec<[u32; 3]>,
    pub(super) face_normals: Vec<DVec3>,
    pub(super) face_edges: Vec<[u32; 3]>,
    pub(super) edges: Vec<Edge>,
}

/// A mesh's faces oriented consistently, with their edges: the first step of a
/// [`Topology`], and all the BVH needs.
pub(super) struct Oriented {
    pub(super) triangles: Vec<[u32; 3]>,
    edges_raw: Vec<RawEdge>,
    face_edges: Vec<[u32; 3]>,
}

impl Oriented {
    pub(super) fn of(mesh: &Mesh, cancel: &CancelFlag) -> Result<Self, Cancelled> {
        let mut triangles = mesh.triangles.clone();
        let (edges_raw, face_edges) = build_edges(&triangles);
        cancel.check()?;
        orient_consistently(&mut triangles, &edges_raw, &face_edges);
        cancel.check()?;
        Ok(Self { triangles, edges_raw, face_edges })
    }
}

impl Topology {
    pub(super) fn of(
        mesh: &Mesh,
        params: SurfaceParams,
        cancel: &CancelFlag,
    ) -> Result<Self, Cancelled> {
        Self::classify(Oriented::of(mesh, cancel)?, mesh, params, cancel)
    }

    /// Face normals and every edge's class (smooth, sharp, boundary, non-manifold).
    pub(super) fn classify(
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
pub(super) fn split_normals(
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
