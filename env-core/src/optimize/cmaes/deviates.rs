//! Sources of standard-normal deviates for sampling (docs/metrics.md §7.1 step 1, §7.4 step 2).

use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// A source of independent N(0, 1) deviates, drawn one at a time.
///
/// Every [`rand::Rng`] is one: it samples [`rand_distr::StandardNormal`] (a ziggurat), so a
/// seeded [`rand_chacha::ChaCha8Rng`] gives reproducible runs. Implement the trait yourself to
/// plug in another generator; to replay recorded deviates with validation use
/// [`CmaesState::ask_with_deviates`](super::CmaesState::ask_with_deviates) instead.
///
/// [`CmaesState::ask`](super::CmaesState::ask) draws λ·n deviates per generation in
/// candidate-major order: n for candidate 0, then n for candidate 1, ... (purecma's order).
pub trait NormalSource {
    /// The next standard-normal deviate.
    fn standard_normal(&mut self) -> f64;
}

impl<R: Rng + ?Sized> NormalSource for R {
    fn standard_normal(&mut self) -> f64 {
        StandardNormal.sample(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn seeded_rng_source_is_reproducible_and_standard() {
        let mut a = ChaCha8Rng::seed_from_u64(3);
        let mut b = ChaCha8Rng::seed_from_u64(3);
        let xa: Vec<f64> = (0..20_000).map(|_| a.standard_normal()).collect();
        let xb: Vec<f64> = (0..20_000).map(|_| b.standard_normal()).collect();
        assert_eq!(xa, xb);
        let mean = xa.iter().sum::<f64>() / xa.len() as f64;
        let var = xa.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xa.len() as f64;
        // 20 000 samples: sd of the mean 0.007, of the variance 0.01.
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 1.0).abs() < 0.05, "var {var}");
    }
}
