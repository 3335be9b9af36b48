//! Savitzky-Golay smoothing and differentiation (Savitzky and Golay, Anal. Chem. 36 (1964)
//! 1627), equal to `scipy.signal.savgol_coeffs` and `savgol_filter(..., mode='interp')`:
//! every interior sample is the derivative of the least-squares polynomial fitted to the
//! window centred on it, and the first and last half-windows take theirs from the
//! polynomial fitted to the first and last full window.
//!
//! The least squares are solved by Householder QR in the centred, scaled abscissa
//! u = (j - c) / h in [-1, 1] with Legendre polynomials P_k(u) as the basis (Golub and
//! Van Loan, "Matrix computations", 4th ed., 5.3): its condition number stays small where
//! SciPy's raw powers j^k grow like h^polyorder, so the weights agree with exact rational
//! ones to ~1e-15, while SciPy's truncated `lstsq` loses digits from a window of about 51
//! at order 8 (see the fixture script's output).

/// Least-squares fit of a polynomial of degree `polyorder` to `window` equally spaced
/// samples, kept as the QR factors of its design matrix V[j][k] = P_k(u_j), V = Q R.
struct Fit {
    window: usize,
    polyorder: usize,
    centre: f64,
    half: f64,
    /// Householder vectors, one per column, each of length `window` (zero above the diagonal).
    reflectors: Vec<Vec<f64>>,
    /// Upper triangle of R, row-major, (polyorder + 1)^2.
    r: Vec<f64>,
}

impl Fit {
    fn new(window: usize, polyorder: usize) -> Self {
        let cols = polyorder + 1;
        let centre = (window - 1) as f64 / 2.0;
        let half = centre.max(1.0);
        let rows: Vec<Vec<f64>> =
            (0..window).map(|j| legendre((j as f64 - centre) / half, polyorder, 0)).collect();
        let mut v: Vec<Vec<f64>> = (0..cols).map(|k| rows.iter().map(|row| row[k]).collect()).collect();
        let mut reflectors = Vec::with_capacity(cols);
        let mut r = vec![0.0; cols * cols];
        for k in 0..cols {
            let norm = v[k][k..].iter().map(|a| a * a).sum::<f64>().sqrt();
            let alpha = if v[k][k] > 0.0 { -norm } else { norm };
            let mut h = vec![0.0; window];
            h[k..].copy_from_slice(&v[k][k..]);
            h[k] -= alpha;
            let hh = h.iter().map(|a| a * a).sum::<f64>();
            for col in v.iter_mut().skip(k) {
                if hh > 0.0 {
                    reflect(&h, hh, col);
                }
            }
            for (i, col) in v.iter().enumerate().skip(k) {
                r[k * cols + i] = col[k];
            }
            reflectors.push(if hh > 0.0 { h } else { Vec::new() });
        }
        Fit { window, polyorder, centre, half, reflectors, r }
    }

    /// Weights w with sum_j w_j x_j = the `deriv`-th derivative, per unit `delta` of sample
    /// spacing, at sample position `pos` of the polynomial fitted to x_0 .. x_{window-1}.
    /// With coefficients a = R^-1 Q^T x in the Legendre basis, that value is g^T a with
    /// g_k = P_k^(deriv)(u) / (h delta)^deriv (chain rule), so w = Q R^-T g.
    fn weights(&self, deriv: usize, delta: f64, pos: f64) -> Vec<f64> {
        let cols = self.polyorder + 1;
        if deriv > self.polyorder {
            return vec![0.0; self.window];
        }
        let unit = (self.half * delta).powi(deriv as i32);
        let g: Vec<f64> = legendre((pos - self.centre) / self.half, self.polyorder, deriv)
            .iter()
            .map(|p| p / unit)
            .collect();
        let mut t = vec![0.0; self.window];
        for (k, gk) in g.iter().enumerate() {
            let dot: f64 = t[..k].iter().enumerate().map(|(i, ti)| self.r[i * cols + k] * ti).sum();
            t[k] = (gk - dot) / self.r[k * cols + k];
        }
        for h in self.reflectors.iter().rev().filter(|h| !h.is_empty()) {
            let hh = h.iter().map(|a| a * a).sum::<f64>();
            reflect(h, hh, &mut t);
        }
        t
    }
}

