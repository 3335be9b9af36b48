//! The report of a sweep: the bifurcation diagram (one constant) or the regime map (two),
//! the points as CSV, summary.json and report.md.

use super::identify::Written;
use super::Folder;
use crate::error::Result;
use crate::sweep::{Direction, Linear, Map, Point, Regime};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde_json::json;
use std::fmt::Write as _;
use std::path::Path;

const STICK_SLIP: RGBColor = RGBColor(200, 30, 30);
const OSCILLATION: RGBColor = RGBColor(230, 140, 20);
const SLIDING: RGBColor = RGBColor(30, 140, 60);
const OTHER: RGBColor = RGBColor(120, 120, 120);
const FAILED: RGBColor = RGBColor(0, 0, 0);

fn color(r: Option<Regime>) -> RGBColor {
    match r {
        Some(Regime::StickSlip) => STICK_SLIP,
        Some(Regime::Oscillation) => OSCILLATION,
        Some(Regime::SteadySliding) => SLIDING,
        Some(Regime::Other) => OTHER,
        None => FAILED,
    }
}

/// Write the sweep's report into `folder`; `model` names the model file mapped.
pub fn write(mut folder: Folder, map: &Map, model: &Path) -> Result<Written> {
    let name = model.display().to_string();
    folder.put("sweep.csv", csv(map).as_bytes())?;
    let summary = summary(map, &name);
    folder.put("summary.json", serde_json::to_string_pretty(&summary).expect("json").as_bytes())?;
    let figure = if map.axes.len() == 1 { "bifurcation.png" } else { "map.png" };
    let path = folder.dir().join(figure);
    draw_map(&path, map, &name)?;
    folder.add(path);
    let lines = lines(map);
    folder.put_report(&markdown(map, &name, figure, &lines))?;
    Ok(Written { files: folder.commit()?, summary, lines, warnings: Vec::new() })
}

/// The map's figure at `path`: the bifurcation diagram of one constant, the regime
/// map of two; `title` names what is mapped.
pub fn draw_map(path: &Path, map: &Map, title: &str) -> Result<()> {
    super::render(path, (1100, 900), |root| {
        if map.axes.len() == 1 {
            bifurcation(root, map, title)
        } else {
            regime_map(root, map, title)
        }
    })
}

/// The linear result at a point's values.
fn linear_at<'a>(map: &'a Map, values: &[f64]) -> Option<&'a Linear> {
    map.linear.iter().find(|l| l.values == values)
}

fn csv(map: &Map) -> String {
    let mut s = String::new();
    let names: Vec<&str> = map.axes.iter().map(|a| a.name.as_str()).collect();
    let _ = writeln!(
        s,
        "{},direction,regime,amplitude,period,multiplicity,stick_fraction,settled_after,sliding_growth,sliding_frequency,sliding_stable,error",
        names.join(",")
    );
    for p in &map.points {
        let vals: Vec<String> = p.values.iter().map(|v| crate::io::num(*v)).collect();
        let dir = match p.direction {
            Direction::Up => "up",
            Direction::Down => "down",
        };
        let (regime, a) = match &p.attractor {
            Some(a) => (a.regime.name(), Some(a)),
            None => ("failed", None),
        };
        let f = |v: Option<f64>| v.filter(|v| v.is_finite()).map(crate::io::num).unwrap_or_default();
        let lin = linear_at(map, &p.values).and_then(|l| l.steady.as_ref());
        let _ = writeln!(
            s,
            "{},{dir},{regime},{},{},{},{},{},{},{},{},{}",
            vals.join(","),
            f(a.map(|a| a.amplitude)),
            f(a.map(|a| a.period)),
            a.map(|a| a.multiplicity.to_string()).unwrap_or_default(),
            f(a.map(|a| a.stick_fraction)),
            f(a.map(|a| a.settled_after)),
            f(lin.map(|l| l.growth())),
            f(lin.map(|l| l.frequency())),
            lin.map(|l| if l.marginal() { "marginal".to_string() } else { l.stable().to_string() })
                .unwrap_or_default(),
            p.error.as_deref().unwrap_or("").replace([',', '\n'], ";"),
        );
    }
    s
}

