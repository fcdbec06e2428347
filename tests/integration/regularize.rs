//! Regularization of deviated drawings (SPEC §8): T-junctions of the analytic drawing are
//! found, broken by a deviation, and restored; overshoots are trimmed; nothing else moves.
//! Constructed drawings check the geometry exactly, real meshes under the synthetic artist's
//! field check that it works where junctions come from visibility.

use crate::common;

use common::*;
use glam::{DVec2, DVec3};
use human_perspective::cancel::{CancelFlag, Cancelled};
use human_perspective::geometry::contours::{
    ContourCurve, ContourParams, Contours, CurveKind, extract_default_contours,
};
use human_perspective::geometry::resample::turning_angles;
use human_perspective::render::drawing::{ANALYTIC_ORANGE, SvgLayer, svg_document};
use human_perspective::render::regularize::{
    End, Junction, RegularizeParams, Regularized, count_held_junctions, find_junctions, regularize,
};
use human_perspective::synth::DeviationField;

// ---------------------------------------------------------------------------------------
// Constructed drawings

/// Sample spacing of a 1024² drawing at the default `l = 0.003·diag`, pixels.
/// [`regularize`] never cancelled, with what it kept and enforced.
fn detailed(
    contours: &Contours,
    deviated: &[Vec<DVec2>],
    params: &RegularizeParams,
) -> Regularized {
    regularize(contours, deviated, params, &CancelFlag::never()).expect("never cancelled")
}

/// [`regularize`] never cancelled: the regularized curves.
fn regularized(
    contours: &Contours,
    deviated: &[Vec<DVec2>],
    params: &RegularizeParams,
) -> Vec<Vec<DVec2>> {
    detailed(contours, deviated, params).curves
}

/// [`find_junctions`] never cancelled.
fn junctions_of(contours: &Contours, params: &RegularizeParams) -> Vec<Junction> {
    find_junctions(contours, params, &CancelFlag::never()).expect("never cancelled")
}

fn spacing_px() -> f64 {
    ContourParams::default().sample_spacing_norm * SQUARE_1024.diag_px()
}

fn tolerance_px() -> f64 {
    RegularizeParams::default().junction_tolerance_norm * SQUARE_1024.diag_px()
}

fn open_curve(points_px: Vec<DVec2>) -> ContourCurve {
    let points3d = vec![DVec3::ZERO; points_px.len()];
    ContourCurve { kind: CurveKind::Silhouette, closed: false, points_px, points3d }
}

fn drawing(curves: Vec<ContourCurve>) -> Contours {
    Contours { image: SQUARE_1024, spacing_px: spacing_px(), curves }
}

/// `count` samples from `start`, `spacing_px()` apart along `direction`.
fn line(start: DVec2, direction: DVec2, count: usize) -> Vec<DVec2> {
    let step = direction.normalize() * spacing_px();
    (0..count).map(|k| start + step * k as f64).collect()
}

fn translated(points: &[DVec2], by: DVec2) -> Vec<DVec2> {
    points.iter().map(|&p| p + by).collect()
}

fn lerp_at(points: &[DVec2], segment: usize, t: f64) -> DVec2 {
    points[segment].lerp(points[segment + 1], t)
}

fn distance_to_polyline(p: DVec2, points: &[DVec2]) -> f64 {
    points.windows(2).map(|w| dist_point_segment(p, w[0], w[1])).fold(f64::INFINITY, f64::min)
}

/// B: horizontal through y = 500 from x = 300 to the right. A: vertical, coming down onto B
/// at x = 512.3 (inside B's segment 49, not at a sample). Returns (drawing, segment, t) with
/// A as curve 0 (ending on B) and B as curve 1.
fn t_junction() -> (Contours, usize, f64) {
    let l = spacing_px();
    let b = line(DVec2::new(300.0, 500.0), DVec2::X, 93);
    let a_count = 41;
    let a = line(DVec2::new(512.3, 500.0 - (a_count - 1) as f64 * l), DVec2::Y, a_count);
    let s = (512.3 - 300.0) / l;
    (drawing(vec![open_curve(a), open_curve(b)]), s.floor() as usize, s.fract())
}

