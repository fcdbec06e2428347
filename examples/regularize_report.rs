//! The measurements behind the regularization defaults (`junction_tolerance_norm`,
//! `blend_samples`; see ARCHITECTURE.md): `cargo run --release --example regularize_report`.

#[path = "../tests/common/mod.rs"]
mod common;

use common::*;
use glam::{DVec2, DVec3};
use human_perspective::cancel::CancelFlag;
use human_perspective::geometry::contours::extract_default_contours;
use human_perspective::geometry::resample::turning_angles;
use human_perspective::io::camera::Eye;
use human_perspective::render::regularize::{End, RegularizeParams, regularize};
use human_perspective::synth::DeviationField;
use std::f64::consts::{PI, TAU};

fn lerp_at(points: &[DVec2], segment: usize, t: f64) -> DVec2 {
    points[segment].lerp(points[(segment + 1).min(points.len() - 1)], t)
}

fn main() {
    measure_end_distances();
    measure_blend();
}

/// How far each open curve end of the real meshes lies from other curves and from itself, in
/// units of `l`, split by whether the curve runs on hidden behind something in front (an
/// occlusion end) — the measurement behind `junction_tolerance_norm`.
/// `cargo run --release --example regularize_report`
fn measure_end_distances() {
    let bins = [0.001, 0.01, 0.05, 0.1, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 4.0, f64::INFINITY];
    let bin = |d: f64| bins.iter().position(|&b| d < b).unwrap_or(bins.len() - 1);
    println!("bins (upper edges, ·l): {bins:?}");
    for name in MESHES {
        let surface = surface(name);
        let diag = surface.mesh.bbox_diagonal();
        let mut hist = [
            vec![0usize; bins.len()],
            vec![0usize; bins.len()],
            vec![0usize; bins.len()],
            vec![0usize; bins.len()],
        ];
        for dir in view_directions() {
            let camera = framed(&surface.mesh, SQUARE_1024, dir);
            let eye: Eye = camera.eye();
            let contours = extract_default_contours(&surface, &camera).unwrap();
            let l = contours.spacing_px;
            for (ci, curve) in contours.curves.iter().enumerate() {
                let n = curve.points_px.len();
                if curve.closed || n < 2 {
                    continue;
                }
                for e in [0, n - 1] {
                    let p = curve.points_px[e];
                    let (mut d_other, mut q3) = (f64::INFINITY, DVec3::ZERO);
                    for (oi, other) in
                        contours.curves.iter().enumerate().filter(|(oi, _)| *oi != ci)
                    {
                        let _ = oi;
                        for (k, w) in other.points_px.windows(2).enumerate() {
                            let d = dist_point_segment(p, w[0], w[1]);
                            if d < d_other {
                                (d_other, q3) = (d, other.points3d[k]);
                            }
                        }
                    }
                    // Own segments more than 10 samples from this end.
                    let d_self = curve
                        .points_px
                        .windows(2)
                        .enumerate()
                        .filter(|(k, _)| if e == 0 { *k >= 10 } else { k + 10 < n - 1 })
                        .map(|(_, w)| dist_point_segment(p, w[0], w[1]))
                        .fold(f64::INFINITY, f64::min);
                    let p3 = curve.points3d[e];
                    let prev = curve.points3d[if e == 0 { 1 } else { n - 2 }];
                    let occlusion_end = [0.25, 0.5, 1.0].iter().any(|&step| {
                        surface.ray_caster.occluded(eye, p3 + (p3 - prev) * step, &[], 0.03 * diag)
                    });
                    let class = if p3.distance(q3) < 1e-6 * diag {
                        0
                    } else if occlusion_end {
                        1
                    } else {
                        2
                    };
                    hist[class][bin(d_other / l)] += 1;
                    hist[3][bin(d_self / l)] += 1;
                }
            }
        }
        println!(
            "{name}:\n  same 3D point  {:?}\n  occlusion end  {:?}\n  other end      {:?}\n  to itself      {:?}",
            hist[0], hist[1], hist[2], hist[3]
        );
    }
}

/// Corrections at the junctions of the six real meshes (four views, the `mixed` field) and
/// the turning the blend adds, for several blend lengths — the measurement behind
/// `blend_samples`. `cargo run --release --example regularize_report`
fn measure_blend() {
    let mixed = DeviationField::preset("mixed").unwrap();
    for blend in [4usize, 6, 8, 12, 16] {
        let params = RegularizeParams { blend_samples: blend, ..Default::default() };
        let mut added = Vec::new();
        let mut deltas = Vec::new();
        for mesh in MESHES {
            let surface = surface(mesh);
            for dir in view_directions() {
                let camera = framed(&surface.mesh, SQUARE_1024, dir);
                let contours = extract_default_contours(&surface, &camera).unwrap();
                let l = contours.spacing_px;
                let deviated = mixed.drawing(&contours, &camera, &surface.mesh.normalization);
                let d = regularize(&contours, &deviated, &params, &CancelFlag::never())
                    .expect("never cancelled");
                for j in &d.junctions {
                    let raw_end = if j.end == End::Start {
                        deviated[j.curve][0]
                    } else {
                        *deviated[j.curve].last().unwrap()
                    };
                    deltas.push(raw_end.distance(lerp_at(&deviated[j.other], j.segment, j.t)) / l);
                }
                for (c, out) in d.curves.iter().enumerate() {
                    let raw = &deviated[c][d.kept[c].clone()];
                    let (a, b) = (turning_angles(out), turning_angles(raw));
                    // Wrapped: a raw cusp turns by ±π either way.
                    added.extend(
                        (1..a.len().saturating_sub(1))
                            .map(|i| (a[i] - b[i] + PI).rem_euclid(TAU) - PI)
                            .map(f64::abs),
                    );
                }
            }
        }
        added.sort_by(f64::total_cmp);
        deltas.sort_by(f64::total_cmp);
        let q = |v: &Vec<f64>, f: f64| v[((v.len() - 1) as f64 * f) as usize];
        println!(
            "blend {blend}: |δ|/l p50 {:.2} p90 {:.2} p99 {:.2} max {:.2}; added turning p99.9 {:.3} max {:.3} rad",
            q(&deltas, 0.5),
            q(&deltas, 0.9),
            q(&deltas, 0.99),
            q(&deltas, 1.0),
            q(&added, 0.999),
            q(&added, 1.0)
        );
    }
}
