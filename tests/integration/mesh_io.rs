//! Integration tests for OBJ loading (SPEC §3 "Meshes"): every bad input is a real file on
//! disk (or bytes for `parse_obj`) and must come back as the specific `MeshError` with a
//! message that says what is wrong and, where it can, on which line. The real meshes in
//! `../shared/data/meshes` must load, weld and normalize as documented.

use std::path::{Path, PathBuf};

use glam::DVec3;
use human_perspective::io::mesh::{
    Mesh, MeshError, MeshLimits, Normalization, load_obj, parse_obj, write_obj,
};
use proptest::prelude::*;

const REAL_MESHES: [&str; 6] = ["teapot", "spot", "fandisk", "cow", "suzanne", "stanford-bunny"];

fn real_mesh_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../shared/data/meshes/{name}.obj"))
}

fn load_real(name: &str) -> Mesh {
    load_obj(&real_mesh_path(name), &MeshLimits::default())
        .unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Writes `contents` to a fresh file in a fresh temporary directory. The directory lives as
/// long as the returned guard.
fn write_temp(contents: &[u8]) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("mesh.obj");
    std::fs::write(&path, contents).expect("write temp mesh");
    (dir, path)
}

/// Loads `contents` both from a file and from memory; both paths must agree on the error.
fn load_err(contents: &[u8], limits: &MeshLimits) -> MeshError {
    let (_dir, path) = write_temp(contents);
    let from_file = load_obj(&path, limits).expect_err("loading the file should fail");
    let from_bytes = parse_obj(contents, limits).expect_err("parsing the bytes should fail");
    assert_eq!(from_file.to_string(), from_bytes.to_string(), "load_obj and parse_obj disagree");
    from_file
}

fn load_ok(contents: &[u8]) -> Mesh {
    let (_dir, path) = write_temp(contents);
    let mesh =
        load_obj(&path, &MeshLimits::default()).unwrap_or_else(|e| panic!("should load: {e}"));
    let again =
        parse_obj(contents, &MeshLimits::default()).unwrap_or_else(|e| panic!("should parse: {e}"));
    assert_eq!(mesh.triangles, again.triangles);
    assert_eq!(mesh.positions, again.positions);
    mesh
}

/// Asserts `err` is `Malformed` at `line` and that its message says so and mentions every
/// word of `mentions`.
fn assert_malformed(err: &MeshError, line: usize, mentions: &[&str]) {
    let msg = err.to_string();
    match err {
        MeshError::Malformed { line: got, .. } => {
            assert_eq!(*got, Some(line), "wrong line in: {msg}")
        }
        other => panic!("expected Malformed at line {line}, got {other:?} ({msg})"),
    }
    assert!(msg.contains(&format!("line {line}")), "message does not name line {line}: {msg}");
    for m in mentions {
        assert!(
            msg.to_lowercase().contains(&m.to_lowercase()),
            "message does not mention {m:?}: {msg}"
        );
    }
}

const TRIANGLE_VERTICES: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";

// ---------------------------------------------------------------------------------------
// Empty and faceless files

#[test]
fn empty_file_has_no_faces() {
    let err = load_err(b"", &MeshLimits::default());
    assert!(matches!(err, MeshError::NoFaces { dropped: 0 }), "{err:?}");
    assert!(err.to_string().contains("no faces"), "{err}");
    assert!(!err.to_string().contains("degenerate"), "nothing was dropped: {err}");
}

#[test]
fn comments_and_blank_lines_only_have_no_faces() {
    let err = load_err(b"# just a comment\n\n   \n# another\n", &MeshLimits::default());
    assert!(matches!(err, MeshError::NoFaces { dropped: 0 }), "{err:?}");
}

