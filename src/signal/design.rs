//! Digital low-pass designs in second-order sections, each equal to SciPy's
//! (`output='sos'`, `btype='low'`, `analog=False`): the elliptic (Cauer) filter the
//! paper uses, `scipy.signal.ellip`; the Butterworth filter of the EMPS benchmark's
//! reference identification, `scipy.signal.butter`; and the Chebyshev type I filter
//! that `scipy.signal.decimate` runs before it downsamples, `scipy.signal.cheby1`.
//!
//! The chain is SciPy's: the analog prototype (`buttap`, `cheb1ap`, `ellipap` (Orfanidis, "Lecture notes on
//! elliptic filter design", 2006, eqs. 49 and 56; Lutovac, Tosic and Evans, "Filter design
//! for signal processing", ch. 5 and 12), the prewarped frequency scaling `lp2lp_zpk`, the
//! bilinear transform `bilinear_zpk` at fs = 2, and `zpk2sos` with the 'nearest' pairing.
//! Each step keeps SciPy's operation order and its sorting and tie rules, so the sections
//! come out in the same order with the same values, not only with the same response.

use std::f64::consts::PI;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// The smallest complex type the design needs; `Div` is Smith's algorithm as NumPy does it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Complex {
    re: f64,
    im: f64,
}

impl Complex {
    const ZERO: Complex = Complex { re: 0.0, im: 0.0 };

    fn new(re: f64, im: f64) -> Self {
        Complex { re, im }
    }

    fn real(re: f64) -> Self {
        Complex { re, im: 0.0 }
    }

    fn conj(self) -> Self {
        Complex { re: self.re, im: -self.im }
    }

    fn abs(self) -> f64 {
        self.re.hypot(self.im)
    }

    /// `np.isreal`: exactly zero imaginary part.
    fn is_real(self) -> bool {
        self.im == 0.0
    }
}

impl Add for Complex {
    type Output = Complex;
    fn add(self, o: Complex) -> Complex {
        Complex::new(self.re + o.re, self.im + o.im)
    }
}

impl Sub for Complex {
    type Output = Complex;
    fn sub(self, o: Complex) -> Complex {
        Complex::new(self.re - o.re, self.im - o.im)
    }
}

impl Mul for Complex {
    type Output = Complex;
    fn mul(self, o: Complex) -> Complex {
        Complex::new(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)
    }
}

impl Div for Complex {
    type Output = Complex;
    fn div(self, o: Complex) -> Complex {
        let (a, b, c, d) = (self.re, self.im, o.re, o.im);
        if c.abs() >= d.abs() {
            if c == 0.0 && d == 0.0 {
                return Complex::new(a / c.abs(), b / c.abs());
            }
            let rat = d / c;
            let scl = 1.0 / (c + d * rat);
            Complex::new((a + b * rat) * scl, (b - a * rat) * scl)
        } else {
            let rat = c / d;
            let scl = 1.0 / (d + c * rat);
            Complex::new((a * rat + b) * scl, (b * rat - a) * scl)
        }
    }
}

impl Neg for Complex {
    type Output = Complex;
    fn neg(self) -> Complex {
        Complex::new(-self.re, -self.im)
    }
}

fn product(values: &[Complex]) -> Complex {
    values.iter().fold(Complex::real(1.0), |acc, &v| acc * v)
}

/// `10^x - 1` without cancellation for small x (SciPy's `_pow10m1`).
fn pow10m1(x: f64) -> f64 {
    (std::f64::consts::LN_10 * x).exp_m1()
}

/// K(1 - m1), the complete elliptic integral of the first kind from the complementary
/// parameter, by the arithmetic-geometric mean: K(m) = pi / (2 AGM(1, sqrt(1 - m)))
/// (DLMF 19.8.5). Taking `m1` directly keeps full accuracy as m -> 1, as `ellipkm1` does.
fn ellipk_complement(m1: f64) -> f64 {
    if m1 == 0.0 {
        return f64::INFINITY;
    }
    let (mut a, mut b) = (1.0_f64, m1.sqrt());
    for _ in 0..64 {
        if (a - b).abs() <= f64::EPSILON * a {
            break;
        }
        (a, b) = (0.5 * (a + b), (a * b).sqrt());
    }
    PI / (2.0 * a)
}

