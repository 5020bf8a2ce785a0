//! `nonrigid mesh info|convert|repair|watertight`: wiring from arguments to `nonrigid_mesh`'s
//! `io`, `check` and `repair`, and to `nonrigid_volume::watertight`.

use crate::error::bad_input;
use clap::Subcommand;
use nonrigid_mesh::check::{check, CheckReport};
use nonrigid_mesh::io::{read_mesh, write_mesh, MeshFormat};
use nonrigid_mesh::repair::{repair, RepairSteps, STEP_NAMES};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Mesh subcommands.
#[derive(Subcommand)]
pub enum MeshCommand {
    /// Print a report of mesh files (or every mesh in folders, sorted by name).
    Info {
        /// Mesh files or folders.
        #[arg(required = true)]
        paths: Vec<PathBuf>,
        /// Print JSON (one array of reports) instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Convert a mesh file to the format named by the output's extension.
    Convert {
        /// Input mesh file.
        input: PathBuf,
        /// Output mesh file (.off, .obj, .ply, .stl, optionally .gz).
        output: PathBuf,
    },
    /// Repair a mesh with the chosen steps and write the result.
    Repair {
        /// Input mesh file.
        input: PathBuf,
        /// Output mesh file.
        output: PathBuf,
        /// Comma-separated steps: weld, degenerate, duplicate-faces, largest-component,
        /// unreferenced, or all. They run in that order whatever order they are named in.
        #[arg(long, default_value = "all")]
        steps: String,
        /// Print the repair log as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Remesh any triangle soup into a closed, oriented, 2-manifold mesh of one component
    /// (generalised winding number, marching tetrahedra, quadric decimation to about the
    /// input's vertex count; inner structures and fragments removed).
    Watertight {
        /// Input mesh file.
        input: PathBuf,
        /// Output mesh file.
        output: PathBuf,
        /// Voxels along the longest side of the bounding box (the surface is within about two
        /// voxels of the input's).
        #[arg(long, default_value_t = nonrigid_volume::watertight::DEFAULT_RESOLUTION)]
        resolution: usize,
    },
}

/// Runs a mesh subcommand.
pub fn run(cmd: MeshCommand) -> anyhow::Result<()> {
    match cmd {
        MeshCommand::Info { paths, json } => info(&paths, json),
        MeshCommand::Convert { input, output } => {
            let mesh = read_mesh(&input).map_err(bad_input)?;
            write_out(&output, &mesh)
        }
        MeshCommand::Watertight {
            input,
            output,
            resolution,
        } => {
            let mesh = read_mesh(&input).map_err(bad_input)?;
            let (fixed, log) = nonrigid_volume::make_watertight(&mesh, resolution)
                .map_err(|e| bad_input(format!("{}: {e}", input.display())))?;
            write_out(&output, &fixed)?;
            let r = check(&fixed);
            println!(
                "{}: {} -> {} vertices, {} -> {} faces; {} faces re-oriented; voxel side {:.4e}, \
                 extracted {} vertices in {} components (largest kept); watertight: {}",
                output.display(),
                mesh.num_vertices(),
                fixed.num_vertices(),
                mesh.num_faces(),
                fixed.num_faces(),
                log.faces_flipped,
                log.voxel_side,
                log.extracted_vertices,
                log.extracted_components,
                if r.watertight { "yes" } else { "no" }
            );
            Ok(())
        }
        MeshCommand::Repair {
            input,
            output,
            steps,
            json,
        } => {
            let steps = RepairSteps::parse(&steps).map_err(bad_input)?;
            let mesh = read_mesh(&input).map_err(bad_input)?;
            let (fixed, log) = repair(&mesh, &steps);
            write_out(&output, &fixed)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&log)?);
            } else {
                println!(
                    "{}: {} -> {} vertices, {} -> {} faces (welded {}, degenerate {}, \
                     duplicate faces {}, components dropped {} with {} faces, unreferenced {}); \
                     steps run in the order {}",
                    output.display(),
                    mesh.num_vertices(),
                    fixed.num_vertices(),
                    mesh.num_faces(),
                    fixed.num_faces(),
                    log.vertices_welded,
                    log.degenerate_faces_dropped,
                    log.duplicate_faces_dropped,
                    log.components_dropped,
                    log.component_faces_dropped,
                    log.unreferenced_vertices_dropped,
                    STEP_NAMES.join(",")
                );
            }
            Ok(())
        }
    }
}

/// Writes a mesh; an output name without a known extension is the user's mistake.
fn write_out(path: &Path, mesh: &nonrigid_mesh::TriMesh) -> anyhow::Result<()> {
    write_mesh(path, mesh).map_err(|e| match e {
        nonrigid_mesh::MeshError::Io { .. } => anyhow::Error::new(e),
        other => bad_input(other),
    })
}