/// Apply the Householder reflection I - 2 h h^T / (h^T h) to `x`.
fn reflect(h: &[f64], hh: f64, x: &mut [f64]) {
    let f = 2.0 * h.iter().zip(x.iter()).map(|(a, b)| a * b).sum::<f64>() / hh;
    for (xi, hi) in x.iter_mut().zip(h) {
        *xi -= f * hi;
    }
}

/// The `deriv`-th derivatives of P_0(u) .. P_degree(u), from Bonnet's recurrence
/// (k + 1) P_(k+1) = (2k + 1) u P_k - k P_(k-1) and, for each further derivative,
/// P_(k+1)^(r) = P_(k-1)^(r) + (2k + 1) P_k^(r-1) (with P_(-1) = 0).
fn legendre(u: f64, degree: usize, deriv: usize) -> Vec<f64> {
    let mut p = vec![0.0; degree + 1];
    p[0] = 1.0;
    for k in 0..degree {
        let before = if k > 0 { p[k - 1] } else { 0.0 };
        p[k + 1] = ((2 * k + 1) as f64 * u * p[k] - k as f64 * before) / (k + 1) as f64;
    }
    for _ in 0..deriv {
        let lower = std::mem::replace(&mut p, vec![0.0; degree + 1]);
        for k in 0..degree {
            let before = if k > 0 { p[k - 1] } else { 0.0 };
            p[k + 1] = before + (2 * k + 1) as f64 * lower[k];
        }
    }
    p
}

fn validate(window: usize, polyorder: usize, delta: f64) -> Result<(), String> {
    if window.is_multiple_of(2) {
        return Err(format!("savgol: window must be odd, got {window}"));
    }
    if polyorder >= window {
        return Err(format!("savgol: polyorder ({polyorder}) must be less than the window ({window})"));
    }
    if !(delta > 0.0) || !delta.is_finite() {
        return Err(format!("savgol: delta (sample spacing) must be positive, got {delta}"));
    }
    Ok(())
}

/// The filter coefficients of `scipy.signal.savgol_coeffs(window, polyorder, deriv, delta)`
/// (default `use='conv'`, so in convolution order: reversed against the samples). All zero
/// when `deriv > polyorder`, as SciPy.
pub fn savgol_coeffs(window: usize, polyorder: usize, deriv: usize, delta: f64) -> Result<Vec<f64>, String> {
    validate(window, polyorder, delta)?;
    let mut w = Fit::new(window, polyorder).weights(deriv, delta, (window / 2) as f64);
    w.reverse();
    Ok(w)
}

