//! Contour extraction time per view (SPEC §13: spot ≤ 10 ms, stanford-bunny ≤ 60 ms at
//! 1024² on 2 cores). Run: `source scripts/env.sh && cargo bench --bench contours`.
//!
//! What is timed is one view of an already prepared mesh — what a render costs once the
//! service has the mesh cached. Preparing the mesh (adjacency, split normals, BVH) happens
//! once per mesh and is timed separately as `prepare/*`.

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use human_perspective::geometry::contours::{ContourParams, extract_contours};
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::{Camera, ImageSize};
use human_perspective::io::mesh::{MeshLimits, load_obj};

fn bench(c: &mut Criterion) {
    for name in ["spot", "stanford-bunny"] {
        let path = format!("{}/../shared/data/meshes/{name}.obj", env!("CARGO_MANIFEST_DIR"));
        let mesh = match load_obj(path.as_ref(), &MeshLimits::default()) {
            Ok(mesh) => mesh,
            Err(e) => panic!("benchmark input {path}: {e}"),
        };
        let (center, radius) = mesh.bounding_sphere();
        let image = ImageSize { width: 1024, height: 1024 };
        let camera = Camera::framing(image, center, radius, DVec3::new(0.6, 0.4, 1.0), 35.0)
            .expect("a framing camera of a real mesh is valid");
        c.bench_function(&format!("prepare/{name}"), |b| {
            b.iter(|| Surface::new(mesh.clone(), SurfaceParams::default()))
        });
        let surface = Surface::new(mesh, SurfaceParams::default());
        let params = ContourParams::default();
        c.bench_function(&format!("contours/{name}/1024"), |b| {
            b.iter(|| extract_contours(&surface, &camera, &params))
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
