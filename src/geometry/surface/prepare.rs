//! [`Surface`]: a mesh prepared once for every view.

use glam::DVec3;

use super::subdivide::{Subdivided, keep_only, subdivide};
use super::topology::{Oriented, Topology, split_normals};
use super::types::{Edge, EdgeClass, SurfaceParams};
use crate::cancel::{CancelFlag, Cancelled};
use crate::geometry::visibility::RayCaster;
use crate::io::mesh::Mesh;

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
        mesh: Mesh,
        params: SurfaceParams,
        cancel: &CancelFlag,
    ) -> Result<Self, Cancelled> {
        let Subdivided { mesh, creases } = subdivide(mesh, params, cancel)?;
        let oriented = Oriented::of(&mesh, cancel)?;
        // The BVH (half the preparation of a large mesh) needs only the oriented faces: it is
        // built on a second thread while this one classifies the edges and sums the normals.
        let bvh_faces = oriented.triangles.clone();
        let (ray_caster, prepared) = std::thread::scope(|scope| {
            let bvh = scope.spawn(|| RayCaster::new(&mesh.positions, &bvh_faces));
            let prepared =
                Topology::classify(oriented, &mesh, params, cancel).map(|mut topology| {
                    // A subdivided mesh's creases are its input's: no new fold from a step.
                    if let Some(allowed) = &creases {
                        keep_only(&mut topology.edges, allowed);
                    }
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

    /// The memory the prepared surface holds, bytes (its mesh, topology, normals and BVH):
    /// what a cache counts it as. About 300 bytes per face.
    pub fn heap_bytes(&self) -> usize {
        fn bytes<T>(v: &Vec<T>) -> usize {
            v.capacity() * size_of::<T>()
        }
        bytes(&self.mesh.positions)
            + bytes(&self.mesh.triangles)
            + bytes(&self.triangles)
            + bytes(&self.face_normals)
            + bytes(&self.face_edges)
            + bytes(&self.edges)
            + bytes(&self.feature_edges)
            + bytes(&self.corner_normals)
            + bytes(&self.face_size)
            + self.ray_caster.heap_bytes()
            + size_of::<Self>()
    }

    /// Position of vertex `v`, world coordinates.
    pub fn position(&self, v: u32) -> DVec3 {
        self.mesh.positions[v as usize]
    }
}