#[test]
fn t_junction_is_found_at_its_parameter() {
    let (contours, segment, t) = t_junction();
    let junctions = junctions_of(&contours, &RegularizeParams::default());
    assert_eq!(junctions.len(), 1, "{junctions:?}");
    let j = junctions[0];
    assert_eq!(
        (j.curve, j.end, j.other, j.segment, j.at_other_end),
        (0, End::End, 1, segment, false)
    );
    assert!((j.t - t).abs() < 1e-9, "t {} vs {t}", j.t);
    assert_eq!(count_held_junctions(&junctions, &analytic(&contours), tolerance_px()), 1);
}

fn analytic(contours: &Contours) -> Vec<Vec<DVec2>> {
    contours.curves.iter().map(|c| c.points_px.clone()).collect()
}

#[test]
fn detached_t_junction_is_reattached_smoothly() {
    let params = RegularizeParams::default();
    let (contours, segment, t) = t_junction();
    let junctions = junctions_of(&contours, &params);
    let (a, b) = (&contours.curves[0].points_px, &contours.curves[1].points_px);
    // A moves 5 px left, B 5 px up and right: A's end is 4 px below B and 8 px to the left
    // of its parameter, so the correction is mostly across A.
    let deviated = vec![translated(a, DVec2::new(-5.0, 0.0)), translated(b, DVec2::new(3.0, -4.0))];
    assert_eq!(
        count_held_junctions(&junctions, &deviated, tolerance_px()),
        0,
        "the deviation must break the junction"
    );

    let out = regularized(&contours, &deviated, &params);
    assert_eq!(out.len(), 2);
    assert_eq!(out[1], deviated[1], "B has no junction of its own");
    assert_eq!(out[0].len(), deviated[0].len(), "nothing to trim");
    let end = *out[0].last().unwrap();
    assert!(
        end.distance(lerp_at(&deviated[1], segment, t)) < 1e-6,
        "A's end {end} is not at B's parameter"
    );
    assert_eq!(count_held_junctions(&junctions, &out, tolerance_px()), 1);

    let n = params.blend_samples;
    let last = out[0].len() - 1;
    for i in 0..=last - n {
        assert_eq!(
            out[0][i],
            deviated[0][i],
            "sample {i} is {} from the end, outside the blend",
            last - i
        );
    }
    // Each sample moves by w·δ with w(k) a smoothstep over n samples, so a segment is the
    // straight step l·û plus δ·Δw (|Δw| ≤ max|s'|/n = 1.5/n) and consecutive segments differ
    // by δ·Δ²w (|Δ²w| ≤ max|s''|/n² = 6/n²): the turning angle is at most
    // asin(|δ|·6/n² / (l − |δ|·1.5/n)). Moving the end alone would turn by atan(|δ|/l)-ish.
    let delta = end - deviated[0][last];
    let l = spacing_px();
    let nf = n as f64;
    let bound = (delta.length() * 6.0 / (nf * nf) / (l - delta.length() * 1.5 / nf)).asin();
    let naive_kink = (l * DVec2::Y).angle_to(l * DVec2::Y + delta).abs();
    assert!(bound < 0.5 * naive_kink, "bound {bound} does not say anything against {naive_kink}");
    let worst = turning_angles(&out[0]).iter().fold(0.0f64, |m, a| m.max(a.abs()));
    println!(
        "reattach: |δ| = {:.2} px, worst turning {worst:.3} rad, bound {bound:.3}, end-only kink {naive_kink:.3}",
        delta.length()
    );
    assert!(worst <= bound, "turning {worst} rad exceeds the smoothstep bound {bound}");
}

/// A (in either orientation) pushed `overshoot_px` down across B, B shifted a little.
fn overshoot_case(
    overshoot_px: f64,
    reversed: bool,
) -> (Contours, Vec<Vec<DVec2>>, Vec<Vec<DVec2>>, f64) {
    let (mut contours, _, _) = t_junction();
    if reversed {
        contours.curves[0].points_px.reverse();
    }
    let (a, b) = (&contours.curves[0].points_px, &contours.curves[1].points_px);
    let b_shift = DVec2::new(2.0, -1.0);
    let deviated = vec![translated(a, DVec2::new(0.0, overshoot_px)), translated(b, b_shift)];
    let out = regularized(&contours, &deviated, &RegularizeParams::default());
    (contours, deviated, out, 500.0 + b_shift.y)
}

