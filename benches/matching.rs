//! Matching time for spot at 1024² with a synthetic sketch (issue 3: well under a second).
//! Run: `source scripts/env.sh && cargo bench --bench matching`.

// The integration tests' loaders of the real meshes.
#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use human_perspective::geometry::contours::extract_default_contours;
use human_perspective::matching::{MatchParams, match_contours};
use human_perspective::synth::{DeviationField, SynthParams, synthesize};

fn bench(c: &mut Criterion) {
    let surface = common::surface("spot");
    let camera = common::framed(&surface.mesh, common::SQUARE_1024, DVec3::new(0.6, 0.4, 1.0));
    let contours = extract_default_contours(&surface, &camera).unwrap();
    let field = DeviationField::preset("mixed").expect("preset exists");
    let synthetic = synthesize(
        &contours,
        &camera,
        &surface.mesh.normalization,
        &field,
        &SynthParams::default(),
        101,
    );
    let params = MatchParams::default();
    c.bench_function("match/spot/1024", |b| {
        b.iter(|| match_contours(&contours, &synthetic.sketch, &params))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
