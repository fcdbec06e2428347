//! Matching contours to strokes, measured against the synthetic artist's ground truth
//! (issue 3, item 6). Defaults were chosen on tuning seeds 1–3
//! (`cargo run --release --example matching_report -- --tune`); these tests use other
//! seeds.

use crate::common;

use common::*;
use glam::{DVec2, DVec3};
use human_perspective::geometry::contours::{
    ContourCurve, Contours, CurveKind, extract_default_contours,
};
use human_perspective::io::camera::{Camera, ImageSize};
use human_perspective::io::sketch::{Sketch, Stroke};
use human_perspective::matching::{
    MatchParams, Matching, match_contours, nearest_neighbour_matches, score_matching,
};
use human_perspective::synth::{
    DeviationField, StrokeOrigin, SynthParams, SyntheticSketch, synthesize,
};

const REPORT_SEEDS: [u64; 2] = [101, 102];
const FIELDS: [&str; 4] = ["height-scale", "twist", "foreshortening", "mixed"];

struct Case {
    name: String,
    contours: Contours,
    synthetic: SyntheticSketch,
}

fn cases(mesh: &str) -> Vec<Case> {
    let surface = surface(mesh);
    let camera = framed(&surface.mesh, SQUARE_1024, DVec3::new(0.6, 0.4, 1.0));
    let contours = extract_default_contours(&surface, &camera).unwrap();
    let mut out = Vec::new();
    for field in FIELDS {
        for seed in REPORT_SEEDS {
            let synthetic = synthesize(
                &contours,
                &camera,
                &surface.mesh.normalization,
                &DeviationField::preset(field).unwrap(),
                &SynthParams::default(),
                seed,
            );
            out.push(Case {
                name: format!("{mesh}/{field}/{seed}"),
                contours: contours.clone(),
                synthetic,
            });
        }
    }
    out
}

fn tolerance(contours: &Contours) -> f64 {
    1.5 * contours.spacing_px
}

#[test]
fn hmm_matching_meets_precision_and_recall_on_synthetic_sketches() {
    for mesh in ["spot", "teapot", "fandisk"] {
        let (mut precision, mut recall, mut nn_precision) = (0.0, 0.0, 0.0);
        let cases = cases(mesh);
        for case in &cases {
            let targets = case.synthetic.targets(&case.contours);
            let hmm = score_matching(
                &match_contours(&case.contours, &case.synthetic.sketch, &MatchParams::default()),
                &targets,
                tolerance(&case.contours),
            );
            let nn = score_matching(
                &nearest_neighbour_matches(
                    &case.contours,
                    &case.synthetic.sketch,
                    &MatchParams::default(),
                ),
                &targets,
                tolerance(&case.contours),
            );
            println!(
                "{}: HMM precision {:.3} recall {:.3}; nearest neighbour precision {:.3}",
                case.name, hmm.precision, hmm.recall, nn.precision
            );
            assert!(
                hmm.precision >= 0.85 && hmm.recall >= 0.80,
                "{}: precision {:.3}, recall {:.3}",
                case.name,
                hmm.precision,
                hmm.recall
            );
            precision += hmm.precision;
            recall += hmm.recall;
            nn_precision += nn.precision;
        }
        let n = cases.len() as f64;
        let (precision, recall, nn_precision) = (precision / n, recall / n, nn_precision / n);
        println!(
            "{mesh}: mean HMM precision {precision:.3}, recall {recall:.3}; nearest neighbour \
             precision {nn_precision:.3}"
        );
        assert!(precision >= 0.90, "{mesh}: mean precision {precision:.3}");
        assert!(recall >= 0.85, "{mesh}: mean recall {recall:.3}");
        assert!(
            precision > nn_precision,
            "{mesh}: HMM {precision:.3} should beat nearest neighbour {nn_precision:.3}"
        );
    }
}

fn assert_no_stroke_sample_serves_two_curves(matching: &Matching, name: &str) {
    let mut owner = std::collections::HashMap::new();
    for (ci, curve) in matching.curves.iter().enumerate() {
        for m in curve.iter().flatten() {
            let previous = owner.insert((m.stroke, m.sample), ci);
            assert!(
                previous.is_none_or(|p| p == ci),
                "{name}: stroke {} sample {} serves curves {previous:?} and {ci}",
                m.stroke,
                m.sample
            );
        }
    }
}

