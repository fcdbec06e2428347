//! Visibility by ray casting against a BVH (`obvhs`): a sample is visible when the segment
//! from the eye to it crosses no triangle clearly in front of it.
//!
//! Casting from the eye is exact where a depth buffer is not: at silhouettes the ray grazes
//! the surface, so the caller ignores the sample's own faces and hits within a small,
//! locally scaled distance of the sample (`tolerance`).

use glam::{DVec3, Vec3A};
use obvhs::{
    aabb::Aabb,
    bvh2::{Bvh2, node::Bvh2Node},
    cwbvh::{CwBvh, bvh2_to_cwbvh::bvh2_to_cwbvh},
    ray::Ray,
    triangle::Triangle,
};

use crate::io::camera::Eye;

/// Ray casting against a triangle BVH (`obvhs`), in a local frame centred on the mesh so that
/// f32 traversal keeps precision far from the origin.
pub struct RayCaster {
    bvh: CwBvh,
    /// Triangles in BVH order, in the caster's local frame.
    triangles: Vec<Triangle>,
    /// Original face index of each BVH-ordered triangle.
    face_of: Vec<u32>,
    /// World → local: `(p − origin) · scale`, keeps f32 well-conditioned for any model size.
    origin: DVec3,
    scale: f64,
    /// Distance from which orthographic rays start, local units.
    far_local: f64,
}

/// The heap bytes a vector holds (its capacity, not its length).
fn vec_bytes<T>(v: &[T], capacity: usize) -> usize {
    capacity.max(v.len()) * size_of::<T>()
}

impl RayCaster {
    /// The memory the caster holds, bytes (its BVH and triangles): what a cache counts it as.
    pub fn heap_bytes(&self) -> usize {
        let aabbs = self.bvh.exact_node_aabbs.as_ref();
        vec_bytes(&self.bvh.nodes, self.bvh.nodes.capacity())
            + vec_bytes(&self.bvh.primitive_indices, self.bvh.primitive_indices.capacity())
            + aabbs.map_or(0, |a| vec_bytes(a, a.capacity()))
            + vec_bytes(&self.triangles, self.triangles.capacity())
            + vec_bytes(&self.face_of, self.face_of.capacity())
    }

    /// Builds the BVH over `triangles`.
    pub fn new(positions: &[DVec3], triangles: &[[u32; 3]]) -> Self {
        let (lo, hi) = positions.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        );
        let origin = (lo + hi) * 0.5;
        let half = ((hi - lo) * 0.5).max_element().max(f64::MIN_POSITIVE);
        let scale = 1.0 / half;
        let local = |p: DVec3| -> Vec3A { ((p - origin) * scale).as_vec3().into() };
        let tris: Vec<Triangle> = triangles
            .iter()
            .map(|t| Triangle {
                v0: local(positions[t[0] as usize]),
                v1: local(positions[t[1] as usize]),
                v2: local(positions[t[2] as usize]),
            })
            .collect();
        // obvhs's own builder (PLOC) makes a chain as deep as the input from many heavily
        // overlapping triangles (30 000 near-copies of one face: a minute, then a stack
        // overflow in its recursive conversion); a median split always halves.
        let tree = median_split_bvh2(&tris);
        // Children unordered: a visible sample's ray (most are) visits every node it crosses
        // whatever their order, and ordering them is a fifth of the conversion.
        let bvh = bvh2_to_cwbvh(&tree, 3, false, false);
        // Reorder triangles to the BVH's primitive order for cache-friendly traversal.
        let face_of: Vec<u32> = bvh.primitive_indices.clone();
        let ordered = face_of.iter().map(|&i| tris[i as usize]).collect();
        Self { bvh, triangles: ordered, face_of, origin, scale, far_local: 8.0 }
    }

    /// True when a triangle other than `own_faces` crosses the line of sight from the eye to
    /// `point` more than `tolerance` (world units) in front of the point.
    pub fn occluded(&self, eye: Eye, point: DVec3, own_faces: &[u32], tolerance: f64) -> bool {
        let p = (point - self.origin) * self.scale;
        let tol = tolerance * self.scale;
        let (origin, dir, dist) = match eye {
            Eye::Point(e) => {
                let e = (e - self.origin) * self.scale;
                let d = p - e;
                let len = d.length();
                if !(len > 0.0) {
                    return false;
                }
                (e, d / len, len)
            }
            Eye::Direction(d) => (p - d * self.far_local, d, self.far_local),
        };
        let tmax = dist - tol;
        if !(tmax > 0.0) {
            return false;
        }
        let ray = Ray::new(origin.as_vec3().into(), dir.as_vec3().into(), 0.0, tmax as f32);
        !self.bvh.ray_traverse_miss(ray, |ray, id| {
            if own_faces.contains(&self.face_of[id]) {
                f32::INFINITY
            } else {
                self.triangles[id].intersect(ray)
            }
        })
    }
}

/// A binary BVH over `tris` by object median: each node's triangles are split in half at the
/// median centroid along the longest axis of their centroids' bounds. Depth ⌈log2 n⌉ whatever
/// the input (equal centroids still split in half), O(n log n) time, an explicit stack.
fn median_split_bvh2(tris: &[Triangle]) -> Bvh2 {
    if tris.is_empty() {
        let root = Bvh2Node { aabb: Aabb::empty(), ..Bvh2Node::default() };
        return Bvh2 { nodes: vec![root], ..Bvh2::default() };
    }
    let boxes: Vec<Aabb> = tris.iter().map(Triangle::aabb).collect();
    // Each centroid beside its triangle's index, 16 bytes: the splits read and move them
    // together.
    let mut order: Vec<([f32; 3], u32)> =
        boxes.iter().zip(0..).map(|(b, i)| (b.center().to_array(), i)).collect();
    let mut nodes = vec![Bvh2Node::default()];
    // (node, first, end) over `order`.
    let mut stack = vec![(0usize, 0usize, tris.len())];
    while let Some((node, lo, hi)) = stack.pop() {
        let part = &mut order[lo..hi];
        if part.len() <= 1 {
            nodes[node].prim_count = part.len() as u32;
            nodes[node].first_index = lo as u32;
            continue;
        }
        let mut spread = Aabb::empty();
        for &(centroid, _) in part.iter() {
            spread.extend(Vec3A::from_array(centroid));
        }
        let axis = spread.largest_axis();
        let half = part.len() / 2;
        part.select_nth_unstable_by(half, |a, b| a.0[axis].total_cmp(&b.0[axis]));
        let first = nodes.len();
        nodes.extend([Bvh2Node::default(); 2]);
        nodes[node].prim_count = 0;
        nodes[node].first_index = first as u32;
        stack.push((first, lo, lo + half));
        stack.push((first + 1, lo + half, hi));
    }
    // Bounds bottom-up, each node's from its children's rather than from all its triangles':
    // children come after their parent, so a backward pass meets them first.
    for i in (0..nodes.len()).rev() {
        let node = nodes[i];
        nodes[i].aabb = if node.is_leaf() {
            boxes[order[node.first_index as usize].1 as usize]
        } else {
            let first = node.first_index as usize;
            nodes[first].aabb.union(&nodes[first + 1].aabb)
        };
    }
    let primitive_indices = order.into_iter().map(|(_, i)| i).collect();
    Bvh2 { nodes, primitive_indices, ..Bvh2::default() }
}
