//! Charts like SHREC'15's (Lian et al., 3DOR 2015): Figure 9, the precision-recall curves of all
//! runs on one chart, and Figure 8, the five measures as grouped columns. Drawn with `plotters`
//! to SVG (a string, for inlining into an HTML report, or a file) and PNG.
//!
//! Text needs no system font: Noto Sans Regular (Apache-2.0), shipped as bytes by the
//! `ttf-noto-sans` crate, is registered with plotters' `ab_glyph` backend as `sans-serif` before
//! the first chart is drawn, so SVG layout and PNG glyphs come from the same embedded face.

use crate::error::{EvalError, Result};
use crate::measures::{Averaging, Evaluation, Measures};
use crate::pr::recalls;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// Chart size in pixels (width, height).
pub const SIZE: (u32, u32) = (1000, 600);
const FONT: &str = "sans-serif";

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType font; a failure would leave text undrawn, which the
        // backend then reports as an error for the chart.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, ttf_noto_sans::REGULAR);
    });
}

fn plot_err(path: &Path, e: impl std::fmt::Display) -> EvalError {
    EvalError::Plot {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

fn color(i: usize) -> RGBColor {
    // Distinct, print-safe colours first (Okabe-Ito), then the 99-colour palette.
    const BASE: [RGBColor; 8] = [
        RGBColor(0, 114, 178),
        RGBColor(213, 94, 0),
        RGBColor(0, 158, 115),
        RGBColor(204, 121, 167),
        RGBColor(230, 159, 0),
        RGBColor(86, 180, 233),
        RGBColor(0, 0, 0),
        RGBColor(240, 228, 66),
    ];
    if i < BASE.len() {
        BASE[i]
    } else {
        let c = Palette99::pick(i - BASE.len()).to_rgba();
        RGBColor(c.0, c.1, c.2)
    }
}

type DrawResult = std::result::Result<(), Box<dyn std::error::Error>>;

/// Splits off a legend panel on the right (sized to the longest run name) and draws one swatch
/// and name per run in it; returns the area left for the chart. A separate panel keeps the
/// legend off the data however many runs there are.
fn legend_panel<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    names: &[&str],
) -> std::result::Result<DrawingArea<DB, Shift>, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let longest = names.iter().map(|n| n.chars().count()).max().unwrap_or(0) as u32;
    let width = (longest * 8 + 50).clamp(110, 320);
    let (w, _) = root.dim_in_pixel();
    let (chart, legend) = root.split_horizontally(w.saturating_sub(width));
    let style = TextStyle::from((FONT, 14).into_font());
    for (i, name) in names.iter().enumerate() {
        let y = 60 + 22 * i as i32;
        legend.draw(&Rectangle::new(
            [(4, y - 6), (20, y + 6)],
            color(i).filled(),
        ))?;
        legend.draw(&Text::new(name.to_string(), (28, y - 8), style.clone()))?;
    }
    Ok(chart)
}

fn names_of(runs: &[(String, Evaluation)]) -> Vec<&str> {
    runs.iter().map(|(n, _)| n.as_str()).collect()
}

/// A line chart: its title, axis names and one named polyline per series.
#[derive(Debug, Clone, PartialEq)]
pub struct LineChart {
    /// Title above the chart.
    pub title: String,
    /// Name of the x axis.
    pub x_label: String,
    /// Name of the y axis.
    pub y_label: String,
    /// `(name, points)` per series; points are drawn in the order given.
    pub series: Vec<(String, Vec<(f64, f64)>)>,
}

fn draw_lines<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, c: &LineChart) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let names: Vec<&str> = c.series.iter().map(|(n, _)| n.as_str()).collect();
    let area = legend_panel(root, &names)?;
    let xs = c.series.iter().flat_map(|(_, p)| p.iter().map(|q| q.0));
    let (mut x0, mut x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    if !(x0.is_finite() && x1.is_finite()) {
        (x0, x1) = (0.0, 1.0);
    }
    if x1 - x0 <= 0.0 {
        (x0, x1) = (x0 - 0.5, x1 + 0.5);
    }
    let pad = 0.04 * (x1 - x0);
    let mut chart = ChartBuilder::on(&area)
        .caption(&c.title, (FONT, 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(55)
        .build_cartesian_2d((x0 - pad)..(x1 + pad), 0.0f64..1.05f64)?;
    chart
        .configure_mesh()
        .x_desc(c.x_label.as_str())
        .y_desc(c.y_label.as_str())
        .light_line_style(RGBColor(235, 235, 235))
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .draw()?;
    for (i, (_, pts)) in c.series.iter().enumerate() {
        let col = color(i);
        chart.draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))?;
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, col.filled())))?;
    }
    root.present()?;
    Ok(())
}

/// A line chart (scores in [0, 1] against any x) as an SVG document.
pub fn lines_svg(chart: &LineChart) -> Result<String> {
    svg_with(|root| draw_lines(root, chart))
}

/// Writes a line chart as a PNG file.
pub fn write_lines_png(path: &Path, chart: &LineChart) -> Result<()> {
    png_with(path, |root| draw_lines(root, chart))
}