#[test]
fn overshoot_is_pulled_back_onto_the_occluder() {
    for reversed in [false, true] {
        let (contours, deviated, out, b_y) = overshoot_case(8.0, reversed);
        let junctions = junctions_of(&contours, &RegularizeParams::default());
        assert_eq!(junctions.len(), 1);
        assert!(deviated[0].iter().any(|p| p.y > b_y + 1.0), "the raw deviation overshoots");
        let end = if reversed { out[0][0] } else { *out[0].last().unwrap() };
        assert!(
            distance_to_polyline(end, &out[1]) < 1e-6,
            "reversed {reversed}: end {end} is off B"
        );
        let far = out[0].iter().filter(|p| p.y > b_y + 1e-9).count();
        assert_eq!(far, 0, "reversed {reversed}: {far} samples of A beyond B");
        assert_eq!(count_held_junctions(&junctions, &out, tolerance_px()), 1);
    }
}

#[test]
fn overshoot_beyond_the_blend_is_trimmed_at_the_crossing() {
    let params = RegularizeParams::default();
    let l = spacing_px();
    // Far enough that the samples just outside the blend region are still past B: only a cut
    // at the crossing can leave nothing on the far side.
    let overshoot = 1.5 * params.blend_samples as f64 * l;
    for reversed in [false, true] {
        let (contours, deviated, out, b_y) = overshoot_case(overshoot, reversed);
        let n = params.blend_samples;
        let outside_blend =
            if reversed { deviated[0][n + 1] } else { deviated[0][deviated[0].len() - 2 - n] };
        assert!(outside_blend.y > b_y, "the case must need trimming");
        let detailed = detailed(&contours, &deviated, &params);
        assert_eq!(detailed.curves, out);
        let kept = &detailed.kept[0];
        assert!(kept.len() < deviated[0].len(), "reversed {reversed}: nothing was trimmed");
        let end = if reversed { out[0][0] } else { *out[0].last().unwrap() };
        assert!(
            distance_to_polyline(end, &out[1]) < 1e-6,
            "reversed {reversed}: end {end} is off B"
        );
        assert!(
            out[0].iter().all(|p| p.y <= b_y + 1e-9),
            "reversed {reversed}: samples of A beyond B"
        );
        // The cut sits on the raw curve's own crossing (A is straight and vertical).
        assert!((end.x - deviated[0][0].x).abs() < 1e-9 && (end.y - b_y).abs() < 1e-9, "end {end}");
        // Everything kept but the moved end is the raw deviated curve, by index.
        for (i, p) in out[0].iter().enumerate() {
            let input = kept.start + i;
            let is_end = if reversed { i == 0 } else { i + 1 == out[0].len() };
            if !is_end {
                assert_eq!(*p, deviated[0][input], "reversed {reversed}: sample {input} moved");
            }
        }
        assert_eq!(
            count_held_junctions(&junctions_of(&contours, &params), &out, tolerance_px()),
            1
        );
    }
}

#[test]
fn curve_running_along_another_is_not_cut() {
    // A runs 0.5 px below B for 25 samples (overlapping silhouettes): both its ends are on B,
    // and the deviation dips it across B a few samples from each end. Those crossings are
    // not overshoots.
    let b = line(DVec2::new(300.0, 500.0), DVec2::X, 93);
    let a = line(DVec2::new(400.0, 500.5), DVec2::X, 25);
    let contours = drawing(vec![open_curve(a), open_curve(b)]);
    let params = RegularizeParams::default();
    let junctions = junctions_of(&contours, &params);
    assert_eq!(junctions.len(), 2, "{junctions:?}");
    let dips = |k: usize| (2..=4).contains(&k.min(24 - k));
    let wobbled: Vec<DVec2> = contours.curves[0]
        .points_px
        .iter()
        .enumerate()
        .map(|(k, p)| *p - DVec2::new(0.0, if dips(k) { 1.2 } else { 0.0 }))
        .collect();
    let deviated = vec![wobbled, contours.curves[1].points_px.clone()];
    let sides: Vec<bool> = deviated[0].iter().map(|p| p.y > 500.0).collect();
    assert!(sides.contains(&true) && sides.contains(&false), "the deviation must cross B");
    let detailed = detailed(&contours, &deviated, &params);
    assert_eq!(detailed.kept[0], 0..25, "A was cut");
    assert_eq!(count_held_junctions(&junctions, &detailed.curves, tolerance_px()), 2);
}

