//! Tables like SHREC'15's Table 1 (run, NN, FT, ST, E, DCG to 4 decimals) as plain text,
//! Markdown and CSV, and `results.json` with every number computed.

use crate::error::{write_atomic, EvalError, Result};
use crate::measures::{Averaging, Evaluation, Measures};
use crate::plots;
use crate::pr::recalls;
use serde::Serialize;
use std::path::{Path, PathBuf};

fn cells(ev: &Evaluation, avg: Averaging) -> Vec<String> {
    let mut v: Vec<String> = match ev.average(avg) {
        Some(m) => m.as_array().iter().map(|x| format!("{x:.4}")).collect(),
        None => vec!["-".into(); 5],
    };
    v.push(
        ev.e_ceiling(avg)
            .map_or_else(|| "-".into(), |x| format!("{x:.4}")),
    );
    v
}

fn header() -> Vec<&'static str> {
    let mut h = vec!["Run"];
    h.extend(Measures::NAMES);
    h.push("E max");
    h
}

fn aligned(rows: &[Vec<String>]) -> String {
    let cols = rows.iter().map(Vec::len).max().unwrap_or(0);
    let widths: Vec<usize> = (0..cols)
        .map(|c| {
            rows.iter()
                .map(|r| r.get(c).map_or(0, |s| s.len()))
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut s = String::new();
    for r in rows {
        let line: Vec<String> = r
            .iter()
            .enumerate()
            .map(|(c, x)| {
                if c == 0 {
                    format!("{x:<w$}", w = widths[c])
                } else {
                    format!("{x:>w$}", w = widths[c])
                }
            })
            .collect();
        s.push_str(line.join("  ").trim_end());
        s.push('\n');
    }
    s
}

/// The table as aligned plain text; "E max" is the highest E the class sizes allow.
pub fn text_table(runs: &[(String, Evaluation)], avg: Averaging) -> String {
    let mut rows = vec![header().iter().map(|s| s.to_string()).collect::<Vec<_>>()];
    for (name, ev) in runs {
        let mut r = vec![name.clone()];
        r.extend(cells(ev, avg));
        rows.push(r);
    }
    aligned(&rows)
}

/// The table in Markdown.
pub fn markdown_table(runs: &[(String, Evaluation)], avg: Averaging) -> String {
    let h = header();
    let mut s = format!("| {} |\n|", h.join(" | "));
    s.push_str(&" --- |".repeat(h.len()));
    s.push('\n');
    for (name, ev) in runs {
        s.push_str(&format!(
            "| {} | {} |\n",
            name.replace('|', "\\|"),
            cells(ev, avg).join(" | ")
        ));
    }
    s
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The table as CSV (header `run,NN,FT,ST,E,DCG,E_max`; empty fields where undefined).
pub fn csv_table(runs: &[(String, Evaluation)], avg: Averaging) -> String {
    let mut s = String::from("run,NN,FT,ST,E,DCG,E_max\n");
    for (name, ev) in runs {
        let c: Vec<String> = cells(ev, avg)
            .into_iter()
            .map(|x| if x == "-" { String::new() } else { x })
            .collect();
        s.push_str(&format!("{},{}\n", csv_field(name), c.join(",")));
    }
    s
}

/// Per-class table of one run as aligned text: class, size, NN, FT, ST, E, DCG; classes not
/// averaged (too small, or `misc`) are marked with `*`.
pub fn per_class_table(ev: &Evaluation) -> String {
    let mut rows = vec![["Class", "Size", "NN", "FT", "ST", "E", "DCG"]
        .iter()
        .map(|s| s.to_string())
        .collect::<Vec<_>>()];
    for c in &ev.per_class {
        let mut r = vec![
            format!("{}{}", c.name, if c.counted { "" } else { "*" }),
            c.size.to_string(),
        ];
        match c.measures {
            Some(m) => r.extend(m.as_array().iter().map(|x| format!("{x:.4}"))),
            None => r.extend(std::iter::repeat_n("-".to_string(), 5)),
        }
        rows.push(r);
    }
    aligned(&rows)
}

#[derive(Serialize)]
struct RunJson<'a> {
    name: &'a str,
    #[serde(flatten)]
    evaluation: &'a Evaluation,
}

#[derive(Serialize)]
struct ResultsJson<'a> {
    /// Format version of this file.
    format: u32,
    recall: [f64; crate::pr::SAMPLES],
    runs: Vec<RunJson<'a>>,
}

/// `results.json`: the recall levels, then for every run every measure per model, per class,
/// the averages and the PR curves (`null` where undefined).
pub fn results_json(runs: &[(String, Evaluation)]) -> String {
    let doc = ResultsJson {
        format: 1,
        recall: recalls(),
        runs: runs
            .iter()
            .map(|(n, e)| RunJson {
                name: n,
                evaluation: e,
            })
            .collect(),
    };
    // Serialising plain structs of numbers and strings cannot fail.
    serde_json::to_string_pretty(&doc).unwrap_or_default()
}

/// Writes `table.md`, `table.csv`, `results.json`, `pr.svg`, `pr.png`, `measures.svg` and
/// `measures.png` into `dir` (created if missing), micro-averaged as SHREC'15 reports.
pub fn write_outputs(dir: &Path, runs: &[(String, Evaluation)]) -> Result<Vec<PathBuf>> {
    write_outputs_with(dir, runs, Averaging::Micro)
}

/// [`write_outputs`] with the averaging chosen; returns the files written.
pub fn write_outputs_with(
    dir: &Path,
    runs: &[(String, Evaluation)],
    avg: Averaging,
) -> Result<Vec<PathBuf>> {
    if runs.is_empty() {
        return Err(EvalError::Input("no runs to report".into()));
    }
    std::fs::create_dir_all(dir).map_err(|e| EvalError::io(dir, e))?;
    let mut written = Vec::new();
    let mut put = |name: &str, bytes: &[u8]| -> Result<()> {
        let p = dir.join(name);
        write_atomic(&p, bytes)?;
        written.push(p);
        Ok(())
    };
    put("table.md", markdown_table(runs, avg).as_bytes())?;
    put("table.csv", csv_table(runs, avg).as_bytes())?;
    put("results.json", results_json(runs).as_bytes())?;
    put("pr.svg", plots::pr_svg(runs, avg)?.as_bytes())?;
    put("measures.svg", plots::measures_svg(runs, avg)?.as_bytes())?;
    let pr_png = dir.join("pr.png");
    plots::write_pr_png(&pr_png, runs, avg)?;
    written.push(pr_png);
    let m_png = dir.join("measures.png");
    plots::write_measures_png(&m_png, runs, avg)?;
    written.push(m_png);
    Ok(written)
}
