//! How clean the analytic drawing is on every shipped mesh (issue 13): in 4 views each at
//! 1024², the share of curves shorter than 5·l (fragments no artist draws), the silhouette
//! coverage (boundary pixels of the rasterized mask within `l` of a drawn curve) and the
//! samples that an independent brute-force ray caster finds hidden.
//!
//! `cargo run --release --example drawing_report -- [--meshes spot,cow] [--no-cleanup]
//!  [--params JSON] [--surface JSON] [--svg DIR]`
//! (`--no-cleanup`: the drawing before issue 13, like `contours --no-cleanup`; `--params`:
//! `ContourParams` as JSON, e.g. `'{"join_gap_intervals": 0}'` to switch one step off;
//! `--surface`: `SurfaceParams`, e.g. `'{"crease_contrast": 0}'`; `--svg`: write every drawing
//! there.)

use std::time::Instant;

use human_perspective::cancel::CancelFlag;
use human_perspective::geometry::contours::{ContourParams, extract_contours};
use human_perspective::geometry::metrics::{short_curve_share, silhouette_coverage};
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::render::drawing::contours_svg;

#[path = "../tests/common/mod.rs"]
mod common;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let arg =
        |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let meshes = common::list_arg(&args, "--meshes", &common::MESHES);
    let raw = args.iter().any(|a| a == "--no-cleanup");
    let mut params: ContourParams =
        arg("--params").map(|j| serde_json::from_str(&j)).transpose()?.unwrap_or_default();
    let mut surface_params: SurfaceParams =
        arg("--surface").map(|j| serde_json::from_str(&j)).transpose()?.unwrap_or_default();
    if raw {
        (params, surface_params) = (params.without_cleanup(), surface_params.every_sharp_edge());
    }
    let svg_dir = arg("--svg");
    if let Some(dir) = &svg_dir {
        std::fs::create_dir_all(dir)?;
    }
    println!(
        "# cargo run --release --example drawing_report -- {}",
        args.iter()
            .skip(1)
            .map(|a| if a.contains(' ') { format!("'{a}'") } else { a.clone() })
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!(
        "| mesh | faces drawn | view | curves | shorter than 5·l | silhouette coverage | \
         input mesh's outline covered | hidden samples | ms |"
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    let mut summary = Vec::new();
    for name in &meshes {
        let mesh = common::load_mesh(name);
        let surface = Surface::new(mesh.clone(), surface_params);
        let (mut worst_short, mut worst_coverage, mut hidden_total) = (0.0f64, 1.0f64, 0usize);
        for (v, from) in common::view_directions().into_iter().enumerate() {
            let camera = common::framed(&surface.mesh, common::SQUARE_1024, from);
            let start = Instant::now();
            let drawing = extract_contours(&surface, &camera, &params, &CancelFlag::never())?;
            let ms = start.elapsed().as_secs_f64() * 1e3;
            let short = short_curve_share(&drawing, 5.0);
            let coverage =
                silhouette_coverage(&surface.mesh, &camera, &drawing, drawing.spacing_px)
                    .unwrap_or(0.0);
            // Against the mesh as loaded, before any subdivision: how far the drawing of the
            // smoother surface strays from the facets' outline.
            let input_coverage =
                silhouette_coverage(&mesh, &camera, &drawing, drawing.spacing_px).unwrap_or(0.0);
            let hidden = common::hidden_samples(&surface.mesh, &camera, &drawing).len();
            worst_short = worst_short.max(short);
            worst_coverage = worst_coverage.min(coverage);
            hidden_total += hidden;
            println!(
                "| {name} | {} | {v} | {} | {:.1}% | {coverage:.3} | {input_coverage:.3} | \
                 {hidden} | {ms:.1} |",
                surface.triangles.len(),
                drawing.curves.len(),
                100.0 * short
            );
            if let Some(dir) = &svg_dir {
                std::fs::write(format!("{dir}/{name}-{v}.svg"), contours_svg(&drawing))?;
            }
        }
        summary.push((name.clone(), worst_short, worst_coverage, hidden_total));
    }
    println!();
    for (name, short, coverage, hidden) in summary {
        println!(
            "- {name}: worst view {:.1}% of curves shorter than 5·l, lowest coverage {coverage:.3}, \
             {hidden} hidden samples",
            100.0 * short
        );
    }
    Ok(())
}
