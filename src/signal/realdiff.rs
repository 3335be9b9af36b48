//! The paper's "real differentiation" (seed paper, section 4): a differentiator with a
//! first-order lag, G(s) = s / (T s + 1), which does not amplify noise without bound as
//! a pure s does, made zero-phase by a second pass backwards in time.
//!
//! Both passes are discretised by the bilinear (Tustin) transform s = (2/dt)(1 - z^-1) /
//! (1 + z^-1). On the unit circle z = e^(j w dt) that is s = j W with the prewarped
//! frequency W = (2/dt) tan(w dt / 2), so G(z) = j W / (1 + j T W) and the lag
//! L(z) = 1 / (1 + j T W) hold exactly at every w below Nyquist.
//!
//! Running G forwards and G again backwards would differentiate twice: a backward pass
//! contributes the complex conjugate of its response (it differentiates with respect to
//! reversed time), and G conj(G) = W^2 / (1 + T^2 W^2) is a smoothed -d^2/dt^2. So the
//! forward pass is G and the backward pass is the pure lag L. The combination is
//!
//! ```text
//! H(w) = G conj(L) = j W / (1 + T^2 W^2),
//! ```
//!
//! a first derivative with exactly the derivative's +90 degrees of phase (the lag's phase
//! cancels) and magnitude W / (1 + T^2 W^2) = |G| |L|: about w for w T << 1, largest
//! (1 / 2T) at W = 1/T, falling as 1 / (T^2 W) above and zero at Nyquist. For
//! x = sin(w t) the steady-state output is W / (1 + T^2 W^2) cos(w t).
//!
//! The ends are handled as `scipy.signal.filtfilt` does: odd extension, and each pass
//! starts from its steady state for the first sample it sees.

use super::iir;

/// Bilinear-transform sections of G(s) = s / (T s + 1) and L(s) = 1 / (T s + 1), with
/// c = 2T/dt: G(z) = (2/dt) (1 - z^-1) / ((1 + c) + (1 - c) z^-1), L(z) likewise with
/// numerator 1 + z^-1.
fn sections(dt: f64, t_lag: f64) -> ([f64; 6], [f64; 6]) {
    let c = 2.0 * t_lag / dt;
    let a1 = (1.0 - c) / (1.0 + c);
    let g = 2.0 / dt / (1.0 + c);
    let l = 1.0 / (1.0 + c);
    ([g, -g, 0.0, 1.0, a1, 0.0], [l, l, 0.0, 1.0, a1, 0.0])
}

/// Default padding: five lag time constants, so that a start-up transient reaching the
/// data is below e^-5 (0.7 %) of its size; at least 6 samples (filtfilt's default for a
/// first-order filter); at most n - 1 (the longest odd extension).
fn default_padlen(n: usize, dt: f64, t_lag: f64) -> usize {
    ((5.0 * t_lag / dt).ceil() as usize).max(6).min(n - 1)
}

/// Zero-phase smoothed first derivative of `x` sampled every `dt`, with lag time constant
/// `t_lag` (same unit as `dt`): forward pass of s / (T s + 1), backward pass of
/// 1 / (T s + 1), frequency response j W / (1 + T^2 W^2) (module docs).
pub fn real_derivative(x: &[f64], dt: f64, t_lag: f64) -> Result<Vec<f64>, String> {
    real_derivative_padded(x, dt, t_lag, None)
}

/// [`real_derivative`] with an explicit odd-extension length (`None`: five lag time
/// constants, see `default_padlen`). The signal must be longer than the padding.
pub fn real_derivative_padded(
    x: &[f64],
    dt: f64,
    t_lag: f64,
    padlen: Option<usize>,
) -> Result<Vec<f64>, String> {
    if !(dt > 0.0) || !dt.is_finite() {
        return Err(format!("real_derivative: sample time dt must be positive, got {dt}"));
    }
    if !(t_lag > 0.0) || !t_lag.is_finite() {
        return Err(format!("real_derivative: lag time constant must be positive, got {t_lag}"));
    }
    if x.len() < 2 {
        return Err(format!("real_derivative: needs at least 2 samples, got {}", x.len()));
    }
    let (g, l) = sections(dt, t_lag);
    let edge = padlen.unwrap_or_else(|| default_padlen(x.len(), dt, t_lag));
    iir::forward_backward(&[g], &[l], x, edge).map_err(|e| format!("real_derivative: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signal::fixture;

    #[test]
    fn sine_gets_the_closed_form_amplitude_and_no_phase_shift() {
        let (dt, t_lag) = (1e-3, 0.01);
        for &f in &[0.5, 5.0, 16.0, 100.0, 400.0] {
            let w = 2.0 * std::f64::consts::PI * f;
            let x: Vec<f64> = (0..4000).map(|k| (w * k as f64 * dt).sin()).collect();
            let y = real_derivative(&x, dt, t_lag).unwrap();
            let big_w = 2.0 / dt * (w * dt / 2.0).tan();
            let gain = big_w / (1.0 + t_lag * t_lag * big_w * big_w);
            // Away from the ends (transients decay as e^(-k dt / T)) it is the closed form.
            let worst =
                (1000..3000).map(|k| (y[k] - gain * (w * k as f64 * dt).cos()).abs()).fold(0.0, f64::max)
                    / gain;
            eprintln!("real_derivative of sin at {f} Hz: worst relative error {worst:.2e}");
            assert!(worst < 1e-9, "f = {f} Hz: {worst:e}");
        }
    }

    #[test]
    fn matches_scipy_lfilter_forward_backward() {
        let x = fixture::read("signal_input.csv").column("x");
        let table = fixture::read("realdiff.csv");
        for name in &table.header {
            // Columns are named dt{dt}_T{t_lag}_pad{padlen}, pad -1 for the default.
            let v: Vec<f64> =
                name.split('_').map(|p| p.trim_start_matches(char::is_alphabetic).parse().unwrap()).collect();
            let padlen = (v[2] >= 0.0).then_some(v[2] as usize);
            let got = real_derivative_padded(&x[..table.rows.len()], v[0], v[1], padlen).unwrap();
            let err = fixture::worst_relative(&got, &table.column(name));
            eprintln!("real_derivative {name}: worst relative error {err:.2e}");
            assert!(err < 1e-9, "{name}: {err:e}");
        }
    }

    #[test]
    fn refuses_bad_settings() {
        assert!(real_derivative(&[1.0, 2.0], 0.0, 0.1).unwrap_err().contains("dt"));
        assert!(real_derivative(&[1.0, 2.0], 0.1, -1.0).unwrap_err().contains("lag"));
        assert!(real_derivative(&[1.0], 0.1, 0.1).unwrap_err().contains("2 samples"));
        assert!(real_derivative_padded(&[1.0; 10], 0.1, 0.1, Some(10)).unwrap_err().contains("at least 11"));
    }
}
