//! Coverage and depth: the fill rule by hand, planes at known depths (orthographic, perspective,
//! clipped by the near plane), and the orthographic depth of a sphere against its formula.

mod common;

use common::Lcg;
use nonrigid_mesh::primitives::{grid, icosphere};
use nonrigid_mesh::TriMesh;
use nonrigid_render::{
    for_each_covered_pixel, rasterize, render_depth, render_depth_views, Camera, Projection,
    BACKGROUND_FACE,
};

fn covered(tri: [[f64; 2]; 3], w: u32, h: u32) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for_each_covered_pixel(tri, w, h, |x, y, _| out.push((x, y)));
    out.sort();
    out
}

#[test]
fn one_triangle_covers_the_pixels_worked_by_hand() {
    // Centres (i + 0.5, j + 0.5) with i + j <= 2 lie strictly inside x + y < 4; those with
    // i + j = 3 lie exactly on the hypotenuse, a right edge, so they are left out.
    let tri = [[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]];
    let mut expected: Vec<(u32, u32)> = (0..4u32)
        .flat_map(|i| (0..4u32).map(move |j| (i, j)))
        .filter(|(i, j)| i + j <= 2)
        .collect();
    expected.sort();
    assert_eq!(covered(tri, 4, 4), expected);
    // The winding does not matter.
    assert_eq!(covered([tri[0], tri[2], tri[1]], 4, 4), expected);
    // Barycentrics at the centre (0.5, 0.5): 1 - 1/8 - 1/8 for the right-angle corner.
    let mut w00 = None;
    for_each_covered_pixel(tri, 4, 4, |x, y, w| {
        if (x, y) == (0, 0) {
            w00 = Some(w);
        }
    });
    assert_eq!(w00, Some([0.75, 0.125, 0.125]));
}

#[test]
fn two_triangles_of_a_square_share_no_pixel_and_leave_no_gap() {
    // The diagonal passes through the centres (i + 0.5, 3.5 - i): every tie is exercised.
    let lower = covered([[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]], 4, 4);
    let upper = covered([[4.0, 0.0], [4.0, 4.0], [0.0, 4.0]], 4, 4);
    assert_eq!(lower.len(), 6);
    assert_eq!(upper.len(), 10);
    let mut all = [lower, upper].concat();
    all.sort();
    all.dedup();
    assert_eq!(all.len(), 16);
    // The other diagonal, and the horizontal/vertical ties of a 2 x 2 split on centres.
    let a = covered([[0.0, 0.0], [4.0, 4.0], [4.0, 0.0]], 4, 4);
    let b = covered([[0.0, 0.0], [0.0, 4.0], [4.0, 4.0]], 4, 4);
    assert_eq!(a.len() + b.len(), 16);
    assert!(a.iter().all(|p| !b.contains(p)));
    let halves = [
        covered([[0.0, 0.0], [4.0, 0.0], [4.0, 2.5]], 4, 4),
        covered([[0.0, 0.0], [4.0, 2.5], [0.0, 2.5]], 4, 4),
        covered([[0.0, 2.5], [4.0, 2.5], [4.0, 4.0]], 4, 4),
        covered([[0.0, 2.5], [4.0, 4.0], [0.0, 4.0]], 4, 4),
    ];
    let total: usize = halves.iter().map(|h| h.len()).sum();
    assert_eq!(total, 16, "the edge y = 2.5 through centres is owned once");
}

