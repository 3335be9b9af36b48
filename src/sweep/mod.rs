//! Stability maps: where a model stick-slips, oscillates or slides steadily, over one
//! or two of its constants (or the belt or drive speed).
//!
//! At each point of the grid the long-time behaviour is found by simulation
//! ([`attractor::settle`]: the run goes on until its cycles repeat or decay), starting
//! from where the neighbouring point's run ended, once up the grid and once down it, so
//! that coexisting attractors show as two branches (hysteresis). Beside it, the linear
//! stability of steady sliding ([`linear`]) and the parameter values where it changes
//! ([`Boundary`], refined by bisection). The up and down runs of each row are
//! independent and run in parallel.

pub mod attractor;
pub mod belt;
pub mod linear;
pub mod slider;

pub use attractor::{Attractor, Regime, Settle};
pub use linear::Steady;

use crate::error::SimError;
use crate::sim::hybrid::{self, End, Grid, HybridSystem, Observer};
use crate::sim::Settings;
use rayon::prelude::*;

/// One axis of the grid: a constant's name and its values.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Axis {
    pub name: String,
    pub values: Vec<f64>,
}

impl Axis {
    /// `name=lo:hi:n`: `n` values evenly from `lo` to `hi` (both included).
    pub fn parse(spec: &str) -> Result<Axis, String> {
        let bad = || format!("--vary `{spec}`: expected NAME=LO:HI:N, for example v_b=0.01:0.5:60");
        let (name, range) = spec.split_once('=').ok_or_else(bad)?;
        let parts: Vec<&str> = range.split(':').collect();
        let [lo, hi, n] = parts.as_slice() else { return Err(bad()) };
        let num = |s: &str, what: &str| {
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("--vary `{spec}`: {what} `{s}` is not a number"))
        };
        let (lo, hi) = (num(lo, "LO")?, num(hi, "HI")?);
        let n: usize = n.trim().parse().map_err(|_| format!("--vary `{spec}`: N `{n}` is not a count"))?;
        if !(2..=100_000).contains(&n) || lo == hi {
            return Err(format!(
                "--vary `{spec}`: at least 2 points (at most 100000) between two different values"
            ));
        }
        let name = name.trim().to_string();
        if name.is_empty() {
            return Err(bad());
        }
        let values = (0..n)
            .map(|i| if i + 1 == n { hi } else { lo + (hi - lo) * i as f64 / (n - 1) as f64 })
            .collect();
        Ok(Axis { name, values })
    }
}

/// A run's samples for [`attractor::settle`]: the section coordinate q and its rate
/// on a uniform grid, and the stick intervals.
#[derive(Clone, Debug, Default)]
pub struct Trace {
    pub t: Vec<f64>,
    pub q: Vec<f64>,
    pub q_rate: Vec<f64>,
    pub stuck: Vec<(f64, f64)>,
}

/// Records a run for [`Trace`]: q and q' from `section`, stick from `stuck`.
struct Recorder<F, G> {
    trace: Trace,
    stuck_since: Option<f64>,
    section: F,
    stuck: G,
}

impl<const N: usize, M, F: Fn(&[f64; N]) -> (f64, f64), G: Fn(&M) -> bool> Observer<N, M> for Recorder<F, G> {
    fn sample(&mut self, x: &[f64; N], _: &M) {
        let (q, rate) = (self.section)(x);
        self.trace.t.push(x[0]);
        self.trace.q.push(q);
        self.trace.q_rate.push(rate);
    }
    fn switched(&mut self, x: &[f64; N], from: &M, to: &M) {
        match ((self.stuck)(from), (self.stuck)(to)) {
            (false, true) => self.stuck_since = Some(x[0]),
            (true, false) => {
                if let Some(s) = self.stuck_since.take() {
                    self.trace.stuck.push((s, x[0]));
                }
            }
            _ => {}
        }
    }
}

