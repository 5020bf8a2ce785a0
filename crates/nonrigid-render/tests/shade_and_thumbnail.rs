//! Shading by hand, anti-aliasing coverage, PNG round trips, thumbnail determinism and
//! invariance, principal frames, and bad input.

mod common;

use common::{asymmetric_blob, flipped, moved, rotation};
use nonrigid_mesh::primitives::{grid, icosphere};
use nonrigid_mesh::TriMesh;
use nonrigid_render::{
    principal_frame, render_depth, render_rgba, thumbnail_image, thumbnail_png, Camera, Light,
    Projection, RenderError, RgbaImage, ShadeOptions, Shading, ThumbnailOptions,
};

fn top_down(half_height: f64, centre: [f64; 2]) -> Camera {
    Camera::along(
        [centre[0], centre[1], 5.0],
        [0.0, 0.0, -1.0],
        [0.0, 1.0, 0.0],
        Projection::Orthographic { half_height },
    )
    .unwrap()
}

fn headlight(ambient: f64, diffuse: f64) -> Light {
    Light {
        ambient,
        diffuse,
        towards_light: [0.0, 0.0, -1.0],
    }
}

fn decode(png_bytes: &[u8]) -> (png::OutputInfo, Vec<u8>) {
    let decoder = png::Decoder::new(png_bytes);
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (info, buf)
}

#[test]
fn lambert_intensities_by_hand_on_both_sides() {
    let plane = grid(4, 4, 2.0, 2.0);
    let camera = top_down(1.0, [1.0, 1.0]);
    let colour = [0.5, 0.8, 1.0];
    for shading in [Shading::Flat, Shading::Gouraud] {
        for mesh in [plane.clone(), flipped(&plane)] {
            let opts = ShadeOptions {
                width: 8,
                height: 8,
                shading,
                light: headlight(0.1, 0.5),
                colour,
                background: None,
                supersample: 1,
            };
            let img = render_rgba(&mesh, &camera, &opts).unwrap();
            // Facing the headlight: intensity 0.1 + 0.5 = 0.6.
            let expected = colour.map(|c| (c * 0.6 * 255.0_f64).round() as u8);
            for row in 0..8 {
                for col in 0..8 {
                    let p = img.pixel(col, row);
                    assert_eq!(&p[..3], &expected, "{shading:?} ({col},{row})");
                    assert_eq!(p[3], 255);
                }
            }
        }
    }
    // A light 60 degrees off the normal: 0.1 + 0.5 cos 60 = 0.35.
    let tilted = Light {
        ambient: 0.1,
        diffuse: 0.5,
        towards_light: [3f64.sqrt() / 2.0, 0.0, -0.5],
    };
    let opts = ShadeOptions {
        width: 4,
        height: 4,
        shading: Shading::Flat,
        light: tilted,
        colour: [1.0, 1.0, 1.0],
        background: None,
        supersample: 1,
    };
    let img = render_rgba(&plane, &camera, &opts).unwrap();
    assert_eq!(img.pixel(1, 2), [89, 89, 89, 255]); // round(0.35 * 255) = 89
}

#[test]
fn gouraud_interpolates_vertex_intensities_and_flat_does_not() {
    // A tent: two faces meeting at a ridge; flat shading gives two values, Gouraud a gradient.
    let tent = TriMesh::new(
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.5],
            [1.0, 2.0, 0.5],
            [0.0, 2.0, 0.0],
            [2.0, 0.0, 0.0],
            [2.0, 2.0, 0.0],
        ],
        vec![[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]],
    )
    .unwrap();
    let camera = top_down(1.0, [1.0, 1.0]);
    let render = |shading| {
        let opts = ShadeOptions {
            width: 16,
            height: 16,
            shading,
            light: headlight(0.0, 1.0),
            colour: [1.0, 1.0, 1.0],
            background: None,
            supersample: 1,
        };
        let img = render_rgba(&tent, &camera, &opts).unwrap();
        (0..16).map(|c| img.pixel(c, 8)[0]).collect::<Vec<u8>>()
    };
    let flat = render(Shading::Flat);
    let mut distinct = flat.clone();
    distinct.sort();
    distinct.dedup();
    // Both slopes have normal (-+0.5, 0, 1)/|.|: cos = 1/sqrt(1.25).
    assert_eq!(distinct, vec![(255.0 / 1.25f64.sqrt()).round() as u8]);
    let gouraud = render(Shading::Gouraud);
    // Ridge vertices have normal (0, 0, 1): brightest at the ridge, darker towards the sides.
    assert!(
        gouraud[7] > gouraud[1] && gouraud[8] > gouraud[14],
        "{gouraud:?}"
    );
    assert!(gouraud[1] >= flat[1]);
}

