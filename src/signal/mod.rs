//! The signal-processing stage of `identify`: the paper filters its measured signals with
//! an elliptic low-pass and differentiates them with a "real differentiation" that keeps
//! noise peaks down (seed paper, section 4). Each routine here reproduces its SciPy
//! counterpart to 1e-9 relative, checked against fixtures that
//! `scripts/scipy_signal_fixtures.py` writes to `fixtures/scipy/signal/`.
//!
//! [`design`] designs the low-pass (elliptic, Butterworth, Chebyshev I), [`iir`] runs it (`sosfilt`, zero-phase `sosfiltfilt`),
//! [`savgol`] is the Savitzky-Golay smoother and differentiator, and [`realdiff`] the
//! lag differentiator run forward and backward.

pub mod design;
pub mod iir;
pub mod noise;
pub mod realdiff;
pub mod savgol;
pub mod spectrum;

/// Central differences with one-sided ones at the ends, `numpy.gradient(y, dt)` (the EMPS
/// benchmark's `diffcent`): the derivative its reference identification uses.
pub fn central_difference(y: &[f64], dt: f64) -> Vec<f64> {
    let n = y.len();
    if n < 2 {
        return vec![0.0; n];
    }
    (0..n)
        .map(|i| match i {
            0 => (y[1] - y[0]) / dt,
            _ if i == n - 1 => (y[n - 1] - y[n - 2]) / dt,
            _ => (y[i + 1] - y[i - 1]) / (2.0 * dt),
        })
        .collect()
}

/// The CSV fixtures of `scripts/scipy_signal_fixtures.py`, read with std only: `#` lines
/// are comments, then a header row and comma-separated numbers.
#[cfg(test)]
pub(crate) mod fixture {
    pub struct Table {
        pub header: Vec<String>,
        pub rows: Vec<Vec<f64>>,
    }

    impl Table {
        pub fn column_index(&self, name: &str) -> usize {
            self.header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"))
        }

        pub fn column(&self, name: &str) -> Vec<f64> {
            let i = self.column_index(name);
            self.rows.iter().map(|r| r[i]).collect()
        }
    }

    /// `CARGO_MANIFEST_DIR` is unset when a test file is built with plain `rustc`.
    pub fn read(name: &str) -> Table {
        let root = option_env!("CARGO_MANIFEST_DIR").unwrap_or("/work/main");
        let path = format!("{root}/fixtures/scipy/signal/{name}");
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        let mut lines = text.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty());
        let header = lines.next().expect("header row").split(',').map(|h| h.trim().to_string()).collect();
        let rows = lines
            .enumerate()
            .map(|(i, l)| {
                l.split(',')
                    .map(|v| v.trim().parse().unwrap_or_else(|e| panic!("{path}: data row {i}: {v:?}: {e}")))
                    .collect()
            })
            .collect();
        Table { header, rows }
    }

    /// Worst |got - want| over the column, relative to the column's largest |want|: the
    /// scale of a filtered signal, where a pointwise ratio would blow up at zero crossings.
    pub fn worst_relative(got: &[f64], want: &[f64]) -> f64 {
        assert_eq!(got.len(), want.len(), "lengths differ");
        let scale = want.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        got.iter().zip(want).fold(0.0_f64, |m, (g, w)| m.max((g - w).abs())) / scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn central_difference_matches_numpy_gradient() {
        let x = fixture::read("signal_input.csv").column("x");
        let want = fixture::read("gradient.csv");
        let d1 = central_difference(&x, 1e-3);
        let d2 = central_difference(&d1, 1e-3);
        for (got, name) in [(&d1, "d1"), (&d2, "d2")] {
            let err = fixture::worst_relative(got, &want.column(name));
            assert!(err < 1e-12, "{name}: {err:e}");
        }
    }
}