/// K(m), SciPy's `special.ellipk`.
fn ellipk(m: f64) -> f64 {
    ellipk_complement(1.0 - m)
}

/// Jacobi sn, cn and dn of parameter m in [0, 1], as `special.ellipj` (Cephes `ellpj`):
/// descending Landen / AGM scale and backward recurrence of the amplitude (DLMF 22.20(ii)),
/// first-order expansions in m for m < 1e-9 and in 1 - m for m > 1 - 1e-10 (DLMF 22.10), and
/// dn = sqrt(1 - m sn^2) where cos(phi_1 - phi_0) is too small to divide by.
fn ellipj(u: f64, m: f64) -> (f64, f64, f64) {
    if m < 1e-9 {
        let (t, b) = (u.sin(), u.cos());
        let ai = 0.25 * m * (u - t * b);
        return (t - ai * b, b + ai * t, 1.0 - 0.5 * m * t * t);
    }
    if m >= 0.9999999999 {
        let ai = 0.25 * (1.0 - m);
        let (b, t) = (u.cosh(), u.tanh());
        let sech = 1.0 / b;
        let twon = b * u.sinh();
        let sn = t + ai * (twon - u) / (b * b);
        let ai = ai * t * sech;
        return (sn, sech - ai * (twon - u), sech + ai * (twon + u));
    }
    // AGM scale: a_i, c_i until c_i / a_i is below the rounding unit (at most 8 steps).
    let mut a = [0.0_f64; 9];
    let mut c = [0.0_f64; 9];
    a[0] = 1.0;
    c[0] = m.sqrt();
    let mut b = (1.0 - m).sqrt();
    let mut twon = 1.0;
    let mut i = 0;
    while (c[i] / a[i]).abs() > f64::EPSILON / 2.0 && i < 8 {
        let ai = a[i];
        i += 1;
        c[i] = 0.5 * (ai - b);
        let g = (ai * b).sqrt();
        a[i] = 0.5 * (ai + b);
        b = g;
        twon *= 2.0;
    }
    // Backward recurrence of the amplitude phi_i down to phi_0.
    let mut phi = twon * a[i] * u;
    let mut prev = phi;
    while i > 0 {
        let t = c[i] * phi.sin() / a[i];
        prev = phi;
        phi = 0.5 * (t.asin() + phi);
        i -= 1;
    }
    let (sn, cn) = (phi.sin(), phi.cos());
    let dnfac = (phi - prev).cos();
    let dn = if dnfac.abs() < 0.1 { (1.0 - m * sn * sn).sqrt() } else { cn / dnfac };
    (sn, cn, dn)
}

/// Solve the degree equation n K(m)/K'(m) = K(m1)/K'(m1) for m through the nomes:
/// q = q1^(1/n), m = 16 q (sum q^(i(i+1)) / (1 + 2 sum q^(i^2)))^4, truncated at the
/// eighth term as SciPy's `_ellipdeg` (Orfanidis eq. 49). Near m = 1 (high order, loose
/// rp and rs) 1 - m carries the rounding of m magnified, so the sums are added in NumPy's
/// pairwise order.
fn ellipdeg(n: usize, m1: f64) -> f64 {
    let q1 = (-PI * ellipk_complement(m1) / ellipk(m1)).exp();
    let q = q1.powf(1.0 / n as f64);
    let terms = |power: fn(usize) -> usize, from: usize| {
        let t: Vec<f64> = (from..from + 8).map(|i| q.powf(power(i) as f64)).collect();
        ((t[0] + t[1]) + (t[2] + t[3])) + ((t[4] + t[5]) + (t[6] + t[7]))
    };
    let num = terms(|i| i * (i + 1), 0);
    let den = 1.0 + 2.0 * terms(|i| i * i, 1);
    16.0 * q * (num / den).powf(4.0)
}