/// Run `sys` on from `x` in `mode` (its initial mode if none) for `duration`, sampled
/// every `dt`: the trace of q and q' (`section` of the state) with the stick intervals
/// (`stuck` tells a stick mode), and where the run ended.
fn record<const N: usize, S: HybridSystem<N>>(
    sys: &S,
    (mut x, mode): ([f64; N], Option<S::Mode>),
    duration: f64,
    dt: f64,
    settings: &Settings,
    section: impl Fn(&[f64; N]) -> (f64, f64),
    stuck: impl Fn(&S::Mode) -> bool,
) -> Result<(Trace, End<N, S::Mode>), SimError> {
    let mode = mode.unwrap_or_else(|| sys.initial_mode(&mut x));
    let t0 = x[0];
    let stuck_since = stuck(&mode).then_some(t0);
    let mut rec = Recorder { trace: Trace::default(), stuck_since, section, stuck };
    let end = hybrid::resume(sys, x, Some(mode), t0 + duration, Some(Grid { t0, dt }), settings, &mut rec)?;
    if let Some(s) = rec.stuck_since {
        rec.trace.stuck.push((s, end.x[0]));
    }
    Ok((rec.trace, end))
}

/// A rig at one operating point, as a sweep varies it.
pub trait Rig: Clone + Send + Sync {
    /// Where a run ended (state and mode), so that the next run goes on exactly there.
    type State: Clone + Send;
    /// Set the constant `name` (as in model files, or the rig's speed) to `value`.
    fn set(&mut self, name: &str, value: f64) -> Result<(), String>;
    /// The start of a sweep's first point.
    fn start(&self) -> Self::State;
    /// Where another point's run ended, as the start of this one.
    fn carry(&self, end: &Self::State) -> Self::State;
    /// Run on from `from` for `duration`.
    fn run(&self, from: &Self::State, duration: f64) -> Result<(Trace, Self::State), SimError>;
    /// The slowest natural period [s]: the unit of a run's first chunk.
    fn time_scale(&self) -> f64;
    /// A scale of q (against which a decayed amplitude counts as zero).
    fn q_scale(&self) -> f64;
    /// The name and unit of q.
    fn coordinate(&self) -> (&'static str, &'static str);
    /// Steady sliding and its linear stability.
    fn steady(&self) -> Result<Steady, String>;
}

/// Up or down the grid.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    Up,
    Down,
}

/// One point of one sweep.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Point {
    /// The axes' values, in the order of the axes.
    pub values: Vec<f64>,
    pub direction: Direction,
    pub attractor: Option<Attractor>,
    /// Why there is no attractor (the simulation failed).
    pub error: Option<String>,
}

/// Where steady sliding changes stability along the first axis (at a value of the
/// second, if any): the value, the frequency of the mode that crosses, and on which
/// side sliding is stable.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Boundary {
    pub row: Option<f64>,
    pub at: f64,
    pub frequency: f64,
    pub stable_above: bool,
}

/// The linear stability at one grid point.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Linear {
    pub values: Vec<f64>,
    pub steady: Option<Steady>,
    pub error: Option<String>,
}

/// A sweep's result.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Map {
    pub axes: Vec<Axis>,
    /// Name and unit of the amplitude's coordinate.
    pub coordinate: (&'static str, &'static str),
    pub points: Vec<Point>,
    pub linear: Vec<Linear>,
    pub boundaries: Vec<Boundary>,
}

