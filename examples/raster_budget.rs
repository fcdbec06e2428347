//! The worst rasters inside the sketch limits, vectorized one by one, each in its own process,
//! reporting its wall time and peak resident memory: the figures the book's hardening
//! section states, and the per-pixel estimate the service reserves from its raster budget
//! (`io::sketch::raster_work_bytes`) is checked against.
//!
//! `cargo run --release --example raster_budget -- [--cases noise1,noise8,grid,checker,lines]
//!  [--sides 2000,6000] [--max]`
//!
//! Cases (pictures any scanner could deliver are far cheaper; these are adversarial):
//! - `noise1`: 1-bit random noise, half the pixels ink (a 6000² one is 4.5 MB of PNG);
//! - `noise30`: the same with 30% ink (a longer skeleton: more of it survives thinning);
//! - `noise8`: 8-bit random grey levels (incompressible: the file size limit bounds it);
//! - `noise-rgba`: the same in colour with alpha (4 bytes a pixel decoded, then converted);
//! - `grid`: a 1-px grid of lines 3 px apart (a junction every 3 px);
//! - `checker`: a 1-px checkerboard (the densest 8-connected skeleton);
//! - `lines`: 2-px lines 4 px apart, the longest skeleton of few junctions;
//! - `lines3`: 1-px lines 3 px apart (the denoising blur erases them);
//! - `dots`: 2-px dots 4 px apart (specks: removed before thinning).
//!
//! `--max` adds each case at the largest picture the default limits accept: 8192 × 4882
//! (40 M pixels), or the largest square whose PNG fits in the file size limit.

use std::io::Write;
use std::process::Command;
use std::time::Instant;

use human_perspective::cancel::CancelFlag;
use human_perspective::io::sketch::{SketchLimits, raster_work_bytes, vectorize_raster};

#[path = "../tests/common/mod.rs"]
mod common;
#[path = "../tests/common/raster.rs"]
mod raster;

/// A line of `/proc/self/status` in bytes (`VmHWM`, `VmRSS`).
fn status_bytes(key: &str) -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix(key)?.trim().strip_suffix("kB")?.trim().parse::<u64>().ok())
        .unwrap_or(0)
        * 1024
}

/// The child: vectorizes the file and prints `seconds peak_bytes before_bytes outcome`.
fn vectorize_one(path: &str) -> Result<(), Box<dyn std::error::Error>> {
    let data = std::fs::read(path)?;
    // Measured, not refused: the bound is what this run checks.
    let limits = SketchLimits { max_raster_work_bytes: u64::MAX, ..SketchLimits::default() };
    let before = status_bytes("VmRSS:");
    let started = Instant::now();
    let outcome = match vectorize_raster(&data, &limits, &CancelFlag::never()) {
        Ok((sketch, report)) => format!(
            "{} strokes, {} skeleton px, {} branches",
            sketch.strokes.len(),
            report.skeleton_px,
            report.branches
        ),
        Err(e) => format!("refused: {e}"),
    };
    let seconds = started.elapsed().as_secs_f64();
    println!("{seconds} {} {before} {outcome}", status_bytes("VmHWM:"));
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--one") {
        return vectorize_one(args.get(i + 1).ok_or("--one FILE")?);
    }
    let cases = common::list_arg(
        &args,
        "--cases",
        &[
            "noise1",
            "noise30",
            "noise8",
            "noise-rgba",
            "grid",
            "checker",
            "lines",
            "lines3",
            "dots",
        ],
    );
    let sides: Vec<u32> = common::list_arg(&args, "--sides", &["2000", "6000"])
        .iter()
        .map(|s| s.parse())
        .collect::<Result<_, _>>()?;
    let limits = SketchLimits::default();
    let mut sizes: Vec<(u32, u32)> = sides.iter().map(|&s| (s, s)).collect();
    if args.iter().any(|a| a == "--max") {
        let side = limits.max_raster_side_px;
        sizes.push((side, (limits.max_raster_pixels / side as u64) as u32));
    }
    let dir = std::env::temp_dir().join(format!("raster_budget_{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let exe = std::env::current_exe()?;
    let mut worst_over = false;
    let mut done = std::collections::HashSet::new();
    println!("| case | picture | PNG MB | bound MB | peak RSS MB (over start) | s | outcome |");
    println!("| --- | --- | --- | --- | --- | --- | --- |");
    for case in &cases {
        for &(w, h) in &sizes {
            let mut png = raster::adversarial_png(case, w, h)?;
            let mut label = format!("{w} × {h}");
            // An incompressible picture is cut to the largest square within the file size
            // limit.
            let mut side = w.min(h);
            while png.len() as u64 > limits.max_bytes {
                let shrink = (limits.max_bytes as f64 / png.len() as f64).sqrt() * 0.99;
                side = (side as f64 * shrink) as u32;
                png = raster::adversarial_png(case, side, side)?;
                label = format!("{side} × {side}");
            }
            if !done.insert((case.clone(), label.clone())) {
                continue;
            }
            let path = dir.join(format!("{case}-{w}x{h}.png"));
            std::fs::File::create(&path)?.write_all(&png)?;
            let reserved = raster_work_bytes(&png, &limits).unwrap_or(0);
            let out = Command::new(&exe).arg("--one").arg(&path).output()?;
            let text = String::from_utf8_lossy(&out.stdout);
            let mut parts = text.trim().splitn(4, ' ');
            let seconds: f64 = parts.next().unwrap_or("0").parse().unwrap_or(f64::NAN);
            let peak: f64 = parts.next().unwrap_or("0").parse().unwrap_or(f64::NAN);
            let before: f64 = parts.next().unwrap_or("0").parse().unwrap_or(f64::NAN);
            let outcome = parts.next().unwrap_or("").to_string();
            if !out.status.success() {
                eprintln!("{}", String::from_utf8_lossy(&out.stderr));
            }
            let mb = |b: f64| b / 1048576.0;
            // The bound must hold: a run over it fails the benchmark.
            let over = peak - before > reserved as f64;
            worst_over |= over;
            println!(
                "| {case} | {label} | {:.1} | {:.0} | {:.0}{} | {seconds:.2} | {outcome} |",
                mb(png.len() as f64),
                mb(reserved as f64),
                mb(peak - before),
                if over { " **over the bound**" } else { "" },
            );
            std::fs::remove_file(&path)?;
        }
    }
    std::fs::remove_dir_all(&dir)?;
    if worst_over {
        return Err("a picture took more memory than its bound (raster_work_bytes)".into());
    }
    Ok(())
}