#[test]
fn supersampling_gives_fractional_coverage_and_background_colour() {
    // [0, 1.5] x [0, 4] in pixel units on a 4 x 4 image: pixel column 1 is half covered.
    let rect = TriMesh::new(
        vec![
            [0.0, 0.0, 0.0],
            [1.5, 0.0, 0.0],
            [1.5, 4.0, 0.0],
            [0.0, 4.0, 0.0],
        ],
        vec![[0, 1, 2], [0, 2, 3]],
    )
    .unwrap();
    let camera = top_down(2.0, [2.0, 2.0]);
    let base = ShadeOptions {
        width: 4,
        height: 4,
        shading: Shading::Flat,
        light: headlight(0.0, 1.0),
        colour: [1.0, 0.5, 0.0],
        background: None,
        supersample: 2,
    };
    let img = render_rgba(&rect, &camera, &base).unwrap();
    assert_eq!(img.pixel(0, 1), [255, 128, 0, 255]);
    assert_eq!(
        img.pixel(1, 1),
        [255, 128, 0, 128],
        "half coverage, straight colour"
    );
    assert_eq!(img.pixel(3, 1), [0, 0, 0, 0]);
    let opaque = render_rgba(
        &rect,
        &camera,
        &ShadeOptions {
            background: Some([0, 0, 255, 255]),
            ..base
        },
    )
    .unwrap();
    assert_eq!(
        opaque.pixel(1, 1),
        [128, 64, 128, 255],
        "an even blend with the background"
    );
    assert_eq!(opaque.pixel(3, 3), [0, 0, 255, 255]);
}