/// Real z with w = sc(z | 1 - m), SciPy's `_arc_jac_sc1`: z = Im sn^-1(i w | m) by the
/// Landen sequence of `_arc_jac_sn` (Orfanidis eq. 56). For an imaginary argument every
/// Landen step stays on the imaginary axis, so the recursion runs on Im alone and the
/// final arcsin(i y) is i asinh(y).
fn arc_jac_sc1(w: f64, m: f64) -> Result<f64, String> {
    let k = m.sqrt();
    if k == 1.0 {
        return Ok(w.atan());
    }
    let complement = |x: f64| ((1.0 - x) * (1.0 + x)).sqrt();
    let mut ks = vec![k];
    while let Some(&last) = ks.last().filter(|&&v| v != 0.0) {
        if ks.len() > 10 {
            return Err("ellip: Landen transformation not converging".into());
        }
        let kp = complement(last);
        ks.push((1.0 - kp) / (1.0 + kp));
    }
    let big_k = ks[1..].iter().fold(1.0, |acc, &kn| acc * (1.0 + kn)) * PI / 2.0;
    let y = ks.windows(2).fold(w, |y, pair| {
        let kw = pair[0] * y;
        2.0 * y / ((1.0 + pair[1]) * (1.0 + (1.0 + kw * kw).sqrt()))
    });
    Ok(big_k * (2.0 / PI * y.asinh()))
}

/// Zeros, poles and gain of the analog elliptic prototype with cutoff 1 rad/s, SciPy's
/// `ellipap`.
fn ellipap(n: usize, rp: f64, rs: f64) -> Result<(Vec<Complex>, Vec<Complex>, f64), String> {
    if n == 1 {
        let p = -(1.0 / pow10m1(0.1 * rp)).sqrt();
        return Ok((Vec::new(), vec![Complex::real(p)], -p));
    }
    let eps_sq = pow10m1(0.1 * rp);
    let eps = eps_sq.sqrt();
    let ck1_sq = eps_sq / pow10m1(0.1 * rs);
    if ck1_sq == 0.0 {
        return Err("ellip: cannot design a filter with the given rp and rs".into());
    }
    let k1 = ellipk(ck1_sq);
    let m = ellipdeg(n, ck1_sq);
    let capk = ellipk(m);
    let r = arc_jac_sc1(1.0 / eps, ck1_sq)?;
    let v0 = capk * r / (n as f64 * k1);
    let (sv, cv, dv) = ellipj(v0, 1.0 - m);

    let mut zeros = Vec::new();
    let mut poles = Vec::new();
    for j in ((1 - n % 2)..n).step_by(2) {
        let (s, c, d) = ellipj(j as f64 * capk / n as f64, m);
        if s.abs() > 2e-16 {
            zeros.push(Complex::new(0.0, 1.0 / (m.sqrt() * s)));
        }
        let num = Complex::new(c * d * sv * cv, s * dv);
        let dsv = d * sv;
        poles.push(-num / Complex::real(1.0 - dsv * dsv));
    }
    let conjugates: Vec<Complex> = zeros.iter().map(|z| z.conj()).collect();
    zeros.extend(conjugates);
    // The odd order's real pole (j = 0) has no conjugate partner.
    let scale = poles.iter().map(|p| p.re * p.re + p.im * p.im).sum::<f64>().sqrt();
    let partners: Vec<Complex> = poles
        .iter()
        .filter(|p| n.is_multiple_of(2) || p.im.abs() > 2e-16 * scale)
        .map(|p| p.conj())
        .collect();
    poles.extend(partners);

    let neg = |v: &[Complex]| v.iter().map(|&x| -x).collect::<Vec<_>>();
    let mut k = (product(&neg(&poles)) / product(&neg(&zeros))).re;
    if n.is_multiple_of(2) {
        k /= (1.0 + eps_sq).sqrt();
    }
    Ok((zeros, poles, k))
}

