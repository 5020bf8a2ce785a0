//! Writes the thumbnail of a mesh file: `cargo run -p nonrigid-render --example thumbnail -- IN OUT.png [flat]`.

use nonrigid_render::{thumbnail_png, Shading, ThumbnailOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        return Err("usage: thumbnail IN_MESH OUT_PNG [flat]".into());
    }
    let mesh = nonrigid_mesh::io::read_mesh(std::path::Path::new(&args[1]))?;
    let options = ThumbnailOptions {
        shading: if args.get(3).is_some_and(|a| a == "flat") {
            Shading::Flat
        } else {
            Shading::Gouraud
        },
        ..Default::default()
    };
    std::fs::write(&args[2], thumbnail_png(&mesh, &options)?)?;
    Ok(())
}
