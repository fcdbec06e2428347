use glam::DVec3;
use human_perspective::geometry::contours::*;
use human_perspective::geometry::surface::*;
use human_perspective::io::camera::*;
use human_perspective::io::mesh::*;
use human_perspective::render::drawing::*;

#[test]
fn scratch() {
    std::fs::create_dir_all("target/scratch").unwrap();
    for name in ["spot", "teapot", "fandisk", "cow", "suzanne", "stanford-bunny"] {
        let mesh = load_obj(format!("../shared/data/meshes/{name}.obj").as_ref(), &MeshLimits::default()).unwrap();
        let (lo, hi) = mesh.bounds();
        println!("{name}: {:?} {:?} report {:?}", lo, hi, mesh.report);
        let t = std::time::Instant::now();
        let surface = Surface::new(mesh, SurfaceParams::default());
        let prep = t.elapsed();
        let cam = Camera::framing(ImageSize { width: 1024, height: 1024 }, (lo + hi) * 0.5, (hi - lo).length() * 0.5, DVec3::new(0.6, 0.4, 1.0), 35.0).unwrap();
        let t = std::time::Instant::now();
        let c = extract_contours(&surface, &cam, &ContourParams { visibility_tolerance_faces: std::env::var("TOL").ok().and_then(|s| s.parse().ok()).unwrap_or(2.0), ..Default::default() });
        println!("  prep {:?} extract {:?} curves {} samples {}", prep, t.elapsed(), c.curves.len(), c.sample_count());
        std::fs::write(format!("target/scratch/{name}.svg"), contours_svg(&c)).unwrap();
    }
}

#[test]
fn scratch_bunny_extent() {
    let mesh = load_obj("../shared/data/meshes/stanford-bunny.obj".as_ref(), &MeshLimits::default()).unwrap();
    let (lo, hi) = mesh.bounds();
    let cam = Camera::framing(ImageSize { width: 1024, height: 1024 }, (lo + hi) * 0.5, (hi - lo).length() * 0.5, DVec3::new(0.6, 0.4, 1.0), 35.0).unwrap();
    let mut mn = glam::DVec2::splat(1e9);
    let mut mx = glam::DVec2::splat(-1e9);
    for p in &mesh.positions { let q = cam.project(*p).unwrap(); mn = mn.min(q); mx = mx.max(q); }
    println!("px bounds {mn:?} {mx:?}");
    let surface = Surface::new(mesh, SurfaceParams::default());
    let nb = surface.edges.iter().filter(|e| e.class == EdgeClass::Boundary).count();
    let ns = surface.edges.iter().filter(|e| e.class == EdgeClass::Sharp).count();
    let nm = surface.edges.iter().filter(|e| e.class == EdgeClass::NonManifold).count();
    println!("boundary {nb} sharp {ns} nonmanifold {nm}");
}