#[test]
fn a_jittered_triangulation_covers_every_pixel_exactly_once() {
    // A 9 x 7 lattice over a 40 x 30 image; interior vertices jittered, some snapped onto pixel
    // centres to provoke ties on edges and at vertices.
    let (w, h, nx, ny) = (40u32, 30u32, 9usize, 7usize);
    let mut rng = Lcg(7);
    let mut pts = vec![[0.0; 2]; (nx + 1) * (ny + 1)];
    for j in 0..=ny {
        for i in 0..=nx {
            let mut p = [
                w as f64 * i as f64 / nx as f64,
                h as f64 * j as f64 / ny as f64,
            ];
            if i > 0 && i < nx && j > 0 && j < ny {
                p[0] += (rng.next_f64() - 0.5) * 3.0;
                p[1] += (rng.next_f64() - 0.5) * 3.0;
                if rng.next_f64() < 0.4 {
                    p = p.map(|c| c.floor() + 0.5);
                }
            }
            pts[j * (nx + 1) + i] = p;
        }
    }
    let mut count = vec![0u32; (w * h) as usize];
    for j in 0..ny {
        for i in 0..nx {
            let id = |i: usize, j: usize| pts[j * (nx + 1) + i];
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            for tri in [[a, b, c], [a, c, d]] {
                for_each_covered_pixel(tri, w, h, |x, y, _| count[(y * w + x) as usize] += 1);
            }
        }
    }
    assert!(count.iter().all(|&c| c == 1), "coverage counts: {count:?}");
}

#[test]
fn degenerate_and_non_finite_triangles_cover_nothing() {
    assert!(covered([[0.0, 0.0], [2.0, 2.0], [4.0, 4.0]], 8, 8).is_empty());
    assert!(covered([[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]], 8, 8).is_empty());
    assert!(covered([[0.0, 0.0], [f64::NAN, 2.0], [4.0, 4.0]], 8, 8).is_empty());
    // Far outside the image on every side: clamped, no panic, no pixel.
    assert!(covered([[-1e300, -1e300], [-1e299, -1e300], [-1e300, -1e299]], 8, 8).is_empty());
    // Huge but covering: the whole image.
    assert_eq!(
        covered([[-1e12, -1e12], [1e12, -1e12], [0.0, 1e12]], 8, 8).len(),
        64
    );
}

#[test]
fn the_mesh_pipeline_splits_a_square_by_the_fill_rule() {
    // The square [0, 4]^2 at z = 0 seen from z = 5 maps world (x, y) to pixel (x, 4 - y) exactly.
    let square = TriMesh::new(
        vec![
            [0.0, 0.0, 0.0],
            [4.0, 0.0, 0.0],
            [4.0, 4.0, 0.0],
            [0.0, 4.0, 0.0],
        ],
        vec![[0, 1, 2], [0, 2, 3]],
    )
    .unwrap();
    let camera = Camera::along(
        [2.0, 2.0, 5.0],
        [0.0, 0.0, -1.0],
        [0.0, 1.0, 0.0],
        Projection::Orthographic { half_height: 2.0 },
    )
    .unwrap();
    let vis = rasterize(&square, &camera, 4, 4).unwrap();
    assert!(vis.face.iter().all(|&f| f != BACKGROUND_FACE), "no gap");
    assert!(vis.depth.iter().all(|&d| d == 5.0));
    let first = vis.face.iter().filter(|&&f| f == 0).count();
    // The diagonal from (0, 0) to (4, 4) passes through 4 centres; face 0 (below it) owns 6 + its
    // share of the diagonal, face 1 the rest, and together exactly the 16 pixels.
    assert!(first == 6 || first == 10, "face 0 covers {first}");
    // Barycentrics reproduce the pixel centre's world position.
    for row in 0..4 {
        for col in 0..4 {
            let i = (row * 4 + col) as usize;
            let t = square.triangles[vis.face[i] as usize];
            let b = vis.barycentric[i];
            let x: f64 = (0..3)
                .map(|k| b[k] as f64 * square.positions[t[k] as usize][0])
                .sum();
            let y: f64 = (0..3)
                .map(|k| b[k] as f64 * square.positions[t[k] as usize][1])
                .sum();
            assert!((x - (col as f64 + 0.5)).abs() < 1e-6 && (y - (3.5 - row as f64)).abs() < 1e-6);
        }
    }
}

