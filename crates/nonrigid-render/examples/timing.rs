//! Times one 10K-vertex thumbnail and CM-BOF's 66 orthographic depth views at 256 x 256.
//!
//! `cargo run --release -p nonrigid-render --example timing [OUT_DIR]`; with `OUT_DIR`, the
//! thumbnail and the first depth view are written there as PNG files.

use nonrigid_mesh::normalize::scale_to_unit_bounding_sphere;
use nonrigid_mesh::primitives::icosphere;
use nonrigid_render::{render_depth_views, thumbnail_png, Camera, ThumbnailOptions};
use std::collections::HashMap;
use std::time::Instant;

/// The 66 vertices of the octahedron subdivided twice (each triangle into four), on the sphere.
fn octahedron_directions() -> Vec<[f64; 3]> {
    let mut points: Vec<[f64; 3]> = vec![
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -1.0],
    ];
    let mut faces: Vec<[usize; 3]> = vec![
        [0, 2, 4],
        [2, 1, 4],
        [1, 3, 4],
        [3, 0, 4],
        [2, 0, 5],
        [1, 2, 5],
        [3, 1, 5],
        [0, 3, 5],
    ];
    for _ in 0..2 {
        let mut midpoints = HashMap::new();
        let mut mid = |a: usize, b: usize, points: &mut Vec<[f64; 3]>| {
            *midpoints.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let m = [0, 1, 2].map(|k| 0.5 * (points[a][k] + points[b][k]));
                let l = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
                points.push(m.map(|c| c / l));
                points.len() - 1
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let (ab, bc, ca) = (
                mid(a, b, &mut points),
                mid(b, c, &mut points),
                mid(c, a, &mut points),
            );
            next.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
        faces = next;
    }
    points
}

fn median_seconds(mut run: impl FnMut(), repeats: usize) -> f64 {
    let mut times: Vec<f64> = (0..repeats)
        .map(|_| {
            let t = Instant::now();
            run();
            t.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[repeats / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out_dir = std::env::args().nth(1);
    // 10,242 vertices, bent out of symmetry so PCA has distinct axes.
    let mut mesh = icosphere(5);
    for p in &mut mesh.positions {
        let [x, y, z] = *p;
        *p = [
            2.0 * x + 0.5 * y * y,
            1.2 * y + 0.4 * z * z + 0.2 * x,
            0.6 * z,
        ];
    }
    println!(
        "mesh: {} vertices, {} faces",
        mesh.num_vertices(),
        mesh.num_faces()
    );

    let options = ThumbnailOptions::default();
    let mut png = Vec::new();
    let t_thumb = median_seconds(|| png = thumbnail_png(&mesh, &options).unwrap(), 9);
    println!(
        "thumbnail {}x{} (x{} supersampling): {:.1} ms, {} PNG bytes",
        options.width,
        options.height,
        options.supersample,
        1e3 * t_thumb,
        png.len()
    );

    let directions = octahedron_directions();
    assert_eq!(directions.len(), 66);
    let mut unit = mesh.clone();
    scale_to_unit_bounding_sphere(&mut unit);
    let cameras: Vec<Camera> = directions
        .iter()
        .map(|&d| Camera::orthographic_view(d, Camera::default_up_hint(d), [0.0; 3], 1.0))
        .collect::<Result<_, _>>()?;
    let mut views = Vec::new();
    let t_views = median_seconds(
        || views = render_depth_views(&unit, &cameras, 256, 256).unwrap(),
        5,
    );
    println!(
        "66 orthographic depth views 256x256: {:.1} ms ({:.2} ms per view)",
        1e3 * t_views,
        1e3 * t_views / 66.0
    );

    if let Some(dir) = out_dir {
        std::fs::create_dir_all(&dir)?;
        std::fs::write(format!("{dir}/thumbnail.png"), &png)?;
        std::fs::write(format!("{dir}/depth0.png"), views[0].to_grey_png()?)?;
        println!("wrote {dir}/thumbnail.png and {dir}/depth0.png");
    }
    Ok(())
}