#[test]
fn vertices_without_faces_have_no_faces() {
    let err = load_err(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n", &MeshLimits::default());
    assert!(matches!(err, MeshError::NoFaces { dropped: 0 }), "{err:?}");
    assert!(err.to_string().contains("no faces"), "{err}");
}

#[test]
fn lines_and_points_only_have_no_faces() {
    // Polylines (`l`) are legal OBJ but not surfaces: ignored, so nothing is left.
    let err = load_err(format!("{TRIANGLE_VERTICES}l 1 2 3\n").as_bytes(), &MeshLimits::default());
    assert!(matches!(err, MeshError::NoFaces { dropped: 0 }), "{err:?}");
}

// ---------------------------------------------------------------------------------------
// Broken face lines

#[test]
fn face_with_non_numeric_index_is_malformed_at_its_line() {
    let err = load_err(format!("{TRIANGLE_VERTICES}f 1 2 x\n").as_bytes(), &MeshLimits::default());
    assert_malformed(&err, 4, &["`x`"]);
}

#[test]
fn face_with_non_numeric_texcoord_index_is_malformed_at_its_line() {
    let text = format!("{TRIANGLE_VERTICES}vt 0 0\n# comment\nf 1/1 2/q 3/1\n");
    let err = load_err(text.as_bytes(), &MeshLimits::default());
    assert_malformed(&err, 6, &["`2/q`"]);
}

#[test]
fn face_with_too_many_slashes_is_malformed() {
    let err =
        load_err(format!("{TRIANGLE_VERTICES}f 1/1/1/1 2 3\n").as_bytes(), &MeshLimits::default());
    assert_malformed(&err, 4, &["`1/1/1/1`"]);
}

#[test]
fn face_with_index_zero_is_malformed_and_says_indices_start_at_one() {
    let err = load_err(format!("{TRIANGLE_VERTICES}f 0 1 2\n").as_bytes(), &MeshLimits::default());
    assert_malformed(&err, 4, &["index 0", "start at 1"]);
}

#[test]
fn face_with_index_past_the_end_is_malformed_and_names_index_and_count() {
    let text = format!("# header\n{TRIANGLE_VERTICES}f 1 2 3\nf 1 2 9\n");
    let err = load_err(text.as_bytes(), &MeshLimits::default());
    assert_malformed(&err, 6, &["9", "3 vertices"]);
}

#[test]
fn face_with_relative_index_before_the_start_is_malformed() {
    // Negative indices count back from the last vertex defined so far: -4 of 3 is invalid.
    let err =
        load_err(format!("{TRIANGLE_VERTICES}f -1 -2 -4\n").as_bytes(), &MeshLimits::default());
    assert_malformed(&err, 4, &["-4", "3 vertices"]);
}

#[test]
fn face_with_texcoord_index_out_of_range_is_malformed() {
    let text = format!("{TRIANGLE_VERTICES}vt 0 0\nf 1/1 2/1 3/2\n");
    let err = load_err(text.as_bytes(), &MeshLimits::default());
    assert_malformed(&err, 5, &["texture", "2"]);
}

#[test]
fn face_with_normal_index_out_of_range_is_malformed() {
    let text = format!("{TRIANGLE_VERTICES}vn 0 0 1\nf 1//1 2//1 3//5\n");
    let err = load_err(text.as_bytes(), &MeshLimits::default());
    assert_malformed(&err, 5, &["normal", "5"]);
}

#[test]
fn face_with_two_indices_is_malformed() {
    let err =
        load_err(format!("{TRIANGLE_VERTICES}f 1 2 3\nf 1 2\n").as_bytes(), &MeshLimits::default());
    assert_malformed(&err, 5, &["2 vertices", "at least 3"]);
}

#[test]
fn face_with_one_or_no_index_is_malformed() {
    let err = load_err(format!("{TRIANGLE_VERTICES}f 1\n").as_bytes(), &MeshLimits::default());
    assert_malformed(&err, 4, &["1 vertex", "at least 3"]);
    let err = load_err(format!("{TRIANGLE_VERTICES}f\n").as_bytes(), &MeshLimits::default());
    assert_malformed(&err, 4, &["0 vertices", "at least 3"]);
}

#[test]
fn polylines_are_ignored_not_read_as_faces() {
    // `l` statements are curves, not surfaces, whatever their length or content.
    let text = format!("{TRIANGLE_VERTICES}v 0 0 1\nf 1 2 3\nl 1 2 4\nl 1 2 3 4 1\nl 1 two\n");
    let mesh = load_ok(text.as_bytes());
    assert_eq!(mesh.triangles.len(), 1);
    assert_eq!(mesh.positions.len(), 3);
    // ...and line numbers after blanked polylines are still right.
    let err = load_err(format!("{text}f 1 2 8\n").as_bytes(), &MeshLimits::default());
    assert_malformed(&err, 9, &["8", "4 vertices"]);
}

#[test]
fn crlf_line_endings_keep_line_numbers() {
    let err = load_err(
        b"v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\nf 1 2 7\r\n",
        &MeshLimits::default(),
    );
    assert_malformed(&err, 5, &["7"]);
}

// ---------------------------------------------------------------------------------------
// Broken vertex lines and non-finite coordinates

#[test]
fn vertex_with_too_few_coordinates_is_malformed() {
    let err = load_err(b"v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n", &MeshLimits::default());
    assert_malformed(&err, 2, &["vertex", "3 coordinates"]);
}

#[test]
fn vertex_with_non_numeric_coordinate_is_malformed() {
    let err = load_err(b"v 0 0 0\nv 1 zero 0\nv 0 1 0\nf 1 2 3\n", &MeshLimits::default());
    assert_malformed(&err, 2, &["`zero`"]);
}

#[test]
fn vertex_with_zero_weight_is_malformed() {
    let err = load_err(b"v 0 0 0\nv 1 0 0\nv 0 1 0 0\nf 1 2 3\n", &MeshLimits::default());
    assert_malformed(&err, 3, &["weight"]);
}

#[test]
fn vertex_with_five_numbers_is_malformed() {
    let err = load_err(b"v 0 0 0\nv 1 0 0 0.5 0.5\nv 0 1 0\nf 1 2 3\n", &MeshLimits::default());
    assert_malformed(&err, 2, &["5 numbers"]);
}

#[test]
fn vertex_colors_are_accepted() {
    let mesh = load_ok(b"v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nf 1 2 3\n");
    assert_eq!(mesh.triangles.len(), 1);
    assert_eq!(mesh.positions.len(), 3);
}

fn assert_non_finite(text: &str, vertex: usize, line: usize) {
    let err = load_err(text.as_bytes(), &MeshLimits::default());
    let msg = err.to_string();
    match err {
        MeshError::NonFinite { index, .. } => assert_eq!(index, vertex, "{msg}"),
        other => panic!("expected NonFinite for {text:?}, got {other:?} ({msg})"),
    }
    assert!(msg.contains("non-finite"), "{msg}");
    assert!(msg.contains(&format!("line {line}")), "message does not name line {line}: {msg}");
}

#[test]
fn nan_coordinate_is_non_finite() {
    assert_non_finite("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", 1, 2);
    assert_non_finite("v 0 0 0\nv 1 0 0\nv 0 NaN 0\nf 1 2 3\n", 2, 3);
}

#[test]
fn infinite_coordinate_is_non_finite() {
    assert_non_finite("v inf 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", 0, 1);
    assert_non_finite("v 0 0 0\nv 1 0 0\nv 0 1 -infinity\nf 1 2 3\n", 2, 3);
}

#[test]
fn coordinate_overflowing_to_infinity_is_non_finite() {
    // Finite as decimal text, but too large for the parser's floats.
    assert_non_finite("v 0 0 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n", 1, 2);
    assert_non_finite("v 0 0 0\nv 1 0 0\nv 0 1 -1e400\nf 1 2 3\n", 2, 3);
}

#[test]
fn non_finite_vertex_is_rejected_even_if_no_face_uses_it() {
    // SPEC §3: reject non-finite coordinates, not only the ones that happen to be referenced.
    assert_non_finite("v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan nan nan\nf 1 2 3\n", 3, 4);
}

#[test]
fn non_finite_vertex_in_second_object_names_its_file_line() {
    let text =
        "o a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\no b\nv 0 0 1\nv 1 0 1\nv 0 inf 1\nf 4 5 6\n";
    assert_non_finite(text, 5, 9);
}

// ---------------------------------------------------------------------------------------
// Limits

#[test]
fn file_larger_than_max_bytes_is_too_large() {
    let text = format!("{TRIANGLE_VERTICES}f 1 2 3\n");
    let limits = MeshLimits { max_bytes: 20, ..MeshLimits::default() };
    let err = load_err(text.as_bytes(), &limits);
    match err {
        MeshError::TooLarge { bytes, limit } => {
            assert_eq!(bytes, text.len() as u64);
            assert_eq!(limit, 20);
        }
        ref other => panic!("expected TooLarge, got {other:?}"),
    }
    let msg = err.to_string();
    assert!(msg.contains(&text.len().to_string()) && msg.contains("20"), "{msg}");
    assert!(msg.contains("limit"), "{msg}");
    // Exactly at the limit is fine.
    let limits = MeshLimits { max_bytes: text.len() as u64, ..MeshLimits::default() };
    let (_dir, path) = write_temp(text.as_bytes());
    assert!(load_obj(&path, &limits).is_ok());
}

#[test]
fn more_triangles_than_max_faces_is_too_many_faces() {
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\n";
    let limits = MeshLimits { max_faces: 2, ..MeshLimits::default() };
    let err = load_err(text.as_bytes(), &limits);
    assert!(matches!(err, MeshError::TooManyFaces { faces: 3, limit: 2 }), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains('3') && msg.contains('2') && msg.contains("limit"), "{msg}");
    let limits = MeshLimits { max_faces: 3, ..MeshLimits::default() };
    assert_eq!(
        parse_obj(text.as_bytes(), &limits).expect("3 faces fit a limit of 3").triangles.len(),
        3
    );
}

#[test]
fn polygons_count_as_their_triangles_against_max_faces() {
    // Two quads and a pentagon are 2 + 2 + 3 = 7 triangles.
    let text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv -1 0.5 0\nv 0 0 1\nv 1 0 1\n\
                f 1 2 3 4\nf 1 2 7 6\nf 1 2 3 4 5\n";
    let limits = MeshLimits { max_faces: 6, ..MeshLimits::default() };
    let err = load_err(text.as_bytes(), &limits);
    assert!(matches!(err, MeshError::TooManyFaces { faces: 7, limit: 6 }), "{err:?}");
}

#[test]
fn from_triangles_enforces_max_faces() {
    let positions = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z];
    let triangles = vec![[0, 1, 2], [0, 1, 3], [0, 2, 3]];
    let limits = MeshLimits { max_faces: 2, ..MeshLimits::default() };
    let err = Mesh::from_triangles(positions, triangles, &limits).unwrap_err();
    assert!(matches!(err, MeshError::TooManyFaces { faces: 3, limit: 2 }), "{err:?}");
}

