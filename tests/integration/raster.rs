//! Raster sketches (issue 13): a picture of a synthetic sketch vectorizes back to its strokes
//! (chamfer ≤ 1.5e-3 of the diagonal), every path that reads a sketch takes PNG and JPEG by
//! content, and hostile pictures are clean errors, decided before anything large is
//! allocated. The `vectorize` verb writes what it found.

use std::process::Command;
use std::time::Instant;

use glam::{DVec2, DVec3};
use human_perspective::cancel::CancelFlag;
use human_perspective::geometry::contours::{Contours, extract_default_contours};
use human_perspective::geometry::metrics::chamfer;
use human_perspective::geometry::surface::{Surface, SurfaceParams};
use human_perspective::io::camera::Camera;
use human_perspective::io::sketch::{
    Binarization, Polarity, Sketch, SketchError, SketchFormat, SketchLimits, load_sketch,
    parse_sketch, parse_sketch_sniffed, vectorize_raster,
};
use human_perspective::synth::{DeviationField, SynthParams, synthesize};

use crate::common;
use crate::pictures as raster;
use raster::Degradation;

/// Spot at 1024², its contours, and the synthetic artist's sketch (mixed field, seed 5).
fn spot_sketch() -> (Contours, Camera, Sketch) {
    let mesh = common::load_mesh("spot");
    let camera = common::framed(&mesh, common::SQUARE_1024, DVec3::new(0.6, 0.4, 1.0));
    let surface = Surface::new(mesh, SurfaceParams::default());
    let contours = extract_default_contours(&surface, &camera).unwrap();
    let field = DeviationField::preset("mixed").unwrap();
    let norm = surface.mesh.normalization;
    let sketch = synthesize(&contours, &camera, &norm, &field, &SynthParams::default(), 5).sketch;
    (contours, camera, sketch)
}

fn polylines(sketch: &Sketch) -> Vec<Vec<DVec2>> {
    sketch.strokes.iter().map(|s| s.points_px.clone()).collect()
}

#[test]
fn a_jpeg_of_a_sketch_vectorizes_back_to_its_strokes() {
    let (contours, camera, sketch) = spot_sketch();
    let limits = SketchLimits::default();
    for (what, d, polarity, binarization) in [
        (
            "3 px lines, JPEG 60",
            Degradation::standard(3.0),
            Polarity::DarkOnLight,
            Binarization::Otsu,
        ),
        (
            "pencil on shaded paper",
            Degradation { pencil: true, shading: true, ..Degradation::standard(2.0) },
            Polarity::DarkOnLight,
            Binarization::Adaptive,
        ),
        (
            "light on dark",
            Degradation { light_on_dark: true, ..Degradation::standard(2.0) },
            Polarity::LightOnDark,
            Binarization::Otsu,
        ),
    ] {
        let file = raster::degraded_file(&sketch, &d, 5);
        let (vectorized, found) = vectorize_raster(&file, &limits, &CancelFlag::never()).unwrap();
        assert_eq!(vectorized.image, Some(camera.image), "{what}");
        assert_eq!((found.polarity, found.binarization), (polarity, binarization), "{what}");
        let c = chamfer(
            &polylines(&vectorized),
            &polylines(&sketch),
            contours.spacing_px,
            camera.diag_px(),
        )
        .unwrap();
        assert!(c <= 1.5e-3, "{what}: chamfer {c:.2e} of the diagonal");
        // The same strokes through the sniffing parser (uploads) and the file loader.
        assert_eq!(
            parse_sketch_sniffed(&file, &limits, &CancelFlag::never()).unwrap(),
            vectorized,
            "{what}"
        );
    }
}

#[test]
fn pictures_load_by_content_whatever_their_extension() {
    let (_, _, sketch) = spot_sketch();
    let dir = tempfile::tempdir().unwrap();
    let jpeg = raster::degraded_file(&sketch, &Degradation::standard(2.0), 1);
    let png = sketch.to_png(2.0).unwrap();
    let limits = SketchLimits::default();
    for (name, bytes) in
        [("a.png", &png), ("b.jpg", &jpeg), ("c.jpeg", &jpeg), ("jpeg-named.png", &jpeg)]
    {
        let path = dir.path().join(name);
        std::fs::write(&path, bytes).unwrap();
        let loaded = load_sketch(&path, &limits).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(
            loaded,
            parse_sketch_sniffed(bytes, &limits, &CancelFlag::never()).unwrap(),
            "{name}"
        );
    }
    let svg_named_png = dir.path().join("not-really.png");
    std::fs::write(&svg_named_png, sketch.to_svg("black", 2.0)).unwrap();
    let e = load_sketch(&svg_named_png, &limits).unwrap_err();
    assert!(
        matches!(e, SketchError::RasterDecode { .. }) && e.to_string().contains("signature"),
        "{e}"
    );
    assert!(parse_sketch(&png, SketchFormat::Png, &limits).is_ok());
    let e = parse_sketch(&png, SketchFormat::Jpeg, &limits).unwrap_err();
    assert!(e.to_string().contains("JPEG signature"), "{e}");
}