/// `scipy.signal.savgol_filter(x, window, polyorder, deriv, delta)` with its default
/// `mode='interp'`: the centred filter inside, the end windows' polynomials at the first
/// and last `window / 2` samples. The signal must hold at least one window.
pub fn savgol_filter(
    x: &[f64],
    window: usize,
    polyorder: usize,
    deriv: usize,
    delta: f64,
) -> Result<Vec<f64>, String> {
    validate(window, polyorder, delta)?;
    if x.len() < window {
        return Err(format!("savgol: the signal has {} samples, fewer than the window ({window})", x.len()));
    }
    let fit = Fit::new(window, polyorder);
    let dot =
        |w: &[f64], start: usize| w.iter().zip(&x[start..start + window]).map(|(a, b)| a * b).sum::<f64>();
    let edge = |pos: usize, start: usize| dot(&fit.weights(deriv, delta, pos as f64), start);
    let half = window / 2;
    let centred = fit.weights(deriv, delta, half as f64);
    let last = x.len() - window;
    Ok((0..half)
        .map(|pos| edge(pos, 0))
        .chain((0..=last).map(|start| dot(&centred, start)))
        .chain((window - half..window).map(|pos| edge(pos, last)))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signal::fixture;

    #[test]
    fn coefficients_match_exact_and_scipy() {
        let table = fixture::read("savgol_coeffs.csv");
        let key = ["window", "polyorder", "deriv", "delta"].map(|c| table.column_index(c));
        let (scipy, exact) = (table.column_index("scipy"), table.column_index("exact"));
        let mut start = 0;
        let (mut worst_exact, mut worst_scipy) = (0.0_f64, 0.0_f64);
        while start < table.rows.len() {
            let r = &table.rows[start];
            let (window, polyorder, deriv, delta) =
                (r[key[0]] as usize, r[key[1]] as usize, r[key[2]] as usize, r[key[3]]);
            let rows = &table.rows[start..start + window];
            let got = savgol_coeffs(window, polyorder, deriv, delta).unwrap();
            let col = |i: usize| rows.iter().map(|row| row[i]).collect::<Vec<_>>();
            let (e, s) =
                (fixture::worst_relative(&got, &col(exact)), fixture::worst_relative(&got, &col(scipy)));
            let label = format!("window {window} polyorder {polyorder} deriv {deriv}");
            assert!(e < 1e-12, "{label}: {e:e} from exact");
            // SciPy's lstsq on raw powers j^k drops singular values below eps * window for
            // large windows and orders (51/8: 2e-6 off, 101/10: wrong); there, only exact counts.
            let scipy_error = fixture::worst_relative(&col(scipy), &col(exact));
            if scipy_error < 1e-10 {
                assert!(s < 1e-9, "{label}: {s:e} from SciPy");
                worst_scipy = worst_scipy.max(s);
            } else {
                eprintln!("savgol_coeffs {label}: SciPy is {scipy_error:.1e} from exact, ours {e:.1e}");
            }
            worst_exact = worst_exact.max(e);
            start += window;
        }
        eprintln!(
            "savgol_coeffs: worst relative error {worst_exact:.2e} from exact, {worst_scipy:.2e} from SciPy"
        );
    }

    #[test]
    fn filter_matches_scipy() {
        let x = fixture::read("signal_input.csv").column("x");
        let table = fixture::read("savgol_filter.csv");
        for name in &table.header {
            // Columns are named w{window}_p{polyorder}_d{deriv}_s{delta}.
            let v: Vec<f64> = name.split('_').map(|p| p[1..].parse().unwrap()).collect();
            let (window, polyorder, deriv) = (v[0] as usize, v[1] as usize, v[2] as usize);
            let got = savgol_filter(&x[..table.rows.len()], window, polyorder, deriv, v[3]).unwrap();
            let err = fixture::worst_relative(&got, &table.column(name));
            eprintln!("savgol_filter {name}: worst relative error {err:.2e}");
            assert!(err < 1e-9, "{name}: {err:e}");
        }
    }

    #[test]
    fn refuses_bad_settings_and_zeroes_high_derivatives() {
        assert!(savgol_coeffs(6, 2, 0, 1.0).unwrap_err().contains("odd"));
        assert!(savgol_coeffs(5, 5, 0, 1.0).unwrap_err().contains("polyorder"));
        assert!(savgol_coeffs(5, 2, 0, 0.0).unwrap_err().contains("delta"));
        assert!(savgol_filter(&[1.0; 4], 5, 2, 0, 1.0).unwrap_err().contains("fewer"));
        assert!(savgol_filter(&[1.0, 2.0, 4.0, 8.0, 16.0], 5, 2, 3, 1.0).unwrap().iter().all(|&v| v == 0.0));
        assert_eq!(savgol_coeffs(1, 0, 0, 1.0).unwrap(), vec![1.0]);
    }
}
