//! Fixed ("strategy") parameters: selection weights and learning rates (docs/metrics.md §7.1, §7.2).

use super::CmaesError;

/// Which published parameter set and update variant a CMA-ES uses (docs/metrics.md §7.1, table
/// "Variants that change numerical results").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ParameterSet {
    /// Hansen (2016) tutorial form, the default (docs/metrics.md §7.1, §7.2):
    /// * active (negative) weights, limited by min(α_μ⁻, α_μeff⁻, α_posdef⁻);
    /// * c_μ with the ¼ offset (as pycma's full implementation);
    /// * c_σ = (μ_eff + 2)/(n + μ_eff + 5), d_σ = 1 + 2 max(0, √((μ_eff−1)/(n+1)) − 1) + c_σ;
    /// * σ update on ‖p_σ‖/E‖N(0,I)‖, with |Δ ln σ| clipped to 1 as pycma's CSA does;
    /// * h_σ: ‖p_σ‖/√(1 − (1−c_σ)^{2(g+1)}) < (1.4 + 2/(n+1)) E‖N(0,I)‖;
    /// * eigendecomposition when more than λ/((c₁ + c_μ)·n·10) evaluations passed since the last
    ///   one (pycma's `lazy_update_gap` of 1/((c₁+c_μ)·n·10) iterations).
    #[default]
    Tutorial2016,
    /// pycma's `purecma.py` v3.0.0 with its default positive weights (docs/metrics.md §7.1 row
    /// "purecma"): c_μ without ¼, d_σ = 2μ_eff/λ + 0.3 + c_σ, squared-length CSA
    /// σ ← σ exp(min(1, (c_σ/d_σ)(‖p_σ‖²/n − 1)/2)), h_σ test on ‖p_σ‖²/n < 2 + 4/(n+1), and
    /// eigendecomposition when more than 0.5·n·λ/((c₁+c_μ)n²) evaluations passed.
    /// With recorded deviates it replays purecma (docs/metrics.md §7.4 step 2).
    PureCma,
    /// [`ParameterSet::PureCma`] with pycma's `RecombinationWeights` (active weights finalised with
    /// purecma's c₁ and c_μ), as in purecma's second and third doctests (docs/metrics.md §7.4 step 3).
    PureCmaActive,
}

impl ParameterSet {
    /// True for the two purecma-compatible variants.
    pub fn is_purecma(self) -> bool {
        matches!(self, ParameterSet::PureCma | ParameterSet::PureCmaActive)
    }
}

/// The fixed parameters of a CMA-ES, computed once from the dimension n and the population
/// size λ (docs/metrics.md §7.1; values checked against §7.2 and
/// `tests/fixtures/cmaes_tutorial2016_parameters.json`).
///
/// ```
/// use env_core::optimize::cmaes::StrategyParams;
/// let p = StrategyParams::new(4, StrategyParams::default_lambda(4)).unwrap();
/// assert_eq!((p.lambda(), p.mu()), (8, 4));
/// assert!((p.mueff() - 2.600179).abs() < 1e-6);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct StrategyParams {
    set: ParameterSet,
    dim: usize,
    lambda: usize,
    mu: usize,
    weights: Vec<f64>,
    mueff: f64,
    mueff_minus: f64,
    cc: f64,
    cs: f64,
    c1: f64,
    cmu: f64,
    damps: f64,
    chi_n: f64,
    alpha_mu_minus: f64,
    alpha_mueff_minus: f64,
    alpha_posdef_minus: f64,
    lazy_gap_evals: f64,
}

impl StrategyParams {
    /// The default population size λ = 4 + ⌊3 ln n⌋ (docs/metrics.md §7.1); 4 for n = 0.
    pub fn default_lambda(dim: usize) -> usize {
        if dim == 0 {
            return 4;
        }
        4 + (3.0 * (dim as f64).ln()).floor() as usize
    }

    /// Hansen (2016) tutorial parameters ([`ParameterSet::Tutorial2016`]) for dimension `dim`
    /// and population size `lambda`.
    ///
    /// # Errors
    /// [`CmaesError::InvalidDimension`] for `dim == 0`, [`CmaesError::PopulationTooSmall`] for
    /// `lambda < 2`.
    pub fn new(dim: usize, lambda: usize) -> Result<Self, CmaesError> {
        Self::with_set(dim, lambda, ParameterSet::Tutorial2016)
    }