#[test]
fn no_stroke_sample_serves_two_curves() {
    for mesh in ["spot", "fandisk"] {
        for case in cases(mesh) {
            let matching =
                match_contours(&case.contours, &case.synthetic.sketch, &MatchParams::default());
            assert_no_stroke_sample_serves_two_curves(&matching, &case.name);
        }
    }
}

fn line(from: DVec2, to: DVec2, spacing: f64) -> Vec<DVec2> {
    let n = (from.distance(to) / spacing).round() as usize;
    (0..=n).map(|i| from.lerp(to, i as f64 / n as f64)).collect()
}

fn straight_contours(lines: &[(DVec2, DVec2)], spacing: f64) -> Contours {
    Contours {
        image: ImageSize { width: 800, height: 600 },
        spacing_px: spacing,
        curves: lines
            .iter()
            .map(|&(a, b)| {
                let points_px = line(a, b, spacing);
                ContourCurve {
                    kind: CurveKind::Silhouette,
                    closed: false,
                    points3d: vec![DVec3::ZERO; points_px.len()],
                    points_px,
                }
            })
            .collect(),
    }
}

/// Two parallel contours 12 px apart and two strokes, one drawn 3 px from each: without
/// the conflict round both contours grab the nearer stroke where the candidate sets
/// overlap; with it, each contour is drawn by its own stroke, as a person reads it.
#[test]
fn parallel_contours_competing_for_one_stroke_resolve_as_a_person_would() {
    let l = 3.0;
    let contours = straight_contours(
        &[
            (DVec2::new(100.0, 300.0), DVec2::new(500.0, 300.0)),
            (DVec2::new(100.0, 312.0), DVec2::new(500.0, 312.0)),
        ],
        l,
    );
    let sketch = Sketch {
        image: Some(contours.image),
        strokes: vec![
            Stroke { points_px: line(DVec2::new(100.0, 302.0), DVec2::new(500.0, 302.0), 1.0) },
            Stroke { points_px: line(DVec2::new(100.0, 315.0), DVec2::new(500.0, 315.0), 1.0) },
        ],
    };
    let matching = match_contours(&contours, &sketch, &MatchParams::default());
    assert_no_stroke_sample_serves_two_curves(&matching, "parallel");
    for (ci, curve) in matching.curves.iter().enumerate() {
        let on_own = curve.iter().flatten().filter(|m| m.stroke as usize == ci).count();
        assert!(
            on_own as f64 >= 0.95 * curve.len() as f64,
            "curve {ci}: {on_own} of {} samples on its own stroke",
            curve.len()
        );
    }
    // One stroke between the two contours, nearer the first: the first keeps it, the second
    // stays unmatched rather than sharing it.
    let single = Sketch {
        image: Some(contours.image),
        strokes: vec![Stroke {
            points_px: line(DVec2::new(100.0, 304.0), DVec2::new(500.0, 304.0), 1.0),
        }],
    };
    let matching = match_contours(&contours, &single, &MatchParams::default());
    assert_no_stroke_sample_serves_two_curves(&matching, "single");
    let first = matching.curves[0].iter().flatten().count();
    let second = matching.curves[1].iter().flatten().count();
    assert!(
        first as f64 >= 0.95 * matching.curves[0].len() as f64,
        "the nearer contour keeps the stroke ({first})"
    );
    assert!(
        second as f64 <= 0.1 * matching.curves[1].len() as f64,
        "the farther contour does not share it ({second})"
    );
}

