//! Compares the two ways of classifying voxel centres, exact crossings and the hierarchy, on
//! the grids SPH's lattice uses: for each mesh, the time of each and the number of voxels
//! whose inside/outside differs.
//!
//! ```text
//! cargo run --release -p nonrigid-volume --example winding_compare -- MESH... [--cells N]
//! ```

use nonrigid_volume::poisson::LATTICE_BLOCK;
use nonrigid_volume::{enclosed_volume, is_inside, ClosedSurface, VoxelGrid, WindingNumberTree};
use std::time::Instant;

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut cells = 250_000.0;
    if let Some(at) = args.iter().position(|a| a == "--cells") {
        cells = args[at + 1].parse().expect("--cells N");
        args.drain(at..at + 2);
    }
    println!("mesh\tvertices\tvoxels\thierarchy_ms\tcrossings_ms\tinside\tdiffering");
    let (mut total_tree, mut total_cross, mut total_diff) = (0.0, 0.0, 0usize);
    for path in &args {
        let mesh = nonrigid_mesh::io::read_mesh(std::path::Path::new(path)).expect("mesh");
        let Some(surface) = ClosedSurface::new(&mesh).expect("mesh") else {
            println!("{path}\t{}\tnot closed", mesh.num_vertices());
            continue;
        };
        let (lo, hi) = mesh.bounding_box().unwrap();
        let side = (enclosed_volume(&mesh).abs() / cells).cbrt();
        let mut a = VoxelGrid::covering(lo, hi, side, 1).unwrap();
        let mut b = a.clone();
        let t = Instant::now();
        let tree = WindingNumberTree::new(&mesh).unwrap();
        tree.fill_grid_in_blocks(&mut a, LATTICE_BLOCK);
        let tree_ms = t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        let broken = surface.fill_grid(&mut b);
        let cross_ms = t.elapsed().as_secs_f64() * 1e3;
        assert_eq!(
            broken, 0,
            "{path}: lines whose crossings do not sum to zero"
        );
        let inside = b.values.iter().filter(|&&w| is_inside(w)).count();
        let differing = a
            .values
            .iter()
            .zip(&b.values)
            .filter(|(x, y)| is_inside(**x) != is_inside(**y))
            .count();
        println!(
            "{path}\t{}\t{}\t{tree_ms:.0}\t{cross_ms:.1}\t{inside}\t{differing}",
            mesh.num_vertices(),
            a.len()
        );
        total_tree += tree_ms;
        total_cross += cross_ms;
        total_diff += differing;
    }
    println!("total\t\t\t{total_tree:.0}\t{total_cross:.1}\t\t{total_diff}");
}
