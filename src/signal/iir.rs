//! Second-order-section filtering as SciPy does it: `sosfilt` (direct form II transposed
//! per section), `sosfilt_zi` (steady-state initial conditions) and the zero-phase
//! `sosfiltfilt` (its "pad" method: odd extension, forward pass, backward pass).
//! Sections are `[b0, b1, b2, a0, a1, a2]` with a0 = 1, as [`super::design::ellip_sos`]
//! returns them.

/// SciPy's `_validate_sos`: at least one section, every a0 exactly 1 (the filter loop
/// never divides by it), no NaN or infinity.
fn validate(sos: &[[f64; 6]]) -> Result<(), String> {
    if sos.is_empty() {
        return Err("sos: at least one second-order section is needed".into());
    }
    if let Some(i) = sos.iter().position(|s| s[3] != 1.0) {
        return Err(format!("sos: section {i} has a0 = {}, every a0 must be 1", sos[i][3]));
    }
    if let Some(i) = sos.iter().position(|s| s.iter().any(|c| !c.is_finite())) {
        return Err(format!("sos: section {i} has a coefficient that is not finite"));
    }
    Ok(())
}

/// Filter `x` through the cascade of sections (direct form II transposed, SciPy's
/// `_sosfilt` loop). With `zi`, filtering starts from that state (one `[z0, z1]` per
/// section) and `zi` is left holding the final state, as SciPy's `zf`; without, from rest.
pub fn sosfilt(sos: &[[f64; 6]], x: &[f64], zi: Option<&mut [[f64; 2]]>) -> Result<Vec<f64>, String> {
    validate(sos)?;
    let mut rest = vec![[0.0; 2]; sos.len()];
    let state = match zi {
        Some(z) if z.len() != sos.len() => {
            return Err(format!("sosfilt: zi has {} sections, sos has {}", z.len(), sos.len()));
        }
        Some(z) => z,
        None => &mut rest[..],
    };
    let y = x
        .iter()
        .map(|&xn| {
            sos.iter().zip(state.iter_mut()).fold(xn, |input, (s, z)| {
                let out = s[0] * input + z[0];
                z[0] = s[1] * input - s[4] * out + z[1];
                z[1] = s[2] * input - s[5] * out;
                out
            })
        })
        .collect();
    Ok(y)
}

/// Steady state of one section for a unit step: solve (I - A^T) zi = b[1:] - a[1:] b0 with
/// A the companion matrix of a, as `scipy.signal.lfilter_zi`, by LU with partial pivoting
/// (LAPACK `dgesv`, which `numpy.linalg.solve` calls).
fn section_zi(s: &[f64; 6]) -> [f64; 2] {
    let mut m = [[1.0 + s[4], -1.0], [s[5], 1.0]];
    let mut rhs = [s[1] - s[4] * s[0], s[2] - s[5] * s[0]];
    if m[1][0].abs() > m[0][0].abs() {
        m.swap(0, 1);
        rhs.swap(0, 1);
    }
    let l = m[1][0] * (1.0 / m[0][0]);
    let u11 = m[1][1] - l * m[0][1];
    let z1 = (rhs[1] - l * rhs[0]) / u11;
    let z0 = (rhs[0] - m[0][1] * z1) / m[0][0];
    [z0, z1]
}

/// Initial state of every section for the steady state of a unit step, as
/// `scipy.signal.sosfilt_zi`: each section's state is scaled by the DC gain of the sections
/// before it. Multiply by the first sample to start a filter without a step transient.
pub fn sosfilt_zi(sos: &[[f64; 6]]) -> Result<Vec<[f64; 2]>, String> {
    validate(sos)?;
    let mut scale = 1.0;
    Ok(sos
        .iter()
        .map(|s| {
            let [z0, z1] = section_zi(s);
            let zi = [scale * z0, scale * z1];
            scale *= (s[0] + s[1] + s[2]) / (s[3] + s[4] + s[5]);
            zi
        })
        .collect())
}

/// Odd extension by `n` samples at each end (SciPy's `odd_ext`): the signal is reflected
/// through its end points, which continues its local slope across the edge.
fn odd_ext(x: &[f64], n: usize) -> Vec<f64> {
    let (first, last) = (x[0], x[x.len() - 1]);
    let left = x[1..=n].iter().rev().map(|&v| 2.0 * first - v);
    let right = x[x.len() - 1 - n..x.len() - 1].iter().rev().map(|&v| 2.0 * last - v);
    left.chain(x.iter().copied()).chain(right).collect()
}

/// Run `forward` over the odd-extended signal and `backward` over the reversed result,
/// each from its steady state for the first sample it sees, then cut the extension off:
/// `scipy.signal.sosfiltfilt`'s pad method, with the two passes allowed to differ.
pub(crate) fn forward_backward(
    forward: &[[f64; 6]],
    backward: &[[f64; 6]],
    x: &[f64],
    edge: usize,
) -> Result<Vec<f64>, String> {
    if x.len() <= edge {
        return Err(format!(
            "the signal has {} samples but needs at least {} (more than the padding of {edge})",
            x.len(),
            edge + 1
        ));
    }
    let ext = if edge > 0 { odd_ext(x, edge) } else { x.to_vec() };
    let start = |sos: &[[f64; 6]], v: f64| -> Result<Vec<[f64; 2]>, String> {
        Ok(sosfilt_zi(sos)?.iter().map(|z| [z[0] * v, z[1] * v]).collect())
    };
    let mut zi = start(forward, ext[0])?;
    let mut y = sosfilt(forward, &ext, Some(&mut zi))?;
    y.reverse();
    let mut zi = start(backward, y[0])?;
    let mut y = sosfilt(backward, &y, Some(&mut zi))?;
    y.reverse();
    Ok(y[edge..y.len() - edge].to_vec())
}

