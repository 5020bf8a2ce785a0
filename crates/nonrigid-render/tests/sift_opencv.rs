//! SIFT against OpenCV's (an independent implementation of Lowe's method) through
//! `tests/sift_opencv.py` with the interpreter named by `NONRIGID_TEST_PYTHON`: on a synthetic
//! image of blobs and on a depth view of a mesh, OpenCV's keypoints are found by ours at the same
//! position and scale, and OpenCV's descriptors at our keypoints are close to ours.
//!
//! Both run OpenCV's setting: first octave -1 (exact 2x upscale), 3 levels, contrast 0.04 (our
//! peak threshold 0.04 / 3 on a [0, 1] image), edge ratio 10. Known differences, hence the
//! tolerances: OpenCV skips a 5-pixel border, lets the refinement move across levels, takes the
//! orientation histogram around the rounded position and smooths it with [1 4 6 4 1] / 16, and
//! samples descriptors around the rounded position.

use nonrigid_mesh::primitives::{icosphere, torus};
use nonrigid_render::{render_depth, sift, Camera, SiftFeature, SiftParams};
use std::process::Command;

/// Blobs and a rectangle at several sizes and contrasts on a mid-grey background, 8-bit.
fn blobs(w: usize, h: usize) -> Vec<u8> {
    let shapes: [(f32, f32, f32, f32); 6] = [
        (40.0, 42.0, 5.0, -0.5),
        (90.0, 36.0, 9.0, 0.4),
        (150.0, 60.0, 3.0, -0.6),
        (60.0, 110.0, 14.0, 0.3),
        (130.0, 120.0, 7.0, -0.35),
        (170.0, 150.0, 4.0, 0.5),
    ];
    let mut img = vec![0.5f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let (px, py) = (x as f32, y as f32);
            let mut v = 0.5;
            for &(cx, cy, r, a) in &shapes {
                // Gaussian bumps stretched a little so they have an orientation.
                let (dx, dy) = ((px - cx) / (1.3 * r), (py - cy) / r);
                let t: f32 = 0.6;
                let (u, w2) = (dx * t.cos() + dy * t.sin(), -dx * t.sin() + dy * t.cos());
                v += a * (-(u * u + w2 * w2) / 2.0).exp();
            }
            if (100.0..140.0).contains(&px) && (160.0..175.0).contains(&py) {
                v -= 0.3;
            }
            img[y * w + x] = v;
        }
    }
    img.iter()
        .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect()
}

