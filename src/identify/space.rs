//! Parameter spaces: which parameters a fit frees, and the transform that maps each
//! onto the whole real line (so that the solver needs no bounds).

use crate::model::BeltModel;
use nalgebra::DVector;

/// One parameter of an effect.
#[derive(Clone, Copy, Debug)]
pub struct Param {
    pub name: &'static str,
    pub transform: Transform,
}

/// How a parameter is fitted: positive ones as their logarithm, fractions in (0, 1) as
/// their logit, phases as they are. Each then ranges over the whole real line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Transform {
    Log,
    Logit,
    Identity,
    /// Between two bounds (a logit scaled onto (lo, hi)): a constant that the sampling
    /// cannot resolve below `lo`, or that would make the model stiff beyond `hi`.
    Between(f64, f64),
    /// Above a bound (the logarithm of the excess): a constant the data cannot resolve
    /// below it.
    Above(f64),
}

impl Transform {
    pub fn z(self, v: f64) -> f64 {
        match self {
            Transform::Log => v.max(1e-300).ln(),
            Transform::Logit => Transform::Between(0.0, 1.0).z(v),
            Transform::Identity => v,
            Transform::Between(lo, hi) => {
                let f = ((v - lo) / (hi - lo)).clamp(1e-12, 1.0 - 1e-12);
                (f / (1.0 - f)).ln()
            }
            Transform::Above(lo) => (v - lo).max(1e-300).ln(),
        }
    }
    pub fn value(self, z: f64) -> f64 {
        match self {
            Transform::Log => z.exp(),
            Transform::Logit => Transform::Between(0.0, 1.0).value(z),
            Transform::Identity => z,
            Transform::Between(lo, hi) => lo + (hi - lo) / (1.0 + (-z).exp()),
            Transform::Above(lo) => lo + z.exp(),
        }
    }
    /// Whether `v` is at an end of its range: further out in the fitted coordinate than
    /// a fraction 3e-7 of the range from an end (|z| > 15), where the fit was stopped by
    /// the range, not by the data.
    pub fn at_bound(self, v: f64) -> bool {
        match self {
            Transform::Logit | Transform::Between(..) => self.z(v).abs() > 15.0,
            Transform::Log | Transform::Identity | Transform::Above(_) => false,
        }
    }

    /// d value / d z, to carry standard errors back.
    pub fn slope(self, v: f64) -> f64 {
        match self {
            Transform::Log => v,
            Transform::Logit => Transform::Between(0.0, 1.0).slope(v),
            Transform::Identity => 1.0,
            Transform::Between(lo, hi) => (v - lo) * (hi - v) / (hi - lo),
            Transform::Above(lo) => v - lo,
        }
    }
}

/// A model family over a parameter vector: which entries are free, how each is fitted,
/// and how a vector becomes a model.
pub struct Space<'a> {
    pub theta: Vec<f64>,
    pub free: Vec<usize>,
    pub transform: Vec<Transform>,
    pub build: &'a (dyn Fn(&[f64]) -> BeltModel + Sync),
}

impl Space<'_> {
    pub(crate) fn params(&self, z: &DVector<f64>) -> Vec<f64> {
        placed(&self.theta, &self.free, &self.transform, z)
    }
    pub(crate) fn z0(&self) -> DVector<f64> {
        DVector::from_iterator(self.free.len(), self.free.iter().map(|&i| self.transform[i].z(self.theta[i])))
    }
}

/// `theta` with its `free` entries set from the fitted coordinates `z`.
pub(crate) fn placed(theta: &[f64], free: &[usize], transform: &[Transform], z: &DVector<f64>) -> Vec<f64> {
    let mut p = theta.to_vec();
    for (k, &i) in free.iter().enumerate() {
        p[i] = transform[i].value(z[k]);
    }
    p
}
