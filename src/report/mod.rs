//! Figures (PNG, drawn with plotters and the DejaVu Sans font shipped in `assets/`).
//!
//! Long recordings are reduced before drawing: a time history to the minimum and
//! maximum of each pixel column (every peak stays visible, at most two points a
//! column), a phase plane to the points that fall on a new pixel.

use crate::error::{Error, Result};
use crate::sim::BeltTrajectory;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

/// Register the shipped font once; plotters built with `ab_glyph` has no system fonts.
fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_err() {
            eprintln!("warning: the shipped font did not load; figures will have no text");
        }
    });
}

pub mod belt;
pub mod driven;
pub mod html;
pub mod identify;
pub mod slider;
pub mod summary;
pub mod sweep;
pub mod validate;

/// A report folder being written: staged whole beside its target and put in place by
/// [`Folder::commit`] in one rename ([`crate::io::Staged`]), so a failed or killed run
/// leaves the previous report as it was.
pub struct Folder {
    staged: crate::io::Staged,
    files: Vec<std::path::PathBuf>,
}

impl Folder {
    /// Stage a report for `out` (before any work: an unwritable `out` fails at once).
    pub fn new(out: &Path) -> Result<Folder> {
        Ok(Folder { staged: crate::io::Staged::new(out)?, files: Vec::new() })
    }
    /// Where the report's files are written until the commit.
    pub fn dir(&self) -> &Path {
        self.staged.dir()
    }
    pub fn put(&mut self, name: &str, bytes: &[u8]) -> Result<()> {
        let p = self.dir().join(name);
        crate::io::write_atomic(&p, bytes)?;
        self.files.push(p);
        Ok(())
    }
    /// `report.md` and beside it `report.html`, the same with the figures written so far
    /// inlined (one file to mail or archive), titled by the first heading.
    pub fn put_report(&mut self, md: &str) -> Result<()> {
        self.put("report.md", md.as_bytes())?;
        let title = md.lines().find_map(|l| l.strip_prefix("# ")).unwrap_or("frictionid report");
        let page = html::page(md, self.dir(), title)?;
        self.put("report.html", page.as_bytes())
    }
    /// A file drawn into [`Folder::dir`] by its own writer.
    pub fn add(&mut self, path: std::path::PathBuf) {
        self.files.push(path);
    }
    /// Put the report in place; the paths of its files there.
    pub fn commit(self) -> Result<Vec<std::path::PathBuf>> {
        let files = self.files.iter().map(|f| self.staged.final_path(f)).collect();
        self.staged.commit()?;
        Ok(files)
    }
}

/// How a series is drawn.
#[derive(Clone, Copy)]
pub enum Style<'a> {
    Line,
    /// A line drawn dashed: a curve the data did not determine (a branch not exercised).
    Dashed,
    /// Dots: reconstructed samples against a fitted curve.
    Dots,
    /// Crosses at each point, large enough to find: events such as breakaways.
    Marks,
    /// The area between `y` and these upper values, shaded: a confidence band.
    Band(&'a [f64]),
}

/// One line (or cloud of points, or band) of a panel.
pub struct Series<'a> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub color: RGBColor,
    pub label: &'a str,
    pub style: Style<'a>,
}

impl<'a> Series<'a> {
    pub fn line(x: &'a [f64], y: &'a [f64], color: RGBColor, label: &'a str) -> Self {
        Series { x, y, color, label, style: Style::Line }
    }
    pub fn dots(x: &'a [f64], y: &'a [f64], color: RGBColor, label: &'a str) -> Self {
        Series { x, y, color, label, style: Style::Dots }
    }
    pub fn dashed(x: &'a [f64], y: &'a [f64], color: RGBColor, label: &'a str) -> Self {
        Series { x, y, color, label, style: Style::Dashed }
    }
    pub fn marks(x: &'a [f64], y: &'a [f64], color: RGBColor, label: &'a str) -> Self {
        Series { x, y, color, label, style: Style::Marks }
    }
    pub fn band(x: &'a [f64], lo: &'a [f64], hi: &'a [f64], color: RGBColor, label: &'a str) -> Self {
        Series { x, y: lo, color, label, style: Style::Band(hi) }
    }
}

/// One panel of a figure; `monotone_x` selects the per-column reduction.
pub struct Panel<'a> {
    pub title: String,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub series: Vec<Series<'a>>,
    pub monotone_x: bool,
}