/// Scale the prototype to cutoff `wo` (`lp2lp_zpk`), then map it to the z-plane with the
/// bilinear transform at fs = 2 (`bilinear_zpk`); the zeros at infinity land at z = -1.
fn lowpass_bilinear(z: &[Complex], p: &[Complex], k: f64, wo: f64) -> (Vec<Complex>, Vec<Complex>, f64) {
    let degree = p.len() - z.len();
    let scale = |v: &[Complex]| v.iter().map(|&x| x * Complex::real(wo)).collect::<Vec<_>>();
    let (z, p, k) = (scale(z), scale(p), k * wo.powf(degree as f64));
    let fs2 = Complex::real(4.0);
    let map = |v: &[Complex]| v.iter().map(|&x| (fs2 + x) / (fs2 - x)).collect::<Vec<_>>();
    let gap = |v: &[Complex]| product(&v.iter().map(|&x| fs2 - x).collect::<Vec<_>>());
    let k_z = k * (gap(&z) / gap(&p)).re;
    let mut z_z = map(&z);
    z_z.extend(std::iter::repeat_n(Complex::real(-1.0), degree));
    (z_z, map(&p), k_z)
}

/// SciPy's `_cplxreal`: the reals, and one member (positive imaginary part, averaged with
/// its partner) of each conjugate pair, both sorted as SciPy sorts them.
fn cplxreal(z: &[Complex]) -> Result<(Vec<Complex>, Vec<f64>), String> {
    let tol = 100.0 * f64::EPSILON;
    let mut z = z.to_vec();
    let order = |a: f64, b: f64| a.partial_cmp(&b).unwrap_or(std::cmp::Ordering::Equal);
    z.sort_by(|a, b| order(a.re, b.re).then(order(a.im.abs(), b.im.abs())));
    let (real, cplx): (Vec<Complex>, Vec<Complex>) = z.into_iter().partition(|v| v.im.abs() <= tol * v.abs());
    let zr = real.iter().map(|v| v.re).collect();
    let mut zp: Vec<Complex> = cplx.iter().copied().filter(|v| v.im > 0.0).collect();
    let mut zn: Vec<Complex> = cplx.iter().copied().filter(|v| v.im < 0.0).collect();
    let unmatched = || "ellip: a complex root has no matching conjugate".to_string();
    if zp.len() != zn.len() {
        return Err(unmatched());
    }
    // Runs of (nearly) equal real part are re-sorted by imaginary magnitude.
    let mut start = 0;
    while start < zp.len() {
        let mut stop = start;
        while stop + 1 < zp.len() && zp[stop + 1].re - zp[stop].re <= tol * zp[stop].abs() {
            stop += 1;
        }
        for half in [&mut zp, &mut zn] {
            half[start..=stop].sort_by(|a, b| order(a.im.abs(), b.im.abs()));
        }
        start = stop + 1;
    }
    if zp.iter().zip(&zn).any(|(a, b)| (*a - b.conj()).abs() > tol * b.abs()) {
        return Err(unmatched());
    }
    let zc = zp.iter().zip(&zn).map(|(a, b)| (*a + b.conj()) / Complex::real(2.0)).collect();
    Ok((zc, zr))
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Real,
    Complex,
    Any,
}

/// Index of the element of `from` nearest to `to` among those of the given kind, first on
/// ties (`_nearest_real_complex_idx`).
fn nearest(from: &[Complex], to: Complex, kind: Kind) -> Option<usize> {
    let fits = |v: &Complex| match kind {
        Kind::Real => v.is_real(),
        Kind::Complex => !v.is_real(),
        Kind::Any => true,
    };
    argmin(from.iter().enumerate().filter(|(_, v)| fits(v)).map(|(i, v)| (i, (*v - to).abs())))
}

/// First index of the smallest key, as `np.argmin`.
fn argmin(keyed: impl Iterator<Item = (usize, f64)>) -> Option<usize> {
    keyed
        .fold(None, |best: Option<(usize, f64)>, (i, key)| match best {
            Some((_, b)) if !(key < b) => best,
            _ => Some((i, key)),
        })
        .map(|(i, _)| i)
}

/// "Worst" digital pole: the one closest to the unit circle.
fn worst(p: &[Complex], pick: impl Fn(&Complex) -> bool) -> Option<usize> {
    argmin(p.iter().enumerate().filter(|(_, v)| pick(v)).map(|(i, v)| (i, (1.0 - v.abs()).abs())))
}

