//! `nonrigid robustness`: how every run's scores fall as the input degrades.
//!
//! For each `--kind` (repeatable, each with its own `--levels` list, paired in order) and each
//! level, the database is perturbed ([`crate::perturb_cmd::perturb_database`]) into
//! `OUT/levels/<kind>-<level>/db` and the track runs on it into `.../track`. Both are cached: a
//! perturbed database is reused when its `perturb.json` key (kind, level, seed and every source
//! file's bytes) matches, and all tracks share the per-mesh cache `OUT/cache`, keyed by mesh
//! content, so a rerun, or a level shared with an earlier run, costs only the evaluation. The
//! clean database is evaluated too (the `clean` column), and drawn at the level where a kind is
//! the identity (noise 0, decimate 1, ...). A run that fails at a level (a method that cannot
//! take meshes with holes, say) is recorded as failed there, with its reason, and the others
//! go on.
//!
//! Outputs: `OUT/robustness.html` (the table, then for each kind the NN, FT and DCG figures
//! against the level, one line per run, inline SVG), `robustness.md`, `robustness.csv`,
//! `robustness.json`, and `<kind>-<measure>.svg|png` for every figure.

use crate::error::bad_input;
use crate::perturb_cmd::{perturb_database, perturb_key, PerturbRecord, RECORD};
use crate::track_cmd::operator_parser;
use nonrigid_eval::plots::{lines_svg, write_lines_png, LineChart};
use nonrigid_eval::Averaging;
use nonrigid_mesh::perturb::{Perturbation, DEFAULT_HOLE_AREA};
use nonrigid_track::{OperatorPolicy, RunSelection, TrackOptions};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Arguments of `nonrigid robustness`.
#[derive(clap::Args)]
pub struct RobustnessArgs {
    /// Database folder (default: the small synthetic benchmark, generated if absent).
    #[arg(long)]
    db: Option<PathBuf>,
    /// `all` (every implemented run) or a comma-separated list of run names.
    #[arg(long, default_value = "all")]
    runs: String,
    /// Perturbation kind (see `nonrigid perturb`); repeat for several, each with its --levels.
    #[arg(long, required = true)]
    kind: Vec<String>,
    /// Comma-separated levels of the matching --kind.
    #[arg(long, required = true)]
    levels: Vec<String>,
    /// Area of each hole as a fraction of the surface (kind holes).
    #[arg(long, default_value_t = DEFAULT_HOLE_AREA)]
    hole_area: f64,
    /// Output folder.
    #[arg(long, default_value = "nonrigid-robustness")]
    out: PathBuf,
    /// Seed of every random step (perturbations and runs).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Laplace-Beltrami operator of the spectral runs: `default` (each run's own: intrinsic
    /// Delaunay for SNU, CompactBoFHKS and FVF, `auto` for the others), `auto` (cotangent, the
    /// robust intrinsic Delaunay one only where a triangle makes the cotangent one unsafe) or
    /// `intrinsic-delaunay` (the robust intrinsic Delaunay one on every mesh), for every run.
    #[arg(long, default_value = "default", value_parser = operator_parser())]
    operator: OperatorPolicy,
    /// Worker threads (default: one per core).
    #[arg(long)]
    jobs: Option<usize>,
    /// Leave meshes a perturbation made unusable out of that level's database.
    #[arg(long)]
    skip_bad: bool,
    /// No progress bars or stage lines.
    #[arg(long)]
    quiet: bool,
}

/// One run's scores at one condition, or why it has none.
#[derive(Debug, Clone, Serialize)]
struct Cell {
    nn: Option<f64>,
    ft: Option<f64>,
    dcg: Option<f64>,
    error: Option<String>,
}

/// One column of the table: the clean database or a kind at a level.
#[derive(Debug, Clone, Serialize)]
struct Condition {
    kind: String,
    level: Option<f64>,
    label: String,
    /// Scores per run name.
    cells: BTreeMap<String, Cell>,
}