/// Colours used for measured (black) and simulated (red) data, as the paper does.
pub const MEASURED: RGBColor = RGBColor(0, 0, 0);
pub const SIMULATED: RGBColor = RGBColor(200, 30, 30);
pub const FITTED: RGBColor = RGBColor(30, 80, 200);
pub const LIFTED: RGBColor = RGBColor(170, 170, 170);
/// Samples drawn for context only (a lift-off cloud), light enough not to hide the data.
pub const CONTEXT: RGBColor = RGBColor(205, 205, 205);

/// Reduce a time history to at most two points per pixel column: the extremes of the
/// column, in the order they occur.
pub fn decimate_columns(x: &[f64], y: &[f64], x0: f64, x1: f64, columns: usize) -> Vec<(f64, f64)> {
    let n = x.len().min(y.len());
    if n <= 2 * columns || !(x1 > x0) {
        return (0..n).map(|i| (x[i], y[i])).collect();
    }
    let mut out = Vec::with_capacity(2 * columns + 2);
    let col = |v: f64| (((v - x0) / (x1 - x0)) * columns as f64).floor() as i64;
    let finite = |i: usize| x[i].is_finite() && y[i].is_finite();
    let mut i = 0;
    while i < n {
        if !finite(i) {
            out.push((f64::NAN, f64::NAN));
            i += 1;
            continue;
        }
        let c = col(x[i]);
        let (mut lo, mut hi) = (i, i);
        let mut j = i;
        while j < n && finite(j) && col(x[j]) == c {
            if y[j] < y[lo] {
                lo = j;
            }
            if y[j] > y[hi] {
                hi = j;
            }
            j += 1;
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push((x[a], y[a]));
        if b != a {
            out.push((x[b], y[b]));
        }
        i = j;
    }
    out
}

/// Keep only the points of a curve that land on a pixel other than the last kept one.
pub fn decimate_pixels(
    x: &[f64],
    y: &[f64],
    bx: (f64, f64),
    by: (f64, f64),
    size: (u32, u32),
) -> Vec<(f64, f64)> {
    let px =
        |v: f64, (a, b): (f64, f64), s: u32| (((v - a) / (b - a).max(f64::MIN_POSITIVE)) * s as f64) as i64;
    let mut out = Vec::new();
    let mut last = (i64::MIN, i64::MIN);
    for i in 0..x.len().min(y.len()) {
        let p = (px(x[i], bx, size.0), px(y[i], by, size.1));
        if p != last || i + 1 == x.len() {
            out.push((x[i], y[i]));
            last = p;
        }
    }
    out
}

fn bounds(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo { 0.04 * (hi - lo) } else { lo.abs().max(1e-12) * 0.1 };
    (lo - pad, hi + pad)
}

/// Draw panels on a grid of `rows` x `cols` into a PNG at `path`, written atomically.
pub fn draw_panels(path: &Path, rows: usize, cols: usize, title: &str, panels: &[Panel]) -> Result<()> {
    draw_rows(path, (560 * cols as u32, cols), &vec![380; rows], title, panels)
}

/// Draw panels row by row, `cols` a row in `width` pixels, each row `heights[r]` pixels
/// high, into a PNG at `path`: an error trace under its overlay needs less height than
/// the overlay.
pub fn draw_rows(
    path: &Path,
    (width, cols): (u32, usize),
    heights: &[u32],
    title: &str,
    panels: &[Panel],
) -> Result<()> {
    let size = (width, heights.iter().sum::<u32>() + 40);
    render(path, size, |root| draw_to(root, cols, heights, title, panels))
}

/// Draw with `f` on a white canvas of `size` pixels into a PNG at `path`, written
/// atomically: drawn beside it under a hidden name and renamed into place, removed if
/// the drawing fails.
pub(crate) fn render(
    path: &Path,
    size: (u32, u32),
    f: impl FnOnce(&DrawingArea<BitMapBackend, plotters::coord::Shift>) -> std::result::Result<(), String>,
) -> Result<()> {
    register_font();
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp.png", std::process::id()));
    if let Some(d) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(d).map_err(|source| Error::Io { path: d.to_path_buf(), source })?;
    }
    let drawn = (|| {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        f(&root)?;
        root.present().map_err(|e| e.to_string())
    })();
    let done = drawn.and_then(|_| std::fs::rename(&tmp, path).map_err(|e| e.to_string()));
    if let Err(e) = done {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::Io { path: path.to_path_buf(), source: std::io::Error::other(e) });
    }
    Ok(())
}