/// Remove and return the root that `find` picks; none left is an error, not a panic.
fn take(roots: &mut Vec<Complex>, find: impl FnOnce(&[Complex]) -> Option<usize>) -> Result<Complex, String> {
    let i = find(roots).ok_or_else(|| "zpk2sos: no root of the kind needed is left to pair".to_string())?;
    Ok(roots.remove(i))
}

/// One section from up to two zeros and two poles (`_single_zpksos`): the polynomials are
/// right-aligned in b and a.
fn section(z: &[Complex], p: &[Complex]) -> [f64; 6] {
    let poly = |roots: &[Complex]| {
        roots.iter().fold(vec![Complex::real(1.0)], |c, &r| {
            let mut next = vec![Complex::ZERO; c.len() + 1];
            for (i, &ci) in c.iter().enumerate() {
                next[i] = next[i] + ci;
                next[i + 1] = next[i + 1] + ci * -r;
            }
            next
        })
    };
    let mut sos = [0.0; 6];
    for (offset, roots) in [(3, z), (6, p)] {
        let c = poly(roots);
        for (slot, v) in sos[offset - c.len()..offset].iter_mut().zip(&c) {
            *slot = v.re;
        }
    }
    sos
}

/// SciPy's `zpk2sos` for a digital filter with `pairing='nearest'`: pair the pole closest
/// to the unit circle with its nearest zero, fill sections from the last one backwards, and
/// put the gain in the first section.
fn zpk2sos(z: &[Complex], p: &[Complex], k: f64) -> Result<Vec<[f64; 6]>, String> {
    if z.is_empty() && p.is_empty() {
        return Ok(vec![[k, 0.0, 0.0, 1.0, 0.0, 0.0]]);
    }
    let (mut z, mut p) = (z.to_vec(), p.to_vec());
    let len = z.len().max(p.len());
    z.resize(len, Complex::ZERO);
    p.resize(len, Complex::ZERO);
    let n_sections = len.div_ceil(2);
    if len % 2 == 1 {
        z.push(Complex::ZERO);
        p.push(Complex::ZERO);
    }
    let flatten = |v: &[Complex]| -> Result<Vec<Complex>, String> {
        let (c, r) = cplxreal(v)?;
        Ok(c.into_iter().chain(r.into_iter().map(Complex::real)).collect())
    };
    let (mut z, mut p) = (flatten(&z)?, flatten(&p)?);
    let count_real = |v: &[Complex]| v.iter().filter(|x| x.is_real()).count();

    let mut sos = vec![[0.0; 6]; n_sections];
    for si in (0..n_sections).rev() {
        let p1 = take(&mut p, |v| worst(v, |_| true))?;
        sos[si] = if p1.is_real() && count_real(&p) == 0 {
            // The last real pole: a first-order section padded with a root at the origin.
            let z1 = take(&mut z, |v| nearest(v, p1, Kind::Real))?;
            section(&[z1, Complex::ZERO], &[p1, Complex::ZERO])
        } else if p.len() + 1 == z.len() && !p1.is_real() && count_real(&p) == 1 && count_real(&z) == 1 {
            // One real pole and one real zero remain for each other: take a complex zero.
            let z1 = take(&mut z, |v| nearest(v, p1, Kind::Complex))?;
            section(&[z1, z1.conj()], &[p1, p1.conj()])
        } else {
            let p2 = if p1.is_real() { take(&mut p, |v| worst(v, |v| v.is_real()))? } else { p1.conj() };
            if z.is_empty() {
                section(&[], &[p1, p2])
            } else {
                let z1 = take(&mut z, |v| nearest(v, p1, Kind::Any))?;
                if !z1.is_real() {
                    section(&[z1, z1.conj()], &[p1, p2])
                } else if z.is_empty() {
                    section(&[z1], &[p1, p2])
                } else {
                    let z2 = take(&mut z, |v| nearest(v, p1, Kind::Real))?;
                    section(&[z1, z2], &[p1, p2])
                }
            }
        };
    }
    for b in &mut sos[0][..3] {
        *b *= k;
    }
    Ok(sos)
}

