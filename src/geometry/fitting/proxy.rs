//! A lighter stand-in for a dense mesh in the fit's global search (issue 25): the search
//! draws every one of a few hundred view directions at 256² pixels, where a 69k-face bunny
//! and its 12k-face simplification draw the same outline to a pixel, and the drawings' cost
//! follows the faces. The refinement and everything after it use the real mesh.

use crate::geometry::surface::{Surface, SurfaceParams};
use crate::io::mesh::{Mesh, MeshLimits};

/// Meshes with more faces than this are drawn from a proxy in the global search.
pub const PROXY_ABOVE_FACES: usize = 20_000;
/// Faces the proxy aims at.
const PROXY_FACES: usize = 12_000;
/// Largest geometric error of the simplification, as a fraction of the mesh's extent
/// (a 256² drawing of the whole object has pixels of about 1/200 of it).
const PROXY_ERROR: f32 = 0.002;

/// The proxy of `surface` for the global search, or `None` when the mesh is light enough
/// (or the simplification keeps too little to be worth it).
pub fn proxy_of(surface: &Surface) -> Option<Surface> {
    let mesh = &surface.mesh;
    if mesh.triangles.len() <= PROXY_ABOVE_FACES {
        return None;
    }
    let center = mesh.normalization.center();
    // Positions relative to the centre in f32, where meshoptimizer works.
    let positions: Vec<[f32; 3]> = mesh
        .positions
        .iter()
        .map(|p| ((*p - center) / mesh.normalization.half_extent).as_vec3().to_array())
        .collect();
    let bytes: &[u8] = meshopt::typed_to_bytes(&positions);
    let adapter = meshopt::VertexDataAdapter::new(bytes, 12, 0).ok()?;
    let indices: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
    let kept = meshopt::simplify(
        &indices,
        &adapter,
        3 * PROXY_FACES,
        PROXY_ERROR,
        meshopt::SimplifyOptions::None,
        None,
    );
    if kept.len() / 3 > mesh.triangles.len() * 3 / 4 {
        return None;
    }
    let triangles: Vec<[u32; 3]> = kept.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
    let proxy = Mesh::from_triangles(mesh.positions.clone(), triangles, &MeshLimits::default())
        .ok()?
        .with_up(mesh.up);
    // The proxy's own normalization may be a hair smaller (a corner vertex collapsed): the
    // search frames by the real mesh's, so only its drawing is used.
    Some(Surface::new(
        proxy,
        SurfaceParams { subdivide_below_faces: 0, ..SurfaceParams::default() },
    ))
}