#[test]
fn nested_junctions_attach_to_final_curves() {
    let l = spacing_px();
    // C horizontal at y = 500; B comes down onto C at x = 450.7; A comes from the left onto
    // B 3.4 samples above B's end, inside B's blend region. Curve 0 = A, 1 = B, 2 = C: in
    // index order A would attach to B before B is moved.
    let c = line(DVec2::new(300.0, 500.0), DVec2::X, 93);
    let b = line(DVec2::new(450.7, 500.0 - 60.0 * l), DVec2::Y, 61);
    let a_y = 500.0 - 3.4 * l;
    let a = line(DVec2::new(450.7 - 30.0 * l, a_y), DVec2::X, 31);
    let contours = drawing(vec![open_curve(a), open_curve(b), open_curve(c)]);
    let params = RegularizeParams::default();
    let junctions = junctions_of(&contours, &params);
    let mut pairs: Vec<(usize, usize)> = junctions.iter().map(|j| (j.curve, j.other)).collect();
    pairs.sort();
    assert_eq!(pairs, vec![(0, 1), (1, 2)], "{junctions:?}");

    let deviated = vec![
        contours.curves[0].points_px.clone(),
        translated(&contours.curves[1].points_px, DVec2::new(5.0, 0.0)),
        translated(&contours.curves[2].points_px, DVec2::new(0.0, 6.0)),
    ];
    assert_eq!(count_held_junctions(&junctions, &deviated, tolerance_px()), 0);
    let out = regularized(&contours, &deviated, &params);
    for j in &junctions {
        let end = match j.end {
            End::Start => out[j.curve][0],
            End::End => *out[j.curve].last().unwrap(),
        };
        let target = lerp_at(&out[j.other], j.segment, j.t);
        assert!(
            end.distance(target) < 1e-6,
            "curve {} is {} px off curve {}",
            j.curve,
            end.distance(target),
            j.other
        );
    }
    assert_eq!(count_held_junctions(&junctions, &out, tolerance_px()), 2);
}

#[test]
fn corner_of_two_ends_attaches_once() {
    // A comes down to (500, 500); B starts 1 px to its right and runs right: ends meeting.
    let l = spacing_px();
    let a = line(DVec2::new(500.0, 500.0 - 20.0 * l), DVec2::Y, 21);
    let b = line(DVec2::new(501.0, 500.0), DVec2::X, 21);
    let contours = drawing(vec![open_curve(a), open_curve(b)]);
    let params = RegularizeParams::default();
    let junctions = junctions_of(&contours, &params);
    assert_eq!(junctions.len(), 1, "{junctions:?}");
    let j = junctions[0];
    assert_eq!((j.curve, j.end, j.other, j.at_other_end), (1, End::Start, 0, true));
    let deviated = vec![
        translated(&contours.curves[0].points_px, DVec2::new(-6.0, 0.0)),
        translated(&contours.curves[1].points_px, DVec2::new(0.0, 6.0)),
    ];
    assert_eq!(count_held_junctions(&junctions, &deviated, tolerance_px()), 0);
    let out = regularized(&contours, &deviated, &params);
    assert_eq!(out[0], deviated[0], "the lower index stays");
    assert_eq!(count_held_junctions(&junctions, &out, tolerance_px()), 1);
}

