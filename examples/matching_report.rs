//! Matching quality on synthetic sketches with known correspondences — the table in the
//! book (docs/sketches.md). `cargo run --release --example matching_report` reports on seeds 101–105;
//! `-- --tune` first searches the parameters on seeds 1–3 (never on the report seeds) and
//! prints the best.

use glam::DVec3;
use human_perspective::geometry::contours::{Contours, extract_default_contours};
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::{Camera, ImageSize};
use human_perspective::io::mesh::{MeshLimits, load_obj};
use human_perspective::matching::{
    MatchParams, MatchScore, match_contours, nearest_neighbour_matches, score_matching,
};
use human_perspective::synth::{DeviationField, SynthParams, SyntheticSketch, synthesize};

const MESHES: [&str; 3] = ["spot", "teapot", "fandisk"];
const FIELDS: [&str; 4] = ["height-scale", "twist", "foreshortening", "mixed"];

struct Case {
    mesh: &'static str,
    contours: Contours,
    synthetic: SyntheticSketch,
}

fn cases(seeds: &[u64]) -> Result<Vec<Case>, Box<dyn std::error::Error>> {
    let mut out = Vec::new();
    for mesh in MESHES {
        let m = load_obj(
            format!("{}/../shared/data/meshes/{mesh}.obj", env!("CARGO_MANIFEST_DIR")).as_ref(),
            &MeshLimits::default(),
        )?;
        let (center, radius) = m.bounding_sphere();
        let camera = Camera::framing(
            ImageSize { width: 1024, height: 1024 },
            center,
            radius,
            DVec3::new(0.6, 0.4, 1.0),
            35.0,
        )?;
        let surface = Surface::new(m, SurfaceParams::default());
        let contours = extract_default_contours(&surface, &camera).unwrap();
        for field in FIELDS {
            let field = DeviationField::preset(field).ok_or("unknown preset")?;
            for &seed in seeds {
                let synthetic = synthesize(
                    &contours,
                    &camera,
                    &surface.mesh.normalization,
                    &field,
                    &SynthParams::default(),
                    seed,
                );
                out.push(Case { mesh, contours: contours.clone(), synthetic });
            }
        }
    }
    Ok(out)
}

fn mean(scores: &[MatchScore]) -> (f64, f64) {
    let n = scores.len().max(1) as f64;
    (
        scores.iter().map(|s| s.precision).sum::<f64>() / n,
        scores.iter().map(|s| s.recall).sum::<f64>() / n,
    )
}

fn evaluate(
    cases: &[Case],
    params: &MatchParams,
    mesh: Option<&str>,
) -> (Vec<MatchScore>, Vec<MatchScore>) {
    let mut hmm = Vec::new();
    let mut nn = Vec::new();
    for case in cases.iter().filter(|c| mesh.is_none_or(|m| m == c.mesh)) {
        let targets = case.synthetic.targets(&case.contours);
        let tol = 1.5 * case.contours.spacing_px;
        hmm.push(score_matching(
            &match_contours(&case.contours, &case.synthetic.sketch, params),
            &targets,
            tol,
        ));
        nn.push(score_matching(
            &nearest_neighbour_matches(&case.contours, &case.synthetic.sketch, params),
            &targets,
            tol,
        ));
    }
    (hmm, nn)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut params = MatchParams::default();
    if std::env::args().any(|a| a == "--tune") {
        let tuning = cases(&[1, 2, 3])?;
        let mut best = (f64::NEG_INFINITY, params);
        for sigma in [0.5, 0.7, 1.0] {
            for consistency in [0.5, 1.0, 1.5] {
                for end_penalty in [0.0, 2.0, 4.0] {
                    for (warp_iterations, warp_degree) in [(0, 2), (2, 2), (3, 2)] {
                        let p = MatchParams {
                            sigma_score: sigma,
                            consistency_scale_intervals: consistency,
                            end_penalty,
                            warp_iterations,
                            warp_degree,
                            ..params
                        };
                        let (precision, recall) = mean(&evaluate(&tuning, &p, None).0);
                        // Precision matters most (wrong matches teach a wrong deviation), then recall.
                        let objective = precision + 0.5 * recall;
                        println!(
                            "tune: sigma {sigma} consistency {consistency} end {end_penalty} warp \
                             {warp_iterations}x{warp_degree}: precision {precision:.4} recall \
                             {recall:.4}"
                        );
                        if objective > best.0 {
                            best = (objective, p);
                        }
                    }
                }
            }
        }
        params = best.1;
        println!("best on tuning seeds 1-3: {params:?}\n");
    }
    let report = cases(&[101, 102, 103, 104, 105])?;
    let plain = MatchParams { warp_iterations: 0, ..params };
    println!(
        "| mesh | precision | recall | plain HMM (no warp) precision / recall | nearest neighbour precision / recall |"
    );
    println!("| --- | --- | --- | --- | --- |");
    for mesh in MESHES {
        let (hmm, nn) = evaluate(&report, &params, Some(mesh));
        let (plain_hmm, _) = evaluate(&report, &plain, Some(mesh));
        let ((p, r), (pp, pr), (np, nr)) = (mean(&hmm), mean(&plain_hmm), mean(&nn));
        println!("| {mesh} | {p:.3} | {r:.3} | {pp:.3} / {pr:.3} | {np:.3} / {nr:.3} |");
    }
    println!(
        "\n{} sketches per mesh: fields {FIELDS:?}, seeds 101-105, 1024² view, tolerance 1.5·l",
        FIELDS.len() * 5
    );
    Ok(())
}
