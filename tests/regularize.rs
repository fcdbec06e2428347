mod common;

use glam::DVec2;
use human_perspective::geometry::contours::extract_contours;
use human_perspective::io::camera::Eye;

fn dist_seg(p: DVec2, a: DVec2, b: DVec2) -> f64 { common::dist_point_segment(p, a, b) }

#[test]
#[ignore]
fn measure_end_distances() {
    let bins = [0.001, 0.01, 0.05, 0.1, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 4.0, f64::INFINITY];
    for name in common::MESHES {
        let surface = common::surface(name);
        let mut hist_c = vec![vec![0usize; bins.len()]; 3];
        let mut hist_s = vec![0usize; bins.len()];
        let mut gap = Vec::new();
        for dir in common::view_directions() {
            let camera = common::framed(&surface.mesh, common::SQUARE_1024, dir);
            let eye = camera.eye();
            let c = extract_contours(&surface, &camera, &Default::default());
            let l = c.spacing_px;
            for (ci, cur) in c.curves.iter().enumerate() {
                if cur.closed || cur.points_px.len() < 2 { continue; }
                let n = cur.points_px.len();
                for (e, p) in [(0usize, cur.points_px[0]), (n - 1, cur.points_px[n - 1])] {
                    let mut d_o = f64::INFINITY;
                    let mut q3 = glam::DVec3::ZERO;
                    for (oi, o) in c.curves.iter().enumerate() {
                        if oi == ci { continue; }
                        for (k, w) in o.points_px.windows(2).enumerate() {
                            let d = dist_seg(p, w[0], w[1]);
                            if d < d_o { d_o = d; q3 = o.points3d[k]; }
                        }
                    }
                    let p3 = cur.points3d[e];
                    let depth = |x: glam::DVec3| match eye { Eye::Point(ep) => x.distance(ep), Eye::Direction(dd) => x.dot(dd) };
                    let rel = (depth(p3) - depth(q3)) / surface.mesh.bbox_diagonal();
                    let _ = rel;
                    let prev = cur.points3d[if e == 0 { 1 } else { n - 2 }];
                    let mut class = 2;
                    for step in [0.25, 0.5, 1.0] {
                        let ext = p3 + (p3 - prev) * step;
                        if surface.ray_caster.occluded(eye, ext, &[], 0.03 * surface.mesh.bbox_diagonal()) { class = 1; }
                    }
                    if p3.distance(q3) < 1e-6 * surface.mesh.bbox_diagonal() { class = 0; }
                    let mut d_s = f64::INFINITY;
                    for (k, w) in cur.points_px.windows(2).enumerate() {
                        let far = if e == 0 { k >= 10 } else { k + 10 < n - 1 };
                        if far { d_s = d_s.min(dist_seg(p, w[0], w[1])); }
                    }
                    let (d_o, d_s) = (d_o / l, d_s / l);
                    hist_c[class][bins.iter().position(|&b| d_o < b || b.is_infinite()).unwrap()] += 1;
                    hist_s[bins.iter().position(|&b| d_s < b || b.is_infinite()).unwrap()] += 1;
                    if (0.1..2.0).contains(&d_o) && class == 1 { gap.push((d_o, format!("{:?}", cur.kind))); }
                }
            }
        }
        gap.sort_by(|a, b| a.0.total_cmp(&b.0));
        println!("{name}: coincident3d {:?}\n  occlusion-end {:?}\n  other-end {:?}", hist_c[0], hist_c[1], hist_c[2]);
        println!("{name}: \n      self {hist_s:?}\n      gap {:?}", gap.iter().map(|g| format!("{:.2}{}", g.0, &g.1[..1])).collect::<Vec<_>>());
    }
}