fn draw_pr<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    runs: &[(String, Evaluation)],
    avg: Averaging,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let area = legend_panel(root, &names_of(runs))?;
    let title = match avg {
        Averaging::Micro => "Precision-recall (micro average)",
        Averaging::Macro => "Precision-recall (macro average)",
    };
    let mut chart = ChartBuilder::on(&area)
        .caption(title, (FONT, 24))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0f64..1.0f64, 0.0f64..1.05f64)?;
    chart
        .configure_mesh()
        .x_desc("Recall")
        .y_desc("Precision")
        .light_line_style(RGBColor(235, 235, 235))
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .draw()?;
    let r = recalls();
    for (i, (_, ev)) in runs.iter().enumerate() {
        let c = color(i);
        let pts: Vec<(f64, f64)> = r
            .iter()
            .zip(ev.pr(avg))
            .filter_map(|(&x, y)| y.map(|y| (x, y)))
            .collect();
        chart.draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))?;
        // Past the 8 base colours, the marker shape tells runs apart.
        match (i / 8) % 3 {
            0 => chart.draw_series(pts.into_iter().map(|p| Circle::new(p, 3, c.filled())))?,
            1 => chart.draw_series(
                pts.into_iter()
                    .map(|p| TriangleMarker::new(p, 5, c.filled())),
            )?,
            _ => chart.draw_series(pts.into_iter().map(|p| Cross::new(p, 4, c.stroke_width(2))))?,
        };
    }
    root.present()?;
    Ok(())
}

fn draw_measures<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    runs: &[(String, Evaluation)],
    avg: Averaging,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let area = legend_panel(root, &names_of(runs))?;
    let title = match avg {
        Averaging::Micro => "Retrieval measures (micro average)",
        Averaging::Macro => "Retrieval measures (macro average)",
    };
    let groups = Measures::NAMES.len();
    let mut chart = ChartBuilder::on(&area)
        .caption(title, (FONT, 24))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0f64..groups as f64, 0.0f64..1.05f64)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .disable_x_axis()
        .y_desc("Score")
        .light_line_style(RGBColor(235, 235, 235))
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17))
        .draw()?;
    let k = runs.len().max(1) as f64;
    let bar = 0.8 / k;
    for (i, (_, ev)) in runs.iter().enumerate() {
        let c = color(i);
        let vals = ev.average(avg).map(|m| m.as_array()).unwrap_or([0.0; 5]);
        chart.draw_series(vals.iter().enumerate().map(|(g, &v)| {
            let x0 = g as f64 + 0.1 + i as f64 * bar;
            Rectangle::new([(x0, 0.0), (x0 + bar * 0.92, v)], c.filled())
        }))?;
    }
    // Group names under the columns, placed in pixels (a float axis has no category ticks).
    let style =
        TextStyle::from((FONT, 17).into_font()).pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Top,
        ));
    for (g, name) in Measures::NAMES.iter().enumerate() {
        let (px, py) = chart.backend_coord(&(g as f64 + 0.5, 0.0));
        area.draw(&Text::new(name.to_string(), (px, py + 8), style.clone()))?;
    }
    root.present()?;
    Ok(())
}

fn svg_with(f: impl Fn(&DrawingArea<SVGBackend<'_>, Shift>) -> DrawResult) -> Result<String> {
    register_font();
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, SIZE).into_drawing_area();
        f(&root).map_err(|e| plot_err(Path::new("<svg>"), e))?;
    }
    Ok(s)
}

fn png_with(
    path: &Path,
    f: impl Fn(&DrawingArea<BitMapBackend<'_>, Shift>) -> DrawResult,
) -> Result<()> {
    register_font();
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    // Render next to the target, then rename, so a reader never sees half a PNG.
    let tmp = tempfile::Builder::new()
        .suffix(".png")
        .tempfile_in(&dir)
        .map_err(|e| EvalError::io(&dir, e))?;
    {
        let root = BitMapBackend::new(tmp.path(), SIZE).into_drawing_area();
        f(&root).map_err(|e| plot_err(path, e))?;
    }
    tmp.persist(path)
        .map_err(|e| EvalError::io(path, e.error))?;
    crate::error::readable(path)
}

/// The precision-recall chart of all runs (like SHREC'15 Figure 9) as an SVG document.
pub fn pr_svg(runs: &[(String, Evaluation)], avg: Averaging) -> Result<String> {
    svg_with(|root| draw_pr(root, runs, avg))
}

/// The grouped-column chart of NN, FT, ST, E, DCG (like SHREC'15 Figure 8) as an SVG document.
pub fn measures_svg(runs: &[(String, Evaluation)], avg: Averaging) -> Result<String> {
    svg_with(|root| draw_measures(root, runs, avg))
}

/// Writes the precision-recall chart as a PNG file.
pub fn write_pr_png(path: &Path, runs: &[(String, Evaluation)], avg: Averaging) -> Result<()> {
    png_with(path, |root| draw_pr(root, runs, avg))
}

/// Writes the grouped-column chart as a PNG file.
pub fn write_measures_png(
    path: &Path,
    runs: &[(String, Evaluation)],
    avg: Averaging,
) -> Result<()> {
    png_with(path, |root| draw_measures(root, runs, avg))
}