fn draw_to(
    root: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    cols: usize,
    heights: &[u32],
    title: &str,
    panels: &[Panel],
) -> std::result::Result<(), String> {
    let root = root.titled(title, ("sans-serif", 22)).map_err(|e| e.to_string())?;
    let mut breaks = Vec::new();
    let mut at = 0;
    for h in &heights[..heights.len().saturating_sub(1)] {
        at += *h as i32;
        breaks.push(at);
    }
    let width = root.dim_in_pixel().0 as i32;
    let col_breaks: Vec<i32> = (1..cols).map(|c| width * c as i32 / cols as i32).collect();
    let areas: Vec<_> = root.split_by_breakpoints(&col_breaks, &breaks).into_iter().collect();
    for (area, p) in areas.iter().zip(panels) {
        draw_panel(area, p)?;
    }
    Ok(())
}

/// One panel: its key in a strip above the data (never over it), then the chart.
fn draw_panel(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    p: &Panel,
) -> std::result::Result<(), String> {
    let keyed: Vec<&Series> = p.series.iter().filter(|s| !s.label.is_empty()).collect();
    let area = if p.title.is_empty() {
        area.clone()
    } else {
        area.titled(&p.title, ("sans-serif", 16)).map_err(|e| e.to_string())?
    };
    let (key, area) = if keyed.len() > 1 {
        let rows = key_rows(&keyed, area.dim_in_pixel().0);
        area.split_vertically(6 + 18 * rows.len() as i32)
    } else {
        let (k, a) = area.split_vertically(0);
        (k, a)
    };
    if keyed.len() > 1 {
        draw_key(&key, &keyed)?;
    }
    let bx = bounds(p.series.iter().flat_map(|s| s.x.iter().copied()));
    let by = bounds(p.series.iter().flat_map(|s| {
        let upper: &[f64] = if let Style::Band(hi) = s.style { hi } else { &[] };
        s.y.iter().chain(upper).copied()
    }));
    let mut chart = ChartBuilder::on(&area)
        .margin(8)
        .x_label_area_size(36)
        .y_label_area_size(70)
        .build_cartesian_2d(bx.0..bx.1, by.0..by.1)
        .map_err(|e| e.to_string())?;
    let (fx, fy) = (ticks(bx, 6), ticks(by, 6));
    chart
        .configure_mesh()
        .x_desc(p.x_label)
        .y_desc(p.y_label)
        .label_style(("sans-serif", 12))
        .x_labels(6)
        .y_labels(6)
        .x_label_formatter(&|v| fx(*v))
        .y_label_formatter(&|v| fy(*v))
        .draw()
        .map_err(|e| e.to_string())?;
    let (w, h) = area.dim_in_pixel();
    for s in &p.series {
        let color = s.color;
        let drawn = match s.style {
            Style::Dots => {
                let pts = decimate_pixels(s.x, s.y, bx, by, (w, h));
                chart
                    .draw_series(pts.into_iter().map(|p| Circle::new(p, 1, color.mix(0.5).filled())))
                    .map(|_| ())
            }
            Style::Marks => chart
                .draw_series(
                    s.x.iter()
                        .zip(s.y)
                        .filter(|(x, y)| x.is_finite() && y.is_finite())
                        .map(|(&x, &y)| Cross::new((x, y), 4, color.stroke_width(2))),
                )
                .map(|_| ()),
            Style::Band(hi) => {
                let n = s.x.len().min(s.y.len()).min(hi.len());
                let outline: Vec<(f64, f64)> = (0..n)
                    .map(|i| (s.x[i], s.y[i]))
                    .chain((0..n).rev().map(|i| (s.x[i], hi[i])))
                    .filter(|p| p.0.is_finite() && p.1.is_finite())
                    .collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(outline, color.mix(0.25).filled())))
                    .map(|_| ())
            }
            Style::Line | Style::Dashed => {
                let pts = if p.monotone_x {
                    decimate_columns(s.x, s.y, bx.0, bx.1, w as usize)
                } else {
                    decimate_pixels(s.x, s.y, bx, by, (w, h))
                };
                // A non-finite value breaks the line (separate pieces of one series).
                let pieces: Vec<Vec<(f64, f64)>> = pts
                    .split(|p| !(p.0.is_finite() && p.1.is_finite()))
                    .filter(|r| !r.is_empty())
                    .map(|r| r.to_vec())
                    .collect();
                if matches!(s.style, Style::Dashed) {
                    chart
                        .draw_series(
                            pieces
                                .into_iter()
                                .map(|piece| DashedPathElement::new(piece, 6, 4, color.stroke_width(1))),
                        )
                        .map(|_| ())
                } else {
                    chart
                        .draw_series(
                            pieces.into_iter().map(|piece| PathElement::new(piece, color.stroke_width(1))),
                        )
                        .map(|_| ())
                }
            }
        };
        drawn.map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Pixel width of a key entry: its swatch and its label.