/// The cutoff of a digital design, prewarped for the bilinear transform at fs = 2.
fn check_design(name: &str, order: usize, wn: f64) -> Result<f64, String> {
    if !(1..=12).contains(&order) {
        return Err(format!("{name}: order must be in 1..=12, got {order}"));
    }
    if !(wn > 0.0 && wn < 1.0) {
        return Err(format!("{name}: cutoff Wn must be in (0, 1) (fraction of Nyquist), got {wn}"));
    }
    Ok(2.0 * 2.0 * (PI * wn / 2.0).tan())
}

/// The angles `pi m / (2 n)`, m = -n+1, -n+3, ..., n-1, of the all-pole prototypes.
fn pole_angles(n: usize) -> impl Iterator<Item = f64> {
    (0..n).map(move |i| PI * (2.0 * i as f64 - n as f64 + 1.0) / (2.0 * n as f64))
}

/// Digital Butterworth low-pass of order `order` (1..=12) with its -3 dB point at `wn`
/// (a fraction of the Nyquist frequency), as `scipy.signal.butter(order, wn,
/// output='sos')`: the poles of `buttap`, `-exp(i theta)`, through the same bilinear chain.
pub fn butter_sos(order: usize, wn: f64) -> Result<Vec<[f64; 6]>, String> {
    let warped = check_design("butter", order, wn)?;
    let p: Vec<Complex> = pole_angles(order).map(|th| -Complex::new(th.cos(), th.sin())).collect();
    let (z, p, k) = lowpass_bilinear(&[], &p, 1.0, warped);
    zpk2sos(&z, &p, k)
}

/// Digital Chebyshev type I low-pass with `rp_db` of passband ripple, the edge of the
/// ripple band at `wn`, as `scipy.signal.cheby1(order, rp_db, wn, output='sos')`: the
/// poles of `cheb1ap`, `-sinh(mu + i theta)`, through the same bilinear chain.
pub fn cheby1_sos(order: usize, rp_db: f64, wn: f64) -> Result<Vec<[f64; 6]>, String> {
    let warped = check_design("cheby1", order, wn)?;
    if !(rp_db > 0.0) || !rp_db.is_finite() {
        return Err(format!("cheby1: passband ripple rp must be a positive number of dB, got {rp_db}"));
    }
    let eps = pow10m1(0.1 * rp_db).sqrt();
    let mu = (1.0 / eps).asinh() / order as f64;
    let p: Vec<Complex> =
        pole_angles(order).map(|th| -Complex::new(mu.sinh() * th.cos(), mu.cosh() * th.sin())).collect();
    let mut k = product(&p.iter().map(|&x| -x).collect::<Vec<_>>()).re;
    if order.is_multiple_of(2) {
        k /= (1.0 + eps * eps).sqrt();
    }
    let (z, p, k) = lowpass_bilinear(&[], &p, k, warped);
    zpk2sos(&z, &p, k)
}