fn summary(map: &Map, model: &str) -> serde_json::Value {
    json!({
        "schema": "frictionid.sweep/1",
        "model": model,
        "axes": map.axes,
        "coordinate": {"name": map.coordinate.0, "unit": map.coordinate.1},
        "boundaries": map.boundaries,
        "hysteresis": hysteresis(map).iter().map(|(v, u, d)| json!({"values": v, "up": u, "down": d})).collect::<Vec<_>>(),
        "points": map.points,
        "linear": map.linear,
    })
}

/// The points where the up and down sweeps end on different regimes: (values, up, down).
fn hysteresis(map: &Map) -> Vec<(Vec<f64>, &'static str, &'static str)> {
    let regime = |p: &Point| p.attractor.map_or("failed", |a| a.regime.name());
    map.points
        .iter()
        .filter(|p| p.direction == Direction::Up)
        .filter_map(|u| {
            let d = map.points.iter().find(|d| d.direction == Direction::Down && d.values == u.values)?;
            (regime(u) != regime(d)).then(|| (u.values.clone(), regime(u), regime(d)))
        })
        .collect()
}

/// The map in words, for a terminal or a report.
pub fn lines(map: &Map) -> Vec<String> {
    let mut lines = Vec::new();
    let axes: Vec<String> = map
        .axes
        .iter()
        .map(|a| {
            format!(
                "{} from {} to {} ({} points)",
                a.name,
                a.values[0],
                a.values[a.values.len() - 1],
                a.values.len()
            )
        })
        .collect();
    lines.push(format!("swept {}", axes.join(" by ")));
    for (dir, word) in [(Direction::Up, "up"), (Direction::Down, "down")] {
        let mut counts: Vec<(&str, usize)> = Vec::new();
        for p in map.points.iter().filter(|p| p.direction == dir) {
            let r = p.attractor.map_or("failed", |a| a.regime.name());
            match counts.iter_mut().find(|c| c.0 == r) {
                Some(c) => c.1 += 1,
                None => counts.push((r, 1)),
            }
        }
        let c: Vec<String> = counts.iter().map(|(r, n)| format!("{r} {n}")).collect();
        lines.push(format!("  {word}: {}", c.join(", ")));
    }
    let unit = unit_of(&map.axes[0].name);
    for b in &map.boundaries {
        let row = match (b.row, map.axes.get(1)) {
            (Some(r), Some(a)) => format!(" at {} = {}", a.name, fmt(r)),
            _ => String::new(),
        };
        lines.push(format!(
            "steady sliding turns {} {} = {}{unit}{row} (the crossing mode at {:.3} Hz)",
            if b.stable_above { "stable above" } else { "unstable above" },
            map.axes[0].name,
            fmt(b.at),
            b.frequency
        ));
    }
    if map.boundaries.is_empty() {
        let count = |f: fn(&crate::sweep::Steady) -> bool| {
            map.linear.iter().filter(|l| l.steady.as_ref().is_some_and(f)).count()
        };
        let (stable, marginal) = (count(|s| s.stable()), count(|s| s.marginal()));
        lines.push(format!(
            "steady sliding is linearly stable at {stable} of {} points{}, with no crossing between them",
            map.linear.len(),
            if marginal > 0 {
                format!(" (marginal, neither growing nor decaying, at {marginal})")
            } else {
                String::new()
            }
        ));
    }
    let h = hysteresis(map);
    if !h.is_empty() {
        lines.push(format!(
            "up and down sweeps differ (coexisting attractors) at {} of {} points",
            h.len(),
            map.linear.len()
        ));
    }
    let failed = map.points.iter().filter(|p| p.attractor.is_none()).count();
    if failed > 0 {
        lines.push(format!("{failed} point(s) failed to simulate (see sweep.csv)"));
    }
    lines
}