// ---------------------------------------------------------------------------------------
// Not text

#[test]
fn invalid_utf8_is_not_text() {
    let mut bytes = format!("{TRIANGLE_VERTICES}f 1 2 3\n").into_bytes();
    bytes.extend_from_slice(&[0xff, 0xfe, 0x00, 0x80, b'\n']);
    let err = load_err(&bytes, &MeshLimits::default());
    assert!(matches!(err, MeshError::NotText { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains("not") && msg.contains("text"), "{msg}");
    assert!(
        msg.contains(&format!("byte {}", bytes.len() - 5)),
        "message should locate the bad byte: {msg}"
    );
}

#[test]
fn binary_garbage_is_not_text() {
    // Deterministic pseudo-random bytes (xorshift): not UTF-8 with overwhelming likelihood.
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let bytes: Vec<u8> = (0..4096)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 56) as u8
        })
        .collect();
    let err = load_err(&bytes, &MeshLimits::default());
    assert!(matches!(err, MeshError::NotText { .. }), "{err:?}");
}

#[test]
fn binary_with_nul_bytes_is_not_text_even_if_valid_utf8() {
    // A valid-UTF-8 binary file (e.g. a little-endian binary header) is still not OBJ text.
    let mut bytes = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".to_vec();
    bytes.extend_from_slice(&[0x00, 0x00, 0x01, 0x02, 0x10, 0x7f, 0x00]);
    let err = load_err(&bytes, &MeshLimits::default());
    assert!(matches!(err, MeshError::NotText { offset: 32 }), "{err:?}");
}

