//! `nonrigid bench spectrum`: our eigensolver against scipy's `eigsh` on the same operator, back
//! to back in one run. For each mesh the operator the spectral runs would use (cotangent, or the
//! robust intrinsic Delaunay one for a hazardous mesh) is solved for each `k` by
//! [`smallest_eigenpairs`], then by `eigsh(L, k, M=M, sigma=-0.01)` through the repository's
//! `scipy_eigsh.py` (embedded in the binary, run with the interpreter `--python` names). Both
//! times are the solve alone (our factorisation included, the operator's assembly excluded),
//! the fastest of `--repeat` rounds in which the two solvers alternate (one solve each), so
//! that both sample the same minutes of a machine whose speed drifts; the
//! machine's one-minute load is read before and after each pair, because a shared machine
//! distorts the ratio (scipy's threaded BLAS loses more to a busy machine than our solver does).
//! `--threads 1,2` repeats each pair with both solvers on each thread count (ours in a thread
//! pool of that size, scipy with its BLAS limited to as many threads through
//! `OPENBLAS_NUM_THREADS`, `OMP_NUM_THREADS` and `MKL_NUM_THREADS`) and then compares each
//! solver at its own fastest count, since neither is fastest on every count (scipy's `eigsh` at
//! `k = 100` runs faster on one BLAS thread than on two on a 2-core machine).

use crate::error::bad_input;
use nonrigid_mesh::io::read_mesh;
use nonrigid_spectral::eigen::{smallest_eigenpairs, EigenOptions};
use nonrigid_spectral::laplacian::{operator_for, OperatorChoice, OperatorKind};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// The reference script, so that an installed binary needs no checkout.
const SCIPY_SCRIPT: &str = include_str!("../../nonrigid-spectral/benches/scipy_eigsh.py");

/// Largest relative eigenvalue difference to scipy the benchmark accepts as agreement.
const AGREEMENT: f64 = 1e-6;

/// `nonrigid bench` subcommands.
#[derive(clap::Subcommand)]
pub enum BenchCommand {
    /// Our eigensolver against scipy's `eigsh` (shift-invert, sigma = -0.01) on the same operator
    /// of each mesh, back to back: both times, the ratio, eigenvalue agreement, residuals, load.
    Spectrum(SpectrumBenchArgs),
}

/// Arguments of `nonrigid bench spectrum`.
#[derive(clap::Args)]
pub struct SpectrumBenchArgs {
    /// Mesh files.
    #[arg(required = true)]
    meshes: Vec<PathBuf>,
    /// Numbers of eigenpairs, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [100usize, 300])]
    k: Vec<usize>,
    /// Python interpreter with numpy and scipy (default: `$NONRIGID_PYTHON`, else `python3`).
    #[arg(long)]
    python: Option<PathBuf>,
    /// Time our solver only.
    #[arg(long)]
    no_scipy: bool,
    /// Rounds per case, each one solve by our solver and then one by scipy; each solver's
    /// fastest counts.
    #[arg(long, default_value_t = 1)]
    repeat: usize,
    /// Thread counts, comma-separated: each pair runs once per count, both solvers on that many
    /// threads, and each solver's fastest count is compared at the end (default: one run on
    /// this machine's thread pool, scipy with its BLAS defaults).
    #[arg(long, value_delimiter = ',')]
    threads: Vec<usize>,
    /// Also write the results as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// One mesh and `k`: both solvers' figures.
#[derive(Serialize)]
struct BenchRow {
    mesh: String,
    vertices: usize,
    operator: String,
    k: usize,
    /// Threads of both solvers (ours: the pool's; scipy: its BLAS limit, or its default when
    /// `--threads` was not given).
    threads: usize,
    /// Our solve, seconds (fastest of `repeat`).
    nonrigid_seconds: f64,
    /// Our largest relative residual `|L x - lambda M x| / (|L|_1 |x|)`.
    max_residual: f64,
    /// Our pairs within the tolerance.
    converged: usize,
    /// scipy's `eigsh` call, seconds (fastest of `repeat`), when it ran.
    scipy_seconds: Option<f64>,
    /// `scipy_seconds / nonrigid_seconds`.
    ratio: Option<f64>,
    /// Largest `|ours - scipy| / max(|scipy|, 1e-8 max|scipy|)` over the pairs.
    max_rel_diff: Option<f64>,
    /// One-minute load average before and after the pair (`/proc/loadavg`).
    load_before: Option<f64>,
    load_after: Option<f64>,
}

/// One mesh and `k` over several thread counts: each solver at its fastest count.
#[derive(Serialize)]
struct BestRow {
    mesh: String,
    k: usize,
    nonrigid_seconds: f64,
    nonrigid_threads: usize,
    scipy_seconds: Option<f64>,
    scipy_threads: Option<usize>,
    /// `scipy_seconds / nonrigid_seconds`.
    ratio: Option<f64>,
}

/// The JSON file's content.
#[derive(Serialize)]
struct BenchReport<'a> {
    /// The thread counts compared (one entry without `--threads`).
    threads: &'a [usize],
    scipy: Option<&'a str>,
    scipy_skipped: Option<&'a str>,
    rows: &'a [BenchRow],
    /// Each solver at its fastest thread count, per mesh and `k` (with several counts).
    best: &'a [BestRow],
}

