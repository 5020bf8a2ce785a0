//! `nonrigid eval`: scores dissimilarity matrices against a `.cla` classification with the
//! Princeton Shape Benchmark's measures (NN, FT, ST, E, DCG, PR), prints a table like SHREC'15's
//! Table 1 and writes tables, `results.json` and charts. Wiring only; the work is in
//! `nonrigid_eval`.

use crate::error::bad_input;
use anyhow::Context;
use nonrigid_eval::report::{per_class_table, text_table};
use nonrigid_eval::{
    evaluate, write_outputs_with, Averaging, Classification, DistMatrix, EvalError, MatrixFormat,
    RowOrder,
};
use std::path::{Path, PathBuf};

/// Which matrix row is which model.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum RowOrderArg {
    /// SHREC convention: row k is the model with the k-th smallest id (numeric ids numerically).
    Id,
    /// PSB convention: rows in the order the .cla lists the models.
    Cla,
}

/// File format of the matrices.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum FormatArg {
    /// Guess from the contents (.npy magic, text, else PSB binary).
    Auto,
    /// SHREC text: N lines of N numbers.
    Text,
    /// PSB binary: N*N little-endian float32.
    Psb,
    /// NumPy .npy (float32 or float64).
    Npy,
}

/// Arguments of `nonrigid eval`.
#[derive(clap::Args)]
pub struct EvalArgs {
    /// Classification file (PSB .cla).
    #[arg(long)]
    cla: PathBuf,
    /// Dissimilarity matrices (N x N, rows are queries), one per run.
    #[arg(required = true, value_name = "RUN")]
    runs: Vec<PathBuf>,
    /// Run names, comma-separated, one per RUN (default: each file's name without extension).
    #[arg(long, value_delimiter = ',')]
    names: Vec<String>,
    /// Average over classes instead of over models (psbTable -macro).
    #[arg(long = "macro")]
    macro_avg: bool,
    /// Also print every run's per-class table.
    #[arg(long)]
    per_class: bool,
    /// Folder for table.md, table.csv, results.json, pr.svg/png and measures.svg/png.
    #[arg(long, default_value = "eval-out")]
    out: PathBuf,
    /// Row order of the matrices.
    #[arg(long, value_enum, default_value = "id")]
    row_order: RowOrderArg,
    /// Matrix file format.
    #[arg(long, value_enum, default_value = "auto")]
    format: FormatArg,
}

fn run_name(p: &Path) -> String {
    let file = p
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string());
    // Drop known matrix extensions only, so names with dots survive.
    let mut name = file.as_str();
    for ext in [".gz", ".npy", ".matrix", ".txt", ".bin", ".dat"] {
        if let Some(s) = name.strip_suffix(ext) {
            name = s;
        }
    }
    name.to_string()
}

fn wrap(e: EvalError) -> anyhow::Error {
    if e.is_bad_input() {
        bad_input(e)
    } else {
        anyhow::Error::new(e)
    }
}

/// Runs `nonrigid eval`.
pub fn run(args: EvalArgs) -> anyhow::Result<()> {
    let cla = Classification::read(&args.cla).map_err(wrap)?;
    let order = match args.row_order {
        RowOrderArg::Id => RowOrder::Id,
        RowOrderArg::Cla => RowOrder::Cla,
    };
    let format = match args.format {
        FormatArg::Auto => MatrixFormat::Auto,
        FormatArg::Text => MatrixFormat::Text,
        FormatArg::Psb => MatrixFormat::PsbBinary,
        FormatArg::Npy => MatrixFormat::Npy,
    };
    let labels = cla.labels(order);
    if !args.names.is_empty() && args.names.len() != args.runs.len() {
        return Err(bad_input(format!(
            "--names gives {} names for {} runs",
            args.names.len(),
            args.runs.len()
        )));
    }
    let avg = if args.macro_avg {
        Averaging::Macro
    } else {
        Averaging::Micro
    };
    let mut runs = Vec::with_capacity(args.runs.len());
    for (k, path) in args.runs.iter().enumerate() {
        let m = DistMatrix::read_as(path, format).map_err(wrap)?;
        m.expect_size(labels.names.len(), path).map_err(wrap)?;
        let name = args.names.get(k).cloned().unwrap_or_else(|| run_name(path));
        let mut ev = evaluate(&m, &labels.class_of, &labels.class_names);
        ev.set_model_names(&labels.names);
        runs.push((name, ev));
    }
    print!("{}", text_table(&runs, avg));
    if args.per_class {
        for (name, ev) in &runs {
            println!("\n{name}: per class (* = not averaged: 2 or fewer models, or misc)");
            print!("{}", per_class_table(ev));
        }
    }
    let files = write_outputs_with(&args.out, &runs, avg)
        .map_err(wrap)
        .with_context(|| format!("writing results to {}", args.out.display()))?;
    eprintln!("wrote {} files to {}", files.len(), args.out.display());
    Ok(())
}
