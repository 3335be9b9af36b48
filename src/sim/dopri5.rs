//! Dormand-Prince 5(4) with its 4th-order continuous extension.
//!
//! Coefficients from Hairer, Nørsett and Wanner, *Solving Ordinary Differential
//! Equations I* (2nd ed.), Table II.5.2, and the dense output of their code DOPRI5
//! (§II.6, "contd5"). The method is FSAL: the last stage of a step is the first of the
//! next, so an accepted step costs six evaluations of the right-hand side.
//!
//! The state is a fixed-size array so that steps never allocate; component 0 is the
//! independent variable of the *physical* system (time), which makes every system
//! autonomous and lets Hénon's method swap the independent variable (see `hybrid`).

use super::rk::{scale, Dense, Step};

const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// Take one step of size `h` from `y0` with derivative `f0`; `f` is the right-hand side.
/// `atol[i]` is the absolute tolerance of component i, `rtol` the relative one.
pub fn step<const N: usize>(
    f: &mut impl FnMut(&[f64; N], &mut [f64; N]),
    y0: &[f64; N],
    f0: &[f64; N],
    h: f64,
    rtol: f64,
    atol: &[f64; N],
) -> Step<N> {
    let k1 = *f0;
    let mut k2 = [0.0; N];
    let mut k3 = [0.0; N];
    let mut k4 = [0.0; N];
    let mut k5 = [0.0; N];
    let mut k6 = [0.0; N];
    let mut k7 = [0.0; N];
    let mut y = [0.0; N];
    for i in 0..N {
        y[i] = y0[i] + h * A21 * k1[i];
    }
    f(&y, &mut k2);
    for i in 0..N {
        y[i] = y0[i] + h * (A31 * k1[i] + A32 * k2[i]);
    }
    f(&y, &mut k3);
    for i in 0..N {
        y[i] = y0[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
    }
    f(&y, &mut k4);
    for i in 0..N {
        y[i] = y0[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
    }
    f(&y, &mut k5);
    for i in 0..N {
        y[i] = y0[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
    }
    f(&y, &mut k6);
    let mut y1 = [0.0; N];
    for i in 0..N {
        y1[i] = y0[i] + h * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i] + A76 * k6[i]);
    }
    f(&y1, &mut k7);
    let sc = scale(y0, &y1, rtol, atol);
    let mut sum = 0.0;
    for i in 0..N {
        let e = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
        sum += (e / sc[i]) * (e / sc[i]);
    }
    let err = (sum / N as f64).sqrt();
    let mut dense = [[0.0; N]; 7];
    for i in 0..N {
        let ydiff = y1[i] - y0[i];
        let bspl = h * k1[i] - ydiff;
        dense[0][i] = ydiff;
        dense[1][i] = bspl;
        dense[2][i] = ydiff - h * k7[i] - bspl;
        dense[3][i] = h * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i] + D7 * k7[i]);
    }
    Step { h, y0: *y0, y1, f0: k1, f1: k7, err, dense, kind: Dense::Dopri5 }
}
