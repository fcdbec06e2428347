//! Matching time for spot at 1024² with a synthetic sketch (issue 3: well under a second).
//! Run: `source scripts/env.sh && cargo bench --bench matching`.

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use human_perspective::geometry::contours::{ContourParams, extract_contours};
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::{Camera, ImageSize};
use human_perspective::io::mesh::{MeshLimits, load_obj};
use human_perspective::matching::{MatchParams, match_contours};
use human_perspective::synth::{DeviationField, SynthParams, synthesize};

fn bench(c: &mut Criterion) {
    let path = format!("{}/../shared/data/meshes/spot.obj", env!("CARGO_MANIFEST_DIR"));
    let mesh = load_obj(path.as_ref(), &MeshLimits::default()).unwrap_or_else(|e| panic!("benchmark input {path}: {e}"));
    let (center, radius) = mesh.bounding_sphere();
    let camera = Camera::framing(ImageSize { width: 1024, height: 1024 }, center, radius, DVec3::new(0.6, 0.4, 1.0), 35.0)
        .expect("a framing camera of a real mesh is valid");
    let surface = Surface::new(mesh, SurfaceParams::default());
    let contours = extract_contours(&surface, &camera, &ContourParams::default());
    let field = DeviationField::preset("mixed").expect("preset exists");
    let synthetic = synthesize(&contours, &camera, &surface.mesh.normalization, &field, &SynthParams::default(), 101);
    let params = MatchParams::default();
    c.bench_function("match/spot/1024", |b| b.iter(|| match_contours(&contours, &synthetic.sketch, &params)));
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