/// Digital elliptic low-pass of order `order` (1..=12) with `rp_db` of passband ripple,
/// `rs_db` of stopband attenuation and cutoff `wn` as a fraction of the Nyquist frequency,
/// as second-order sections `[b0, b1, b2, 1, a1, a2]` in SciPy's order.
pub fn ellip_sos(order: usize, rp_db: f64, rs_db: f64, wn: f64) -> Result<Vec<[f64; 6]>, String> {
    let warped = check_design("ellip", order, wn)?;
    if !(rp_db > 0.0) || !rp_db.is_finite() {
        return Err(format!("ellip: passband ripple rp must be a positive number of dB, got {rp_db}"));
    }
    if !(rs_db > rp_db) || !rs_db.is_finite() {
        return Err(format!("ellip: stopband attenuation rs must exceed rp ({rp_db} dB), got {rs_db}"));
    }
    let (z, p, k) = ellipap(order, rp_db, rs_db)?;
    let (z, p, k) = lowpass_bilinear(&z, &p, k, warped);
    zpk2sos(&z, &p, k)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signal::fixture;

    /// Design every row group of a fixture (one row per section, `section` counting from
    /// 0) with `design` and compare each coefficient relative to its section's largest;
    /// returns the number of designs and the worst error.
    fn compare(name: &str, design: impl Fn(&[f64], &dyn Fn(&str) -> usize) -> Vec<[f64; 6]>) -> (usize, f64) {
        let table = fixture::read(name);
        let col = |name: &str| table.column_index(name);
        let sec = col("section");
        let coef: Vec<usize> = ["b0", "b1", "b2", "a0", "a1", "a2"].iter().map(|c| col(c)).collect();
        let (mut worst, mut designs, mut row) = (0.0_f64, 0, 0);
        while row < table.rows.len() {
            let sos = design(&table.rows[row], &col);
            designs += 1;
            for (i, s) in sos.iter().enumerate() {
                let want = &table.rows[row + i];
                assert_eq!(want[sec] as usize, i, "{name}: section count differs at row {row}");
                let scale = coef.iter().map(|&c| want[c].abs()).fold(0.0, f64::max);
                for (j, &c) in coef.iter().enumerate() {
                    let err = (s[j] - want[c]).abs() / scale;
                    worst = worst.max(err);
                    assert!(err < 1e-9, "{name} row {}: coef {j}: {} vs {}", row + i, s[j], want[c]);
                }
            }
            row += sos.len();
            assert!(
                row >= table.rows.len() || table.rows[row][sec] == 0.0,
                "{name}: more sections at row {row}"
            );
        }
        (designs, worst)
    }

    #[test]
    fn matches_scipy_ellip_sos() {
        let (n, worst) = compare("ellip_sos.csv", |r, col| {
            ellip_sos(r[col("order")] as usize, r[col("rp")], r[col("rs")], r[col("wn")]).unwrap()
        });
        eprintln!("ellip_sos: {n} designs, worst relative error {worst:.2e}");
    }

    #[test]
    fn matches_scipy_butter_and_cheby1_sos() {
        let (n, worst) = compare("lowpass_sos.csv", |r, col| {
            let (order, wn) = (r[col("order")] as usize, r[col("wn")]);
            match r[col("kind")] as u8 {
                0 => butter_sos(order, wn).unwrap(),
                _ => cheby1_sos(order, r[col("rp")], wn).unwrap(),
            }
        });
        assert_eq!(n, 12 * 5 * 4);
        eprintln!("butter_sos, cheby1_sos: {n} designs, worst relative error {worst:.2e}");
    }

    #[test]
    fn jacobi_functions_satisfy_identities() {
        for &m in &[0.0, 1e-12, 0.3, 0.9, 0.999999, 1.0 - 1e-12] {
            for &u in &[0.0, 0.4, 1.1, 2.5] {
                let (sn, cn, dn) = ellipj(u, m);
                assert!((sn * sn + cn * cn - 1.0).abs() < 1e-14, "sn^2 + cn^2 at u={u} m={m}");
                assert!((dn * dn + m * sn * sn - 1.0).abs() < 1e-14, "dn^2 + m sn^2 at u={u} m={m}");
            }
        }
        assert!((ellipk(0.0) - PI / 2.0).abs() < 1e-15);
    }

    #[test]
    fn refuses_bad_settings() {
        assert!(ellip_sos(0, 1.0, 40.0, 0.2).unwrap_err().contains("order"));
        assert!(ellip_sos(13, 1.0, 40.0, 0.2).unwrap_err().contains("order"));
        assert!(ellip_sos(4, 0.0, 40.0, 0.2).unwrap_err().contains("rp"));
        assert!(ellip_sos(4, 1.0, 0.5, 0.2).unwrap_err().contains("rs"));
        assert!(ellip_sos(4, 1.0, 40.0, 1.0).unwrap_err().contains("Wn"));
        assert!(ellip_sos(4, 1.0, 40.0, f64::NAN).unwrap_err().contains("Wn"));
        assert!(butter_sos(0, 0.2).unwrap_err().contains("order"));
        assert!(cheby1_sos(4, -1.0, 0.2).unwrap_err().contains("rp"));
        assert!(cheby1_sos(4, 1.0, 0.0).unwrap_err().contains("Wn"));
    }
}