/// Zero-phase filtering, `scipy.signal.sosfiltfilt(sos, x)` with padtype 'odd': the
/// magnitude response is squared and the phase cancels. `padlen = None` takes SciPy's
/// default 3 (2 n_sections + 1 - min(#(b2 = 0), #(a2 = 0))); the signal must be longer than
/// the padding.
pub fn sosfiltfilt(sos: &[[f64; 6]], x: &[f64], padlen: Option<usize>) -> Result<Vec<f64>, String> {
    validate(sos)?;
    let zeros_at = |i: usize| sos.iter().filter(|s| s[i] == 0.0).count();
    let ntaps = 2 * sos.len() + 1 - zeros_at(2).min(zeros_at(5));
    let edge = padlen.unwrap_or(3 * ntaps);
    forward_backward(sos, sos, x, edge).map_err(|e| format!("sosfiltfilt: {e}"))
}

/// Low-pass and keep every `q`-th sample, `scipy.signal.decimate(x, q)` with its
/// defaults: a Chebyshev type I filter of order 8 with 0.05 dB ripple up to 0.8 of the
/// new Nyquist frequency, run forward and backward, then `y[::q]`.
pub fn decimate(x: &[f64], q: usize) -> Result<Vec<f64>, String> {
    if q < 2 {
        return Ok(x.to_vec());
    }
    let sos = super::design::cheby1_sos(8, 0.05, 0.8 / q as f64)?;
    let y = sosfiltfilt(&sos, x, None).map_err(|e| format!("decimate by {q}: {e}"))?;
    Ok(y.into_iter().step_by(q).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signal::fixture;

    fn designs() -> Vec<Vec<[f64; 6]>> {
        let table = fixture::read("sosfiltfilt_sos.csv");
        let design = table.column_index("design");
        let coef: Vec<usize> =
            ["b0", "b1", "b2", "a0", "a1", "a2"].iter().map(|c| table.column_index(c)).collect();
        let mut out: Vec<Vec<[f64; 6]>> = Vec::new();
        for r in &table.rows {
            let d = r[design] as usize;
            if out.len() <= d {
                out.resize(d + 1, Vec::new());
            }
            let mut s = [0.0; 6];
            for (slot, &c) in s.iter_mut().zip(&coef) {
                *slot = r[c];
            }
            out[d].push(s);
        }
        out
    }

    #[test]
    fn sosfilt_zi_matches_scipy() {
        let table = fixture::read("sosfiltfilt_sos.csv");
        let want: Vec<[f64; 2]> =
            table.column("zi0").into_iter().zip(table.column("zi1")).map(|(a, b)| [a, b]).collect();
        let got: Vec<[f64; 2]> = designs().iter().flat_map(|sos| sosfilt_zi(sos).unwrap()).collect();
        let flat = |v: &[[f64; 2]]| v.iter().flatten().copied().collect::<Vec<_>>();
        let err = fixture::worst_relative(&flat(&got), &flat(&want));
        eprintln!("sosfilt_zi: worst relative error {err:.2e}");
        assert!(err < 1e-9);
    }

    #[test]
    fn sosfiltfilt_matches_scipy() {
        let x = fixture::read("signal_input.csv").column("x");
        let table = fixture::read("sosfiltfilt.csv");
        for (d, sos) in designs().iter().enumerate() {
            let got = sosfiltfilt(sos, &x, None).unwrap();
            let err = fixture::worst_relative(&got, &table.column(&format!("y{d}")));
            eprintln!("sosfiltfilt design {d}: worst relative error {err:.2e}");
            assert!(err < 1e-9, "design {d}: {err:e}");
        }
    }

    #[test]
    fn sosfilt_and_explicit_padlen_match_scipy() {
        let x = fixture::read("signal_input.csv").column("x");
        let table = fixture::read("sosfiltfilt_padlen.csv");
        let sos = &designs()[0];
        let n = table.rows.len();
        let cases = [("sosfilt", None), ("padlen0", Some(0)), ("padlen100", Some(100))];
        for (name, padlen) in cases {
            let got = match padlen {
                None => sosfilt(sos, &x[..n], None).unwrap(),
                Some(p) => sosfiltfilt(sos, &x[..n], Some(p)).unwrap(),
            };
            let err = fixture::worst_relative(&got, &table.column(name));
            eprintln!("{name}: worst relative error {err:.2e}");
            assert!(err < 1e-9, "{name}: {err:e}");
        }
    }

    #[test]
    fn decimate_matches_scipy() {
        let x = fixture::read("signal_input.csv").column("x");
        let table = fixture::read("decimate.csv");
        for q in [2, 5, 10] {
            let want: Vec<f64> = table.column(&format!("q{q}")).into_iter().filter(|v| !v.is_nan()).collect();
            let got = decimate(&x, q).unwrap();
            let err = fixture::worst_relative(&got, &want);
            eprintln!("decimate by {q}: worst relative error {err:.2e}");
            assert!(err < 1e-9, "q {q}: {err:e}");
        }
    }

    #[test]
    fn short_signal_is_an_error_naming_the_length() {
        let sos = &designs()[0];
        let ntaps = 2 * sos.len() + 1;
        let err = sosfiltfilt(sos, &vec![1.0; 3 * ntaps], None).unwrap_err();
        assert!(err.contains(&format!("at least {}", 3 * ntaps + 1)), "{err}");
        assert!(sosfiltfilt(sos, &[], Some(0)).is_err());
        assert!(sosfilt(&[[1.0, 0.0, 0.0, 2.0, 0.0, 0.0]], &[1.0], None).is_err());
    }
}
