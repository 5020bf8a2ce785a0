//! `nonrigid spectrum` and `nonrigid signature`: wiring from arguments to `nonrigid_spectral`.

use crate::error::bad_input;
use nonrigid_mesh::cache::DiskCache;
use nonrigid_mesh::io::read_mesh;
use nonrigid_spectral::eigen::{eigenpairs_cached, EigenOptions, EigenPairs};
use nonrigid_spectral::signatures;
use nonrigid_spectral::SpectralError;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `nonrigid spectrum`.
#[derive(clap::Args)]
pub struct SpectrumArgs {
    /// The mesh file.
    mesh: PathBuf,
    /// Number of eigenpairs (capped at the number of vertices).
    #[arg(long, default_value_t = 300)]
    k: usize,
    /// Relative residual tolerance.
    #[arg(long, default_value_t = 1e-8)]
    tol: f64,
    /// Seed of the random start block.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write the eigenvectors (n x k, f64) to this .npy file.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Cache eigenpairs in this folder.
    #[arg(long)]
    cache: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Which signature `nonrigid signature` computes.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
pub enum SignatureKind {
    /// Heat kernel signature (100 times).
    Hks,
    /// Scale-invariant HKS (6 frequencies).
    Sihks,
    /// Wave kernel signature (100 energies).
    Wks,
    /// Spectral graph wavelet signature, level 2 (5 columns).
    Sgws,
}

/// Arguments of `nonrigid signature`.
#[derive(clap::Args)]
pub struct SignatureArgs {
    /// The mesh file.
    mesh: PathBuf,
    /// The signature.
    #[arg(long, value_enum, default_value = "hks")]
    kind: SignatureKind,
    /// Number of eigenpairs.
    #[arg(long, default_value_t = 300)]
    k: usize,
    /// Write the signature (n x m, f64) to this .npy file.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Cache eigenpairs in this folder.
    #[arg(long)]
    cache: Option<PathBuf>,
}

/// Spectral errors caused by the input (the mesh or a parameter) exit with code 2.
fn wrap(e: SpectralError) -> anyhow::Error {
    match e {
        SpectralError::InvalidMesh(_)
        | SpectralError::UnreferencedVertex { .. }
        | SpectralError::InvalidParameter(_)
        | SpectralError::TooFewPairs(_) => bad_input(e),
        other => anyhow::Error::new(other),
    }
}

fn cache_of(dir: Option<PathBuf>) -> DiskCache {
    dir.map(DiskCache::new).unwrap_or_else(DiskCache::disabled)
}

/// Writes an `rows x cols` row-major f64 matrix as .npy (atomically).
fn write_npy(path: &Path, data: &[f64], rows: usize, cols: usize) -> anyhow::Result<()> {
    use npyz::WriterBuilder;
    let mut bytes = Vec::new();
    {
        let mut w = npyz::WriteOptions::<f64>::new()
            .default_dtype()
            .shape(&[rows as u64, cols as u64])
            .writer(&mut bytes)
            .begin_nd()?;
        w.extend(data.iter().copied())?;
        w.finish()?;
    }
    nonrigid_mesh::cache::write_atomic(path, &bytes)
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

fn solve(mesh: &Path, opts: &EigenOptions, cache: &DiskCache) -> anyhow::Result<EigenPairs> {
    let m = read_mesh(mesh).map_err(bad_input)?;
    eigenpairs_cached(&m, opts, cache).map_err(wrap)
}

/// Prints lines to stdout, stopping quietly when the reader goes away (`| head`).
fn print_lines(lines: impl Iterator<Item = String>) -> anyhow::Result<()> {
    use std::io::Write;
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    for line in lines {
        match writeln!(out, "{line}") {
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => return Ok(()),
            r => r?,
        }
    }
    match out.flush() {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => Ok(r?),
    }
}

#[derive(Serialize)]
struct SpectrumReport<'a> {
    mesh: String,
    n: usize,
    k: usize,
    method: &'a str,
    seconds: f64,
    max_residual: f64,
    restarts: usize,
    warnings: &'a [String],
    eigenvalues: &'a [f64],
}

/// Runs `nonrigid spectrum`.
pub fn run_spectrum(args: SpectrumArgs) -> anyhow::Result<()> {
    let opts = EigenOptions {
        k: args.k,
        tol: args.tol,
        seed: args.seed,
        ..Default::default()
    };
    let t = Instant::now();
    let p = solve(&args.mesh, &opts, &cache_of(args.cache))?;
    let seconds = t.elapsed().as_secs_f64();
    if let Some(out) = &args.out {
        // Row-major n x k: vertex v, pair i at [v, i].
        let (n, k) = (p.n, p.k());
        let mut rm = vec![0.0; n * k];
        for i in 0..k {
            for (v, x) in p.vector(i).iter().enumerate() {
                rm[v * k + i] = *x;
            }
        }
        write_npy(out, &rm, n, k)?;
    }
    for w in &p.warnings {
        eprintln!("warning: {w}");
    }
    if args.json {
        let r = SpectrumReport {
            mesh: args.mesh.display().to_string(),
            n: p.n,
            k: p.k(),
            method: &p.method,
            seconds,
            max_residual: p.max_residual,
            restarts: p.restarts,
            warnings: &p.warnings,
            eigenvalues: &p.values,
        };
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!(
            "{}: {} vertices, {} eigenpairs ({}), {:.3} s, largest residual {:.2e}",
            args.mesh.display(),
            p.n,
            p.k(),
            p.method,
            seconds,
            p.max_residual
        );
        print_lines(
            p.values
                .iter()
                .enumerate()
                .map(|(i, l)| format!("{i:5} {l:.10e}")),
        )?;
    }
    Ok(())
}

/// Runs `nonrigid signature`.
pub fn run_signature(args: SignatureArgs) -> anyhow::Result<()> {
    let p = solve(
        &args.mesh,
        &EigenOptions::with_k(args.k),
        &cache_of(args.cache),
    )?;
    for w in &p.warnings {
        eprintln!("warning: {w}");
    }
    let sig = match args.kind {
        SignatureKind::Hks => signatures::hks(&p, &Default::default()),
        SignatureKind::Sihks => signatures::sihks(&p, &Default::default()),
        SignatureKind::Wks => signatures::wks(&p, &Default::default()),
        SignatureKind::Sgws => signatures::sgws(&p, &Default::default()),
    }
    .map_err(wrap)?;
    let cols = sig.len() / p.n.max(1);
    match &args.out {
        Some(out) => {
            write_npy(out, &sig, p.n, cols)?;
            eprintln!(
                "{} -> {} ({} x {cols})",
                args.mesh.display(),
                out.display(),
                p.n
            );
        }
        None => {
            let lines = sig.chunks(cols.max(1)).map(|row| {
                let line: Vec<String> = row.iter().map(|x| format!("{x:.6e}")).collect();
                line.join(" ")
            });
            print_lines(lines)?;
        }
    }
    Ok(())
}