/// Map `rig` over `axes` (one or two): every point up and down the first axis, each
/// row of the second in turn; `progress` is told the points done and their count.
pub fn sweep<R: Rig>(
    rig: &R,
    axes: &[Axis],
    how: &Settle,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Map, String> {
    if axes.is_empty() || axes.len() > 2 {
        return Err("a sweep varies one or two constants".into());
    }
    if axes.len() == 2 && axes[0].name == axes[1].name {
        return Err(format!("`{}` is varied twice", axes[0].name));
    }
    for a in axes {
        rig.clone().set(&a.name, a.values[0]).map_err(|e| format!("--vary {}: {e}", a.name))?;
    }
    let rows: Vec<Option<f64>> = match axes.get(1) {
        Some(a) => a.values.iter().map(|&v| Some(v)).collect(),
        None => vec![None],
    };
    let inner = &axes[0];
    let total = 2 * rows.len() * inner.values.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let tasks: Vec<(Option<f64>, Direction)> =
        rows.iter().flat_map(|&r| [(r, Direction::Up), (r, Direction::Down)]).collect();
    let runs: Vec<Vec<Point>> = tasks
        .par_iter()
        .map(|&(row, dir)| {
            let mut r = rig.clone();
            if let (Some(v), Some(a)) = (row, axes.get(1)) {
                r.set(&a.name, v).expect("checked above");
            }
            let order: Vec<f64> = match dir {
                Direction::Up => inner.values.clone(),
                Direction::Down => inner.values.iter().rev().copied().collect(),
            };
            let mut end: Option<R::State> = None;
            let mut out = Vec::with_capacity(order.len());
            for v in order {
                r.set(&inner.name, v).expect("checked above");
                let start = match &end {
                    Some(e) => r.carry(e),
                    None => r.start(),
                };
                let values = std::iter::once(v).chain(row).collect();
                match attractor::settle(&r, &start, how) {
                    Ok((a, e)) => {
                        end = Some(e);
                        out.push(Point { values, direction: dir, attractor: Some(a), error: None });
                    }
                    Err(e) => {
                        end = None;
                        out.push(Point {
                            values,
                            direction: dir,
                            attractor: None,
                            error: Some(e.to_string()),
                        });
                    }
                }
                progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1, total);
            }
            if dir == Direction::Down {
                out.reverse();
            }
            out
        })
        .collect();
    let linear: Vec<Linear> = rows
        .par_iter()
        .flat_map_iter(|&row| {
            let mut r = rig.clone();
            if let (Some(v), Some(a)) = (row, axes.get(1)) {
                r.set(&a.name, v).expect("checked above");
            }
            inner
                .values
                .iter()
                .map(|&v| {
                    r.set(&inner.name, v).expect("checked above");
                    let values = std::iter::once(v).chain(row).collect();
                    match r.steady() {
                        Ok(s) => Linear { values, steady: Some(s), error: None },
                        Err(e) => Linear { values, steady: None, error: Some(e) },
                    }
                })
                .collect::<Vec<_>>()
        })
        .collect();
    let mut boundaries = Vec::new();
    for (ri, &row) in rows.iter().enumerate() {
        let line = &linear[ri * inner.values.len()..(ri + 1) * inner.values.len()];
        boundaries.extend(crossings(rig, axes, row, line));
    }
    Ok(Map {
        axes: axes.to_vec(),
        coordinate: rig.coordinate(),
        points: runs.into_iter().flatten().collect(),
        linear,
        boundaries,
    })
}

/// The values along a row where the growth rate of steady sliding changes sign,
/// refined by bisection to 1e-10 of the step, or until the halves meet in floating point.
fn crossings<R: Rig>(rig: &R, axes: &[Axis], row: Option<f64>, line: &[Linear]) -> Vec<Boundary> {
    let mut r = rig.clone();
    if let (Some(v), Some(a)) = (row, axes.get(1)) {
        r.set(&a.name, v).expect("checked above");
    }
    let name = &axes[0].name;
    let mut growth_at = |v: f64| -> Option<Steady> {
        r.set(name, v).ok()?;
        r.steady().ok()
    };
    let mut out = Vec::new();
    // Between neighbours on either side of zero; a marginal point (zero within what the
    // Jacobian resolves) is on neither, so its noise makes no boundary.
    for w in line.windows(2) {
        let (Some(a), Some(b)) = (&w[0].steady, &w[1].steady) else { continue };
        if a.marginal() || b.marginal() || a.stable() == b.stable() {
            continue;
        }
        let (ga, gb) = (a.growth(), b.growth());
        let (mut lo, mut hi) = (w[0].values[0], w[1].values[0]);
        let step = (hi - lo).abs();
        let mut frequency = a.frequency();
        while (hi - lo).abs() > 1e-10 * step {
            let mid = 0.5 * (lo + hi);
            // (Values far larger than their step meet before 1e-10 of it.)
            if mid == lo || mid == hi {
                break;
            }
            let Some(s) = growth_at(mid) else { break };
            frequency = s.frequency();
            if (s.growth() < 0.0) == (ga < 0.0) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        out.push(Boundary { row, at: 0.5 * (lo + hi), frequency, stable_above: gb < 0.0 });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_axis_is_parsed_or_refused_with_its_reason() {
        let a = Axis::parse("v_b=0.01:0.5:50").unwrap();
        assert_eq!(a.name, "v_b");
        assert_eq!(a.values.len(), 50);
        assert!((a.values[49] - 0.5).abs() < 1e-15 && (a.values[1] - 0.02).abs() < 1e-15);
        assert!(Axis::parse("v_b=0.01:0.5").unwrap_err().contains("NAME=LO:HI:N"));
        assert!(Axis::parse("v_b=0.01:x:5").unwrap_err().contains("HI `x`"));
        assert!(Axis::parse("v_b=0.1:0.1:5").is_err());
        assert!(Axis::parse("v_b=0.1:0.2:1").is_err());
    }
}