#[test]
fn utf8_byte_order_mark_is_ignored() {
    // A BOM must not hide the first line (`\u{feff}v` is not the `v` keyword otherwise).
    let mesh = load_ok("\u{feff}v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".as_bytes());
    assert_eq!(mesh.triangles.len(), 1);
    assert_eq!(mesh.positions.len(), 3);
}

#[test]
fn utf8_comments_and_names_are_fine() {
    let mesh =
        load_ok("# modèle — été\no théière\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".as_bytes());
    assert_eq!(mesh.triangles.len(), 1);
}

// ---------------------------------------------------------------------------------------
// Degenerate and flat meshes

#[test]
fn faces_with_repeated_indices_are_dropped_and_counted() {
    let text = format!("{TRIANGLE_VERTICES}f 1 1 2\nf 2 3 3\nf 3 1 3\n");
    let err = load_err(text.as_bytes(), &MeshLimits::default());
    assert!(matches!(err, MeshError::NoFaces { dropped: 3 }), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains("no faces") && msg.contains("3 degenerate"), "{msg}");
}

#[test]
fn collinear_faces_are_dropped_and_counted() {
    let text = "v 0 0 0\nv 1 1 1\nv 2 2 2\nv 3 3 3\nf 1 2 3\nf 1 2 4\n";
    let err = load_err(text.as_bytes(), &MeshLimits::default());
    assert!(matches!(err, MeshError::NoFaces { dropped: 2 }), "{err:?}");
    assert!(err.to_string().contains("2 degenerate"), "{err}");
}

#[test]
fn collinear_faces_with_inexact_decimals_are_dropped() {
    // 0.1, 0.2, 0.3 are not exact binary fractions: the points are collinear only up to
    // rounding, which must still count as degenerate.
    let text =
        "v 0.1 0.2 0.3\nv 0.2 0.4 0.6\nv 0.3 0.6 0.9\nv 0.7 1.4 2.1\nf 1 2 3\nf 1 3 4\nf 2 4 1\n";
    let err = load_err(text.as_bytes(), &MeshLimits::default());
    assert!(matches!(err, MeshError::NoFaces { dropped: 3 }), "{err:?}");
}

#[test]
fn faces_collapsed_by_welding_are_dropped() {
    // Vertices 1 and 4 are the same position written twice: the face using both collapses.
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 0\nf 1 4 2\n";
    let err = load_err(text.as_bytes(), &MeshLimits::default());
    assert!(matches!(err, MeshError::NoFaces { dropped: 1 }), "{err:?}");
}

#[test]
fn degenerate_faces_are_dropped_from_an_otherwise_good_mesh() {
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\nf 1 1 3\n";
    let mesh = load_ok(text.as_bytes());
    assert_eq!(mesh.triangles.len(), 1);
    assert_eq!(mesh.report.degenerate_faces, 2);
    assert_eq!(mesh.report.input_triangles, 3);
    assert_eq!(mesh.report.input_vertices, 4);
    // The vertex only used by dropped faces is gone.
    assert_eq!(mesh.positions.len(), 3);
}

#[test]
fn single_triangle_is_flat_but_valid() {
    let mesh = load_ok(format!("{TRIANGLE_VERTICES}f 1 2 3\n").as_bytes());
    assert_eq!(mesh.triangles.len(), 1);
    assert_eq!(mesh.positions.len(), 3);
    let n = mesh.normalization;
    assert_eq!(n.center, [0.5, 0.5, 0.0]);
    assert_eq!(n.half_extent, 0.5);
    assert_eq!(n.scale(), 2.0);
    assert_eq!(mesh.report.degenerate_faces, 0);
}

#[test]
fn flat_quad_grid_loads() {
    let mut text = String::new();
    for j in 0..4 {
        for i in 0..4 {
            text += &format!("v {i} 0 {j}\n");
        }
    }
    for j in 0..3 {
        for i in 0..3 {
            let a = j * 4 + i + 1;
            text += &format!("f {a} {} {} {}\n", a + 4, a + 5, a + 1);
        }
    }
    let mesh = load_ok(text.as_bytes());
    assert_eq!(mesh.triangles.len(), 18);
    assert_eq!(mesh.positions.len(), 16);
    let (lo, hi) = mesh.bounds();
    assert_eq!((lo, hi), (DVec3::ZERO, DVec3::new(3.0, 0.0, 3.0)));
}