fn key_width(s: &Series) -> u32 {
    34 + 7 * s.label.chars().count() as u32
}

/// The key's entries in rows that fit `width` pixels.
fn key_rows<'s, 'a>(keyed: &[&'s Series<'a>], width: u32) -> Vec<Vec<&'s Series<'a>>> {
    let mut rows: Vec<Vec<&Series>> = vec![Vec::new()];
    let mut used = 70;
    for s in keyed {
        let w = key_width(s);
        if used + w > width && !rows.last().expect("a row").is_empty() {
            rows.push(Vec::new());
            used = 70;
        }
        used += w;
        rows.last_mut().expect("a row").push(s);
    }
    rows
}

/// The key: each series' swatch (its line, dots, crosses or band) and label.
fn draw_key(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    keyed: &[&Series],
) -> std::result::Result<(), String> {
    let err = |e: DrawingAreaErrorKind<_>| e.to_string();
    for (r, row) in key_rows(keyed, area.dim_in_pixel().0).iter().enumerate() {
        let y = 12 + 18 * r as i32;
        let mut x = 70;
        for s in row {
            let c = s.color;
            match s.style {
                Style::Line => {
                    area.draw(&PathElement::new(vec![(x, y), (x + 22, y)], c.stroke_width(2))).map_err(err)?
                }
                Style::Dashed => area
                    .draw(&DashedPathElement::new(vec![(x, y), (x + 22, y)], 6, 4, c.stroke_width(2)))
                    .map_err(err)?,
                Style::Dots => area.draw(&Circle::new((x + 11, y), 2, c.filled())).map_err(err)?,
                Style::Marks => area.draw(&Cross::new((x + 11, y), 4, c.stroke_width(2))).map_err(err)?,
                Style::Band(_) => area
                    .draw(&Rectangle::new([(x, y - 5), (x + 22, y + 5)], c.mix(0.25).filled()))
                    .map_err(err)?,
            }
            area.draw(&Text::new(s.label.to_string(), (x + 28, y - 7), ("sans-serif", 12))).map_err(err)?;
            x += key_width(s) as i32;
        }
    }
    Ok(())
}

/// A tick label formatter for `n` ticks over `range` that resolves it: enough decimals
/// that neighbouring ticks differ (a range of 1e-5 m about 0.3 m reads 0.300002, not
/// 0.3 three times), no more; scientific notation far from unity; 0 for zero.
pub fn ticks((lo, hi): (f64, f64), n: usize) -> impl Fn(f64) -> String {
    let step = ((hi - lo) / n.max(1) as f64).abs().max(f64::MIN_POSITIVE);
    let top = lo.abs().max(hi.abs());
    let sci = top >= 1e5 || (top < 1e-3 && top > 0.0);
    let decimals = (-step.log10()).ceil().clamp(0.0, 12.0) as usize;
    let mantissa = (top.log10().floor() - step.log10().floor()).clamp(0.0, 12.0) as usize;
    move |v: f64| {
        if v.abs() < 1e-9 * step.max(top) || v.abs() < 0.01 * step {
            "0".to_string()
        } else if sci {
            format!("{v:.mantissa$e}")
        } else {
            format!("{v:.decimals$}")
        }
    }
}

