//! Dormand-Prince 8(5,3) with its 7th-order continuous extension.
//!
//! Hairer, Nørsett and Wanner, *Solving Ordinary Differential Equations I* (2nd ed.),
//! code DOP853; the error norm combines the 5th- and 3rd-order estimators as there
//! (and as SciPy's `DOP853` does), and the dense output needs three extra stages.
//! Coefficients: `dop853_coefficients.rs`, generated from SciPy's table.

use super::dop853_coefficients::{A, D, E3_SUB, E5};
use super::rk::{scale, Dense, Step};

const STAGES: usize = 12;

/// Take one step of size `h` from `y0` with derivative `f0`.
pub fn step<const N: usize>(
    f: &mut impl FnMut(&[f64; N], &mut [f64; N]),
    y0: &[f64; N],
    f0: &[f64; N],
    h: f64,
    rtol: f64,
    atol: &[f64; N],
) -> Step<N> {
    let mut k = [[0.0; N]; 16];
    k[0] = *f0;
    let mut y = [0.0; N];
    // Stage by stage over the components (vectorises), skipping the tableau's zeros.
    let combine = |k: &[[f64; N]; 16], row: &[f64; 16], upto: usize, y: &mut [f64; N]| {
        let mut acc = [0.0; N];
        for j in 0..upto {
            let a = row[j];
            if a != 0.0 {
                for i in 0..N {
                    acc[i] += a * k[j][i];
                }
            }
        }
        for i in 0..N {
            y[i] = y0[i] + h * acc[i];
        }
    };
    for s in 1..STAGES {
        combine(&k, &A[s], s, &mut y);
        let mut d = [0.0; N];
        f(&y, &mut d);
        k[s] = d;
    }
    // The propagated solution: weights B = A[12][..12].
    let mut y1 = [0.0; N];
    combine(&k, &A[STAGES], STAGES, &mut y1);
    let mut f1 = [0.0; N];
    f(&y1, &mut f1);
    k[STAGES] = f1;
    let sc = scale(y0, &y1, rtol, atol);
    let mut a5 = [0.0; N];
    let mut a3 = [0.0; N];
    for j in 0..=STAGES {
        let (w5, w3) = (E5[j], if j < STAGES { A[STAGES][j] } else { 0.0 });
        for i in 0..N {
            a5[i] += w5 * k[j][i];
            a3[i] += w3 * k[j][i];
        }
    }
    for &(j, sub) in &E3_SUB {
        for i in 0..N {
            a3[i] -= sub * k[j][i];
        }
    }
    let (mut e5, mut e3) = (0.0, 0.0);
    for i in 0..N {
        e5 += (a5[i] / sc[i]) * (a5[i] / sc[i]);
        e3 += (a3[i] / sc[i]) * (a3[i] / sc[i]);
    }
    let err = if e5 == 0.0 && e3 == 0.0 { 0.0 } else { h.abs() * e5 / ((e5 + 0.01 * e3) * N as f64).sqrt() };
    // Three extra stages for the continuous extension.
    for s in STAGES + 1..16 {
        combine(&k, &A[s], s, &mut y);
        let mut d = [0.0; N];
        f(&y, &mut d);
        k[s] = d;
    }
    let mut dense = [[0.0; N]; 7];
    for i in 0..N {
        let dy = y1[i] - y0[i];
        dense[0][i] = dy;
        dense[1][i] = h * f0[i] - dy;
        dense[2][i] = 2.0 * dy - h * (f1[i] + f0[i]);
    }
    for r in 0..4 {
        let mut acc = [0.0; N];
        for j in 0..16 {
            let d = D[r][j];
            if d != 0.0 {
                for i in 0..N {
                    acc[i] += d * k[j][i];
                }
            }
        }
        for i in 0..N {
            dense[3 + r][i] = h * acc[i];
        }
    }
    Step { h, y0: *y0, y1, f0: *f0, f1, err, dense, kind: Dense::Dop853 }
}

#[cfg(test)]
mod tests {
    use super::super::dop853_coefficients::C;
    use super::*;

    /// Each stage's weights sum to its node (the consistency the autonomous form, which
    /// never uses C directly, relies on), and the weights B sum to one.
    #[test]
    fn tableau_rows_sum_to_their_nodes() {
        for s in 0..16 {
            let sum: f64 = A[s].iter().sum();
            assert!((sum - C[s]).abs() < 1e-14, "stage {s}: {sum} vs {}", C[s]);
        }
        let b: f64 = A[STAGES][..STAGES].iter().sum();
        assert!((b - 1.0).abs() < 1e-14);
    }
}