#[test]
fn degenerate_input_never_panics_and_is_left_alone() {
    let params = RegularizeParams::default();
    let (t_contours, _, _) = t_junction();
    let closed_loop = {
        let mut points: Vec<DVec2> = (0..40)
            .map(|k| DVec2::new(700.0, 300.0) + 30.0 * DVec2::from_angle(k as f64 * 0.16))
            .collect();
        points.push(points[0]);
        ContourCurve { closed: true, ..open_curve(points) }
    };
    let mut curves = t_contours.curves.clone();
    curves.push(open_curve(Vec::new()));
    curves.push(open_curve(vec![DVec2::new(512.3, 500.0)])); // a single point on B
    curves.push(closed_loop);
    let contours = drawing(curves);
    let junctions = junctions_of(&contours, &params);
    assert_eq!(junctions.len(), 1, "only A's end: {junctions:?}");
    let deviated: Vec<Vec<DVec2>> =
        contours.curves.iter().map(|c| translated(&c.points_px, DVec2::new(1.0, 7.0))).collect();
    let out = regularized(&contours, &deviated, &params);
    assert_eq!(&out[2..], &deviated[2..]);

    // One array short: everything comes back unchanged.
    assert_eq!(regularized(&contours, &deviated[..4], &params), deviated[..4].to_vec());
    assert!(regularized(&contours, &[], &params).is_empty());
    // A's array the wrong length: A is unchanged, and so is the rest.
    let mut wrong = deviated.clone();
    wrong[0].pop();
    let moved_b = {
        let mut w = wrong.clone();
        w[1] = translated(&contours.curves[1].points_px, DVec2::new(0.0, -9.0));
        w
    };
    assert_eq!(regularized(&contours, &moved_b, &params), moved_b);
    // B's array the wrong length: A's junction cannot be evaluated, A is unchanged.
    let mut short_b = deviated.clone();
    short_b[1].truncate(10);
    assert_eq!(regularized(&contours, &short_b, &params), short_b);
    // Non-finite deviated points do not propagate into other curves.
    let mut nan = deviated.clone();
    nan[1] = vec![DVec2::NAN; nan[1].len()];
    let out = regularized(&contours, &nan, &params);
    assert_eq!(out[0], nan[0], "a NaN target is skipped");
    // An empty drawing, and a drawing of one single-point curve.
    assert!(regularized(&drawing(Vec::new()), &[], &params).is_empty());
    let lone = drawing(vec![open_curve(vec![DVec2::new(1.0, 2.0)])]);
    assert!(junctions_of(&lone, &params).is_empty());
    assert_eq!(
        regularized(&lone, &[vec![DVec2::new(3.0, 4.0)]], &params),
        vec![vec![DVec2::new(3.0, 4.0)]]
    );
    // A NaN inside A stays where it is and changes nothing else.
    let mut hole = deviated.clone();
    hole[0][38] = DVec2::NAN;
    let out = regularized(&contours, &hole, &params);
    assert!(out[0][38].is_nan() && out[0][..30] == hole[0][..30] && out[1] == hole[1]);
    // Extreme parameters (as a config file may hold) do not panic.
    for extreme in [
        RegularizeParams { blend_samples: usize::MAX, ..params },
        RegularizeParams { blend_samples: 0, ..params },
        RegularizeParams { junction_tolerance_norm: f64::NAN, ..params },
        RegularizeParams { junction_tolerance_norm: -1.0, ..params },
        RegularizeParams { junction_tolerance_norm: f64::INFINITY, ..params },
        RegularizeParams { junction_tolerance_norm: 10.0, ..params },
    ] {
        let out = regularized(&contours, &deviated, &extreme);
        assert_eq!(out.len(), deviated.len());
    }
    // Junctions naming curves that are not there do not hold, and do not panic.
    let stray =
        Junction { curve: 7, end: End::Start, other: 0, segment: 0, t: 0.0, at_other_end: false };
    assert_eq!(count_held_junctions(&[stray], &out, 1e9), 0);
}