#[test]
fn degeneracy_does_not_depend_on_units() {
    // A right triangle and a thin but genuine sliver (height 1e-5 of its length): the same
    // shape in micrometres, metres or kilometres must keep the same faces.
    for scale in [1e-200, 1e-9, 1e-6, 1.0, 1e3, 1e9, 1e200] {
        let positions = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(0.5, -1e-5, 0.0)]
            .map(|p| p * scale)
            .to_vec();
        let mesh =
            Mesh::from_triangles(positions, vec![[0, 1, 2], [0, 3, 1]], &MeshLimits::default())
                .unwrap_or_else(|e| panic!("scale {scale}: {e}"));
        assert_eq!(mesh.triangles.len(), 2, "scale {scale}: {:?}", mesh.report);
        assert_eq!(mesh.report.welded_vertices, 0, "scale {scale}");
        let diag = mesh.bbox_diagonal() / scale;
        let expected = DVec3::new(1.0, 1.0 + 1e-5, 0.0).length();
        assert!((diag - expected).abs() < 1e-9, "scale {scale}: diagonal {diag} × scale");
        // A corner 1e-10 of the size off the line is collinear at every scale.
        let positions = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(0.5, -1e-10, 0.0)]
            .map(|p| p * scale)
            .to_vec();
        let mesh =
            Mesh::from_triangles(positions, vec![[0, 1, 2], [0, 3, 1]], &MeshLimits::default())
                .unwrap();
        assert_eq!(mesh.triangles.len(), 1, "scale {scale}: {:?}", mesh.report);
        assert_eq!(mesh.report.degenerate_faces, 1);
    }
}

#[test]
fn welding_merges_near_duplicates_only() {
    // Two triangles sharing an edge whose copies differ by 1e-9 of the model size weld into
    // 4 vertices; at 1e-4 they stay apart.
    let build = |gap: f64| {
        let positions = vec![
            DVec3::ZERO,
            DVec3::X,
            DVec3::Y,
            DVec3::new(gap, 0.0, 0.0),
            DVec3::new(0.0, 1.0 + gap, 0.0),
            DVec3::ONE,
        ];
        Mesh::from_triangles(positions, vec![[0, 1, 2], [3, 5, 4]], &MeshLimits::default()).unwrap()
    };
    let welded = build(1e-9);
    assert_eq!(welded.positions.len(), 4);
    assert_eq!(welded.report.welded_vertices, 2);
    let apart = build(1e-4);
    assert_eq!(apart.positions.len(), 6);
    assert_eq!(apart.report.welded_vertices, 0);
}

#[test]
fn from_triangles_rejects_non_finite_and_out_of_range() {
    let err = Mesh::from_triangles(
        vec![DVec3::ZERO, DVec3::X, DVec3::new(0.0, f64::NAN, 0.0)],
        vec![[0, 1, 2]],
        &MeshLimits::default(),
    )
    .unwrap_err();
    assert!(matches!(err, MeshError::NonFinite { index: 2, .. }), "{err:?}");
    assert!(err.to_string().contains("vertex 2"), "{err}");
    let err = Mesh::from_triangles(
        vec![DVec3::ZERO, DVec3::X, DVec3::Y],
        vec![[0, 1, 2], [0, 1, 3]],
        &MeshLimits::default(),
    )
    .unwrap_err();
    assert!(matches!(err, MeshError::IndexOutOfRange { face: 1, index: 3, count: 3 }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.contains("face 1") && msg.contains("vertex 3") && msg.contains("3 vertices"),
        "{msg}"
    );
}

#[test]
fn from_triangles_with_no_triangles_has_no_faces() {
    let err =
        Mesh::from_triangles(vec![DVec3::ZERO, DVec3::X, DVec3::Y], vec![], &MeshLimits::default())
            .unwrap_err();
    assert!(matches!(err, MeshError::NoFaces { dropped: 0 }), "{err:?}");
}

#[test]
fn from_triangles_with_an_overflowing_extent_is_degenerate_not_silently_welded() {
    // Every coordinate is finite, but the bounding box is wider than f64 can measure.
    let positions = vec![
        DVec3::splat(-1e308),
        DVec3::new(1e308, -1e308, -1e308),
        DVec3::new(-1e308, 1e308, 1e308),
    ];
    let err = Mesh::from_triangles(positions, vec![[0, 1, 2]], &MeshLimits::default()).unwrap_err();
    assert!(matches!(err, MeshError::Degenerate { .. }), "{err:?}");
    assert!(err.to_string().contains("extent"), "{err}");
}

// ---------------------------------------------------------------------------------------
// Read errors

#[test]
fn missing_file_is_a_read_error_naming_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("does-not-exist.obj");
    let err = load_obj(&path, &MeshLimits::default()).unwrap_err();
    assert!(matches!(err, MeshError::Read { .. }), "{err:?}");
    assert!(err.to_string().contains("does-not-exist.obj"), "{err}");
}

