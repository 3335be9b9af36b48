//! The explicit Runge-Kutta methods the engine can use, behind one step type.
//!
//! Every step carries its continuous extension, so that switching functions can be
//! searched and outputs sampled anywhere inside it.

use super::{dop853, dopri5};

/// Which embedded pair integrates the modes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Method {
    /// Dormand-Prince 5(4), 4th-order dense output: cheap steps, for loose tolerances.
    Dopri5,
    /// Dormand-Prince 8(5,3), 7th-order dense output: far fewer steps at the tight
    /// tolerances that switching times to 1e-9 s need.
    Dop853,
}

impl Method {
    /// Order of the propagated solution.
    pub fn order(self) -> i32 {
        match self {
            Method::Dopri5 => 5,
            Method::Dop853 => 8,
        }
    }

    /// Take one step of size `h` from `y0` with derivative `f0`.
    pub fn step<const N: usize>(
        self,
        f: &mut impl FnMut(&[f64; N], &mut [f64; N]),
        y0: &[f64; N],
        f0: &[f64; N],
        h: f64,
        rtol: f64,
        atol: &[f64; N],
    ) -> Step<N> {
        match self {
            Method::Dopri5 => dopri5::step(f, y0, f0, h, rtol, atol),
            Method::Dop853 => dop853::step(f, y0, f0, h, rtol, atol),
        }
    }

    /// The factor by which to scale the step after a step with error norm `err`
    /// (safety 0.9, bounded to [0.2, 10]; the exponent is one over the order of the
    /// error estimator plus one).
    pub fn step_factor(self, err: f64) -> f64 {
        if err == 0.0 {
            return 10.0;
        }
        let exponent = match self {
            Method::Dopri5 => 1.0 / 5.0,
            Method::Dop853 => 1.0 / 8.0,
        };
        (0.9 * err.powf(-exponent)).clamp(0.2, 10.0)
    }
}

/// How a step's dense coefficients are combined.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Dense {
    /// Hairer's contd5: `y0 + th (r1 + th1 (r2 + th (r3 + th1 r4)))`.
    Dopri5,
    /// SciPy's Dop853DenseOutput: `y0 + th (F0 + th1 (F1 + th (F2 + ...)))`.
    Dop853,
}

/// One attempted step: the new state, the derivatives at both ends (FSAL), the scaled
/// error norm and the coefficients of the continuous extension over the step.
#[derive(Clone, Debug)]
pub struct Step<const N: usize> {
    pub h: f64,
    pub y0: [f64; N],
    pub y1: [f64; N],
    pub f0: [f64; N],
    pub f1: [f64; N],
    /// Weighted RMS of the local error estimate; the step is acceptable when <= 1.
    pub err: f64,
    pub(crate) dense: [[f64; N]; 7],
    pub(crate) kind: Dense,
}

impl<const N: usize> Step<N> {
    /// State at `theta` in [0, 1] of the step.
    pub fn dense(&self, theta: f64) -> [f64; N] {
        std::array::from_fn(|i| self.dense_component(theta, i))
    }

    /// Component `i` of the state at `theta` in [0, 1] of the step.
    pub fn dense_component(&self, theta: f64, i: usize) -> f64 {
        let t1 = 1.0 - theta;
        let r = &self.dense;
        match self.kind {
            Dense::Dopri5 => {
                self.y0[i] + theta * (r[0][i] + t1 * (r[1][i] + theta * (r[2][i] + t1 * r[3][i])))
            }
            Dense::Dop853 => {
                let mut acc = 0.0;
                for (j, row) in r.iter().enumerate().rev() {
                    acc += row[i];
                    acc *= if j % 2 == 0 { theta } else { t1 };
                }
                self.y0[i] + acc
            }
        }
    }

    /// A zero-length "step" holding one state, for emitting a sample at a point.
    pub(crate) fn constant(x: [f64; N]) -> Self {
        Step {
            h: 0.0,
            y0: x,
            y1: x,
            f0: [0.0; N],
            f1: [0.0; N],
            err: 0.0,
            dense: [[0.0; N]; 7],
            kind: Dense::Dopri5,
        }
    }
}

/// The scale of each component's error: `atol + rtol max(|y0|, |y1|)`.
pub(crate) fn scale<const N: usize>(y0: &[f64; N], y1: &[f64; N], rtol: f64, atol: &[f64; N]) -> [f64; N] {
    let mut s = [0.0; N];
    for i in 0..N {
        // Never zero: a component that is exactly zero with zero error must not be 0/0.
        s[i] = atol[i] + rtol * y0[i].abs().max(y1[i].abs()) + f64::MIN_POSITIVE;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y'' = -y as [t, y, y']: the solution is cos t. Fixed steps must converge at each
    /// method's order, and the dense output must carry its own accuracy.
    #[test]
    fn harmonic_oscillator_converges_at_each_methods_order() {
        let mut f = |y: &[f64; 3], d: &mut [f64; 3]| {
            d[0] = 1.0;
            d[1] = y[2];
            d[2] = -y[1];
        };
        for (method, n1, dense_order) in [(Method::Dopri5, 20, 4.0), (Method::Dop853, 8, 7.0)] {
            let mut run = |n: usize| {
                let h = 4.0 / n as f64;
                let mut y = [0.0, 1.0, 0.0];
                let mut d = [1.0, 0.0, -1.0];
                let mut dense_err: f64 = 0.0;
                for _ in 0..n {
                    let s = method.step(&mut f, &y, &d, h, 1e-6, &[1e-6; 3]);
                    let mid = s.dense(0.37);
                    dense_err = dense_err.max((mid[1] - mid[0].cos()).abs());
                    y = s.y1;
                    d = s.f1;
                }
                ((y[1] - 4f64.cos()).abs(), dense_err)
            };
            let (e1, d1) = run(n1);
            let (e2, d2) = run(2 * n1);
            let order = (e1 / e2).log2();
            let expect = method.order() as f64;
            assert!((expect - 0.4..expect + 0.8).contains(&order), "{method:?}: observed order {order}");
            let dorder = (d1 / d2).log2();
            assert!(dorder > dense_order + 0.5, "{method:?}: dense output order {dorder} ({d1:e}, {d2:e})");
        }
    }
}