#[test]
fn params_deserialize_with_defaults_and_reject_unknown_fields() {
    let params: RegularizeParams = serde_json::from_str("{}").unwrap();
    assert_eq!(params, RegularizeParams::default());
    let params: RegularizeParams = serde_json::from_str(r#"{"blend_samples": 3}"#).unwrap();
    assert_eq!(params.blend_samples, 3);
    assert!(serde_json::from_str::<RegularizeParams>(r#"{"blend": 3}"#).is_err());
}

// ---------------------------------------------------------------------------------------
// Real meshes under the synthetic artist

#[test]
fn real_mesh_junctions_are_broken_by_deviation_and_restored() {
    let params = RegularizeParams::default();
    let mixed = DeviationField::preset("mixed").unwrap();
    // The preset breaks only a few junctions (the curves meeting there are close in 3D
    // compared to the field's scale); three times its terms is a clumsier artist.
    let strong = DeviationField {
        height_scale: 3.0 * mixed.height_scale,
        foreshortening: 3.0 * mixed.foreshortening,
        twist_deg: 3.0 * mixed.twist_deg,
        lean: 3.0 * mixed.lean,
        ..mixed
    };
    let n = params.blend_samples;
    for (mesh, (field_name, field)) in ["spot", "teapot", "fandisk"]
        .into_iter()
        .flat_map(|m| [("mixed", mixed), ("mixed×3", strong)].map(|f| (m, f)))
    {
        let surface = surface(mesh);
        let (mut analytic_total, mut raw_total, mut regular_total) = (0, 0, 0);
        for (view, dir) in view_directions().into_iter().enumerate() {
            let camera = framed(&surface.mesh, SQUARE_1024, dir);
            let contours = extract_default_contours(&surface, &camera).unwrap();
            let tolerance = params.junction_tolerance_px(&contours);
            let junctions = junctions_of(&contours, &params);
            let deviated = field.drawing(&contours, &camera, &surface.mesh.normalization);
            let detailed = detailed(&contours, &deviated, &params);
            assert_eq!(
                detailed.junctions, junctions,
                "every curve has a deviated array of its length"
            );
            let analytic_held = count_held_junctions(&junctions, &analytic(&contours), tolerance);
            let raw_held = count_held_junctions(&junctions, &deviated, tolerance);
            let regular_held = count_held_junctions(&junctions, &detailed.curves, tolerance);
            let corrections: Vec<f64> = junctions
                .iter()
                .map(|j| {
                    let raw_end = match j.end {
                        End::Start => deviated[j.curve][0],
                        End::End => *deviated[j.curve].last().unwrap(),
                    };
                    raw_end.distance(lerp_at(&deviated[j.other], j.segment, j.t))
                        / contours.spacing_px
                })
                .collect();
            // Junctions whose two points are one surface point deviate alike and hold anyway.
            let diag = surface.mesh.bbox_diagonal();
            let same_point = junctions
                .iter()
                .filter(|j| {
                    let (c, o) =
                        (&contours.curves[j.curve].points3d, &contours.curves[j.other].points3d);
                    let p = if j.end == End::Start { c[0] } else { c[c.len() - 1] };
                    p.distance(o[j.segment].lerp(o[j.segment + 1], j.t)) < 1e-6 * diag
                })
                .count();
            let trimmed =
                detailed.kept.iter().zip(&deviated).filter(|(k, d)| k.len() < d.len()).count();
            println!(
                "{mesh} {field_name} view {view}: {} curves, {} junctions ({} end to end, \
                 {same_point} at one surface point): held analytic {analytic_held}, raw deviated \
                 {raw_held}, regularized {regular_held}; {trimmed} curves trimmed; raw gap at \
                 junctions max {:.2}·l",
                contours.curves.len(),
                junctions.len(),
                junctions.iter().filter(|j| j.at_other_end).count(),
                corrections.iter().fold(0.0f64, |m, &c| m.max(c))
            );
            assert_eq!(
                analytic_held,
                junctions.len(),
                "{mesh} {field_name} view {view}: every junction holds analytically"
            );
            assert_eq!(
                regular_held,
                junctions.len(),
                "{mesh} {field_name} view {view}: regularization restores every junction"
            );
            write_regularized_svg(
                &format!(
                    "regularize-{mesh}-{}-{view}",
                    if field_name == "mixed" { "mixed" } else { "strong" }
                ),
                &contours,
                &deviated,
                &detailed.curves,
            );

            // Away from junction ends nothing moves; trims stay within the end's window.
            let mut moved_px = 0.0f64;
            for (c, (out, kept)) in detailed.curves.iter().zip(&detailed.kept).enumerate() {
                let len = deviated[c].len();
                let ends: Vec<usize> = junctions
                    .iter()
                    .filter(|j| j.curve == c)
                    .map(|j| if j.end == End::Start { 0 } else { len - 1 })
                    .collect();
                assert!(
                    kept.start <= 2 * n + 3 && len - kept.end <= 2 * n + 3,
                    "{mesh} {field_name} view {view} curve {c}: trimmed {kept:?} of {len}"
                );
                if ends.is_empty() {
                    assert_eq!(
                        *out, deviated[c],
                        "{mesh} {field_name} view {view}: curve {c} without junctions moved"
                    );
                }
                for (i, p) in out.iter().enumerate() {
                    let input = kept.start + i;
                    moved_px = moved_px.max(p.distance(deviated[c][input]));
                    if ends.iter().all(|&e| e.abs_diff(input) >= n) && i != 0 && i + 1 != out.len()
                    {
                        assert_eq!(
                            *p, deviated[c][input],
                            "{mesh} {field_name} view {view}: curve {c} sample {input} moved"
                        );
                    }
                }
            }
            println!("   largest move of a sample {:.2}·l", moved_px / contours.spacing_px);
            analytic_total += analytic_held;
            raw_total += raw_held;
            regular_total += regular_held;
        }
        println!(
            "{mesh} {field_name}: junctions {analytic_total}, held raw deviated {raw_total}, \
             regularized {regular_total}"
        );
        assert!(analytic_total >= 8, "{mesh}: only {analytic_total} junctions in four views");
        assert!(
            raw_total < analytic_total,
            "{mesh} {field_name}: the field breaks no junction, so nothing is tested"
        );
        assert_eq!(regular_total, analytic_total);
    }
}

/// Raw deviated (grey), analytic (orange) and regularized (black) drawings, for people.
fn write_regularized_svg(
    name: &str,
    contours: &Contours,
    raw: &[Vec<DVec2>],
    regular: &[Vec<DVec2>],
) {
    let dir = format!("{}/target/test-output", env!("CARGO_MANIFEST_DIR"));
    let svg = svg_document(
        contours.image,
        &[
            SvgLayer {
                id: "analytic",
                stroke: ANALYTIC_ORANGE,
                stroke_width_px: 1.0,
                curves: contours.curves.iter().map(|c| c.points_px.as_slice()).collect(),
            },
            SvgLayer {
                id: "raw-deviated",
                stroke: "#999999",
                stroke_width_px: 2.0,
                curves: raw.iter().map(Vec::as_slice).collect(),
            },
            SvgLayer {
                id: "regularized",
                stroke: "black",
                stroke_width_px: 1.0,
                curves: regular.iter().map(Vec::as_slice).collect(),
            },
        ],
    );
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(format!("{dir}/{name}.svg"), svg).unwrap();
}

#[test]
fn a_raised_flag_stops_regularization_and_a_quiet_one_changes_nothing() {
    let (contours, _, _) = t_junction();
    let deviated: Vec<Vec<DVec2>> =
        contours.curves.iter().map(|c| translated(&c.points_px, DVec2::new(3.0, -2.0))).collect();
    let params = RegularizeParams::default();
    let quiet = CancelFlag::new();
    let checked = regularize(&contours, &deviated, &params, &quiet).unwrap();
    assert_eq!(checked.curves, regularized(&contours, &deviated, &params));
    assert_eq!(checked.junctions.len(), 1, "the T-junction is enforced");
    let raised = CancelFlag::new();
    raised.cancel();
    assert_eq!(regularize(&contours, &deviated, &params, &raised).err(), Some(Cancelled));
    assert_eq!(find_junctions(&contours, &params, &raised), Err(Cancelled));
}