fn unit_of(name: &str) -> String {
    let u = match name {
        "v_b" | "V" => "m/s",
        "k" | "k1" | "k2" | "k3" => "N/m",
        "c1" | "c2" => "N s/m",
        "m" | "M" | "J" => {
            if name == "J" {
                "kg m^2"
            } else {
                "kg"
            }
        }
        "N" => "N",
        other => crate::model::unit(other.rsplit('.').next().unwrap_or(other)),
    };
    if u.is_empty() || u == "1" {
        String::new()
    } else {
        format!(" {u}")
    }
}

/// An axis label: the name with its unit in brackets.
fn label(name: &str) -> String {
    match unit_of(name).trim() {
        "" => name.to_string(),
        u => format!("{name} [{u}]"),
    }
}

fn fmt(v: f64) -> String {
    format!("{v:.6}")
}

fn markdown(map: &Map, model: &str, figure: &str, lines: &[String]) -> String {
    let mut s = format!("# Stability map of {model}\n\n![{figure}]({figure})\n\n");
    for l in lines {
        let _ = writeln!(s, "- {}", l.trim());
    }
    let (q, qu) = map.coordinate;
    let _ = writeln!(
        s,
        "\nEach point is run until its cycles repeat (to 1e-4) or its oscillation decays, starting from where \
         the neighbouring point's run ended: once up the grid and once down it. Amplitude is half the range of \
         {q} [{qu}] over the attractor's period. Steady sliding's linear stability comes from the eigenvalues of \
         the simulator's Jacobian at the sliding equilibrium; a boundary is where the largest real part crosses \
         zero, refined by bisection. The points are in `sweep.csv`, everything in `summary.json`.\n"
    );
    if let Some(n) = map.linear.iter().find_map(|l| l.steady.as_ref().and_then(|s| s.note.clone())) {
        let _ = writeln!(s, "Linearization: {n}.\n");
    }
    s
}

/// Amplitude, stick fraction and sliding's growth rate against the constant swept:
/// up-sweep points as triangles, down-sweep as circles, coloured by regime; the
/// linear boundary as a vertical line in each panel.
fn bifurcation(
    root: &DrawingArea<BitMapBackend, Shift>,
    map: &Map,
    model: &str,
) -> std::result::Result<(), String> {
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    let axis = &map.axes[0];
    let x_label = label(&axis.name);
    let root = root.titled(&format!("stability map of {model}"), ("sans-serif", 22)).map_err(e)?;
    let panels = root.split_evenly((3, 1));
    let xr = super::bounds(axis.values.iter().copied());
    let amp = |p: &Point| p.attractor.map(|a| a.amplitude);
    let stick = |p: &Point| p.attractor.map(|a| a.stick_fraction);
    let (q, qu) = map.coordinate;
    let growth: Vec<(f64, f64)> =
        map.linear.iter().filter_map(|l| Some((l.values[0], l.steady.as_ref()?.growth()))).collect();
    type Get = dyn Fn(&Point) -> Option<f64>;
    let rows: [(&str, String, &Get); 2] = [
        (
            "attractor amplitude",
            if qu == "1" { format!("{q}: amplitude") } else { format!("{q} amplitude [{qu}]") },
            &amp,
        ),
        ("stick fraction", "stick fraction".to_string(), &stick),
    ];
    for (i, (panel, (title, y_label, get))) in panels.iter().zip(rows.iter()).enumerate() {
        // The key in a column of its own, right of the data.
        let (area, key) = panel.split_horizontally(panel.dim_in_pixel().0 as i32 - KEY_WIDTH);
        if i == 0 {
            legend(&key, true)?;
        }
        let yr = super::bounds(map.points.iter().filter_map(get).chain([0.0]));
        let mut chart = axes(&area, title, &x_label, y_label, xr, yr, 80)?;
        boundary_lines(&mut chart, map, yr)?;
        if i == 0 {
            sliding_line(&mut chart, &growth, true)?;
        }
        for p in &map.points {
            let Some(y) = get(p) else { continue };
            let c = color(p.attractor.map(|a| a.regime));
            let at = (p.values[0], y);
            match p.direction {
                Direction::Up => chart.draw_series([TriangleMarker::new(at, 6, c.filled())]).map_err(e)?,
                Direction::Down => chart.draw_series([Circle::new(at, 6, c.stroke_width(2))]).map_err(e)?,
            };
        }
    }
    let (growth_area, _) = panels[2].split_horizontally(panels[2].dim_in_pixel().0 as i32 - KEY_WIDTH);
    let gr = super::bounds(growth.iter().map(|g| g.1).chain([0.0]));
    let caption = "steady sliding: growth rate of its least stable mode (max Re of the eigenvalues)";
    let mut chart = axes(&growth_area, caption, &x_label, "growth rate [1/s]", xr, gr, 80)?;
    chart
        .draw_series([PathElement::new(vec![(xr.0, 0.0), (xr.1, 0.0)], BLACK.stroke_width(1))])
        .map_err(e)?;
    boundary_lines(&mut chart, map, gr)?;
    sliding_line(&mut chart, &growth, false)?;
    Ok(())
}

