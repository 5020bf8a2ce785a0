//! Timing of the volume crate's stages at the sizes of the HAPT descriptor: a 10,242-vertex
//! icosphere and a 20,000-vertex torus voxelised at side `cbrt(V)/25` with an 8-voxel margin,
//! then ball sums of radius 1 to 6.5 voxels at the inner voxels, by row runs and by the direct
//! sum over the ball's offsets (the comparison behind the `ball` module's choice).
//!
//! ```text
//! cargo run --release -p nonrigid-volume --example volume_bench
//! ```

use nonrigid_mesh::primitives::{icosphere, torus};
use nonrigid_volume::ball::{ball_sums_at, ball_sums_at_direct, Ball};
use nonrigid_volume::{enclosed_volume, is_inside, VoxelGrid, WindingNumberTree};
use std::time::Instant;

fn main() {
    for (name, mesh) in [
        ("icosphere(5)", icosphere(5)),
        ("torus 200x100", torus(1.0, 0.3, 200, 100)),
    ] {
        let volume = enclosed_volume(&mesh);
        let side = volume.cbrt() / 25.0;
        let t = Instant::now();
        let tree = WindingNumberTree::new(&mesh).expect("tree");
        let build = t.elapsed();
        let (lo, hi) = mesh.bounding_box().expect("box");
        let mut grid = VoxelGrid::covering(lo, hi, side, 8).expect("grid");
        let t = Instant::now();
        tree.fill_grid(&mut grid);
        let fill = t.elapsed();
        let inner: Vec<usize> = (0..grid.len())
            .filter(|&i| is_inside(grid.values[i]))
            .collect();
        println!(
            "{name}: {} vertices, grid {:?} ({} voxels), {} inner; tree {:.1} ms, winding grid {:.1} ms",
            mesh.num_vertices(),
            grid.dims,
            grid.len(),
            inner.len(),
            build.as_secs_f64() * 1e3,
            fill.as_secs_f64() * 1e3
        );
        // Any values do for timing; a smooth field keeps the sums realistic.
        for (n, v) in grid.values.iter_mut().enumerate() {
            *v = (n % 97) as f32 * 0.01;
        }
        let (mut rows, mut direct) = (0.0, 0.0);
        let mut check = 0.0f64;
        for step in 2..=13 {
            let ball = Ball::new(0.5 * step as f64).expect("ball");
            let t = Instant::now();
            let a = ball_sums_at(&grid, &ball, &inner);
            rows += t.elapsed().as_secs_f64();
            let t = Instant::now();
            let b = ball_sums_at_direct(&grid, &ball, &inner);
            direct += t.elapsed().as_secs_f64();
            check += a.iter().zip(&b).map(|(x, y)| (x - y).abs()).sum::<f64>();
        }
        println!(
            "  12 ball radii (1..6.5 voxels) at the inner voxels: row runs {:.1} ms, direct {:.1} ms (sum of differences {check:.2e})",
            rows * 1e3,
            direct * 1e3
        );
    }
}
