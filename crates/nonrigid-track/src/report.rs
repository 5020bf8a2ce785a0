//! `report.html`: one self-contained page (inline CSS and SVG, no external assets) laid out like
//! the SHREC'15 paper's results section: Table 1 with our numbers and, beside them, the paper's
//! (on the paper's own 1,200-mesh database, labelled as such), Figure 8 (grouped columns of the
//! five measures for the best run of each group), Figure 9 (precision-recall curves of the same
//! runs), per-class results, and the time per run and per stage.
//!
//! "Best run of a group" is the run with the highest mean of NN, FT, ST, E and DCG (the paper
//! does not say how it picked them).
//! `timings.json` beside the page holds the same times for machines.

use crate::error::{Result, TrackError};
use crate::runner::{RunSummary, TrackSummary};
use nonrigid_eval::{Averaging, Evaluation, Measures};
use nonrigid_methods::registry;
use std::fmt::Write as _;

/// Escapes text for HTML.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn f4(x: Option<f64>) -> String {
    x.map_or_else(|| "&ndash;".to_string(), |v| format!("{v:.4}"))
}

/// Mean of the five micro-averaged measures (the "best run" score).
fn score(ev: &Evaluation) -> f64 {
    ev.micro.map_or(f64::NEG_INFINITY, |m| {
        m.as_array().iter().sum::<f64>() / 5.0
    })
}

/// The best run of each group (participant; each baseline is its own group), in run order.
pub fn best_per_group(runs: &[RunSummary]) -> Vec<&RunSummary> {
    let mut best: Vec<&RunSummary> = Vec::new();
    for r in runs {
        let group = |x: &RunSummary| {
            if x.info.participant == "baseline" {
                x.name.clone()
            } else {
                x.info.participant.to_string()
            }
        };
        match best.iter_mut().find(|b| group(b) == group(r)) {
            Some(b) => {
                if score(&r.evaluation) > score(&b.evaluation) {
                    *b = r;
                }
            }
            None => best.push(r),
        }
    }
    best
}

/// An SVG document as an inline element: the XML prologue and any doctype dropped.
fn inline_svg(doc: &str) -> String {
    match doc.find("<svg") {
        Some(i) => doc[i..].to_string(),
        None => doc.to_string(),
    }
}

const STYLE: &str = "body{font-family:sans-serif;margin:2em;max-width:1200px;color:#222}\
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}\
th,td{border:1px solid #bbb;padding:3px 6px;text-align:right}\
th{background:#eee}td.l,th.l{text-align:left}\
td.paper{color:#666;background:#f7f7f7}.note{color:#555;font-size:0.9em}\
figure{margin:1em 0}figcaption{font-size:0.9em;color:#444}svg{max-width:100%;height:auto}\
pre{background:#f7f7f7;padding:0.5em;overflow-x:auto}";

