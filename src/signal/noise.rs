//! Reproducible Gaussian noise: for synthetic recordings (sensor noise added to a
//! simulation) and for measuring the noise gain of a processing chain.

/// `n` samples of unit-variance Gaussian noise from `seed` (xorshift64 and Box-Muller:
/// the same sequence on every machine).
pub fn gaussian(n: usize, seed: u64) -> Vec<f64> {
    let mut s = seed.max(1).wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut u = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    (0..n).map(|_| (-2.0 * u().ln()).sqrt() * (2.0 * std::f64::consts::PI * u()).cos()).collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn unit_variance_and_reproducible() {
        let a = super::gaussian(100_000, 42);
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        let var = a.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / a.len() as f64;
        assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.02, "mean {mean} var {var}");
        assert_eq!(a[..10], super::gaussian(10, 42)[..]);
        assert_ne!(a[..10], super::gaussian(10, 43)[..]);
    }
}
