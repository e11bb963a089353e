//! The crate's one pseudo-random generator, [`SplitMix64`] (Steele, Lea & Flood, "Fast
//! splittable pseudorandom number generators", OOPSLA 2014; the constants of Vigna's
//! `splitmix64.c`): deterministic, seedable, no dependency. The simulator's photon noise, random
//! apertures and the test and benchmark fields all draw from it, so one seed gives the same stream
//! everywhere.
//!
//! It is not a cryptographic generator, and its streams are part of the tests' fixtures: changing
//! the algorithm changes every seeded test input.

/// SplitMix64 with uniform and Poisson draws. Two generators with the same seed give the same
/// stream.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in (0, 1): 53 random bits at the centres of the bins (never exactly 0, so its
    /// logarithm is finite). The Poisson draws use this.
    pub fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// Uniform in [0, 1): 53 random bits, `k / 2^53`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [−1, 1): `2 · unit() − 1`.
    pub fn signed_unit(&mut self) -> f64 {
        self.unit() * 2.0 - 1.0
    }

    /// A Poisson draw of mean `lambda` (≥ 0; non-finite or negative means give 0). Knuth's
    /// product method below 10, Hörmann's transformed rejection (PTRS, 1993) above.
    pub fn poisson(&mut self, lambda: f64) -> u64 {
        if lambda.is_nan() || lambda <= 0.0 || !lambda.is_finite() {
            return 0;
        }
        if lambda < 10.0 {
            let l = (-lambda).exp();
            let (mut k, mut p) = (0u64, 1.0);
            loop {
                p *= self.uniform();
                if p <= l {
                    return k;
                }
                k += 1;
            }
        }
        let slam = lambda.sqrt();
        let loglam = lambda.ln();
        let b = 0.931 + 2.53 * slam;
        let a = -0.059 + 0.02483 * b;
        let inv_alpha = 1.1239 + 1.1328 / (b - 3.4);
        let vr = 0.9277 - 3.6224 / (b - 2.0);
        loop {
            let u = self.uniform() - 0.5;
            let v = self.uniform();
            let us = 0.5 - u.abs();
            let k = ((2.0 * a / us + b) * u + lambda + 0.43).floor();
            if us >= 0.07 && v <= vr {
                return k as u64;
            }
            if k < 0.0 || (us < 0.013 && v > us) {
                continue;
            }
            if v.ln() + inv_alpha.ln() - (a / (us * us) + b).ln()
                <= -lambda + k * loglam - ln_factorial(k)
            {
                return k as u64;
            }
        }
    }
}

/// `ln k!` for integer-valued `k ≥ 0`: exact products below 16, Stirling's series (error below
/// 1e-12) above.
fn ln_factorial(k: f64) -> f64 {
    if k < 16.0 {
        let mut p = 1.0f64;
        let mut i = 2.0;
        while i <= k {
            p *= i;
            i += 1.0;
        }
        return p.ln();
    }
    let x = k + 1.0;
    let ix2 = 1.0 / (x * x);
    (x - 0.5) * x.ln() - x
        + 0.5 * (std::f64::consts::TAU).ln()
        + (1.0 / 12.0 - ix2 * (1.0 / 360.0 - ix2 / 1260.0)) / x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_reference_streams() {
        // The published SplitMix64 outputs (splitmix64.c) for seeds 0 and 1234567.
        assert_eq!(SplitMix64::new(0).next_u64(), 0xE220_A839_7B1D_CDAF);
        let mut g = SplitMix64::new(1_234_567);
        let want = [
            6_457_827_717_110_365_317,
            3_203_168_211_198_807_973,
            9_817_491_932_198_370_423,
            4_593_380_528_125_082_431,
            16_408_922_859_458_223_821,
        ];
        for w in want {
            assert_eq!(g.next_u64(), w);
        }
    }

    #[test]
    fn uniform_draws_are_the_top_53_bits() {
        let bits = SplitMix64::new(7).next_u64() >> 11;
        let scale = (1u64 << 53) as f64;
        assert_eq!(SplitMix64::new(7).unit(), bits as f64 / scale);
        assert_eq!(SplitMix64::new(7).uniform(), (bits as f64 + 0.5) / scale);
        assert_eq!(
            SplitMix64::new(7).signed_unit(),
            2.0 * bits as f64 / scale - 1.0
        );
    }

    #[test]
    fn poisson_moments_and_edge_means() {
        // Mean and variance of 20 000 draws within 5 standard errors of λ, below and above the
        // switch to rejection sampling at λ = 10. The standard error of the sample mean is
        // √(λ/n); that of the sample variance about λ·√(2/n) (+ the excess kurtosis 1/λ term).
        let n = 20_000usize;
        for (seed, lambda) in [
            (1u64, 0.3),
            (2, 4.0),
            (3, 9.9),
            (4, 10.0),
            (5, 37.5),
            (6, 1e4),
        ] {
            let mut g = SplitMix64::new(seed);
            let draws: Vec<f64> = (0..n).map(|_| g.poisson(lambda) as f64).collect();
            let mean = draws.iter().sum::<f64>() / n as f64;
            let var = draws.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            let se_mean = (lambda / n as f64).sqrt();
            let se_var = lambda * ((2.0 + 1.0 / lambda) / n as f64).sqrt();
            assert!(
                (mean - lambda).abs() < 5.0 * se_mean,
                "λ {lambda}: mean {mean}"
            );
            assert!(
                (var - lambda).abs() < 5.0 * se_var,
                "λ {lambda}: variance {var}"
            );
        }
        let mut g = SplitMix64::new(9);
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert_eq!(g.poisson(bad), 0);
        }
    }

    #[test]
    fn ln_factorial_matches_products() {
        // Exact products below 16, Stirling's series from 16: compare at the switch and above
        // against the running sum of logarithms.
        let mut sum = 0.0f64;
        for k in 1..=60u32 {
            sum += f64::from(k).ln();
            let got = ln_factorial(f64::from(k));
            assert!(
                (got - sum).abs() <= 1e-12 * sum.max(1.0),
                "k {k}: {got} vs {sum}"
            );
        }
        assert_eq!(ln_factorial(0.0), 0.0);
    }
}