/// The figure of a simulated belt run: time histories (the paper's Fig. 10) beside the
/// phase planes (its Fig. 9) and the friction force against relative velocity. A
/// `dimensionless` run (the paper's form: lengths in L, time in 1/omega, forces in
/// k2 L) is labelled without SI units.
pub fn belt_run_figure(
    path: &Path,
    tr: &BeltTrajectory,
    v_b: f64,
    title: &str,
    dimensionless: bool,
) -> Result<()> {
    let v_rel: Vec<f64> = tr.v.iter().map(|v| v - v_b).collect();
    let t_char = neg(&tr.f);
    let l: [&str; 7] = if dimensionless {
        ["t [-]", "x [-]", "v [-]", "phi [rad]", "w [-]", "v_rel [-]", "T = -F [-]"]
    } else {
        ["t [s]", "x [m]", "v [m/s]", "phi [rad]", "w [m/s]", "v_rel [m/s]", "T = -F [N]"]
    };
    let panels = vec![
        panel("block displacement", l[0], l[1], Series::line(&tr.t, &tr.x, SIMULATED, "x"), true),
        panel("block phase plane", l[1], l[2], Series::line(&tr.x, &tr.v, SIMULATED, "v"), false),
        panel("block velocity", l[0], l[2], Series::line(&tr.t, &tr.v, SIMULATED, "v"), true),
        panel("angle-body phase plane", l[3], l[4], Series::line(&tr.phi, &tr.w, SIMULATED, "w"), false),
        panel("angle-body rotation", l[0], l[3], Series::line(&tr.t, &tr.phi, SIMULATED, "phi"), true),
        panel("friction characteristic", l[5], l[6], Series::line(&v_rel, &t_char, SIMULATED, "T"), false),
    ];
    draw_panels(path, 3, 2, title, &panels)
}

/// The figure of a driven-mass run: position, drive, phase plane, friction.
pub fn driven_run_figure(path: &Path, tr: &crate::sim::DrivenTrajectory) -> Result<()> {
    let panels = vec![
        panel("position", "t [s]", "q [m]", Series::line(&tr.t, &tr.q, SIMULATED, "q"), true),
        panel("drive force", "t [s]", "u [N]", Series::line(&tr.t, &tr.u, SIMULATED, "u"), true),
        panel("phase plane", "q [m]", "q' [m/s]", Series::line(&tr.q, &tr.qd, SIMULATED, "q'"), false),
        panel("friction", "q' [m/s]", "F_f [N]", Series::line(&tr.qd, &tr.f, SIMULATED, "F"), false),
    ];
    draw_panels(path, 2, 2, "driven-mass run", &panels)
}

pub fn panel<'a>(
    title: &str,
    x_label: &'a str,
    y_label: &'a str,
    s: Series<'a>,
    monotone_x: bool,
) -> Panel<'a> {
    Panel { title: title.into(), x_label, y_label, series: vec![s], monotone_x }
}

fn neg(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| -x).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_decimation_keeps_every_peak() {
        let n = 100_000;
        let x: Vec<f64> = (0..n).map(|i| i as f64 / n as f64).collect();
        let mut y: Vec<f64> = x.iter().map(|t| (40.0 * t).sin()).collect();
        y[54_321] = 7.0; // a one-sample spike
        let d = decimate_columns(&x, &y, 0.0, 1.0, 500);
        assert!(d.len() <= 1000);
        let max = d.iter().map(|p| p.1).fold(f64::MIN, f64::max);
        let min = d.iter().map(|p| p.1).fold(f64::MAX, f64::min);
        assert_eq!(max, 7.0);
        assert!((min + 1.0).abs() < 1e-6);
    }

    /// Tick labels tell neighbouring ticks apart and no more; zero reads 0.
    #[test]
    fn tick_labels_resolve_their_range() {
        let f = ticks((0.3, 0.30001), 6);
        let labels: Vec<String> = (0..6).map(|k| f(0.3 + 2e-6 * k as f64)).collect();
        let mut unique = labels.clone();
        unique.dedup();
        assert_eq!(unique.len(), 6, "{labels:?}");
        assert_eq!(f(0.300004), "0.300004");
        let f = ticks((-3.4e-5, 1.1e-5), 6);
        assert_eq!(f(-2e-5), "-2.0e-5");
        assert_eq!(f(-6.8e-21), "0");
        let f = ticks((-0.01, 0.026), 6);
        assert_eq!(f(0.02), "0.020");
        assert_eq!(f(0.0), "0");
        let f = ticks((0.0, 5000.0), 6);
        assert_eq!(f(2000.0), "2000");
    }
}