/// One row of `mesh info`.
#[derive(Serialize)]
struct InfoRow {
    file: String,
    #[serde(flatten)]
    report: CheckReport,
}

/// True for names the readers understand (`.off`, `.obj`, `.ply`, `.stl`, optionally `.gz`).
fn is_mesh_file(path: &Path) -> bool {
    path.is_file() && MeshFormat::from_path(path).0.is_some()
}

/// Expands folders into their mesh files (sorted by name, not recursive); files pass through.
fn expand(paths: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut inside: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| bad_input(format!("{}: {e}", p.display())))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|q| is_mesh_file(q))
                .collect();
            inside.sort();
            out.extend(inside);
        } else {
            out.push(p.clone());
        }
    }
    Ok(out)
}

/// `mesh info`: a check report per file, as a table or JSON.
fn info(paths: &[PathBuf], json: bool) -> anyhow::Result<()> {
    let files = expand(paths)?;
    let mut rows = Vec::with_capacity(files.len());
    for f in &files {
        let mesh = read_mesh(f).map_err(bad_input)?;
        rows.push(InfoRow {
            file: f.display().to_string(),
            report: check(&mesh),
        });
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    let header = [
        "file",
        "vertices",
        "faces",
        "components",
        "genus",
        "boundary",
        "loops",
        "nm-edges",
        "nm-verts",
        "degenerate",
        "dup-faces",
        "dup-verts",
        "unref",
        "watertight",
    ];
    let table: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            let c = &r.report;
            vec![
                r.file.clone(),
                c.vertices.to_string(),
                c.faces.to_string(),
                c.components.to_string(),
                c.genus.map_or("-".to_string(), |g| g.to_string()),
                c.boundary_edges.to_string(),
                c.boundary_loops.to_string(),
                c.non_manifold_edges.to_string(),
                c.non_manifold_vertices.to_string(),
                c.zero_area_faces.to_string(),
                c.duplicate_faces.to_string(),
                c.duplicate_vertex_positions.to_string(),
                c.unreferenced_vertices.to_string(),
                if c.watertight { "yes" } else { "no" }.to_string(),
            ]
        })
        .collect();
    let widths: Vec<usize> = (0..header.len())
        .map(|k| {
            table
                .iter()
                .map(|row| row[k].len())
                .chain([header[k].len()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let line = |cells: Vec<&str>| {
        let parts: Vec<String> = cells
            .iter()
            .enumerate()
            .map(|(k, s)| {
                if k == 0 {
                    format!("{s:<w$}", w = widths[k])
                } else {
                    format!("{s:>w$}", w = widths[k])
                }
            })
            .collect();
        parts.join("  ").trim_end().to_string()
    };
    println!("{}", line(header.to_vec()));
    for row in &table {
        println!("{}", line(row.iter().map(String::as_str).collect()));
    }
    for r in &rows {
        let problems = r.report.summary_problems();
        if !problems.is_empty() {
            println!("{}: {}", r.file, problems.join(", "));
        }
    }
    Ok(())
}

/// The watertight copy of a database (every mesh through
/// [`nonrigid_volume::make_watertight`]) in `out`, reused when its record matches the source's
/// contents and the resolution; returns `out`. A mesh that fails is an error naming it.
pub fn watertight_database(db: &Path, out: &Path, resolution: usize) -> anyhow::Result<PathBuf> {
    use crate::perturb_cmd::{database_key, transform_database, PerturbRecord, RECORD};
    // v2: closed inputs get exact integer winding numbers (`nonrigid_volume::crossings`).
    let key = database_key(db, &format!("watertight-v2|{resolution}"))?;
    let cached = std::fs::read_to_string(out.join(RECORD))
        .ok()
        .and_then(|s| serde_json::from_str::<PerturbRecord>(&s).ok());
    if cached.is_some_and(|r| r.key == key && r.failed.is_empty()) {
        return Ok(out.to_path_buf());
    }
    if out.exists() {
        std::fs::remove_dir_all(out).map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))?;
    }
    let mut record = PerturbRecord {
        kind: "watertight".into(),
        level: resolution as f64,
        hole_area: 0.0,
        seed: 0,
        source: db.to_path_buf(),
        key,
        written: 0,
        failed: Vec::new(),
    };
    transform_database(db, out, &mut record, &|m, _| {
        nonrigid_volume::make_watertight(m, resolution)
            .map(|(w, _)| w)
            .map_err(|e| e.to_string())
    })?;
    if !record.failed.is_empty() {
        return Err(bad_input(format!(
            "watertight: {} meshes failed: {}",
            record.failed.len(),
            record.failed.join("; ")
        )));
    }
    Ok(out.to_path_buf())
}