/// Matches on over-sketched repeats and on extra strokes have lower confidence than
/// matches on clean strokes.
#[test]
fn confidence_is_lower_on_oversketched_and_extra_strokes() {
    let (mut clean, mut degraded) = (Vec::new(), Vec::new());
    for mesh in ["spot", "teapot"] {
        for case in cases(mesh) {
            let matching =
                match_contours(&case.contours, &case.synthetic.sketch, &MatchParams::default());
            // Map resampled stroke indices back to the synthetic stroke's origin.
            for m in matching.curves.iter().flatten().flatten() {
                match case.synthetic.origins[m.stroke as usize] {
                    StrokeOrigin::Contour => clean.push(m.confidence),
                    StrokeOrigin::Oversketch | StrokeOrigin::Extra => degraded.push(m.confidence),
                }
            }
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    println!(
        "confidence: clean {:.3} ({} matches), over-sketched/extra {:.3} ({} matches)",
        mean(&clean),
        clean.len(),
        mean(&degraded),
        degraded.len()
    );
    assert!(degraded.len() > 50, "the sketches should lure some matches onto degraded strokes");
    assert!(
        mean(&degraded) < mean(&clean) - 0.05,
        "clean {:.3} vs degraded {:.3}",
        mean(&clean),
        mean(&degraded)
    );
}

/// The synthetic artist drawing spot with the `mixed` field: sketches by seed, and the camera.
fn spot_artist(params: SynthParams) -> (impl Fn(u64) -> SyntheticSketch, Camera) {
    let surface = surface("spot");
    let camera = framed(&surface.mesh, SQUARE_1024, DVec3::new(0.6, 0.4, 1.0));
    let contours = extract_default_contours(&surface, &camera).unwrap();
    let field = DeviationField::preset("mixed").unwrap();
    let normalization = surface.mesh.normalization;
    let view = camera.clone();
    (move |seed| synthesize(&contours, &view, &normalization, &field, &params, seed), camera)
}

/// The synthetic artist is deterministic for a seed and different across seeds.
#[test]
fn synthetic_sketches_are_seeded() {
    let (make, camera) = spot_artist(SynthParams::default());
    assert_eq!(make(7).sketch, make(7).sketch);
    assert_ne!(make(7).sketch, make(8).sketch);
    // Every stroke point's recorded source is the deviated contour sample it was drawn from,
    // up to the wobble and over-sketch offsets.
    let s = make(7);
    let diag = camera.diag_px();
    for ((stroke, sources), origin) in s.sketch.strokes.iter().zip(&s.sources).zip(&s.origins) {
        for (p, r) in stroke.points_px.iter().zip(sources) {
            match (origin, r) {
                (StrokeOrigin::Extra, None) => {}
                (StrokeOrigin::Contour | StrokeOrigin::Oversketch, Some(r)) => {
                    let target = s.deviated[r.curve as usize].as_ref().unwrap()[r.sample as usize];
                    assert!(
                        p.distance(target) < 0.012 * diag,
                        "stroke point {p} far from its source {target}"
                    );
                }
                other => panic!("inconsistent origin/source {other:?}"),
            }
        }
    }
}

/// Slips bend about the asked fraction of pieces by up to their amplitude, away from where
/// the artist's perspective puts them; the ends stay attached.
#[test]
fn slips_bend_pieces_by_their_amplitude() {
    let params = SynthParams {
        slip_probability: 0.5,
        slip_amplitude_norm: 0.006,
        oversketch_probability: 0.0,
        ..SynthParams::default()
    };
    let (make, camera) = spot_artist(params);
    let diag = camera.diag_px();
    let s = make(7);
    let wobble = params.wobble_amplitude_norm * diag;
    let amplitude = params.slip_amplitude_norm * diag;
    let (mut pieces, mut slipped) = (0, 0);
    for ((stroke, sources), origin) in s.sketch.strokes.iter().zip(&s.sources).zip(&s.origins) {
        if *origin != StrokeOrigin::Contour {
            continue;
        }
        let offsets: Vec<f64> = stroke
            .points_px
            .iter()
            .zip(sources)
            .map(|(p, r)| {
                let r = r.unwrap();
                p.distance(s.deviated[r.curve as usize].as_ref().unwrap()[r.sample as usize])
            })
            .collect();
        let peak = offsets.iter().copied().fold(0.0, f64::max);
        assert!(peak <= amplitude + 1.5 * wobble, "offset {peak:.2} px beyond slip + wobble");
        assert!(
            offsets[0] <= 1.5 * wobble && offsets[offsets.len() - 1] <= 1.5 * wobble,
            "a slip's ends stay on the curve"
        );
        pieces += 1;
        if peak > 0.5 * amplitude {
            slipped += 1;
        }
    }
    let fraction = slipped as f64 / pieces as f64;
    assert!(
        pieces > 20 && (0.25..0.75).contains(&fraction),
        "{slipped} of {pieces} pieces slipped"
    );
}
