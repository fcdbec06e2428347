//! Contour extraction time per view (SPEC §13: spot ≤ 10 ms, stanford-bunny ≤ 60 ms at
//! 1024² on 2 cores). Run: `source scripts/env.sh && cargo bench --bench contours`.
//!
//! What is timed is one view of an already prepared mesh — what a render costs once the
//! service has the mesh cached. Preparing the mesh (adjacency, split normals, BVH) happens
//! once per mesh and is timed separately as `prepare/*`.

// The integration tests' loaders of the real meshes.
#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use human_perspective::cancel::CancelFlag;
use human_perspective::geometry::contours::{ContourParams, extract_contours};
use human_perspective::geometry::surface::{Surface, SurfaceParams};

fn bench(c: &mut Criterion) {
    for name in ["spot", "stanford-bunny"] {
        let mesh = common::load_mesh(name);
        let camera = common::framed(&mesh, common::SQUARE_1024, DVec3::new(0.6, 0.4, 1.0));
        c.bench_function(&format!("prepare/{name}"), |b| {
            b.iter(|| Surface::new(mesh.clone(), SurfaceParams::default()))
        });
        let surface = Surface::new(mesh, SurfaceParams::default());
        let params = ContourParams::default();
        c.bench_function(&format!("contours/{name}/1024"), |b| {
            b.iter(|| extract_contours(&surface, &camera, &params, &CancelFlag::never()).unwrap())
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