#[test]
fn png_round_trips_through_the_png_crate() {
    let mesh = asymmetric_blob(2);
    let img = thumbnail_image(
        &mesh,
        &ThumbnailOptions {
            width: 40,
            height: 24,
            ..Default::default()
        },
    )
    .unwrap();
    let bytes = img.to_png().unwrap();
    let (info, pixels) = decode(&bytes);
    assert_eq!((info.width, info.height), (40, 24));
    assert_eq!(info.color_type, png::ColorType::Rgba);
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    assert_eq!(pixels, img.data);
    assert!(img.data.chunks(4).any(|p| p[3] == 255) && img.data.chunks(4).any(|p| p[3] == 0));

    // The 16-bit depth preview: background 0, nearest 65535, farthest 1.
    let camera =
        Camera::orthographic_view([0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [0.0; 3], 1.2).unwrap();
    let depth = render_depth(&icosphere(3), &camera, 32, 32).unwrap();
    let (info, grey) = decode(&depth.to_grey_png().unwrap());
    assert_eq!(info.color_type, png::ColorType::Grayscale);
    let values: Vec<u16> = grey
        .chunks(2)
        .map(|b| u16::from_be_bytes([b[0], b[1]]))
        .collect();
    assert_eq!(values[0], 0);
    assert_eq!(*values.iter().max().unwrap(), 65535);
    assert_eq!(*values.iter().filter(|&&v| v > 0).min().unwrap(), 1);
    assert_eq!(
        values.iter().filter(|&&v| v > 0).count(),
        depth.foreground_count()
    );
}

#[test]
fn thumbnails_are_deterministic_and_blind_to_face_orientation() {
    let mesh = asymmetric_blob(3);
    let opts = ThumbnailOptions::default();
    let a = thumbnail_png(&mesh, &opts).unwrap();
    let b = thumbnail_png(&mesh.clone(), &opts).unwrap();
    assert_eq!(a, b);
    let (info, _) = decode(&a);
    assert_eq!((info.width, info.height), (256, 256));
    // Two-sided lighting and orientation-free moments: a flipped mesh draws the same picture.
    assert_eq!(thumbnail_png(&flipped(&mesh), &opts).unwrap(), a);
}

/// Fraction of pixels whose largest channel difference exceeds `level`, and the mean channel
/// difference.
fn difference(a: &RgbaImage, b: &RgbaImage, level: u8) -> (f64, f64) {
    let mut over = 0;
    let mut sum = 0u64;
    for (p, q) in a.data.chunks(4).zip(b.data.chunks(4)) {
        let d = (0..4).map(|k| p[k].abs_diff(q[k])).max().unwrap();
        over += (d > level) as usize;
        sum += (0..4).map(|k| p[k].abs_diff(q[k]) as u64).sum::<u64>();
    }
    let n = (a.width * a.height) as f64;
    (over as f64 / n, sum as f64 / (4.0 * n))
}

#[test]
fn thumbnails_are_invariant_under_rigid_motions() {
    // Tolerance: at most 0.1% of the pixels differ by more than 2 levels in any channel and the
    // mean channel difference is below 0.05 levels: only rounding in the alignment can differ
    // (on x86-64 the three motions below give identical pixels).
    let mesh = asymmetric_blob(3);
    let opts = ThumbnailOptions::default();
    let reference = thumbnail_image(&mesh, &opts).unwrap();
    let motions = [
        (rotation([1.0, 2.0, 3.0], 1.1), [5.0, -3.0, 2.0]),
        (
            rotation([0.0, 0.0, 1.0], std::f64::consts::PI),
            [0.0, 0.0, 0.0],
        ),
        (rotation([-2.0, 0.5, 1.0], 4.0), [-100.0, 40.0, 7.5]),
    ];
    for (r, t) in motions {
        let img = thumbnail_image(&moved(&mesh, r, t), &opts).unwrap();
        let (over, mean) = difference(&reference, &img, 2);
        assert!(
            over <= 0.001 && mean < 0.05,
            "{over} of pixels over 2 levels, mean {mean}"
        );
    }
    // A different shape is not "near": the check has teeth.
    let other = thumbnail_image(&asymmetric_blob(3).tap_scale_z(2.0), &opts).unwrap();
    assert!(difference(&reference, &other, 2).0 > 0.02);
}

trait ScaleZ {
    fn tap_scale_z(self, s: f64) -> TriMesh;
}

impl ScaleZ for TriMesh {
    fn tap_scale_z(mut self, s: f64) -> TriMesh {
        for p in &mut self.positions {
            p[2] *= s;
            p[0] += 0.3 * p[2];
        }
        self
    }
}

#[test]
fn the_principal_frame_is_an_invariant_proper_rotation() {
    let mesh = asymmetric_blob(3);
    let frame = principal_frame(&mesh).unwrap();
    let e = frame.axes;
    let det = e[0][0] * (e[1][1] * e[2][2] - e[1][2] * e[2][1])
        - e[0][1] * (e[1][0] * e[2][2] - e[1][2] * e[2][0])
        + e[0][2] * (e[1][0] * e[2][1] - e[1][1] * e[2][0]);
    assert!((det - 1.0).abs() < 1e-12);
    assert!(frame.variances[0] > frame.variances[1] && frame.variances[1] > frame.variances[2]);
    // The aligned copy has a diagonal covariance (principal frame of the frame is the identity).
    let aligned = frame.apply(&mesh);
    let again = principal_frame(&aligned).unwrap();
    for i in 0..3 {
        assert!(again.centroid[i].abs() < 1e-12);
        assert!((again.axes[i][i] - 1.0).abs() < 1e-9, "{:?}", again.axes);
        assert!((again.variances[i] - frame.variances[i]).abs() < 1e-12);
    }
    // A moved copy aligns to the same coordinates.
    let r = rotation([0.3, -1.0, 0.2], 2.2);
    let moved_mesh = moved(&mesh, r, [1.0, 2.0, 3.0]);
    let moved_aligned = principal_frame(&moved_mesh).unwrap().apply(&moved_mesh);
    for (p, q) in aligned.positions.iter().zip(&moved_aligned.positions) {
        for k in 0..3 {
            assert!((p[k] - q[k]).abs() < 1e-9);
        }
    }
    // Continuous PCA of the unit sphere: variance r^2 / 3 along every axis.
    let sphere = principal_frame(&icosphere(4)).unwrap();
    for v in sphere.variances {
        assert!((v - 1.0 / 3.0).abs() < 0.005, "{v}");
    }
}

#[test]
fn empty_and_degenerate_meshes_give_blank_images_or_clear_errors() {
    let camera = top_down(1.0, [0.0, 0.0]);
    let empty = TriMesh::default();
    let depth = render_depth(&empty, &camera, 8, 8).unwrap();
    assert_eq!(depth.foreground_count(), 0);
    let img = render_rgba(&empty, &camera, &ShadeOptions::default()).unwrap();
    assert!(img.data.iter().all(|&b| b == 0), "transparent blank");
    let err = thumbnail_png(&empty, &ThumbnailOptions::default()).unwrap_err();
    assert!(matches!(err, RenderError::NoSurface { faces: 0 }), "{err}");

    // Only degenerate triangles: blank render, no surface to frame.
    let sliver = TriMesh::new(
        vec![
            [0.0, 0.0, 0.0],
            [0.5, 0.5, 0.0],
            [1.0, 1.0, 0.0],
            [0.2, 0.2, 0.0],
        ],
        vec![[0, 1, 2], [3, 3, 3]],
    )
    .unwrap();
    assert_eq!(
        render_depth(&sliver, &camera, 8, 8)
            .unwrap()
            .foreground_count(),
        0
    );
    let err = thumbnail_png(&sliver, &ThumbnailOptions::default()).unwrap_err();
    assert!(
        err.to_string().contains("no triangle with positive"),
        "{err}"
    );

    // Degenerate faces among good ones are skipped; the good ones still draw.
    let mut plane = grid(2, 2, 2.0, 2.0);
    plane.triangles.push([0, 0, 1]);
    assert!(thumbnail_png(&plane, &ThumbnailOptions::default()).is_ok());
    let camera_on_plane = top_down(1.0, [1.0, 1.0]);
    assert_eq!(
        render_depth(&plane, &camera_on_plane, 8, 8)
            .unwrap()
            .foreground_count(),
        64
    );
}

#[test]
fn bad_input_is_an_error_naming_the_element() {
    let camera = top_down(1.0, [0.0, 0.0]);
    let bad_index = TriMesh {
        positions: vec![[0.0; 3]; 3],
        triangles: vec![[0, 1, 2], [0, 1, 7]],
    };
    let err = render_depth(&bad_index, &camera, 8, 8).unwrap_err();
    assert_eq!(
        err.to_string(),
        "face 1 refers to vertex 7, but there are only 3 vertices"
    );
    assert!(thumbnail_png(&bad_index, &ThumbnailOptions::default()).is_err());

    let mut nan = grid(1, 1, 1.0, 1.0);
    nan.positions[2][1] = f64::NAN;
    let err = render_rgba(&nan, &camera, &ShadeOptions::default()).unwrap_err();
    assert!(
        matches!(err, RenderError::NonFiniteVertex { vertex: 2, .. }),
        "{err}"
    );
    assert!(thumbnail_png(&nan, &ThumbnailOptions::default()).is_err());

    let plane = grid(1, 1, 1.0, 1.0);
    assert!(matches!(
        render_depth(&plane, &camera, 0, 8),
        Err(RenderError::ImageSize { width: 0, .. })
    ));
    assert!(render_depth(&plane, &camera, 100_000, 100_000).is_err());
    for s in [0, 9] {
        let opts = ShadeOptions {
            supersample: s,
            ..Default::default()
        };
        assert!(matches!(
            render_rgba(&plane, &camera, &opts),
            Err(RenderError::Supersample(_))
        ));
    }
    let bad_thumb = ThumbnailOptions {
        elevation_deg: 90.0,
        ..Default::default()
    };
    assert!(matches!(
        thumbnail_png(&plane, &bad_thumb),
        Err(RenderError::Camera(_))
    ));
    let bad_margin = ThumbnailOptions {
        margin: 0.5,
        ..Default::default()
    };
    assert!(thumbnail_png(&plane, &bad_margin).is_err());

    // Cameras: parallel up hint, zero direction, bad projections.
    let ortho = Projection::Orthographic { half_height: 1.0 };
    assert!(Camera::along([0.0; 3], [0.0, 0.0, 1.0], [0.0, 0.0, 2.0], ortho).is_err());
    assert!(Camera::look_at([1.0; 3], [1.0; 3], [0.0, 1.0, 0.0], ortho).is_err());
    assert!(Camera::along(
        [0.0; 3],
        [0.0, 0.0, 1.0],
        [0.0, 1.0, 0.0],
        Projection::Orthographic { half_height: 0.0 }
    )
    .is_err());
    let persp = |fov_y, near| Projection::Perspective { fov_y, near };
    assert!(Camera::along([0.0; 3], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0], persp(3.2, 0.1)).is_err());
    assert!(Camera::along([0.0; 3], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0], persp(1.0, 0.0)).is_err());
    assert!(Camera::along([f64::NAN; 3], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0], ortho).is_err());
}