/// An orthographic depth view as CM-BOF draws it (near 0, far 1, background 1) of a tilted torus
/// with three balls of different sizes.
fn depth_view(side: u32) -> Vec<u8> {
    let mut mesh = torus(0.5, 0.2, 48, 24);
    for p in &mut mesh.positions {
        let [x, y, z] = *p;
        *p = [x, 0.8 * y - 0.6 * z, 0.6 * y + 0.8 * z];
    }
    for (c, r) in [
        ([0.55, 0.5, 0.2], 0.2),
        ([-0.6, -0.45, 0.0], 0.12),
        ([0.0, 0.0, 0.3], 0.08),
    ] {
        let ball = icosphere(3);
        let base = mesh.positions.len() as u32;
        mesh.positions.extend(
            ball.positions
                .iter()
                .map(|p| [0, 1, 2].map(|k| c[k] + r * p[k])),
        );
        mesh.triangles
            .extend(ball.triangles.iter().map(|t| t.map(|v| v + base)));
    }
    let cam = Camera::orthographic_view([0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [0.0; 3], 1.0).unwrap();
    let d = render_depth(&mesh, &cam, side, side).unwrap();
    d.depth
        .iter()
        .map(|&z| {
            let v = if z.is_finite() { z / 2.0 } else { 1.0 };
            (v.clamp(0.0, 1.0) * 255.0).round() as u8
        })
        .collect()
}

/// OpenCV's output for an image (and our keypoints), or `None` when no Python is configured
/// outside CI.
fn opencv(img: &[u8], w: usize, h: usize, ours: &[SiftFeature]) -> Option<serde_json::Value> {
    let python = match std::env::var("NONRIGID_TEST_PYTHON") {
        Ok(p) if !p.is_empty() => p,
        _ => {
            assert!(
                std::env::var("CI").map_or(true, |v| v != "true"),
                "CI=true but NONRIGID_TEST_PYTHON is not set"
            );
            eprintln!("NONRIGID_TEST_PYTHON not set: skipping the OpenCV comparison");
            return None;
        }
    };
    let dir = tempfile::tempdir().unwrap();
    let image = dir.path().join("image.u8");
    std::fs::write(&image, img).unwrap();
    let kps: Vec<[f64; 6]> = ours
        .iter()
        .map(|f| {
            let k = f.keypoint;
            [
                k.x as f64,
                k.y as f64,
                k.sigma as f64,
                k.angle as f64,
                k.octave as f64,
                k.level as f64,
            ]
        })
        .collect();
    let kp_path = dir.path().join("keypoints.json");
    std::fs::write(&kp_path, serde_json::to_vec(&kps).unwrap()).unwrap();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/sift_opencv.py");
    let out = Command::new(&python)
        .arg(script)
        .arg(&image)
        .arg(w.to_string())
        .arg(h.to_string())
        .arg(&kp_path)
        .output()
        .unwrap_or_else(|e| panic!("could not run {python} {script}: {e}"));
    assert!(
        out.status.success(),
        "{script} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(serde_json::from_slice(&out.stdout).expect("reference output is JSON"))
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// OpenCV's descriptor with its angle bins turned into ours (its bin k is our (8 - k) % 8).
fn to_our_layout(cv: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; 128];
    for cell in 0..16 {
        for k in 0..8 {
            out[cell * 8 + (8 - k) % 8] = cv[cell * 8 + k];
        }
    }
    out
}

fn l2(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

fn compare(name: &str, img: &[u8], w: usize, h: usize) {
    let pixels: Vec<f32> = img.iter().map(|&v| v as f32 / 255.0).collect();
    let params = SiftParams {
        first_octave: -1,
        peak_threshold: 0.04 / 3.0,
        ..SiftParams::default()
    };
    let ours = sift(&pixels, w, h, &params).unwrap();
    let Some(cv) = opencv(img, w, h, &ours) else {
        return;
    };
    let detected: Vec<Vec<f64>> = cv["detected"]
        .as_array()
        .unwrap()
        .iter()
        .map(floats)
        .collect();
    assert!(
        detected.len() >= 8,
        "{name}: OpenCV found {}",
        detected.len()
    );
    // Detection: OpenCV's keypoints (one per position) have one of ours within half a pixel at
    // a scale within 10%.
    let mut positions: Vec<&Vec<f64>> = Vec::new();
    for d in &detected {
        if !positions
            .iter()
            .any(|p| (p[0] - d[0]).abs() < 1e-3 && (p[1] - d[1]).abs() < 1e-3)
        {
            positions.push(d);
        }
    }
    let found = positions
        .iter()
        .filter(|d| {
            ours.iter().any(|f| {
                let k = f.keypoint;
                (k.x as f64 - d[0]).hypot(k.y as f64 - d[1]) < 0.5
                    && ((2.0 * k.sigma as f64) / d[2] - 1.0).abs() < 0.1
            })
        })
        .count();
    eprintln!(
        "{name}: OpenCV {} positions, ours {} features, {found} of OpenCV's found",
        positions.len(),
        ours.len()
    );
    assert!(
        found * 10 >= positions.len() * 9,
        "{name}: only {found} of OpenCV's {} keypoints found",
        positions.len()
    );
    // Descriptors at our keypoints: close to OpenCV's (relative L2), far from other keypoints'.
    let theirs: Vec<Vec<f64>> = cv["descriptors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| to_our_layout(&floats(d)))
        .collect();
    assert_eq!(theirs.len(), ours.len());
    let mut same: Vec<f64> = Vec::new();
    let mut other: Vec<f64> = Vec::new();
    for (i, (f, t)) in ours.iter().zip(&theirs).enumerate() {
        let mine: Vec<f64> = f.descriptor.iter().map(|&v| v as f64).collect();
        let norm = l2(t, &vec![0.0; 128]).max(1.0);
        same.push(l2(&mine, t) / norm);
        let j = (i + ours.len() / 2) % ours.len();
        if j != i
            && (ours[j].keypoint.x - f.keypoint.x).hypot(ours[j].keypoint.y - f.keypoint.y) > 2.0
        {
            other.push(l2(&mine, &theirs[j]) / norm);
        }
    }
    same.sort_by(f64::total_cmp);
    other.sort_by(f64::total_cmp);
    let median = |v: &[f64]| v[v.len() / 2];
    let p90 = same[same.len() * 9 / 10];
    eprintln!(
        "{name}: descriptor distance to OpenCV's: median {:.3}, 90% {:.3}; other keypoints: median {:.3}",
        median(&same),
        p90,
        median(&other)
    );
    assert!(median(&same) < 0.1, "{name}: median {}", median(&same));
    assert!(p90 < 0.25, "{name}: 90th percentile {p90}");
    assert!(median(&other) > 4.0 * median(&same));
}

#[test]
fn blobs_match_opencv() {
    let (w, h) = (200, 190);
    compare("blobs", &blobs(w, h), w, h);
}

#[test]
fn a_depth_view_matches_opencv() {
    compare("depth view", &depth_view(256), 256, 256);
}
