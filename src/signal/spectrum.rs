//! Spectra, the noise floor, and the cutoff it implies.
//!
//! The cutoff of the low-pass is chosen from the recording itself: the highest
//! frequency at which the signal still stands clearly above the white sensor-noise
//! floor. Welch's averaged periodogram (P. Welch, IEEE Trans. Audio Electroacoust. 15
//! (1967) 70-73; Hann window, 50 % overlap) gives the spectrum; its floor is the median
//! over the top of the band, where stick-slip has no power left but noise does.

use std::f64::consts::PI;

/// In-place radix-2 FFT of `re + i im` (length a power of two).
fn fft(re: &mut [f64], im: &mut [f64]) {
    let n = re.len();
    debug_assert!(n.is_power_of_two() && im.len() == n);
    let mut j = 0;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            re.swap(i, j);
            im.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= n {
        let ang = -2.0 * PI / len as f64;
        let (ws, wc) = ang.sin_cos();
        for start in (0..n).step_by(len) {
            let (mut cr, mut ci) = (1.0, 0.0);
            for k in 0..len / 2 {
                let (a, b) = (start + k, start + k + len / 2);
                let tr = re[b] * cr - im[b] * ci;
                let ti = re[b] * ci + im[b] * cr;
                re[b] = re[a] - tr;
                im[b] = im[a] - ti;
                re[a] += tr;
                im[a] += ti;
                let ncr = cr * wc - ci * ws;
                ci = cr * ws + ci * wc;
                cr = ncr;
            }
        }
        len <<= 1;
    }
}

/// One-sided power spectral density by Welch's method: (frequencies [Hz], PSD [unit^2/Hz]).
/// `segment` is rounded down to a power of two and to at most the signal length.
pub fn welch(x: &[f64], fs: f64, segment: usize) -> (Vec<f64>, Vec<f64>) {
    let mut l = segment.min(x.len()).max(8);
    l = 1 << (usize::BITS - 1 - l.leading_zeros());
    let win: Vec<f64> = (0..l).map(|i| 0.5 - 0.5 * (2.0 * PI * i as f64 / l as f64).cos()).collect();
    let wss: f64 = win.iter().map(|w| w * w).sum();
    let mut psd = vec![0.0; l / 2 + 1];
    let mut count = 0;
    let mut start = 0;
    while start + l <= x.len() {
        let seg = &x[start..start + l];
        let mean = seg.iter().sum::<f64>() / l as f64;
        let mut re: Vec<f64> = seg.iter().zip(&win).map(|(v, w)| (v - mean) * w).collect();
        let mut im = vec![0.0; l];
        fft(&mut re, &mut im);
        for k in 0..=l / 2 {
            let p = re[k] * re[k] + im[k] * im[k];
            psd[k] += if k == 0 || k == l / 2 { p } else { 2.0 * p };
        }
        count += 1;
        start += l / 2;
    }
    let norm = 1.0 / (fs * wss * count.max(1) as f64);
    let f = (0..=l / 2).map(|k| k as f64 * fs / l as f64).collect();
    (f, psd.into_iter().map(|p| p * norm).collect())
}

/// The cutoff chosen from a recording and what it was read from.
#[derive(Clone, Debug, serde::Serialize)]
pub struct NoiseFloor {
    /// Highest frequency [Hz] at which the spectrum stands `margin` above the floor.
    pub cutoff: f64,
    /// The noise floor's PSD [unit^2/Hz].
    pub floor: f64,
    /// Standard deviation of white noise with that floor [unit].
    pub sigma: f64,
}

/// How far above the floor (power ratio, 10 dB) the spectrum must stand to count as signal.
const MARGIN: f64 = 10.0;

/// The noise floor of `x` sampled at `fs` and the cutoff it implies, bounded to
/// [`fs` / 200, 0.4 `fs`] (the filter must leave the signal's fundamental and stay
/// clear of Nyquist).
pub fn noise_floor(x: &[f64], fs: f64) -> NoiseFloor {
    // Segments of about a second, at least 256 samples: fine enough in frequency to see
    // the stick-slip harmonics, enough of them to average the noise.
    let segment = (fs as usize).max(256).min((x.len() / 4).max(8));
    let (f, p) = welch(x, fs, segment);
    let nyq = fs / 2.0;
    let mut top: Vec<f64> = f
        .iter()
        .zip(&p)
        .filter(|(fk, _)| **fk >= 0.6 * nyq && **fk <= 0.95 * nyq)
        .map(|(_, pk)| *pk)
        .collect();
    top.sort_by(f64::total_cmp);
    let floor = if top.is_empty() { 0.0 } else { top[top.len() / 2] };
    // White noise of variance s^2 has a one-sided PSD of 2 s^2 / fs.
    let sigma = (floor * fs / 2.0).sqrt();
    // A running median over five bins keeps a single noisy bin from deciding.
    let smooth: Vec<f64> = (0..p.len())
        .map(|k| {
            let mut w: Vec<f64> = p[k.saturating_sub(2)..(k + 3).min(p.len())].to_vec();
            w.sort_by(f64::total_cmp);
            w[w.len() / 2]
        })
        .collect();
    let last = (1..p.len()).rev().find(|&k| smooth[k] > MARGIN * floor).unwrap_or(1);
    let cutoff = f[last].clamp(fs / 200.0, 0.4 * fs);
    NoiseFloor { cutoff, floor, sigma }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic Gaussian sequence (xorshift and Box-Muller), for tests.
    fn gauss(n: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        let mut u = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n).map(|_| (-2.0 * u().max(1e-300).ln()).sqrt() * (2.0 * PI * u()).cos()).collect()
    }

    /// Parseval: the PSD integrates to the variance, for a sine and for white noise.
    #[test]
    fn welch_integrates_to_the_variance() {
        let fs = 1000.0;
        let x: Vec<f64> = (0..20_000).map(|i| 2.0 * (2.0 * PI * 37.0 * i as f64 / fs).sin()).collect();
        let (f, p) = welch(&x, fs, 1024);
        let df = f[1] - f[0];
        let total: f64 = p.iter().sum::<f64>() * df;
        assert!((total - 2.0).abs() < 0.02, "sine power {total}");
        let peak = f[p.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap().0];
        assert!((peak - 37.0).abs() <= df);
        let noise = gauss(50_000, 7);
        let (_, p) = welch(&noise, fs, 1024);
        let total: f64 = p.iter().sum::<f64>() * df;
        assert!((total - 1.0).abs() < 0.05, "noise power {total}");
    }

    /// Harmonics up to 80 Hz in noise of sigma 1e-3: the cutoff lands above the last
    /// harmonic that clears the floor and the noise level is read back.
    #[test]
    fn cutoff_sits_where_the_signal_meets_the_floor() {
        let fs = 1000.0;
        let noise = gauss(40_000, 3);
        let x: Vec<f64> = (0..40_000)
            .map(|i| {
                let t = i as f64 / fs;
                (1..=8).map(|h| (2.0 * PI * 10.0 * h as f64 * t).sin() / h as f64).sum::<f64>()
                    + 1e-3 * noise[i]
            })
            .collect();
        let nf = noise_floor(&x, fs);
        assert!((nf.sigma / 1e-3 - 1.0).abs() < 0.1, "sigma {}", nf.sigma);
        assert!(nf.cutoff >= 80.0 && nf.cutoff < 100.0, "cutoff {}", nf.cutoff);
    }
}
