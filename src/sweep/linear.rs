//! The linear stability of steady sliding: the equilibrium of a slip mode, the Jacobian
//! of the simulator's own right-hand side there (central differences, so that every
//! effect the simulator has enters as it is simulated), and its eigenvalues.
//!
//! Steady sliding is stable where every eigenvalue has a negative real part; on the
//! 1-DOF slider with a linear law the pair is `(-N mu' ± sqrt(N^2 mu'^2 - 4 m k)) / 2m`,
//! unstable exactly where the friction slope mu' is negative (no damper).

use crate::sim::hybrid::HybridSystem;
use nalgebra::{DMatrix, DVector};

/// Steady sliding at one operating point.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Steady {
    /// The equilibrium's coordinates, by name.
    pub state: Vec<(&'static str, f64)>,
    /// The slope of the friction law at the sliding speed [N s/m, or 1/(m/s) for a
    /// coefficient]: negative where friction weakens with speed.
    pub slope: f64,
    /// Eigenvalues of the Jacobian (real, imaginary) [1/s].
    pub eigenvalues: Vec<(f64, f64)>,
    /// What the linearization leaves out or assumes (a rippling belt taken as steady).
    pub note: Option<String>,
}

impl Steady {
    /// The largest real part: the growth rate of the least stable mode [1/s].
    pub fn growth(&self) -> f64 {
        self.eigenvalues.iter().map(|e| e.0).fold(f64::NEG_INFINITY, f64::max)
    }
    /// The frequency of the least stable mode [Hz] (0 for a real eigenvalue).
    pub fn frequency(&self) -> f64 {
        let g = self.growth();
        let im = self.eigenvalues.iter().filter(|e| e.0 == g).map(|e| e.1.abs()).fold(0.0, f64::max);
        im / (2.0 * std::f64::consts::PI)
    }
    /// Every eigenvalue has a real part below zero, by more than the Jacobian resolves.
    pub fn stable(&self) -> bool {
        self.growth() < -self.resolution()
    }
    /// The largest real part is zero within what the Jacobian resolves (an undamped rig
    /// on a flat stretch of its law): neither growth nor decay is shown.
    pub fn marginal(&self) -> bool {
        self.growth().abs() <= self.resolution()
    }
    /// What the central differences resolve of a real part: 1e-6 of the largest
    /// eigenvalue's magnitude.
    fn resolution(&self) -> f64 {
        1e-6 * self.eigenvalues.iter().map(|e| e.0.hypot(e.1)).fold(0.0, f64::max)
    }
}

/// Which components of a hybrid system's state a linearization uses.
pub struct Layout<'a> {
    /// Unknowns of the equilibrium (the others are held at the given state).
    pub unknowns: &'a [usize],
    /// The right-hand side's rows that vanish at the equilibrium, one per unknown.
    pub balance: &'a [usize],
    /// The state's coordinates of the linear flow.
    pub flow: &'a [usize],
}

/// The equilibrium of `sys` in `mode` near `z0` (Newton on the balance rows, held at
/// `z0` elsewhere), and the Jacobian of the flow there.
pub fn linearize<const N: usize, S: HybridSystem<N>>(
    sys: &S,
    mode: &S::Mode,
    z0: [f64; N],
    layout: &Layout,
) -> Result<([f64; N], DMatrix<f64>), String> {
    let scales = sys.scales();
    let step = |k: usize, z: &[f64; N]| 1e-6 * scales[k].max(z[k].abs());
    let rhs = |z: &[f64; N]| {
        let mut d = [0.0; N];
        sys.rhs(mode, z, &mut d);
        d
    };
    let jac = |z: &[f64; N], rows: &[usize], cols: &[usize]| {
        let mut j = DMatrix::zeros(rows.len(), cols.len());
        for (c, &k) in cols.iter().enumerate() {
            let h = step(k, z);
            let (mut zp, mut zm) = (*z, *z);
            zp[k] += h;
            zm[k] -= h;
            let (dp, dm) = (rhs(&zp), rhs(&zm));
            for (r, &i) in rows.iter().enumerate() {
                j[(r, c)] = (dp[i] - dm[i]) / (2.0 * h);
            }
        }
        j
    };
    let mut z = z0;
    for _ in 0..8 {
        let d = rhs(&z);
        let r = DVector::from_iterator(layout.balance.len(), layout.balance.iter().map(|&i| d[i]));
        let j = jac(&z, layout.balance, layout.unknowns);
        let dz = j
            .lu()
            .solve(&(-r))
            .ok_or("the equilibrium's equations are singular: no unique steady sliding")?;
        for (c, &k) in layout.unknowns.iter().enumerate() {
            z[k] += dz[c];
        }
        if layout.unknowns.iter().enumerate().all(|(c, &k)| dz[c].abs() <= 1e-13 * scales[k].max(z[k].abs()))
        {
            break;
        }
    }
    if z.iter().any(|v| !v.is_finite()) {
        return Err("the equilibrium is not finite".into());
    }
    Ok((z, jac(&z, layout.flow, layout.flow)))
}

/// Eigenvalues of a real square matrix as (real, imaginary) pairs, by real part.
pub fn eigenvalues(j: DMatrix<f64>) -> Vec<(f64, f64)> {
    let mut e: Vec<(f64, f64)> = j.complex_eigenvalues().iter().map(|c| (c.re, c.im)).collect();
    e.sort_by(|a, b| b.0.total_cmp(&a.0).then(b.1.total_cmp(&a.1)));
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_damped_oscillator_has_its_closed_form_pair() {
        let (m, c, k) = (2.0_f64, 0.3_f64, 50.0_f64);
        let j = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -k / m, -c / m]);
        let e = eigenvalues(j);
        let re = -c / (2.0 * m);
        let im = (k / m - re * re).sqrt();
        assert!((e[0].0 - re).abs() < 1e-12 && (e[0].1 - im).abs() < 1e-12, "{e:?}");
        assert!((e[1].1 + im).abs() < 1e-12);
    }
}