/// The error `data` is refused with, within a second (nothing large decoded).
fn refused(data: &[u8], what: &str) -> SketchError {
    let started = Instant::now();
    let e = parse_sketch_sniffed(data, &SketchLimits::default(), &CancelFlag::never())
        .err()
        .unwrap_or_else(|| panic!("{what}: accepted"));
    assert!(started.elapsed().as_secs_f64() < 1.0, "{what}: {:?}", started.elapsed());
    e
}

#[test]
fn hostile_pictures_are_clean_errors() {
    // Decompression bombs: a 1×1 PNG declaring huge sizes, refused from its header.
    for (w, h) in [(100_000, 100_000), (8193, 10), (7000, 7000)] {
        let e = refused(&raster::png_declaring(w, h), "bomb");
        assert!(matches!(e, SketchError::RasterTooLarge { .. }), "{w}x{h}: {e}");
        assert!(e.to_string().contains(&format!("{w}x{h}")), "{e}");
    }
    let e = refused(&raster::png_declaring(0, 0), "0x0");
    assert!(matches!(e, SketchError::RasterDecode { .. }), "{e}");

    // Truncated files.
    let (_, _, sketch) = spot_sketch();
    let png = sketch.to_png(2.0).unwrap();
    let jpeg = raster::degraded_file(&sketch, &Degradation::standard(2.0), 1);
    for (what, cut) in [
        ("PNG", &png[..png.len() / 2]),
        ("PNG header", &png[..20]),
        ("JPEG", &jpeg[..jpeg.len() / 3]),
    ] {
        let e = refused(cut, what);
        assert!(
            matches!(e, SketchError::RasterDecode { .. } | SketchError::NoStrokes { .. }),
            "{what}: {e}"
        );
    }
    // A JPEG whose scan is garbage decodes to noise, or not at all: either way no sketch
    // of specks.
    for end in [false, true] {
        let garbage = raster::jpeg_with_garbage_scan(&jpeg, 20_000, 3, end);
        let e = refused(&garbage, "garbage scan");
        assert!(
            matches!(e, SketchError::RasterDecode { .. } | SketchError::NoStrokes { .. }),
            "{e}"
        );
    }

    // Blank pictures: no strokes, said so.
    for (what, data) in [
        ("1×1", raster::flat_png(1, 1, 0)),
        ("all white", raster::flat_png(640, 480, 255)),
        ("all black", raster::flat_png(640, 480, 0)),
        ("all grey", raster::flat_png(64, 64, 128)),
    ] {
        let e = refused(&data, what);
        assert!(matches!(e, SketchError::NoStrokes { .. }), "{what}: {e}");
        assert!(e.to_string().starts_with("no strokes found"), "{what}: {e}");
    }

    // The file-size limit holds for pictures too.
    let small = SketchLimits { max_bytes: 1000, ..SketchLimits::default() };
    assert!(matches!(
        parse_sketch_sniffed(&png, &small, &CancelFlag::never()),
        Err(SketchError::TooLarge { .. })
    ));
}

#[test]
fn the_vectorize_verb_writes_strokes_and_refuses_bad_pictures() {
    let (_, _, sketch) = spot_sketch();
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("spot.jpg");
    std::fs::write(&input, raster::degraded_file(&sketch, &Degradation::standard(2.0), 1)).unwrap();
    let run = |args: &[&std::ffi::OsStr]| {
        Command::new(env!("CARGO_BIN_EXE_human-perspective")).args(args).output().unwrap()
    };
    let (svg, json) = (dir.path().join("out.svg"), dir.path().join("out.json"));
    for out in [&svg, &json] {
        let o = run(&[
            "vectorize".as_ref(),
            "--sketch".as_ref(),
            input.as_os_str(),
            "--out".as_ref(),
            out.as_os_str(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let said = String::from_utf8_lossy(&o.stderr);
        assert!(said.contains("JPEG 1024x1024") && said.contains("Otsu threshold"), "{said}");
    }
    let limits = SketchLimits::default();
    let from_svg = parse_sketch(&std::fs::read(&svg).unwrap(), SketchFormat::Svg, &limits).unwrap();
    let from_json =
        parse_sketch(&std::fs::read(&json).unwrap(), SketchFormat::StrokesJson, &limits).unwrap();
    assert_eq!(from_json.strokes.len(), from_svg.strokes.len());
    assert_eq!(from_json, load_sketch(&input, &limits).unwrap());

    let bomb = dir.path().join("bomb.png");
    std::fs::write(&bomb, raster::png_declaring(100_000, 100_000)).unwrap();
    let o = run(&[
        "vectorize".as_ref(),
        "--sketch".as_ref(),
        bomb.as_os_str(),
        "--out".as_ref(),
        svg.as_os_str(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(said.contains("bomb.png") && said.contains("100000x100000"), "{said}");
}