type Chart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A panel's axes with their caption, labels and mesh; `y_area` the width of the y
/// labels' margin [px].
fn axes<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    caption: &str,
    x_label: &str,
    y_label: &str,
    xr: (f64, f64),
    yr: (f64, f64),
    y_area: u32,
) -> std::result::Result<Chart<'a, 'b>, String> {
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(y_area)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(e)?;
    Ok(chart)
}

/// Steady sliding along the axis, solid green where it is linearly stable, dashed red
/// where not: at its growth rates (`at_zero` false) or at amplitude zero.
fn sliding_line(chart: &mut Chart, growth: &[(f64, f64)], at_zero: bool) -> std::result::Result<(), String> {
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    let y = |g: f64| if at_zero { 0.0 } else { g };
    for w in growth.windows(2) {
        let (p, q) = ((w[0].0, y(w[0].1)), (w[1].0, y(w[1].1)));
        if w[0].1 < 0.0 && w[1].1 < 0.0 {
            chart.draw_series([PathElement::new(vec![p, q], SLIDING.stroke_width(2))]).map_err(e)?;
        } else {
            let seg = |k: f64| (p.0 + (q.0 - p.0) * k, p.1 + (q.1 - p.1) * k);
            for i in 0..4 {
                let (a, b) = (i as f64 / 4.0, (i as f64 + 0.5) / 4.0);
                chart
                    .draw_series([PathElement::new(vec![seg(a), seg(b)], STICK_SLIP.stroke_width(2))])
                    .map_err(e)?;
            }
        }
    }
    Ok(())
}