/// Runs `nonrigid bench ...`.
pub fn run(c: BenchCommand) -> anyhow::Result<()> {
    match c {
        BenchCommand::Spectrum(a) => run_spectrum(a),
    }
}

/// The one-minute load average, where the system reports one.
fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Runs `cmd` (a Python process) to its end: its stdout, or why it failed, `what` naming it
/// with the last line of its stderr (Python's exception).
fn run_python(cmd: &mut Command, python: &Path, what: &str) -> Result<String, String> {
    let out = cmd
        .output()
        .map_err(|e| format!("could not run {}: {e}", python.display()))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let last = err.lines().last().unwrap_or("").trim();
        return Err(format!("{what} ({last})"));
    }
    Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// scipy's version from `python`, or why it cannot be used.
fn probe_scipy(python: &Path) -> Result<String, String> {
    run_python(
        Command::new(python).args(["-c", "import numpy, scipy; print(scipy.__version__)"]),
        python,
        &format!("{} cannot import numpy and scipy", python.display()),
    )
}

/// A folder under the system temp dir for the operator and the script, removed on drop.
struct Scratch(PathBuf);

impl Scratch {
    fn new() -> anyhow::Result<Scratch> {
        let p = std::env::temp_dir().join(format!("nonrigid-bench-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p)
            .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", p.display()))?;
        Ok(Scratch(p))
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// What `scipy_eigsh.py --json` prints for one `k`.
#[derive(serde::Deserialize)]
struct ScipyResult {
    seconds: f64,
    eigenvalues: Vec<f64>,
}

/// One scipy solve for `k` pairs of the pencil in `dir`, its BLAS limited to `threads` when
/// given.
fn run_scipy(
    python: &Path,
    script: &Path,
    dir: &Path,
    k: usize,
    threads: Option<usize>,
) -> Result<ScipyResult, String> {
    let mut cmd = Command::new(python);
    cmd.arg(script).arg(dir).arg(k.to_string()).arg("--json");
    if let Some(t) = threads {
        for var in ["OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"] {
            cmd.env(var, t.to_string());
        }
    }
    let text = run_python(
        &mut cmd,
        python,
        &format!("scipy_eigsh.py failed for k = {k}"),
    )?;
    serde_json::from_str(&text)
        .map_err(|e| format!("scipy_eigsh.py printed no result for k = {k}: {e}"))
}

/// Largest relative difference of two ascending spectra, `|a - b| / max(|a|, |b|)` for each pair, except
/// that a null eigenvalue, one that both solvers put within [`NULL_EIGENVALUE`] of the largest
/// magnitude (zero to round-off: about `eps ||L||`, which no solver pins down relative to
/// itself), is measured against that largest magnitude.
fn max_relative_difference(ours: &[f64], reference: &[f64]) -> f64 {
    let top = reference.iter().fold(0.0f64, |a, &x| a.max(x.abs()));
    ours.iter()
        .zip(reference)
        .map(|(&a, &b)| {
            let null = a.abs().max(b.abs()) <= NULL_EIGENVALUE * top;
            let scale = if null { top } else { a.abs().max(b.abs()) };
            (a - b).abs() / scale.max(f64::MIN_POSITIVE)
        })
        .fold(0.0, f64::max)
}

/// Below this fraction of the spectrum's largest magnitude, both solvers' value is a null
/// eigenvalue ([`max_relative_difference`]); the smallest non-zero eigenvalue of a long thin
/// tube is still about `1e-5` of `lambda_300`.
const NULL_EIGENVALUE: f64 = 1e-9;

/// Each solver's fastest row among `rows` (one mesh and `k`, one row per thread count; the
/// first of equal times).
fn best_of(rows: &[BenchRow]) -> BestRow {
    let ours = rows
        .iter()
        .min_by(|a, b| a.nonrigid_seconds.total_cmp(&b.nonrigid_seconds))
        .expect("one row per thread count");
    let theirs = rows
        .iter()
        .filter_map(|r| r.scipy_seconds.map(|s| (s, r.threads)))
        .min_by(|a, b| a.0.total_cmp(&b.0));
    BestRow {
        mesh: ours.mesh.clone(),
        k: ours.k,
        nonrigid_seconds: ours.nonrigid_seconds,
        nonrigid_threads: ours.threads,
        scipy_seconds: theirs.map(|t| t.0),
        scipy_threads: theirs.map(|t| t.1),
        ratio: theirs.map(|t| t.0 / ours.nonrigid_seconds),
    }
}

/// "1 thread", "2 threads".
fn threads_word(t: usize) -> String {
    if t == 1 {
        "1 thread".into()
    } else {
        format!("{t} threads")
    }
}

fn fmt_opt(x: Option<f64>, f: impl Fn(f64) -> String) -> String {
    x.map(f).unwrap_or_else(|| "-".into())
}

/// Runs `nonrigid bench spectrum`.
fn run_spectrum(args: SpectrumBenchArgs) -> anyhow::Result<()> {
    if args.k.is_empty() || args.k.contains(&0) {
        return Err(bad_input("--k: every number of pairs must be at least 1"));
    }
    if args.threads.contains(&0) {
        return Err(bad_input(
            "--threads: every thread count must be at least 1",
        ));
    }
    // One pool per requested count; without `--threads`, the global pool and scipy's defaults.
    let mut pools = Vec::new();
    for &t in &args.threads {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build()
            .map_err(|e| anyhow::anyhow!("cannot start a pool of {t} threads: {e}"))?;
        pools.push((t, Some(pool)));
    }
    if pools.is_empty() {
        pools.push((rayon::current_num_threads(), None));
    }
    let counts: Vec<usize> = pools.iter().map(|(t, _)| *t).collect();
    let repeat = args.repeat.max(1);
    // Every mesh is read and its operator built before anything is timed, so a bad file stops
    // the benchmark at once, naming itself.
    let mut cases = Vec::new();
    for path in &args.meshes {
        let mesh = read_mesh(path).map_err(bad_input)?;
        let (lb, kind, _) = operator_for(&mesh, OperatorChoice::Auto)
            .map_err(|e| bad_input(format!("{}: {e}", path.display())))?;
        cases.push((path.clone(), lb, kind));
    }
    let python = args
        .python
        .clone()
        .or_else(|| std::env::var_os("NONRIGID_PYTHON").map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("python3"));
    let scipy = if args.no_scipy {
        Err("--no-scipy".to_string())
    } else {
        probe_scipy(&python)
    };
    let on = if args.threads.is_empty() {
        format!("{} threads (scipy: its BLAS default)", counts[0])
    } else {
        format!(
            "{} threads, both solvers on each count",
            counts
                .iter()
                .map(|t| t.to_string())
                .collect::<Vec<_>>()
                .join(" and ")
        )
    };
    match &scipy {
        Ok(v) => println!(
            "nonrigid against scipy {v} eigsh(L, k, M=M, sigma=-0.01) ({}) on {on}; \
             solve times only, each solver's fastest of {repeat} alternating rounds",
            python.display()
        ),
        Err(why) => println!("scipy reference skipped: {why}; nonrigid on {on}"),
    }
    let scratch = Scratch::new()?;
    let script = scratch.0.join("scipy_eigsh.py");
    std::fs::write(&script, SCIPY_SCRIPT)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", script.display()))?;
    println!(
        "{:<24} {:>8} {:<10} {:>5} {:>7} {:>11} {:>9} {:>7} {:>12} {:>12} {:>11}",
        "mesh",
        "vertices",
        "operator",
        "k",
        "threads",
        "nonrigid s",
        "scipy s",
        "ratio",
        "max rel diff",
        "max residual",
        "load before/after"
    );
    let mut rows = Vec::new();
    let mut best_rows = Vec::new();
    let mut disagreements = Vec::new();
    for (path, lb, kind) in &cases {
        let n = lb.n();
        if scipy.is_ok() {
            lb.write_raw_pencil(&scratch.0)
                .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", scratch.0.display()))?;
        }
        for &k in &args.k {
            // eigsh's shift-invert mode needs k < n.
            if k + 1 >= n {
                println!(
                    "{:<24} {n:>8} skipped k = {k}: at least k + 2 vertices needed",
                    path.display()
                );
                continue;
            }
            let first_row = rows.len();
            let opts = EigenOptions::with_k(k);
            for (threads, pool) in &pools {
                let load_before = load_average();
                let mut best: Option<(f64, nonrigid_spectral::eigen::EigenPairs)> = None;
                let mut reference: Option<ScipyResult> = None;
                let mut scipy_failed = false;
                // The two solvers alternate, one solve each per round, so that both sample the
                // same minutes of a machine whose speed drifts.
                for _ in 0..repeat {
                    let solve = || {
                        let t = Instant::now();
                        smallest_eigenpairs(lb, &opts).map(|p| (t.elapsed().as_secs_f64(), p))
                    };
                    let (s, p) = match pool {
                        Some(pool) => pool.install(solve),
                        None => solve(),
                    }
                    .map_err(|e| anyhow::anyhow!("{}: k = {k}: {e}", path.display()))?;
                    if best.as_ref().is_none_or(|(b, _)| s < *b) {
                        best = Some((s, p));
                    }
                    if scipy.is_ok() && !scipy_failed {
                        let limit = pool.as_ref().map(|_| *threads);
                        match run_scipy(&python, &script, &scratch.0, k, limit) {
                            Ok(r) => {
                                if reference.as_ref().is_none_or(|b| r.seconds < b.seconds) {
                                    reference = Some(r);
                                }
                            }
                            Err(why) => {
                                eprintln!("warning: {}: {why}", path.display());
                                scipy_failed = true;
                                reference = None;
                            }
                        }
                    }
                }
                let (ours_s, pairs) = best.expect("repeat is at least 1");
                let load_after = load_average();
                let scipy_s = reference.as_ref().map(|r| r.seconds);
                let diff = reference
                    .as_ref()
                    .map(|r| max_relative_difference(&pairs.values, &r.eigenvalues));
                if let Some(d) = diff {
                    if d.is_nan() || d > AGREEMENT {
                        disagreements.push(format!(
                            "{} k = {k} ({threads} threads): {d:.2e}",
                            path.display()
                        ));
                    }
                }
                let row = BenchRow {
                    mesh: path.display().to_string(),
                    vertices: n,
                    operator: kind.name().to_string(),
                    k,
                    threads: *threads,
                    nonrigid_seconds: ours_s,
                    max_residual: pairs.max_residual,
                    converged: pairs.num_converged(opts.tol),
                    scipy_seconds: scipy_s,
                    ratio: scipy_s.map(|s| s / ours_s),
                    max_rel_diff: diff,
                    load_before,
                    load_after,
                };
                let mut out = std::io::stdout().lock();
                writeln!(
                    out,
                    "{:<24} {:>8} {:<10} {:>5} {:>7} {:>11.3} {:>9} {:>7} {:>12} {:>12.2e} {:>11}",
                    row.mesh,
                    n,
                    match kind {
                        OperatorKind::Cotangent => "cotangent",
                        _ => "robust",
                    },
                    k,
                    threads,
                    ours_s,
                    fmt_opt(scipy_s, |s| format!("{s:.3}")),
                    fmt_opt(row.ratio, |r| format!("{r:.2}x")),
                    fmt_opt(diff, |d| format!("{d:.2e}")),
                    row.max_residual,
                    format!(
                        "{}/{}",
                        fmt_opt(load_before, |l| format!("{l:.2}")),
                        fmt_opt(load_after, |l| format!("{l:.2}"))
                    )
                )?;
                out.flush()?;
                rows.push(row);
            }
            if pools.len() > 1 {
                let best = best_of(&rows[first_row..]);
                println!(
                    "{:<24} {:>8} {:<10} {k:>5}   best: nonrigid {:.3} s on {}, scipy {} -> {}",
                    best.mesh,
                    n,
                    "",
                    best.nonrigid_seconds,
                    threads_word(best.nonrigid_threads),
                    match (best.scipy_seconds, best.scipy_threads) {
                        (Some(s), Some(t)) => format!("{s:.3} s on {}", threads_word(t)),
                        _ => "-".into(),
                    },
                    fmt_opt(best.ratio, |r| format!("{r:.2}x")),
                );
                best_rows.push(best);
            }
        }
    }
    if let Some(path) = &args.json {
        let report = BenchReport {
            threads: &counts,
            scipy: scipy.as_ref().ok().map(String::as_str),
            scipy_skipped: scipy.as_ref().err().map(String::as_str),
            rows: &rows,
            best: &best_rows,
        };
        nonrigid_mesh::cache::write_atomic(path, &serde_json::to_vec_pretty(&report)?)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    }
    if !disagreements.is_empty() {
        anyhow::bail!(
            "eigenvalues differ from scipy's by more than {AGREEMENT:e} relative: {}",
            disagreements.join(", ")
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::max_relative_difference;

    #[test]
    fn relative_difference_scales_each_value_and_treats_zero_absolutely() {
        // 1e-9 off at 1.0 is 1e-9 relative.
        let d = max_relative_difference(&[1.0 + 1e-9, 2.0, 4.0], &[1.0, 2.0, 4.0]);
        assert!((d - 1e-9).abs() < 1e-15, "{d}");
        // 1e-12 off at zero: both within 1e-9 x 4 of zero, so measured against 4.
        let d = max_relative_difference(&[1e-12, 1.0, 4.0], &[0.0, 1.0, 4.0]);
        assert!((d - 1e-12 / 4.0).abs() < 1e-25, "{d}");
        // A small but non-null value (1e-6 of the top) is still compared relative to itself.
        let d = max_relative_difference(&[5e-6, 4.0], &[4e-6, 4.0]);
        assert!((d - 0.2).abs() < 1e-12, "{d}");
        // One solver's zero against the other's non-null value differs completely.
        let d = max_relative_difference(&[1e-3, 4.0], &[0.0, 4.0]);
        assert!((d - 1.0).abs() < 1e-15, "{d}");
        // Identical spectra differ by nothing.
        assert_eq!(max_relative_difference(&[0.0, 3.0], &[0.0, 3.0]), 0.0);
    }
}