    /// purecma-compatible parameters ([`ParameterSet::PureCma`]).
    ///
    /// # Errors
    /// As [`StrategyParams::new`].
    pub fn purecma(dim: usize, lambda: usize) -> Result<Self, CmaesError> {
        Self::with_set(dim, lambda, ParameterSet::PureCma)
    }

    /// Parameters of the given variant (docs/metrics.md §7.1).
    ///
    /// # Errors
    /// As [`StrategyParams::new`].
    pub fn with_set(dim: usize, lambda: usize, set: ParameterSet) -> Result<Self, CmaesError> {
        if dim == 0 {
            return Err(CmaesError::InvalidDimension { dim });
        }
        if lambda < 2 {
            return Err(CmaesError::PopulationTooSmall { lambda });
        }
        let n = dim as f64;
        let lam = lambda as f64;
        let mu = lambda / 2;

        // Raw weights w'_i = ln((λ+1)/2) − ln i, i = 1…λ; positive for i ≤ μ, ≤ 0 after.
        let raw: Vec<f64> = (1..=lambda)
            .map(|i| ((lam + 1.0) / 2.0).ln() - (i as f64).ln())
            .collect();
        let (pos, neg) = raw.split_at(mu);
        let mueff = variance_effectiveness(pos);
        let mueff_minus = if neg.iter().any(|&w| w != 0.0) {
            variance_effectiveness(neg)
        } else {
            0.0
        };

        // Learning rates.
        let c1 = 2.0 / ((n + 1.3).powi(2) + mueff);
        let rankmu_offset = if set.is_purecma() { 0.0 } else { 0.25 };
        let cmu = (1.0 - c1)
            .min(2.0 * (rankmu_offset + mueff + 1.0 / mueff - 2.0) / ((n + 2.0).powi(2) + mueff));
        let cs = (mueff + 2.0) / (n + mueff + 5.0);
        let cc = (4.0 + mueff / n) / (n + 4.0 + 2.0 * mueff / n);
        let damps = if set.is_purecma() {
            2.0 * mueff / lam + 0.3 + cs
        } else {
            1.0 + 2.0 * (((mueff - 1.0) / (n + 1.0)).sqrt() - 1.0).max(0.0) + cs
        };
        let chi_n = n.sqrt() * (1.0 - 1.0 / (4.0 * n) + 1.0 / (21.0 * n * n));

        // Negative-weight limits (pycma `finalize_negative_weights`): zero decay, positive
        // definiteness, μ_eff⁻.
        let alpha_mu_minus = 1.0 + c1 / cmu;
        let alpha_mueff_minus = 1.0 + 2.0 * mueff_minus / (mueff + 2.0);
        let alpha_posdef_minus = (1.0 - c1 - cmu) / (n * cmu);
        let sum_pos: f64 = pos.iter().sum();
        let sum_neg_abs: f64 = neg.iter().map(|w| w.abs()).sum();
        let neg_scale = match set {
            ParameterSet::PureCma => 0.0,
            // With c_μ = 0 (possible without the ¼ offset for μ_eff = 1) the negative weights
            // have no effect; pycma then keeps Σ|w⁻| = 1 limited by α_μeff⁻.
            _ if cmu <= 0.0 => 1.0f64.min(alpha_mueff_minus) / sum_neg_abs,
            _ => {
                alpha_mu_minus
                    .min(alpha_mueff_minus)
                    .min(alpha_posdef_minus)
                    / sum_neg_abs
            }
        };
        let weights = pos
            .iter()
            .map(|w| w / sum_pos)
            .chain(neg.iter().map(|w| w * neg_scale))
            .collect();

        let lazy_gap_evals = if set.is_purecma() {
            0.5 * n * lam / ((c1 + cmu) * n * n)
        } else {
            lam / ((c1 + cmu) * n * 10.0)
        };

        Ok(Self {
            set,
            dim,
            lambda,
            mu,
            weights,
            mueff,
            mueff_minus,
            cc,
            cs,
            c1,
            cmu,
            damps,
            chi_n,
            alpha_mu_minus,
            alpha_mueff_minus,
            alpha_posdef_minus,
            lazy_gap_evals,
        })
    }