fn boundary_lines(chart: &mut Chart, map: &Map, yr: (f64, f64)) -> std::result::Result<(), String> {
    for b in &map.boundaries {
        chart
            .draw_series([PathElement::new(vec![(b.at, yr.0), (b.at, yr.1)], BLUE.stroke_width(1))])
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Width of the key's column [px].
const KEY_WIDTH: i32 = 190;

/// The key: regimes by colour, sweeps by marker, the linear boundary.
/// `sweeps`: the markers of the up and down sweeps and the boundary as a line (the
/// bifurcation diagram); else the boundary as dots (the regime map).
fn legend(area: &DrawingArea<BitMapBackend, Shift>, sweeps: bool) -> std::result::Result<(), String> {
    let x0 = 8;
    let items = [
        (STICK_SLIP, "stick-slip"),
        (OSCILLATION, "oscillation (no stick)"),
        (SLIDING, "steady sliding"),
        (OTHER, "other / not settled"),
    ];
    let style = ("sans-serif", 12).into_font();
    for (i, (c, label)) in items.iter().enumerate() {
        let y = 8 + 15 * i as i32;
        area.draw(&Rectangle::new([(x0, y), (x0 + 10, y + 10)], c.filled())).map_err(|e| e.to_string())?;
        area.draw(&Text::new(*label, (x0 + 14, y - 1), style.clone())).map_err(|e| e.to_string())?;
    }
    let y = 8 + 15 * 4;
    if !sweeps {
        area.draw(&Circle::new((x0 + 5, y + 5), 3, BLUE.filled())).map_err(|e| e.to_string())?;
        area.draw(&Text::new("sliding's stability changes", (x0 + 14, y - 1), style))
            .map_err(|e| e.to_string())?;
        return Ok(());
    }
    area.draw(&TriangleMarker::new((x0 + 5, y + 5), 5, BLACK.filled())).map_err(|e| e.to_string())?;
    area.draw(&Text::new("sweep up", (x0 + 14, y - 1), style.clone())).map_err(|e| e.to_string())?;
    let y = y + 15;
    area.draw(&Circle::new((x0 + 5, y + 5), 5, BLACK.stroke_width(2))).map_err(|e| e.to_string())?;
    area.draw(&Text::new("sweep down", (x0 + 14, y - 1), style.clone())).map_err(|e| e.to_string())?;
    let y = y + 15;
    area.draw(&PathElement::new(vec![(x0, y + 5), (x0 + 10, y + 5)], BLUE.stroke_width(1)))
        .map_err(|e| e.to_string())?;
    area.draw(&Text::new("sliding's stability changes", (x0 + 14, y - 1), style.clone()))
        .map_err(|e| e.to_string())?;
    for (c, dashed, label) in
        [(SLIDING, false, "sliding stable (linear)"), (STICK_SLIP, true, "sliding unstable")]
    {
        let y = y + if dashed { 30 } else { 15 };
        let pieces: Vec<(i32, i32)> = if dashed { vec![(0, 3), (6, 10)] } else { vec![(0, 10)] };
        for (a, b) in pieces {
            area.draw(&PathElement::new(vec![(x0 + a, y + 5), (x0 + b, y + 5)], c.stroke_width(2)))
                .map_err(|e| e.to_string())?;
        }
        area.draw(&Text::new(label, (x0 + 14, y - 1), style.clone())).map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Two constants: the regime of each cell, up sweep on the left, down on the right,
/// with the linear boundary's points.
fn regime_map(
    root: &DrawingArea<BitMapBackend, Shift>,
    map: &Map,
    model: &str,
) -> std::result::Result<(), String> {
    let e = |e: DrawingAreaErrorKind<_>| e.to_string();
    let root = root.titled(&format!("regime map of {model}"), ("sans-serif", 22)).map_err(e)?;
    let (ax, ay) = (&map.axes[0], &map.axes[1]);
    let half = |v: &[f64]| if v.len() > 1 { 0.5 * (v[1] - v[0]).abs() } else { 0.5 };
    let (hx, hy) = (half(&ax.values), half(&ay.values));
    let xr = (
        ax.values[0].min(ax.values[ax.values.len() - 1]) - hx,
        ax.values[0].max(ax.values[ax.values.len() - 1]) + hx,
    );
    let yr = (
        ay.values[0].min(ay.values[ay.values.len() - 1]) - hy,
        ay.values[0].max(ay.values[ay.values.len() - 1]) + hy,
    );
    let (maps, key) = root.split_horizontally(root.dim_in_pixel().0 as i32 - KEY_WIDTH);
    legend(&key, false)?;
    let areas = maps.split_evenly((1, 2));
    for (area, (dir, word)) in areas.iter().zip([(Direction::Up, "up"), (Direction::Down, "down")]) {
        let caption = format!("{word} the {} axis", ax.name);
        let mut chart = axes(area, &caption, &label(&ax.name), &label(&ay.name), xr, yr, 70)?;
        chart
            .draw_series(map.points.iter().filter(|p| p.direction == dir).map(|p| {
                let (x, y) = (p.values[0], p.values[1]);
                Rectangle::new(
                    [(x - hx, y - hy), (x + hx, y + hy)],
                    color(p.attractor.map(|a| a.regime)).filled(),
                )
            }))
            .map_err(e)?;
        chart
            .draw_series(
                map.boundaries.iter().filter_map(|b| Some(Circle::new((b.at, b.row?), 3, BLUE.filled()))),
            )
            .map_err(e)?;
    }
    Ok(())
}
