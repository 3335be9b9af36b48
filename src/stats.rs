//! The statistics the diagnosis rests on: normal, Student's t and chi-square tails, a regression
//! z-score, and the Ljung-Box whiteness test.

use nalgebra::{DMatrix, DVector};

/// `erfc(x)`, with relative error below 1.2e-7 (W. H. Press et al., *Numerical Recipes*,
/// 3rd ed., §6.2.2, the Chebyshev fit `erfccheb`'s predecessor `erfcc`).
pub fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let ans = t
        * (-z * z - 1.26551223
            + t * (1.00002368
                + t * (0.37409196
                    + t * (0.09678418
                        + t * (-0.18628806
                            + t * (0.27886807
                                + t * (-1.13520398
                                    + t * (1.48851587 + t * (-0.82215223 + t * 0.17087277)))))))))
            .exp();
    if x >= 0.0 {
        ans
    } else {
        2.0 - ans
    }
}

/// Upper tail of the standard normal, P(Z > z).
pub fn normal_sf(z: f64) -> f64 {
    0.5 * erfc(z / std::f64::consts::SQRT_2)
}

/// The z with P(Z > z) = p.
pub fn normal_isf(p: f64) -> f64 {
    inverse_sf(&normal_sf, p, 40.0)
}

/// The x with `sf(x) = p` for a decreasing tail `sf`, by bisection on [-span, span]
/// (1e-12 of the span is plenty).
fn inverse_sf(sf: &dyn Fn(f64) -> f64, p: f64, span: f64) -> f64 {
    if p <= 0.0 {
        return span;
    }
    if p >= 1.0 {
        return -span;
    }
    let (mut lo, mut hi) = (-span, span);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if sf(mid) > p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// P(T > t) for Student's t with `dof` degrees of freedom: `I_x(dof/2, 1/2) / 2` with
/// `x = dof / (dof + t^2)` (Abramowitz and Stegun 26.7.1, 26.5.27).
pub fn student_sf(t: f64, dof: f64) -> f64 {
    // (Beyond 10^5 degrees of freedom t is the normal to 1e-4 of its value, and the
    // continued fraction, which needs about sqrt(dof) terms, would run out.)
    if dof > 1e5 {
        return normal_sf(t);
    }
    let tail = 0.5 * beta_i(0.5 * dof, 0.5, dof / (dof + t * t));
    if t >= 0.0 {
        tail
    } else {
        1.0 - tail
    }
}

/// The t with P(T > t) = p for Student's t with `dof` degrees of freedom (one degree
/// puts the 0.1 % point at 318).
pub fn student_isf(p: f64, dof: f64) -> f64 {
    inverse_sf(&|t| student_sf(t, dof), p, 1e7)
}

/// Regularised incomplete beta `I_x(a, b)`: its continued fraction by Lentz's method,
/// on the side where it converges fast (Numerical Recipes §6.4, `betacf`).
fn beta_i(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let front = (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_cf(a, b, x) / a
    } else {
        1.0 - front * beta_cf(b, a, 1.0 - x) / b
    }
}

fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    let tiny = 1e-300;
    let clamp = |v: f64| if v.abs() < tiny { tiny } else { v };
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 / clamp(1.0 - qab * x / qap);
    let mut h = d;
    for m in 1..1000 {
        let m = m as f64;
        let m2 = 2.0 * m;
        let even = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 / clamp(1.0 + even * d);
        c = clamp(1.0 + even / c);
        h *= d * c;
        let odd = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 / clamp(1.0 + odd * d);
        c = clamp(1.0 + odd / c);
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

/// `ln Gamma(x)` for x > 0 (Lanczos, g = 7, n = 9).
fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.5203681218851,
        -1259.1392167224028,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507343278686905,
        -0.13857109526572012,
        9.984_369_578_019_572e-6,
        1.5056327351493116e-7,
    ];
    if x < 0.5 {
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Regularised upper incomplete gamma `Q(a, x)` (series below a + 1, Lentz's continued
/// fraction above; Numerical Recipes §6.2).
fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let gln = ln_gamma(a);
    if x < a + 1.0 {
        let (mut sum, mut del, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..1000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        1.0 - sum * (-x + a * x.ln() - gln).exp()
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..1000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        (-x + a * x.ln() - gln).exp() * h
    }
}

/// P(chi-square with `dof` degrees of freedom > x).
pub fn chi2_sf(x: f64, dof: f64) -> f64 {
    gamma_q(0.5 * dof, 0.5 * x)
}

/// The middle element of `v` (the upper one of an even count), NaN for none; `v` is
/// reordered.
pub fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let m = v.len() / 2;
    v.select_nth_unstable_by(m, |a, b| a.total_cmp(b));
    v[m]
}

/// Least squares of `y` on the columns of `x` (an intercept is added): the coefficient
/// of the column `target`, its standard error, and their ratio, the z-score (a Student's
/// t with n - p degrees of freedom, p the coefficients with the intercept: for a few
/// points read it through [`t_as_z`]).
pub fn regression_z(y: &[f64], x: &[Vec<f64>], target: usize) -> Option<(f64, f64, f64)> {
    let n = y.len();
    let p = x.len() + 1;
    if n <= p + 2 {
        return None;
    }
    let m = DMatrix::from_fn(n, p, |i, j| if j == 0 { 1.0 } else { x[j - 1][i] });
    let yv = DVector::from_column_slice(y);
    let beta = m.clone().svd(true, true).solve(&yv, 1e-12).ok()?;
    let res = &yv - &m * &beta;
    let s2 = res.norm_squared() / (n - p) as f64;
    let cov = (m.tr_mul(&m)).try_inverse()?;
    let k = target + 1;
    let se = (s2 * cov[(k, k)]).sqrt();
    (se > 0.0 && se.is_finite()).then(|| (beta[k], se, beta[k] / se))
}

/// The normal deviate with the tail of Student's `t` at `dof` degrees of freedom: the
/// z-scores are read against normal thresholds, which a t from a handful of points
/// passes far more often by chance. (`t` itself where that tail underflows: there the
/// two agree to far better than any threshold needs.)
pub fn t_as_z(t: f64, dof: f64) -> f64 {
    let tail = student_sf(t.abs(), dof);
    let z = if tail > 1e-300 { normal_isf(tail) } else { t.abs() };
    z.copysign(t)
}

/// Lag-one autocorrelation of `e` (clamped to +-0.99).
pub fn lag_one(e: &[f64]) -> f64 {
    let n = e.len();
    let mean = e.iter().sum::<f64>() / n as f64;
    let var: f64 = e.iter().map(|v| (v - mean).powi(2)).sum();
    let cov: f64 = (1..n).map(|i| (e[i] - mean) * (e[i - 1] - mean)).sum();
    if var > 0.0 {
        (cov / var).clamp(-0.99, 0.99)
    } else {
        0.0
    }
}

/// Samples' worth of independent evidence in a residual of `n` with lag-one
/// autocorrelation `rho` (at most `n`).
pub fn effective(n: usize, rho: f64) -> f64 {
    (n as f64 * (1.0 - rho) / (1.0 + rho)).min(n as f64)
}

/// The sample cross-correlation of `a` and `b` at `lag` (`a` leading `b` by `lag`
/// samples): `sum (a[i+lag] - mean a)(b[i] - mean b)` over the overlap, divided by
/// the product of the two series' root sums of squares (the biased estimator MATLAB's
/// `resid` and Box and Jenkins use: at lag 0 of a series with itself it is 1). 0 where
/// either series is constant.
pub fn xcorr(a: &[f64], b: &[f64], lag: isize) -> f64 {
    let n = a.len().min(b.len());
    if n == 0 {
        return 0.0;
    }
    let ma = a[..n].iter().sum::<f64>() / n as f64;
    let mb = b[..n].iter().sum::<f64>() / n as f64;
    let ss = |v: &[f64], m: f64| v[..n].iter().map(|x| (x - m) * (x - m)).sum::<f64>();
    let norm = (ss(a, ma) * ss(b, mb)).sqrt();
    let l = lag.unsigned_abs();
    if !(norm > 0.0) || l >= n {
        return 0.0;
    }
    let c: f64 = if lag >= 0 {
        (0..n - l).map(|i| (a[i + l] - ma) * (b[i] - mb)).sum()
    } else {
        (0..n - l).map(|i| (a[i] - ma) * (b[i + l] - mb)).sum()
    };
    c / norm
}

/// Ljung-Box statistic of `x` over `lags` lags and its p-value (chi-square with `lags`
/// degrees of freedom): small p means the sequence is not white.
pub fn ljung_box(x: &[f64], lags: usize) -> (f64, f64) {
    let n = x.len();
    if n <= lags + 1 {
        return (0.0, 1.0);
    }
    let mut q = 0.0;
    for k in 1..=lags {
        let rho = xcorr(x, x, k as isize);
        q += rho * rho / (n - k) as f64;
    }
    q *= (n * (n + 2)) as f64;
    (q, chi2_sf(q, lags as f64))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tail values from tables (Abramowitz and Stegun 26.2, 26.4).
    #[test]
    fn tails_match_tables() {
        assert!((normal_sf(1.96) - 0.024997895).abs() < 1e-7);
        assert!((normal_sf(-1.0) - 0.841344746).abs() < 1e-7);
        assert!((normal_isf(0.001) - 3.090232306).abs() < 1e-6);
        // chi-square: P(X > 18.307) = 0.05 at 10 dof, P(X > 3.841) = 0.05 at 1 dof.
        assert!((chi2_sf(18.307, 10.0) - 0.05).abs() < 1e-4);
        assert!((chi2_sf(3.841459, 1.0) - 0.05).abs() < 1e-5);
        assert!((chi2_sf(50.0, 20.0) - 2.1e-4).abs() < 2e-5);
        // Student's t (A and S table 26.10): t = 5.841 at 0.5 % with 3 dof, 2.228 at
        // 2.5 % with 10, 5.893 at 0.1 % with 5; P(T > 2) = 0.0581 with 4.
        assert!((student_isf(0.005, 3.0) - 5.840909).abs() < 1e-5);
        assert!((student_isf(0.025, 10.0) - 2.228139).abs() < 1e-5);
        assert!((student_isf(0.001, 5.0) - 5.893430).abs() < 1e-5);
        assert!((student_sf(2.0, 4.0) - 0.0580583).abs() < 1e-6);
        assert!((student_sf(-2.0, 4.0) - 0.9419417).abs() < 1e-6);
        // Many degrees of freedom: the normal (3 + 30 / (4 dof) to first order).
        assert!((student_isf(normal_sf(3.0), 1e5) - 3.000075).abs() < 1e-5);
        assert!((student_isf(normal_sf(3.0), 1e7) - 3.0).abs() < 1e-9);
    }

    /// The autocorrelation of a sampled sine is the cosine of the lag's phase, times the
    /// overlap's share (n - k)/n of the biased estimator, to within the sum of its
    /// oscillating part, at most 1/(n sin w) = 1e-4 here; a cross-correlation finds a
    /// delay where it is.
    #[test]
    fn correlations_of_a_sine_and_a_delay() {
        let (n, w) = (200_000usize, 0.05);
        let x: Vec<f64> = (0..n).map(|i| (w * i as f64).sin()).collect();
        for k in [0usize, 1, 7, 30, 120] {
            let want = (n - k) as f64 / n as f64 * (w * k as f64).cos();
            assert!((xcorr(&x, &x, k as isize) - want).abs() < 2e-4, "lag {k}");
        }
        let noise = crate::signal::noise::gaussian(n, 9);
        let delayed: Vec<f64> = (0..n).map(|i| if i >= 5 { noise[i - 5] } else { 0.0 }).collect();
        let best = (-20..=20isize)
            .max_by(|&a, &b| xcorr(&delayed, &noise, a).total_cmp(&xcorr(&delayed, &noise, b)));
        assert_eq!(best, Some(5));
        assert!(xcorr(&delayed, &noise, 5) > 0.99);
        assert!(xcorr(&delayed, &noise, -5).abs() < 4.0 / (n as f64).sqrt());
    }

    /// A t at a table's point is the normal's deviate of that tail (A and S 26.10 and
    /// 26.2): t = 5.841 at 0.5 % with 3 dof is z = 2.5758, -2.228 at 2.5 % with 10 is
    /// -1.9600; with many degrees of freedom t is z (to the 1e-7 of the normal tail used).
    #[test]
    fn a_t_reads_as_the_z_of_its_tail() {
        assert!((t_as_z(5.840909, 3.0) - 2.575829).abs() < 1e-5);
        assert!((t_as_z(-2.228139, 10.0) + 1.959964).abs() < 1e-5);
        assert!((t_as_z(3.0, 1e6) - 3.0).abs() < 1e-5);
        assert!(t_as_z(0.0, 5.0).abs() < 1e-6);
    }

    #[test]
    fn regression_and_whiteness() {
        let noise = crate::signal::noise::gaussian(2000, 5);
        let x: Vec<f64> = (0..2000).map(|i| (i as f64 * 0.01).sin()).collect();
        let y: Vec<f64> = (0..2000).map(|i| 0.3 * x[i] + noise[i]).collect();
        let (b, se, z) = regression_z(&y, std::slice::from_ref(&x), 0).unwrap();
        assert!((b - 0.3).abs() < 3.0 * se && z > 5.0, "{b} {se} {z}");
        let (_, p_white) = ljung_box(&noise, 20);
        assert!(p_white > 0.01, "white noise flagged: p = {p_white}");
        let ar: Vec<f64> = (0..2000)
            .scan(0.0, |s, i| {
                *s = 0.8 * *s + noise[i];
                Some(*s)
            })
            .collect();
        assert!(ljung_box(&ar, 20).1 < 1e-10);
    }
}