    /// The variant these parameters belong to.
    pub fn set(&self) -> ParameterSet {
        self.set
    }
    /// Search-space dimension n.
    pub fn dim(&self) -> usize {
        self.dim
    }
    /// Population size λ.
    pub fn lambda(&self) -> usize {
        self.lambda
    }
    /// Number of positive weights μ = ⌊λ/2⌋.
    pub fn mu(&self) -> usize {
        self.mu
    }
    /// All λ recombination weights, best rank first: μ positive ones summing to 1, then the
    /// negative (active) ones, or zeros for [`ParameterSet::PureCma`].
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }
    /// Σ w_i over all λ weights (= −c₁/c_μ under zero decay).
    pub fn sum_weights(&self) -> f64 {
        self.weights.iter().sum()
    }
    /// Variance-effective selection mass μ_eff of the positive weights.
    pub fn mueff(&self) -> f64 {
        self.mueff
    }
    /// μ_eff⁻ of the raw weights i > μ (0 if all are zero).
    pub fn mueff_minus(&self) -> f64 {
        self.mueff_minus
    }
    /// Cumulation constant c_c of the covariance path p_c.
    pub fn cc(&self) -> f64 {
        self.cc
    }
    /// Cumulation constant c_σ of the step-size path p_σ.
    pub fn cs(&self) -> f64 {
        self.cs
    }
    /// Rank-one learning rate c₁.
    pub fn c1(&self) -> f64 {
        self.c1
    }
    /// Rank-μ learning rate c_μ.
    pub fn cmu(&self) -> f64 {
        self.cmu
    }
    /// Step-size damping d_σ.
    pub fn damps(&self) -> f64 {
        self.damps
    }
    /// E‖N(0,I)‖ ≈ √n (1 − 1/(4n) + 1/(21n²)).
    pub fn chi_n(&self) -> f64 {
        self.chi_n
    }
    /// α_μ⁻ = 1 + c₁/c_μ (zero-decay limit of Σ|w⁻|).
    pub fn alpha_mu_minus(&self) -> f64 {
        self.alpha_mu_minus
    }
    /// α_μeff⁻ = 1 + 2μ_eff⁻/(μ_eff + 2).
    pub fn alpha_mueff_minus(&self) -> f64 {
        self.alpha_mueff_minus
    }
    /// α_posdef⁻ = (1 − c₁ − c_μ)/(n c_μ).
    pub fn alpha_posdef_minus(&self) -> f64 {
        self.alpha_posdef_minus
    }
    /// Evaluations that must pass before the eigendecomposition of C is refreshed (lazy update).
    pub fn lazy_gap_evals(&self) -> f64 {
        self.lazy_gap_evals
    }
}

/// (Σ w)² / Σ w².
fn variance_effectiveness(w: &[f64]) -> f64 {
    let s: f64 = w.iter().sum();
    s * s / w.iter().map(|x| x * x).sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_lambda_follows_4_plus_3_ln_n() {
        let got: Vec<usize> = [1, 2, 3, 4, 10, 20, 50]
            .iter()
            .map(|&n| StrategyParams::default_lambda(n))
            .collect();
        assert_eq!(got, vec![4, 6, 7, 8, 10, 12, 15]);
    }

    #[test]
    fn purecma_set_has_purecma_cmu_and_damps_for_n4() {
        // docs/metrics.md §7.2: purecma's n = 4 values, verified there by running purecma.
        let p = StrategyParams::purecma(4, 8).unwrap();
        assert!((p.cmu() - 0.05102400).abs() < 5e-9, "cmu {}", p.cmu());
        assert!((p.damps() - 1.346606).abs() < 5e-7, "damps {}", p.damps());
        assert!(p.weights()[4..].iter().all(|&w| w == 0.0));
        assert!((p.sum_weights() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn active_weights_are_decreasing_and_positive_part_sums_to_one() {
        for set in [ParameterSet::Tutorial2016, ParameterSet::PureCmaActive] {
            for (n, lam) in [(1, 2), (1, 3), (3, 7), (10, 40), (40, 15)] {
                let p = StrategyParams::with_set(n, lam, set).unwrap();
                let w = p.weights();
                assert_eq!(w.len(), lam);
                assert!(
                    w.windows(2).all(|v| v[0] >= v[1]),
                    "{set:?} {n} {lam}: {w:?}"
                );
                let sp: f64 = w[..p.mu()].iter().sum();
                assert!((sp - 1.0).abs() < 1e-14);
                assert!(w[lam - 1] < 0.0);
                assert!(p.cmu() > 0.0 || set.is_purecma());
            }
        }
    }
}
