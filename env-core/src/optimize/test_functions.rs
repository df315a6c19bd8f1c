//! Standard test objectives for optimisers (as pycma's `cma.ff`), used by the tests, the
//! `cmaes_budgets` example and docs/metrics.md §7.4's reference numbers.
//!
//! ```
//! use env_core::optimize::test_functions::{rosenbrock, sphere};
//! assert_eq!(sphere(&[3.0, 4.0]), 25.0);
//! assert_eq!(rosenbrock(&[1.0; 4]), 0.0);
//! ```

/// Σ x_i².
pub fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum()
}

/// Σ_{i<n−1} 100 (x_i² − x_{i+1})² + (x_i − 1)², minimum 0 at x = 1 (purecma's `rosenbrock`).
pub fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2)
        .map(|w| 100.0 * (w[0] * w[0] - w[1]).powi(2) + (w[0] - 1.0).powi(2))
        .sum()
}

/// Σ 1e6^{i/(n−1)} x_i², condition 1e6 (purecma's and pycma's `elli`); x₀² for n = 1.
pub fn ellipsoid(x: &[f64]) -> f64 {
    let denominator = (x.len().max(2) - 1) as f64;
    weighted_squares(x, denominator)
}

/// Σ 1e6^{i/n} x_i², the ellipsoid of the `cmaes` crate's tests (docs/metrics.md §7.4 step 5).
pub fn ellipsoid_cmaes_crate(x: &[f64]) -> f64 {
    weighted_squares(x, x.len() as f64)
}

/// 10n + Σ x_i² − 10 cos(2π x_i), multimodal, minimum 0 at x = 0.
pub fn rastrigin(x: &[f64]) -> f64 {
    let tau = std::f64::consts::TAU;
    10.0 * x.len() as f64
        + x.iter()
            .map(|v| v * v - 10.0 * (tau * v).cos())
            .sum::<f64>()
}

fn weighted_squares(x: &[f64], denominator: f64) -> f64 {
    x.iter()
        .enumerate()
        .map(|(i, v)| 1e6f64.powf(i as f64 / denominator) * v * v)
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minima_are_zero_and_ellipsoid_axes_span_1e6() {
        assert_eq!(rosenbrock(&[1.0; 5]), 0.0);
        assert_eq!(rastrigin(&[0.0; 5]), 0.0);
        assert_eq!(ellipsoid(&[0.0, 0.0, 1.0]), 1e6);
        assert_eq!(ellipsoid(&[2.0]), 4.0);
        assert!((ellipsoid_cmaes_crate(&[0.0, 1.0]) - 1e3).abs() < 1e-9);
        // purecma: rosenbrock([0.5]*4) = 3 · (100·0.0625 + 0.25)
        assert!((rosenbrock(&[0.5; 4]) - 19.5).abs() < 1e-12);
    }
}
