//! Figures (PNG, drawn with plotters and the DejaVu Sans font shipped in `assets/`).
//!
//! Long recordings are reduced before drawing: a time history to the minimum and
//! maximum of each pixel column (every peak stays visible, at most two points a
//! column), a phase plane to the points that fall on a new pixel.

use crate::error::{Error, Result};
use crate::sim::BeltTrajectory;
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

pub mod driven;
pub mod html;
pub mod identify;
pub mod slider;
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

/// One line (or cloud of points) of a panel.
pub struct Series<'a> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub color: RGBColor,
    pub label: &'a str,
    /// Draw dots instead of a line (reconstructed samples against a fitted curve).
    pub points: bool,
}

impl<'a> Series<'a> {
    pub fn line(x: &'a [f64], y: &'a [f64], color: RGBColor, label: &'a str) -> Self {
        Series { x, y, color, label, points: false }
    }
    pub fn dots(x: &'a [f64], y: &'a [f64], color: RGBColor, label: &'a str) -> Self {
        Series { x, y, color, label, points: true }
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
    let size = (560 * cols as u32, 380 * rows as u32 + 40);
    render(path, size, |root| draw_to(root, rows, cols, title, panels))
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
    rows: usize,
    cols: usize,
    title: &str,
    panels: &[Panel],
) -> std::result::Result<(), String> {
    let root = root.titled(title, ("sans-serif", 22)).map_err(|e| e.to_string())?;
    let areas = root.split_evenly((rows, cols));
    for (area, p) in areas.iter().zip(panels) {
        let bx = bounds(p.series.iter().flat_map(|s| s.x.iter().copied()));
        let by = bounds(p.series.iter().flat_map(|s| s.y.iter().copied()));
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(64)
            .build_cartesian_2d(bx.0..bx.1, by.0..by.1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(p.x_label)
            .y_desc(p.y_label)
            .label_style(("sans-serif", 12))
            .x_labels(6)
            .y_labels(6)
            .draw()
            .map_err(|e| e.to_string())?;
        let (w, h) = area.dim_in_pixel();
        for s in &p.series {
            let pts = if p.monotone_x {
                decimate_columns(s.x, s.y, bx.0, bx.1, w as usize)
            } else {
                decimate_pixels(s.x, s.y, bx, by, (w, h))
            };
            let color = s.color;
            let drawn = if s.points {
                let pts = decimate_pixels(s.x, s.y, bx, by, (w, h));
                chart.draw_series(pts.into_iter().map(|p| Circle::new(p, 1, color.mix(0.5).filled())))
            } else {
                // A non-finite value breaks the line (separate pieces of one series).
                let pieces: Vec<Vec<(f64, f64)>> = pts
                    .split(|p| !(p.0.is_finite() && p.1.is_finite()))
                    .filter(|r| !r.is_empty())
                    .map(|r| r.to_vec())
                    .collect();
                chart.draw_series(
                    pieces.into_iter().map(|piece| PathElement::new(piece, color.stroke_width(1))),
                )
            };
            drawn
                .map_err(|e| e.to_string())?
                .label(s.label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color));
        }
        if p.series.len() > 1 {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 12))
                .draw()
                .map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

/// The figure of a simulated belt run: time histories (the paper's Fig. 10) beside the
/// phase planes (its Fig. 9) and the friction force against relative velocity.
pub fn belt_run_figure(path: &Path, tr: &BeltTrajectory, v_b: f64, title: &str) -> Result<()> {
    let v_rel: Vec<f64> = tr.v.iter().map(|v| v - v_b).collect();
    let t_char = neg(&tr.f);
    let panels = vec![
        panel("block displacement", "t [s]", "x [m]", Series::line(&tr.t, &tr.x, SIMULATED, "x"), true),
        panel("block phase plane", "x [m]", "v [m/s]", Series::line(&tr.x, &tr.v, SIMULATED, "v"), false),
        panel("block velocity", "t [s]", "v [m/s]", Series::line(&tr.t, &tr.v, SIMULATED, "v"), true),
        panel(
            "angle-body phase plane",
            "phi [rad]",
            "w [m/s]",
            Series::line(&tr.phi, &tr.w, SIMULATED, "w"),
            false,
        ),
        panel(
            "angle-body rotation",
            "t [s]",
            "phi [rad]",
            Series::line(&tr.t, &tr.phi, SIMULATED, "phi"),
            true,
        ),
        panel(
            "friction characteristic",
            "v_rel [m/s]",
            "T = -F [N]",
            Series::line(&v_rel, &t_char, SIMULATED, "T"),
            false,
        ),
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
}