#[test]
fn a_plane_at_a_known_distance_has_that_depth() {
    let plane = grid(8, 8, 2.0, 2.0); // [0, 2]^2 at z = 0
    let ortho = Camera::look_at(
        [1.0, 1.0, 3.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        Projection::Orthographic { half_height: 0.45 },
    )
    .unwrap();
    let persp = Camera::look_at(
        [1.0, 1.0, 3.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        Projection::Perspective {
            fov_y: 15f64.to_radians(),
            near: 0.1,
        },
    )
    .unwrap();
    for camera in [ortho, persp] {
        let depth = render_depth(&plane, &camera, 33, 17).unwrap();
        assert_eq!(depth.foreground_count(), 33 * 17, "{camera:?}");
        for &d in &depth.depth {
            assert!((d - 3.0).abs() < 1e-6, "depth {d}");
        }
    }
}

/// Camera-space ray direction `(u t a, v t, 1)` through the centre of pixel `(col, row)`.
fn pixel_ray(col: u32, row: u32, w: u32, h: u32, fov_y: f64) -> [f64; 3] {
    let t = (0.5 * fov_y).tan();
    let u = 2.0 * (col as f64 + 0.5) / w as f64 - 1.0;
    let v = 1.0 - 2.0 * (row as f64 + 0.5) / h as f64;
    [u * t * w as f64 / h as f64, v * t, 1.0]
}

#[test]
fn perspective_depth_of_a_tilted_plane_is_perspective_correct() {
    // Camera at the origin looking down +z; the plane z = 3 + 0.5 x + 0.25 y in camera
    // coordinates, one large triangle, so affine screen interpolation would be visibly wrong.
    let fov_y = 60f64.to_radians();
    let camera = Camera::along(
        [0.0; 3],
        [0.0, 0.0, 1.0],
        [0.0, 1.0, 0.0],
        Projection::Perspective { fov_y, near: 0.1 },
    )
    .unwrap();
    let on_plane = |x: f64, y: f64| {
        // Camera x is world -x here (right = forward x up); build world points from camera ones.
        let c = [x, y, 3.0 + 0.5 * x + 0.25 * y];
        [0, 1, 2].map(|k| c[0] * camera.right[k] + c[1] * camera.up[k] + c[2] * camera.forward[k])
    };
    let tri = TriMesh::new(
        vec![
            on_plane(-3.0, -3.0),
            on_plane(3.0, -3.0),
            on_plane(0.0, 3.0),
        ],
        vec![[0, 1, 2]],
    )
    .unwrap();
    let (w, h) = (48, 32);
    let vis = rasterize(&tri, &camera, w, h).unwrap();
    let mut seen = 0;
    for row in 0..h {
        for col in 0..w {
            let i = (row * w + col) as usize;
            if vis.face[i] == BACKGROUND_FACE {
                continue;
            }
            seen += 1;
            let r = pixel_ray(col, row, w, h, fov_y);
            let s = 3.0 / (1.0 - 0.5 * r[0] - 0.25 * r[1]);
            assert!(
                (vis.depth[i] - s).abs() < 1e-9 * s,
                "({col},{row}): {} vs {s}",
                vis.depth[i]
            );
            // The barycentric point lies on the pixel's ray.
            let b = vis.barycentric[i];
            let p: [f64; 3] = [0, 1, 2].map(|k| {
                (0..3)
                    .map(|j| b[j] as f64 * camera.to_camera(tri.positions[j])[k])
                    .sum()
            });
            assert!((p[0] / p[2] - r[0]).abs() < 1e-5 && (p[1] / p[2] - r[1]).abs() < 1e-5);
        }
    }
    assert!(seen > 200, "only {seen} pixels");
}

#[test]
fn near_plane_clipping_keeps_the_visible_part_of_a_ground_plane() {
    // A ground plane y = -1 running from behind the camera (z = -10) to z = 10, seen from the
    // origin looking down +z: every face near the camera straddles the near plane.
    let fov_y = 60f64.to_radians();
    let camera = Camera::along(
        [0.0; 3],
        [0.0, 0.0, 1.0],
        [0.0, 1.0, 0.0],
        Projection::Perspective { fov_y, near: 0.1 },
    )
    .unwrap();
    let mut ground = grid(10, 10, 40.0, 20.0);
    for p in &mut ground.positions {
        *p = [p[0] - 20.0, -1.0, p[1] - 10.0];
    }
    let (w, h) = (40, 30);
    let depth = render_depth(&ground, &camera, w, h).unwrap();
    for row in 0..h {
        for col in 0..w {
            let d = depth.get(col, row);
            let r = pixel_ray(col, row, w, h, fov_y);
            // The ray meets y = -1 at depth -1 / r_y, within the plane's extent up to z = 10.
            let s = if r[1] < 0.0 {
                -1.0 / r[1]
            } else {
                f64::INFINITY
            };
            let inside = s <= 10.0 && (s * r[0]).abs() <= 20.0;
            if inside && s < 9.5 {
                assert!(
                    ((d as f64) - s).abs() < 1e-5 * s,
                    "({col},{row}): {d} vs {s}"
                );
            } else if !inside {
                assert!(
                    d.is_infinite() || s > 9.0,
                    "({col},{row}) should be sky: {d}"
                );
            }
        }
    }
    assert!(depth.foreground_count() > 0);
}

/// Checks a unit-sphere orthographic view with image plane at distance `e` from the centre.
fn check_sphere_view(
    depth: &nonrigid_render::DepthImage,
    camera: &Camera,
    e: f64,
    size: u32,
    sagitta: f64,
) {
    let pixel = 2.0 * e / size as f64;
    for row in 0..size {
        for col in 0..size {
            let x = ((col as f64 + 0.5) / size as f64 * 2.0 - 1.0) * e;
            let y = (1.0 - (row as f64 + 0.5) / size as f64 * 2.0) * e;
            let rho2 = x * x + y * y;
            let d = depth.get(col, row) as f64;
            if rho2 > 1.0 {
                assert!(
                    d.is_infinite(),
                    "{camera:?} ({col},{row}) outside the disk: {d}"
                );
                continue;
            }
            let analytic = e - (1.0 - rho2).sqrt();
            if rho2 < 0.98 {
                assert!(d.is_finite(), "({col},{row}) inside the disk is background");
            }
            if d.is_finite() {
                // The inscribed polyhedron lies behind the sphere but within its sagitta radially.
                assert!(
                    d >= analytic - 1e-6,
                    "({col},{row}): {d} in front of {analytic}"
                );
                if rho2 < 0.95 {
                    assert!(
                        d - analytic <= pixel,
                        "({col},{row}): {d} vs {analytic}, pixel {pixel}"
                    );
                }
                let inner = (1.0 - sagitta).powi(2) - rho2;
                if inner > 0.0 {
                    assert!(
                        d <= e - inner.sqrt() + 1e-6,
                        "({col},{row}): {d} behind the insphere"
                    );
                }
            }
        }
    }
}

#[test]
fn sphere_depth_matches_the_analytic_height_and_its_area() {
    let sphere = icosphere(4);
    // Every face's plane is within `sagitta` of the unit sphere (its distance from the centre).
    let sagitta = sphere
        .face_normals()
        .iter()
        .enumerate()
        .map(|(f, n)| 1.0 - nonrigid_mesh::trimesh::dot(*n, sphere.corners(f)[0]))
        .fold(0.0, f64::max);
    assert!(sagitta < 2e-3, "{sagitta}");
    let (size, e) = (256u32, 1.25);
    let dirs = [[0.0, 0.0, -1.0], [1.0, 2.0, 0.5], [-0.3, -0.1, 0.9]];
    let cameras: Vec<Camera> = dirs
        .iter()
        .map(|&d| Camera::orthographic_view(d, Camera::default_up_hint(d), [0.0; 3], e).unwrap())
        .collect();
    let views = render_depth_views(&sphere, &cameras, size, size).unwrap();
    for (view, camera) in views.iter().zip(&cameras) {
        check_sphere_view(view, camera, e, size, sagitta);
        // Foreground pixels ~ pi r^2 with r = 128 / 1.25 pixels.
        let r = size as f64 / 2.0 / e;
        let expected = std::f64::consts::PI * r * r;
        let count = view.foreground_count() as f64;
        assert!(
            (count / expected - 1.0).abs() < 0.01,
            "{count} vs {expected}"
        );
    }
    // The batch form equals single renders.
    assert_eq!(
        views[1],
        render_depth(&sphere, &cameras[1], size, size).unwrap()
    );
}