#[test]
fn directory_is_a_read_error() {
    let dir = tempfile::tempdir().unwrap();
    let err = load_obj(dir.path(), &MeshLimits::default()).unwrap_err();
    assert!(matches!(err, MeshError::Read { .. }), "{err:?}");
}

// ---------------------------------------------------------------------------------------
// Valid OBJ variants

#[test]
fn texcoord_and_normal_index_forms_load() {
    let text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\n\
                f 1/1/1 2/2/1 3/3/1\nf 1//1 3//1 4//1\n";
    let mesh = load_ok(text.as_bytes());
    assert_eq!(mesh.triangles.len(), 2);
    assert_eq!(mesh.positions.len(), 4);
}

#[test]
fn relative_indices_load() {
    let mesh = load_ok(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 0 0 1\nf -4 -3 -1\n");
    assert_eq!(mesh.triangles.len(), 2);
    assert_eq!(mesh.positions.len(), 4);
}

#[test]
fn vertex_weight_divides_coordinates() {
    let mesh = load_ok(b"v 0 0 0\nv 2 0 0 2\nv 0 4 0 4\nf 1 2 3\n");
    let (lo, hi) = mesh.bounds();
    assert_eq!((lo, hi), (DVec3::ZERO, DVec3::new(1.0, 1.0, 0.0)));
}

#[test]
fn groups_objects_and_materials_are_concatenated_without_opening_files() {
    let text = "mtllib /etc/passwd\no first\nusemtl red\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n\
                g second\nusemtl blue\nv 0 0 1\nv 1 0 1\nv 0 1 1\nf 4 5 6\ns off\nf -1 -2 -3\n";
    let mesh = load_ok(text.as_bytes());
    // `f -1 -2 -3` is `f 4 5 6` reversed: the same face, dropped as a duplicate.
    assert_eq!(mesh.triangles.len(), 2);
    assert_eq!(mesh.report.duplicate_faces, 1);
    assert_eq!(mesh.positions.len(), 6);
}

#[test]
fn bare_usemtl_and_mtllib_are_ignored() {
    let mesh = load_ok(format!("mtllib\nusemtl\n{TRIANGLE_VERTICES}usemtl \nf 1 2 3\n").as_bytes());
    assert_eq!(mesh.triangles.len(), 1);
}

#[test]
fn polygon_is_fan_triangulated() {
    let mesh = load_ok(b"v 1 0 0\nv 0 1 0\nv -1 0 0\nv 0 -1 0\nv 0.7 -0.7 0\nf 1 2 3 4 5\n");
    assert_eq!(mesh.triangles.len(), 3);
}

// ---------------------------------------------------------------------------------------
// The real meshes

#[test]
fn teapot_welds_duplicated_seam_vertices() {
    let mesh = load_real("teapot");
    assert!(mesh.report.welded_vertices > 0, "{:?}", mesh.report);
    assert_eq!(mesh.report.input_vertices, 3644);
    assert_eq!(mesh.report.input_triangles, 6320);
    assert_eq!(mesh.positions.len(), mesh.report.input_vertices - mesh.report.welded_vertices);
    // After welding no two kept vertices share a position.
    let mut keys: Vec<[u64; 3]> =
        mesh.positions.iter().map(|p| p.to_array().map(f64::to_bits)).collect();
    keys.sort_unstable();
    keys.dedup();
    assert_eq!(keys.len(), mesh.positions.len());
}

#[test]
fn suzanne_quads_and_parts_triangulate_to_968_triangles() {
    let mesh = load_real("suzanne");
    assert_eq!(mesh.report.input_triangles, 968, "{:?}", mesh.report);
    // Two of them coincide once the 2 seam vertices are welded: one is dropped.
    assert_eq!(mesh.report.duplicate_faces, 1, "{:?}", mesh.report);
    assert_eq!(mesh.triangles.len(), 967, "{:?}", mesh.report);
    assert_eq!(mesh.report.degenerate_faces, 0);
}

#[test]
fn stanford_bunny_loads() {
    let mesh = load_real("stanford-bunny");
    assert_eq!(mesh.report.input_triangles, 69451);
    assert!(mesh.triangles.len() > 69_000, "{:?}", mesh.report);
    let report = mesh.report;
    assert_eq!(mesh.triangles.len() + report.degenerate_faces + report.duplicate_faces, 69451);
    assert!(mesh.positions.iter().all(|p| p.is_finite()));
}

#[test]
fn real_meshes_have_valid_indices_and_no_degenerate_triangles() {
    for name in REAL_MESHES {
        let mesh = load_real(name);
        let n = mesh.positions.len();
        let mut used = vec![false; n];
        for t in &mesh.triangles {
            assert!(t.iter().all(|&i| (i as usize) < n), "{name}: index out of range");
            assert!(t[0] != t[1] && t[1] != t[2] && t[0] != t[2], "{name}: repeated index {t:?}");
            t.iter().for_each(|&i| used[i as usize] = true);
        }
        assert!(used.iter().all(|&u| u), "{name}: unused vertex kept");
        assert_eq!(
            mesh.triangles.len() + mesh.report.degenerate_faces + mesh.report.duplicate_faces,
            mesh.report.input_triangles,
            "{name}"
        );
    }
}

#[test]
fn real_meshes_normalize_into_the_unit_cube() {
    for name in REAL_MESHES {
        let mesh = load_real(name);
        let n = mesh.normalization;
        let (lo, hi) = mesh.bounds();
        assert_eq!(Some(n), Normalization::of_points(&mesh.positions), "{name}");
        let (nlo, nhi) = (n.to_normalized(lo), n.to_normalized(hi));
        // The bounding box maps into [-1,1]^3, with no rounding past the faces of the cube...
        for p in &mesh.positions {
            let q = n.to_normalized(*p);
            assert!(
                q.abs().max_element() <= 1.0,
                "{name}: {p} normalizes to {q}, outside [-1,1]^3"
            );
        }
        // ...and touches it on the longest axis: largest half-extent is exactly 1.
        let half = (nhi - nlo) * 0.5;
        assert_eq!(half.max_element(), 1.0, "{name}: half-extents {half}");
        assert!(half.min_element() > 0.0, "{name}");
        // Centred: the box is symmetric about the origin (up to rounding).
        assert!((nlo + nhi).abs().max_element() < 1e-12, "{name}: {nlo} {nhi}");
        // The map is invertible: world → normalized → world is the identity.
        for p in mesh.positions.iter().step_by(7).chain([&lo, &hi]) {
            let back = n.to_world(n.to_normalized(*p));
            let tol = 1e-12 * p.abs().max_element().max(n.half_extent);
            assert!((back - *p).abs().max_element() <= tol, "{name}: {p} comes back as {back}");
        }
    }
}

#[test]
fn normalization_of_degenerate_point_sets_is_none() {
    assert_eq!(Normalization::of_points(&[]), None);
    assert_eq!(Normalization::of_points(&[DVec3::ONE, DVec3::ONE]), None);
    assert_eq!(Normalization::of_points(&[DVec3::ZERO, DVec3::new(f64::INFINITY, 0.0, 0.0)]), None);
}

// ---------------------------------------------------------------------------------------
// Properties

/// Integer-grid positions (exact in f32 and f64, so a write/parse round trip is lossless and
/// collinearity can be decided exactly) and triangles over them, some degenerate.
fn soup() -> impl Strategy<Value = (Vec<DVec3>, Vec<[u32; 3]>)> {
    prop::collection::vec((-50i32..=50, -50i32..=50, -50i32..=50), 3..40).prop_flat_map(|pts| {
        let n = pts.len() as u32;
        let positions: Vec<DVec3> =
            pts.iter().map(|&(x, y, z)| DVec3::new(x as f64, y as f64, z as f64)).collect();
        // Bias toward repeated indices so degenerate faces are common.
        let index = prop_oneof![3 => 0..n, 1 => 0..n.min(3)];
        (Just(positions), prop::collection::vec([index.clone(), index.clone(), index], 1..60))
    })
}

fn is_degenerate(p: &[DVec3], t: &[u32; 3]) -> bool {
    let [a, b, c] = t.map(|i| p[i as usize]);
    a == b || b == c || a == c || (b - a).cross(c - a) == DVec3::ZERO
}

/// Bytes that keep a mutated OBJ close to OBJ.
const ALPHABET: &[u8] = b"0123456789-./ \nvfnaie#";

proptest! {
    // Failures are reported with their minimal input; no regression files are written.
    #![proptest_config(ProptestConfig { failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn written_soups_parse_back_to_their_non_degenerate_triangles((positions, triangles) in soup()) {
        let mut obj = Vec::new();
        write_obj(&positions, &triangles, &mut obj).unwrap();
        let kept: Vec<&[u32; 3]> =
            triangles.iter().filter(|t| !is_degenerate(&positions, t)).collect();
        // The first of faces with the same corners (in any order) is kept.
        let mut seen = std::collections::HashSet::new();
        let expected: Vec<[DVec3; 3]> = kept
            .iter()
            .filter(|t| {
                let mut corners = t.map(|i| positions[i as usize].to_array().map(f64::to_bits));
                corners.sort_unstable();
                seen.insert(corners)
            })
            .map(|t| t.map(|i| positions[i as usize]))
            .collect();
        let duplicates = kept.len() - expected.len();
        match parse_obj(&obj, &MeshLimits::default()) {
            Ok(mesh) => {
                prop_assert_eq!(mesh.triangles.len(), expected.len());
                prop_assert_eq!(mesh.report.degenerate_faces, triangles.len() - kept.len());
                prop_assert_eq!(mesh.report.duplicate_faces, duplicates);
                prop_assert!(mesh.positions.iter().all(|p| p.is_finite()));
                let got: Vec<[DVec3; 3]> =
                    mesh.triangles.iter().map(|t| t.map(|i| mesh.positions[i as usize])).collect();
                prop_assert_eq!(got, expected);
            }
            Err(MeshError::NoFaces { dropped }) => {
                prop_assert!(expected.is_empty());
                prop_assert_eq!(dropped, triangles.len());
            }
            Err(e) => prop_assert!(false, "unexpected error: {}", e),
        }
    }

    #[test]
    fn normalization_maps_any_point_set_into_the_unit_cube(
        points in prop::collection::vec(prop::array::uniform3(-1e6f64..1e6), 2..50),
        offset in prop::array::uniform3(-1e9f64..1e9),
        scale in prop_oneof![Just(1e-9), Just(1e-3), Just(1.0), Just(1e3), Just(1e9)],
    ) {
        let points: Vec<DVec3> =
            points.iter().map(|&p| DVec3::from_array(p) * scale + DVec3::from_array(offset)).collect();
        let Some(n) = Normalization::of_points(&points) else {
            // Only a set of coincident points has no normalization.
            prop_assert!(points.iter().all(|p| *p == points[0]));
            return Ok(());
        };
        let normalized: Vec<DVec3> = points.iter().map(|&p| n.to_normalized(p)).collect();
        let largest = normalized.iter().map(|q| q.abs().max_element()).fold(0.0, f64::max);
        prop_assert_eq!(largest, 1.0);
        for (p, q) in points.iter().zip(&normalized) {
            let back = n.to_world(*q);
            let tol = 1e-12 * p.abs().max_element().max(n.half_extent);
            prop_assert!((back - *p).abs().max_element() <= tol, "{} -> {} -> {}", p, q, back);
        }
    }

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        let limits = MeshLimits { max_bytes: 4096, max_faces: 1000 };
        check_outcome(parse_obj(&bytes, &limits), &limits)?;
    }

    #[test]
    fn random_obj_like_text_never_panics(words in prop::collection::vec(obj_word(), 0..120)) {
        let text = words.concat();
        let limits = MeshLimits { max_bytes: 1 << 16, max_faces: 50 };
        check_outcome(parse_obj(text.as_bytes(), &limits), &limits)?;
    }

    #[test]
    fn mutated_valid_obj_never_panics(edits in prop::collection::vec((0usize..10_000, any::<u8>(), 0u8..4), 1..12)) {
        let mut bytes = cube_obj();
        for (at, byte, op) in edits {
            let at = at % (bytes.len() + 1);
            match op {
                0 if at < bytes.len() => { bytes.remove(at); }
                1 => bytes.insert(at, byte),
                2 if at < bytes.len() => bytes[at] = ALPHABET[byte as usize % ALPHABET.len()],
                _ => bytes.truncate(at),
            }
        }
        let limits = MeshLimits { max_bytes: 4096, max_faces: 100 };
        check_outcome(parse_obj(&bytes, &limits), &limits)?;
    }
}

