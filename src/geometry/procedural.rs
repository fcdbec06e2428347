//! Procedural meshes with known geometry: the README examples and the analytic tests
//! (a sphere's contour is a circle of known radius, a cube has known visible edges).

use glam::DVec3;

/// Triangle soup with shared vertices, ready for [`crate::io::mesh::Mesh::from_triangles`].
#[derive(Debug, Clone, Default)]
pub struct TriangleMesh {
    /// Vertex positions.
    pub positions: Vec<DVec3>,
    /// Triangles as indices into `positions`.
    pub triangles: Vec<[u32; 3]>,
}

impl TriangleMesh {
    /// Appends another mesh (disjoint parts of one scene).
    pub fn append(&mut self, other: &TriangleMesh) {
        let base = self.positions.len() as u32;
        self.positions.extend_from_slice(&other.positions);
        self.triangles.extend(other.triangles.iter().map(|t| t.map(|i| i + base)));
    }
}

/// Icosphere: an icosahedron subdivided `subdivisions` times and projected to the sphere.
/// Nearly uniform triangles, so contour accuracy does not depend on where the pole is.
pub fn icosphere(center: DVec3, radius: f64, subdivisions: u32) -> TriangleMesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut positions: Vec<DVec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|&p| DVec3::from_array(p).normalize())
    .collect();
    let mut triangles: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut midpoint = std::collections::HashMap::new();
        let mut mid = |a: u32, b: u32, positions: &mut Vec<DVec3>| -> u32 {
            *midpoint.entry((a.min(b), a.max(b))).or_insert_with(|| {
                positions.push(((positions[a as usize] + positions[b as usize]) * 0.5).normalize());
                (positions.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(triangles.len() * 4);
        for [a, b, c] in triangles {
            let (ab, bc, ca) =
                (mid(a, b, &mut positions), mid(b, c, &mut positions), mid(c, a, &mut positions));
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        triangles = next;
    }
    let positions = positions.into_iter().map(|p| center + p * radius).collect();
    TriangleMesh { positions, triangles }
}

/// Axis-aligned box with outward-facing triangles (two per side).
pub fn cuboid(center: DVec3, size: DVec3) -> TriangleMesh {
    let h = size * 0.5;
    let positions = (0..8)
        .map(|i| {
            let s = DVec3::new(
                if i & 1 == 0 { -1.0 } else { 1.0 },
                if i & 2 == 0 { -1.0 } else { 1.0 },
                if i & 4 == 0 { -1.0 } else { 1.0 },
            );
            center + s * h
        })
        .collect();
    // Quads as (a, b, c, d) counter-clockwise seen from outside.
    let quads =
        [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]];
    let triangles = quads.iter().flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]]).collect();
    TriangleMesh { positions, triangles }
}

/// Torus around the y axis: `major` radius of the ring, `minor` radius of the tube.
pub fn torus(major: f64, minor: f64, ring_segments: u32, tube_segments: u32) -> TriangleMesh {
    let (n, m) = (ring_segments.max(3), tube_segments.max(3));
    let mut positions = Vec::with_capacity((n * m) as usize);
    for i in 0..n {
        let u = i as f64 / n as f64 * std::f64::consts::TAU;
        for j in 0..m {
            let v = j as f64 / m as f64 * std::f64::consts::TAU;
            let r = major + minor * v.cos();
            positions.push(DVec3::new(r * u.cos(), minor * v.sin(), r * u.sin()));
        }
    }
    let id = |i: u32, j: u32| (i % n) * m + (j % m);
    let mut triangles = Vec::with_capacity((2 * n * m) as usize);
    for i in 0..n {
        for j in 0..m {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            triangles.push([a, c, b]);
            triangles.push([a, d, c]);
        }
    }
    TriangleMesh { positions, triangles }
}

/// The README's example scene: a torus with a ball resting inside its ring, a cube behind
/// it; smooth contours, creases, and occlusion between parts, in about 4k triangles.
pub fn example_scene() -> TriangleMesh {
    let mut scene = torus(1.0, 0.35, 64, 24);
    scene.append(&icosphere(DVec3::new(0.0, 0.15, 0.0), 0.5, 3));
    scene.append(&cuboid(DVec3::new(0.9, 0.2, -1.6), DVec3::new(0.8, 1.1, 0.8)));
    scene
}

/// The README's second example shape, for rendering a model on a mesh it was not trained
/// on: a fat torus alone (the scene's ring is thinner and shares the frame with a ball and
/// a box).
pub fn example_torus() -> TriangleMesh {
    torus(1.0, 0.5, 48, 24)
}

/// The camera of the README's example scene.
pub const EXAMPLE_CAMERA_JSON: &str = r#"{
  "image": { "width": 1024, "height": 768 },
  "view": { "eye": [3.2, 2.4, 4.2], "target": [0.0, 0.0, -0.3], "up": [0.0, 1.0, 0.0] },
  "projection": { "type": "perspective", "fov_y_deg": 35.0, "near": 0.01, "far": 100.0 }
}
"#;