fn level_name(level: f64) -> String {
    let s = format!("{level}");
    s.replace('.', "_")
}

fn parse_levels(list: &str) -> anyhow::Result<Vec<f64>> {
    list.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<f64>()
                .map_err(|_| bad_input(format!("level '{s}' is not a number")))
        })
        .collect()
}

/// Runs the track on `db`; on failure, each run alone so one run's failure costs only its cell.
fn evaluate(
    db: &Path,
    out: &Path,
    runs: &[&'static str],
    a: &RobustnessArgs,
    cache: &Path,
) -> BTreeMap<String, Cell> {
    let opts = |sel: RunSelection| TrackOptions {
        db: Some(db.to_path_buf()),
        runs: sel,
        out: out.to_path_buf(),
        jobs: a.jobs,
        quiet: a.quiet,
        skip_bad: a.skip_bad,
        cache: Some(cache.to_path_buf()),
        seed: a.seed,
        operator: a.operator,
        ..Default::default()
    };
    let cell_of = |ev: &nonrigid_eval::Evaluation| {
        let m = ev.average(Averaging::Micro);
        Cell {
            nn: m.map(|m| m.nn),
            ft: m.map(|m| m.ft),
            dcg: m.map(|m| m.dcg),
            error: None,
        }
    };
    let names: Vec<String> = runs.iter().map(|s| s.to_string()).collect();
    match nonrigid_track::run_track(&opts(RunSelection::parse(&names.join(",")))) {
        Ok(s) => s
            .runs
            .iter()
            .map(|r| (r.name.clone(), cell_of(&r.evaluation)))
            .collect(),
        Err(_) => names
            .iter()
            .map(|name| {
                let one = opts(RunSelection::parse(name));
                let cell = match nonrigid_track::run_track(&one) {
                    Ok(s) => s
                        .runs
                        .first()
                        .map(|r| cell_of(&r.evaluation))
                        .unwrap_or(Cell {
                            nn: None,
                            ft: None,
                            dcg: None,
                            error: Some("no result".into()),
                        }),
                    Err(e) => Cell {
                        nn: None,
                        ft: None,
                        dcg: None,
                        error: Some(e.to_string()),
                    },
                };
                (name.clone(), cell)
            })
            .collect(),
    }
}

/// The perturbed database of one level, reused when its record's key matches.
fn perturbed(
    db: &Path,
    dir: &Path,
    kind: &str,
    level: f64,
    a: &RobustnessArgs,
) -> anyhow::Result<PathBuf> {
    let target = dir.join("db");
    let key = perturb_key(db, kind, level, a.hole_area, a.seed)?;
    let cached = std::fs::read_to_string(target.join(RECORD))
        .ok()
        .and_then(|s| serde_json::from_str::<PerturbRecord>(&s).ok());
    let record = match cached {
        Some(r) if r.key == key => r,
        _ => {
            if target.exists() {
                std::fs::remove_dir_all(&target)
                    .map_err(|e| anyhow::anyhow!("{}: {e}", target.display()))?;
            }
            perturb_database(db, &target, kind, level, a.hole_area, a.seed)?
        }
    };
    if !record.failed.is_empty() && !a.skip_bad {
        return Err(bad_input(format!(
            "{kind} at {level}: {} meshes could not be perturbed: {} (--skip-bad leaves them out)",
            record.failed.len(),
            record.failed.join("; ")
        )));
    }
    Ok(target)
}

fn fmt(x: Option<f64>) -> String {
    x.map_or_else(|| "-".to_string(), |v| format!("{v:.3}"))
}

/// Runs `nonrigid robustness`.
pub fn run(a: RobustnessArgs) -> anyhow::Result<()> {
    if a.kind.len() != a.levels.len() {
        return Err(bad_input(format!(
            "{} --kind but {} --levels: give one list of levels per kind",
            a.kind.len(),
            a.levels.len()
        )));
    }
    let mut plan: Vec<(String, Vec<f64>)> = Vec::new();
    for (k, l) in a.kind.iter().zip(&a.levels) {
        let levels = parse_levels(l)?;
        if levels.is_empty() {
            return Err(bad_input(format!("no levels for kind {k}")));
        }
        for &x in &levels {
            Perturbation::parse(k, x, a.hole_area).map_err(bad_input)?;
        }
        plan.push((k.clone(), levels));
    }
    let runs = nonrigid_track::resolve_runs(&RunSelection::parse(&a.runs)).map_err(bad_input)?;
    let db = match &a.db {
        Some(d) => d.clone(),
        None => {
            let d = PathBuf::from(nonrigid_track::DEFAULT_DB);
            nonrigid_track::ensure_default_db(&d, &nonrigid_track::TrackProgress::new(a.quiet))
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            d
        }
    };
    std::fs::create_dir_all(&a.out).map_err(|e| anyhow::anyhow!("{}: {e}", a.out.display()))?;
    let cache = a.out.join("cache");
    let mut conditions = vec![Condition {
        kind: "clean".into(),
        level: None,
        label: "clean".into(),
        cells: evaluate(&db, &a.out.join("levels/clean/track"), &runs, &a, &cache),
    }];
    for (kind, levels) in &plan {
        for &level in levels {
            let dir = a
                .out
                .join("levels")
                .join(format!("{kind}-{}", level_name(level)));
            let pdb = perturbed(&db, &dir, kind, level, &a)?;
            if !a.quiet {
                eprintln!("robustness: {kind} at {level}");
            }
            conditions.push(Condition {
                kind: kind.clone(),
                level: Some(level),
                label: format!("{kind} {level}"),
                cells: evaluate(&pdb, &dir.join("track"), &runs, &a, &cache),
            });
        }
    }
    write_outputs(&a.out, &runs, &plan, &conditions)?;
    println!("{}", a.out.join("robustness.html").display());
    Ok(())
}

fn write_outputs(
    out: &Path,
    runs: &[&str],
    plan: &[(String, Vec<f64>)],
    conditions: &[Condition],
) -> anyhow::Result<()> {
    let mut md = String::from("| run |");
    for c in conditions {
        let _ = write!(md, " {} NN | {} FT | {} DCG |", c.label, c.label, c.label);
    }
    md.push_str("\n|---|");
    for _ in conditions {
        md.push_str("---|---|---|");
    }
    md.push('\n');
    let mut csv = String::from("run,kind,level,nn,ft,dcg,error\n");
    let mut html_rows = String::new();
    for r in runs {
        let _ = write!(md, "| {r} |");
        let _ = write!(html_rows, "<tr><th>{}</th>", nonrigid_track::report::esc(r));
        for c in conditions {
            let cell = c.cells.get(*r);
            match cell {
                Some(Cell { error: Some(e), .. }) => {
                    md.push_str(" failed | | |");
                    let _ = write!(
                        html_rows,
                        "<td colspan=3 title=\"{}\">failed</td>",
                        nonrigid_track::report::esc(e)
                    );
                }
                Some(x) => {
                    let _ = write!(md, " {} | {} | {} |", fmt(x.nn), fmt(x.ft), fmt(x.dcg));
                    let _ = write!(
                        html_rows,
                        "<td>{}</td><td>{}</td><td>{}</td>",
                        fmt(x.nn),
                        fmt(x.ft),
                        fmt(x.dcg)
                    );
                }
                None => {
                    md.push_str(" - | - | - |");
                    html_rows.push_str("<td>-</td><td>-</td><td>-</td>");
                }
            }
            if let Some(x) = cell {
                let _ = writeln!(
                    csv,
                    "{r},{},{},{},{},{},{}",
                    c.kind,
                    c.level.map_or(String::new(), |l| l.to_string()),
                    x.nn.map_or(String::new(), |v| format!("{v:.6}")),
                    x.ft.map_or(String::new(), |v| format!("{v:.6}")),
                    x.dcg.map_or(String::new(), |v| format!("{v:.6}")),
                    x.error.as_deref().unwrap_or("").replace([',', '\n'], " ")
                );
            }
        }
        md.push('\n');
        html_rows.push_str("</tr>\n");
    }
    let mut head = String::from("<tr><th rowspan=2>run</th>");
    for c in conditions {
        let _ = write!(
            head,
            "<th colspan=3>{}</th>",
            nonrigid_track::report::esc(&c.label)
        );
    }
    head.push_str("</tr>\n<tr>");
    for _ in conditions {
        head.push_str("<th>NN</th><th>FT</th><th>DCG</th>");
    }
    head.push_str("</tr>\n");
    let mut figures = String::new();
    let clean = &conditions[0];
    for (kind, _) in plan {
        let identity = Perturbation::identity_level(kind);
        for (measure, pick) in [
            ("NN", (|c: &Cell| c.nn) as fn(&Cell) -> Option<f64>),
            ("FT", |c: &Cell| c.ft),
            ("DCG", |c: &Cell| c.dcg),
        ] {
            let series: Vec<(String, Vec<(f64, f64)>)> = runs
                .iter()
                .map(|r| {
                    let mut pts: Vec<(f64, f64)> = conditions
                        .iter()
                        .filter(|c| &c.kind == kind)
                        .filter_map(|c| Some((c.level?, pick(c.cells.get(*r)?)?)))
                        .collect();
                    if let (Some(x), Some(y)) = (identity, clean.cells.get(*r).and_then(&pick)) {
                        if !pts.iter().any(|p| p.0 == x) {
                            pts.push((x, y));
                        }
                    }
                    pts.sort_by(|p, q| p.0.total_cmp(&q.0));
                    (r.to_string(), pts)
                })
                .collect();
            let chart = LineChart {
                title: format!("{measure} against {kind} level"),
                x_label: format!("{kind} level"),
                y_label: measure.to_string(),
                series,
            };
            let stem = format!("{kind}-{}", measure.to_ascii_lowercase());
            let svg = lines_svg(&chart)?;
            std::fs::write(out.join(format!("{stem}.svg")), &svg)
                .map_err(|e| anyhow::anyhow!("{}: {e}", out.join(&stem).display()))?;
            write_lines_png(&out.join(format!("{stem}.png")), &chart)?;
            let _ = writeln!(
                figures,
                "<figure>{svg}<figcaption>{measure} against the {kind} level \
                 (<a href=\"{stem}.png\">PNG</a>, <a href=\"{stem}.svg\">SVG</a>)</figcaption></figure>",
                kind = nonrigid_track::report::esc(kind)
            );
        }
    }
    let html = format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>Robustness</title>\n\
         <style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}\
         td,th{{border:1px solid #ccc;padding:3px 6px;text-align:right}}figure svg{{max-width:100%;height:auto}}</style>\n\
         </head><body><h1>Robustness of the runs to perturbed inputs</h1>\n\
         <p>NN, FT and DCG (micro averages) on the clean database and at each perturbation level \
         (see <code>nonrigid perturb</code> for the levels' meaning).</p>\n\
         <table>\n{head}{html_rows}</table>\n{figures}</body></html>\n"
    );
    let write = |name: &str, text: &str| {
        nonrigid_mesh::cache::write_atomic(&out.join(name), text.as_bytes())
            .map_err(|e| anyhow::anyhow!("{}: {e}", out.join(name).display()))
    };
    write("robustness.html", &html)?;
    write("robustness.md", &md)?;
    write("robustness.csv", &csv)?;
    write(
        "robustness.json",
        &serde_json::to_string_pretty(conditions)?,
    )?;
    Ok(())
}