/// Whatever parsing returned must be a sound mesh or a displayable error.
fn check_outcome(
    result: Result<Mesh, MeshError>,
    limits: &MeshLimits,
) -> Result<(), TestCaseError> {
    match result {
        Ok(mesh) => {
            prop_assert!(!mesh.triangles.is_empty());
            prop_assert!(mesh.triangles.len() <= limits.max_faces);
            prop_assert!(mesh.positions.iter().all(|p| p.is_finite()));
            for t in &mesh.triangles {
                prop_assert!(t.iter().all(|&i| (i as usize) < mesh.positions.len()));
                prop_assert!(t[0] != t[1] && t[1] != t[2] && t[0] != t[2]);
            }
            prop_assert!(
                mesh.normalization.half_extent.is_finite() && mesh.normalization.half_extent > 0.0
            );
        }
        Err(e) => prop_assert!(!e.to_string().is_empty()),
    }
    Ok(())
}

fn obj_word() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("v".to_string()),
        Just("f".to_string()),
        Just("vt".to_string()),
        Just("vn".to_string()),
        Just("l".to_string()),
        Just("o x".to_string()),
        Just("g".to_string()),
        Just("usemtl m".to_string()),
        Just("mtllib a.mtl".to_string()),
        Just("#".to_string()),
        Just("\n".to_string()),
        Just("\n".to_string()),
        Just("\r\n".to_string()),
        Just(" ".to_string()),
        Just("/".to_string()),
        Just("//".to_string()),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("1e39".to_string()),
        Just("-0".to_string()),
        Just("0".to_string()),
        (-5i64..6).prop_map(|i| format!(" {i}")),
        (-5i64..6, -5i64..6).prop_map(|(a, b)| format!(" {a}/{b}")),
        (-5i64..6, -5i64..6, -5i64..6).prop_map(|(a, b, c)| format!(" {a}/{b}/{c}")),
        any::<f32>().prop_map(|x| format!(" {x}")),
        (-10.0f64..10.0).prop_map(|x| format!(" {x:.2}")),
        Just(format!(" {}", u64::MAX)),
        Just(" 99999999999999999999999".to_string()),
    ]
}

fn cube_obj() -> Vec<u8> {
    b"# cube\no cube\nv -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n\
      vt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\n\
      f 1 4 3 2\nf 5 6 7 8\nf 1/1 2/2 6/3 5/1\nf 2//1 3//1 7//1 6//1\nf 3 4 8 7\nf -8 -4 -1 -5\n"
        .to_vec()
}
