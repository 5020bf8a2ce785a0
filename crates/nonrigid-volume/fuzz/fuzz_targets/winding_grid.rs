//! Fuzzes the inside/outside classification of any mesh a reader accepts (an upload described by
//! SPH or HAPT): no panic; for a closed mesh of moderate coordinates (no underflow or overflow), every x line's crossings sum
//! to zero (the exactness the predicates promise), the values are whole numbers, and the grid's
//! margin, outside the bounding box, is 0.
#![no_main]

use libfuzzer_sys::fuzz_target;
use nonrigid_volume::{ClosedSurface, VoxelGrid, WindingNumbers};
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(mesh) = nonrigid_mesh::io::read_mesh_from_bytes(data, None, Path::new("fuzz")) else {
        return;
    };
    let Some((lo, hi)) = mesh.bounding_box() else {
        return;
    };
    let extent = (0..3).map(|a| hi[a] - lo[a]).fold(0.0f64, f64::max);
    let Ok(mut grid) = VoxelGrid::covering(lo, hi, extent / 6.0, 1) else {
        return;
    };
    if grid.len() > 4096 {
        return;
    }
    if let Ok(winding) = WindingNumbers::new(&mesh) {
        let _ = winding.fill_grid(&mut grid.clone());
    }
    // Exact predicates assume no overflow or underflow in their products.
    let moderate = extent > 1e-20
        && mesh
            .positions
            .iter()
            .flatten()
            .all(|c| *c == 0.0 || (1e-30..1e30).contains(&c.abs()));
    if let Ok(Some(surface)) = ClosedSurface::new(&mesh) {
        let broken = surface.fill_grid(&mut grid);
        if moderate {
            assert_eq!(broken, 0);
            assert!(grid.values.iter().all(|w| w.fract() == 0.0));
            let nx = grid.dims[0];
            assert!(grid.values[..nx].iter().all(|&w| w == 0.0));
        }
    }
});