fn table1(s: &TrackSummary, out: &mut String) {
    let _ = write!(
        out,
        "<h2>Table 1: retrieval performance of all runs</h2>\
<p class=\"note\">Ours: micro averages over the {} models of this database ({}). \
The paper's: the figures of SHREC'15 Table 1 (Lian et al. 2015), on <b>the paper's own \
1,200-mesh database</b>, shown for reference only; they are not comparable number for number. \
E max is the highest E the class sizes allow.</p>\
<table><tr><th class=\"l\" rowspan=\"2\">Run</th><th class=\"l\" rowspan=\"2\">Participant</th>\
<th rowspan=\"2\">Section</th><th colspan=\"6\">Ours (this database)</th>\
<th colspan=\"5\">The paper's (its database)</th></tr><tr>",
        s.dataset.len(),
        esc(&s.db.display().to_string())
    );
    for n in Measures::NAMES {
        let _ = write!(out, "<th>{n}</th>");
    }
    out.push_str("<th>E max</th>");
    for n in Measures::NAMES {
        let _ = write!(out, "<th>{n}</th>");
    }
    out.push_str("</tr>\n");
    for info in registry::all_runs() {
        let ours = s.runs.iter().find(|r| r.name == info.name);
        let _ = write!(
            out,
            "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td>",
            esc(info.name),
            esc(info.participant),
            esc(info.section)
        );
        match ours {
            Some(r) => {
                let m = r.evaluation.micro.map(|m| m.as_array());
                for k in 0..5 {
                    let _ = write!(out, "<td>{}</td>", f4(m.map(|a| a[k])));
                }
                let _ = write!(out, "<td>{}</td>", f4(r.evaluation.e_ceiling_micro));
            }
            None => {
                let why = if registry::is_implemented(info.name) {
                    "not selected"
                } else {
                    "not implemented yet"
                };
                let _ = write!(out, "<td class=\"l note\" colspan=\"6\">{why}</td>");
            }
        }
        for k in 0..5 {
            let _ = write!(
                out,
                "<td class=\"paper\">{}</td>",
                f4(info.paper.map(|p| p[k]))
            );
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</table>\n");
}

fn figures(s: &TrackSummary, out: &mut String) -> Result<()> {
    let best: Vec<(String, Evaluation)> = best_per_group(&s.runs)
        .iter()
        .map(|r| (r.name.clone(), r.evaluation.clone()))
        .collect();
    if best.is_empty() {
        return Ok(());
    }
    let names: Vec<&str> = best.iter().map(|(n, _)| n.as_str()).collect();
    let bars = nonrigid_eval::plots::measures_svg(&best, Averaging::Micro)?;
    let pr = nonrigid_eval::plots::pr_svg(&best, Averaging::Micro)?;
    let _ = writeln!(
        out,
        "<h2>Figure 8: best run of each group, five measures</h2><figure>{}\
<figcaption>Column charts of NN, FT, ST, E and DCG of the best run of each group ({}), \
micro-averaged on this database.</figcaption></figure>\
<h2>Figure 9: precision-recall curves of the best runs</h2><figure>{}\
<figcaption>Precision at recall 0.05, ..., 1.00, averaged over all queries.</figcaption></figure>",
        inline_svg(&bars),
        esc(&names.join(", ")),
        inline_svg(&pr)
    );
    Ok(())
}

fn per_class(s: &TrackSummary, out: &mut String) {
    out.push_str(
        "<h2>Per-class results</h2><p class=\"note\">First tier (FT) of every run per class; \
hover a cell for all five measures. Classes marked * are too small (or <code>misc</code>) and \
not averaged.</p><table><tr><th class=\"l\">Class</th><th>Size</th>",
    );
    for r in &s.runs {
        let _ = write!(out, "<th>{}</th>", esc(&r.name));
    }
    out.push_str("</tr>\n");
    for (c, name) in s.dataset.class_names.iter().enumerate() {
        let first = s.runs.first().and_then(|r| r.evaluation.per_class.get(c));
        let size = first.map_or(0, |x| x.size);
        let counted = first.is_none_or(|x| x.counted);
        let _ = write!(
            out,
            "<tr><td class=\"l\">{}{}</td><td>{size}</td>",
            esc(name),
            if counted { "" } else { "*" }
        );
        for r in &s.runs {
            let m = r.evaluation.per_class.get(c).and_then(|x| x.measures);
            let title = m.map_or(String::new(), |m| {
                let a = m.as_array();
                format!(
                    "NN {:.4}, FT {:.4}, ST {:.4}, E {:.4}, DCG {:.4}",
                    a[0], a[1], a[2], a[3], a[4]
                )
            });
            let _ = write!(
                out,
                "<td title=\"{}\">{}</td>",
                esc(&title),
                f4(m.map(|m| m.ft))
            );
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</table>\n");
    for r in &s.runs {
        let _ = writeln!(
            out,
            "<details><summary>{}: all measures per class</summary><pre>{}</pre></details>",
            esc(&r.name),
            esc(&nonrigid_eval::report::per_class_table(&r.evaluation))
        );
    }
}

fn timings(s: &TrackSummary, out: &mut String) {
    let _ = writeln!(
        out,
        "<h2>Time per run and per stage</h2><p class=\"note\">Whole track: {:.1} s on {} \
threads. Per-mesh cache: {} entries reused, {} computed. Runs of one family share its \
computation; its time is shown on each of them.</p>\
<table><tr><th class=\"l\">Run</th><th class=\"l\">Family</th><th>Family s</th>\
<th>Matrix s</th><th class=\"l\">Parameters</th></tr>",
        s.seconds, s.threads, s.cache_hits, s.cache_misses
    );
    for r in &s.runs {
        let _ = writeln!(
            out,
            "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{:.2}</td><td>{:.3}</td>\
<td class=\"l\">{}</td></tr>",
            esc(&r.name),
            esc(&r.family),
            r.family_seconds,
            r.matrix_seconds,
            esc(&r.params)
        );
    }
    out.push_str(
        "</table><table><tr><th class=\"l\">Family</th><th class=\"l\">Stage</th><th>Steps</th>\
<th>Seconds</th><th>Cache reused</th><th>Cache computed</th></tr>\n",
    );
    for t in &s.stages {
        let _ = writeln!(
            out,
            "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td>{:.3}</td>\
<td>{}</td><td>{}</td></tr>",
            esc(&t.family),
            esc(&t.stage),
            t.steps,
            t.seconds,
            t.cache_hits,
            t.cache_misses
        );
    }
    out.push_str("</table>\n");
}

fn notes(s: &TrackSummary, out: &mut String) {
    if !s.skipped.is_empty() {
        out.push_str(
            "<h2>Meshes left out</h2><p class=\"note\">These meshes could not be used and were \
left out of the database and of their classes (<code>--skip-bad</code>).</p><table>\
<tr><th class=\"l\">Model</th><th class=\"l\">Class</th><th class=\"l\">File</th>\
<th class=\"l\">Reason</th></tr>\n",
        );
        for b in &s.skipped {
            let _ = writeln!(
                out,
                "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td>\
<td class=\"l\">{}</td></tr>",
                esc(&b.name),
                esc(&b.class),
                esc(&b.path.display().to_string()),
                esc(&b.reason)
            );
        }
        out.push_str("</table>\n");
    }
    let run_notes: Vec<(&str, &String)> = s
        .runs
        .iter()
        .flat_map(|r| r.notes.iter().map(move |n| (r.name.as_str(), n)))
        .collect();
    if !run_notes.is_empty() {
        out.push_str("<h2>Notes from the runs</h2><ul>");
        for (r, n) in run_notes {
            let _ = write!(out, "<li><b>{}</b>: {}</li>", esc(r), esc(n));
        }
        out.push_str("</ul>\n");
    }
    if !s.warnings.is_empty() {
        let _ = write!(
            out,
            "<details><summary>{} warning(s) about the database</summary><ul>",
            s.warnings.len()
        );
        for w in &s.warnings {
            let _ = write!(out, "<li>{}</li>", esc(w));
        }
        out.push_str("</ul></details>\n");
    }
}

/// The report page as a string.
pub fn render(s: &TrackSummary) -> Result<String> {
    let mut out = String::new();
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
<title>nonrigid track report</title><style>{STYLE}</style></head><body>\
<h1>SHREC'15 non-rigid track: our runs</h1>\
<p>Database <code>{}</code>: {} models in {} classes. {} run(s) computed. \
Matrices: <code>&lt;run&gt;.matrix</code> (SHREC text) beside this page.</p>\n",
        esc(&s.db.display().to_string()),
        s.dataset.len(),
        s.dataset.class_names.len(),
        s.runs.len()
    );
    table1(s, &mut out);
    figures(s, &mut out)?;
    per_class(s, &mut out);
    timings(s, &mut out);
    notes(s, &mut out);
    out.push_str("</body></html>\n");
    Ok(out)
}

/// Writes `report.html` and `timings.json` into the summary's output folder (atomically).
pub fn write_report(s: &TrackSummary) -> Result<()> {
    let html = render(s)?;
    let p = s.out.join("report.html");
    nonrigid_mesh::cache::write_atomic(&p, html.as_bytes()).map_err(|e| TrackError::io(&p, e))?;
    let t = serde_json::json!({
        "seconds": s.seconds,
        "threads": s.threads,
        "cache_hits": s.cache_hits,
        "cache_misses": s.cache_misses,
        "runs": s.runs,
        "stages": s.stages,
        "skipped": s.skipped,
    });
    let p = s.out.join("timings.json");
    let bytes = serde_json::to_vec_pretty(&t).unwrap_or_default();
    nonrigid_mesh::cache::write_atomic(&p, &bytes).map_err(|e| TrackError::io(&p, e))?;
    Ok(())
}
