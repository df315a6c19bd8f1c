//! CMA-ES, the covariance matrix adaptation evolution strategy (docs/metrics.md §7).
//!
//! The shape follows pycma's `purecma`: [`StrategyParams`] holds the fixed
//! parameters computed once from n and λ, [`CmaesState`] the changing ones (mean, σ, the paths
//! p_σ and p_c, C and its lazily refreshed eigendecomposition, counters). The loop is
//! ask/tell:
//!
//! ```
//! use env_core::optimize::cmaes::{CmaesOptions, CmaesState, StrategyParams};
//! use rand::SeedableRng;
//!
//! let sphere = |x: &[f64]| x.iter().map(|v| v * v).sum::<f64>();
//! let params = StrategyParams::new(3, StrategyParams::default_lambda(3))?;
//! let mut es = CmaesState::new(params, &[1.0, 1.0, 1.0], 0.5, CmaesOptions::default())?;
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
//! while es.stop().is_empty() {
//!     let generation = es.ask(&mut rng);
//!     let f: Vec<f64> = generation.candidates().iter().map(|x| sphere(x.as_slice())).collect();
//!     es.tell(generation, &f)?; // consumes the generation: no second tell
//! }
//! assert!(es.best().unwrap().f < 1e-10);
//! # Ok::<(), env_core::optimize::cmaes::CmaesError>(())
//! ```
//!
//! or, in one call with parallel evaluation and optional IPOP restarts, [`minimize`].
//!
//! Decisions where the algorithm's description leaves room:
//! * **Ranking.** Only the order of the f-values matters. The sort is stable (ties keep the
//!   candidate order, as purecma's `argsort`) and NaN ranks last, after +∞, so a failed
//!   evaluation is simply the worst. A generation of NaN only is rejected
//!   ([`CmaesError::AllFitnessNan`]). pycma instead replaces NaN by the median f-value.
//! * **Steps.** `tell` uses the steps y_k = B D z_k stored by `ask`, not (x_k − m)/σ
//!   recomputed from the candidates as purecma does; the two agree to rounding.
//! * **Bounds.** With [`BoxBounds`] the strategy runs in genotype space and the candidates
//!   handed out are the transformed phenotypes (see [`bounds`](self::BoxBounds)).
//! * **Errors in `tell`.** All checks, including the eigendecomposition, happen before the
//!   state changes: a failed `tell` leaves the state as it was (the generation is consumed).

mod bounds;
mod deviates;
mod error;
mod minimize;
mod params;
mod termination;

pub use bounds::BoxBounds;
pub use deviates::NormalSource;
pub use error::CmaesError;
pub use minimize::{minimize, IpopOptions, MinimizeOptions, MinimizeResult};
pub use params::{ParameterSet, StrategyParams};
pub use termination::{Termination, TerminationOptions};

use std::cmp::Ordering;

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use termination::FitnessHistory;

/// Options of a single CMA-ES run besides the strategy parameters.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CmaesOptions {
    /// Stopping criteria (docs/metrics.md §7.3).
    pub termination: TerminationOptions,
    /// Optional box bounds, handled by a transform (docs/metrics.md §7.3, [`BoxBounds`]).
    pub bounds: Option<BoxBounds>,
}

/// The best candidate seen so far.
#[derive(Clone, Debug, PartialEq)]
pub struct BestSolution {
    /// The candidate as evaluated (the phenotype when bounds are set).
    pub x: Vec<f64>,
    /// Its f-value.
    pub f: f64,
    /// Evaluations done when its generation was told (purecma's `best.evals` convention).
    pub evaluation: usize,
}

/// One generation of λ candidates from [`CmaesState::ask`]; the token that
/// [`CmaesState::tell`] consumes.
///
/// Tell it the f-values of [`candidates`](Generation::candidates) in the same order. It is
/// deliberately not `Clone`: `tell` takes it by value, so one generation is told once.
#[derive(Debug)]
pub struct Generation {
    iteration: usize,
    /// y_k = B D z_k, the steps in units of σ.
    steps: Vec<DVector<f64>>,
    /// x_k = m + σ y_k.
    genotypes: Vec<DVector<f64>>,
    /// φ(x_k) when bounds are set.
    phenotypes: Option<Vec<DVector<f64>>>,
}

impl Generation {
    /// The candidates to evaluate (inside the box when bounds are set).
    pub fn candidates(&self) -> &[DVector<f64>] {
        self.phenotypes.as_deref().unwrap_or(&self.genotypes)
    }
    /// The candidates in the strategy's own (unbounded) space; equal to
    /// [`candidates`](Generation::candidates) without bounds.
    pub fn genotypes(&self) -> &[DVector<f64>] {
        &self.genotypes
    }
    /// Number of candidates λ.
    pub fn len(&self) -> usize {
        self.genotypes.len()
    }
    /// Always false: a generation has λ ≥ 2 candidates.
    pub fn is_empty(&self) -> bool {
        self.genotypes.is_empty()
    }
    /// The iteration (number of completed tells) at which it was sampled.
    pub fn iteration(&self) -> usize {
        self.iteration
    }
}

/// C = B diag(d)² Bᵀ with d ascending, and C^{-1/2} = B diag(d)⁻¹ Bᵀ.
#[derive(Clone, Debug)]
struct Eigen {
    b: DMatrix<f64>,
    d: DVector<f64>,
    inv_sqrt: DMatrix<f64>,
    /// `evaluations` when it was computed.
    evaluation: usize,
}

impl Eigen {
    fn identity(n: usize) -> Self {
        Self {
            b: DMatrix::identity(n, n),
            d: DVector::from_element(n, 1.0),
            inv_sqrt: DMatrix::identity(n, n),
            evaluation: 0,
        }
    }

    /// Eigendecomposition of the symmetric `c` (docs/metrics.md §7.1 step 9).
    fn of(c: &DMatrix<f64>, iteration: usize, evaluation: usize) -> Result<Self, CmaesError> {
        let n = c.nrows();
        if let Some((k, &value)) = c.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(CmaesError::NonFiniteCovariance {
                row: k % n,
                col: k / n,
                value,
                iteration,
            });
        }
        let eig = SymmetricEigen::try_new(c.clone(), f64::EPSILON, 1000 * n.max(10))
            .ok_or(CmaesError::EigenNoConvergence { dim: n, iteration })?;
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
        let min_eigenvalue = eig.eigenvalues[order[0]];
        if min_eigenvalue.is_nan() || min_eigenvalue <= 0.0 {
            return Err(CmaesError::NotPositiveDefinite {
                min_eigenvalue,
                iteration,
            });
        }
        let b = DMatrix::from_fn(n, n, |i, j| eig.eigenvectors[(i, order[j])]);
        let d = DVector::from_fn(n, |j, _| eig.eigenvalues[order[j]].sqrt());
        let b_scaled = DMatrix::from_fn(n, n, |i, j| b[(i, j)] / d[j]);
        let inv_sqrt = &b_scaled * b.transpose();
        Ok(Self {
            b,
            d,
            inv_sqrt,
            evaluation,
        })
    }
}

/// The changing state of a CMA-ES run (docs/metrics.md §7.1): mean m, step size σ, evolution
/// paths p_σ and p_c, covariance C = B D² Bᵀ, counters, best solution and f-value histories.
#[derive(Clone, Debug)]
pub struct CmaesState {
    params: StrategyParams,
    termination: TerminationOptions,
    bounds: Option<BoxBounds>,
    mean: DVector<f64>,
    sigma: f64,
    sigma0: f64,
    ps: DVector<f64>,
    pc: DVector<f64>,
    c: DMatrix<f64>,
    eigen: Eigen,
    iteration: usize,
    evaluations: usize,
    best: Option<BestSolution>,
    history: FitnessHistory,
}

impl CmaesState {
    /// A fresh state at `x0` with step size `sigma0`, C = I and zero paths.
    ///
    /// With bounds, `x0` is a point of the box and the mean starts at φ⁻¹(x0).
    ///
    /// # Errors
    /// [`CmaesError::X0Dimension`], [`CmaesError::NonFiniteX0`], [`CmaesError::InvalidSigma`],
    /// [`CmaesError::BoundsDimension`], [`CmaesError::OutOfBounds`], or
    /// [`CmaesError::InvalidOption`] from the termination options.
    pub fn new(
        params: StrategyParams,
        x0: &[f64],
        sigma0: f64,
        options: CmaesOptions,
    ) -> Result<Self, CmaesError> {
        let n = params.dim();
        if x0.len() != n {
            return Err(CmaesError::X0Dimension {
                expected: n,
                got: x0.len(),
            });
        }
        if let Some((index, &value)) = x0.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(CmaesError::NonFiniteX0 { index, value });
        }
        if !(sigma0.is_finite() && sigma0 > 0.0) {
            return Err(CmaesError::InvalidSigma { sigma: sigma0 });
        }
        options.termination.validate()?;
        let mean = match &options.bounds {
            Some(b) if b.dim() != n => {
                return Err(CmaesError::BoundsDimension {
                    lower: b.dim(),
                    upper: b.dim(),
                    dim: n,
                })
            }
            Some(b) => DVector::from_vec(b.inverse(x0)?),
            None => DVector::from_column_slice(x0),
        };
        Ok(Self {
            params,
            termination: options.termination,
            bounds: options.bounds,
            mean,
            sigma: sigma0,
            sigma0,
            ps: DVector::zeros(n),
            pc: DVector::zeros(n),
            c: DMatrix::identity(n, n),
            eigen: Eigen::identity(n),
            iteration: 0,
            evaluations: 0,
            best: None,
            history: FitnessHistory::default(),
        })
    }

    /// Samples λ candidates x_k = m + σ B D z_k with z_k ~ N(0, I) drawn from `source`
    /// (docs/metrics.md §7.1 step 1), candidate-major.
    ///
    /// `source` is any [`rand::Rng`] or another [`NormalSource`].
    pub fn ask<S: NormalSource + ?Sized>(&self, source: &mut S) -> Generation {
        let n = self.params.dim();
        let z = (0..self.params.lambda())
            .map(|_| DVector::from_iterator(n, (0..n).map(|_| source.standard_normal())))
            .collect();
        self.sample(z)
    }

    /// As [`ask`](CmaesState::ask) with the standard-normal vectors z_k given, e.g. deviates
    /// recorded from purecma (docs/metrics.md §7.4 step 2).
    ///
    /// # Errors
    /// [`CmaesError::DeviateCount`], [`CmaesError::DeviateDimension`],
    /// [`CmaesError::NonFiniteDeviate`].
    pub fn ask_with_deviates(&self, z: Vec<DVector<f64>>) -> Result<Generation, CmaesError> {
        let (n, lambda) = (self.params.dim(), self.params.lambda());
        if z.len() != lambda {
            return Err(CmaesError::DeviateCount {
                expected: lambda,
                got: z.len(),
            });
        }
        for (index, zk) in z.iter().enumerate() {
            if zk.len() != n {
                return Err(CmaesError::DeviateDimension {
                    index,
                    expected: n,
                    got: zk.len(),
                });
            }
            if let Some((coord, &value)) = zk.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(CmaesError::NonFiniteDeviate {
                    index,
                    coord,
                    value,
                });
            }
        }
        Ok(self.sample(z))
    }

    fn sample(&self, z: Vec<DVector<f64>>) -> Generation {
        let steps: Vec<DVector<f64>> = z
            .into_iter()
            .map(|zk| &self.eigen.b * zk.component_mul(&self.eigen.d))
            .collect();
        let genotypes: Vec<DVector<f64>> =
            steps.iter().map(|y| &self.mean + self.sigma * y).collect();
        let phenotypes = self.bounds.as_ref().map(|b| {
            genotypes
                .iter()
                .map(|x| DVector::from_fn(x.len(), |i, _| b.transform_coord(i, x[i])))
                .collect()
        });
        Generation {
            iteration: self.iteration,
            steps,
            genotypes,
            phenotypes,
        }
    }

    /// Updates mean, paths, C and σ from the f-values of `generation` (docs/metrics.md §7.1
    /// steps 2–9).
    ///
    /// # Arguments
    /// * `generation`: the token returned by the last [`ask`](CmaesState::ask), consumed.
    /// * `fitness`: `fitness[k]` is f(`generation.candidates()[k]`), to be minimised.
    ///
    /// # Details
    /// Only the ranking of the f-values matters: any strictly increasing transform of f gives
    /// the same run. The sort is stable and NaN ranks last (see the module doc). The sections
    /// below are sort, recombine, cumulate, adapt C, adapt σ and the lazy eigendecomposition,
    /// each with its equation.
    ///
    /// # Errors
    /// [`CmaesError::StaleGeneration`] if the generation was sampled before the last `tell`,
    /// [`CmaesError::FitnessLengthMismatch`], [`CmaesError::AllFitnessNan`], and the
    /// covariance errors of the eigendecomposition. On error the state is unchanged.
    pub fn tell(&mut self, generation: Generation, fitness: &[f64]) -> Result<(), CmaesError> {
        let p = &self.params;
        let (n, lambda, mu) = (p.dim(), p.lambda(), p.mu());
        if generation.iteration != self.iteration {
            return Err(CmaesError::StaleGeneration {
                asked_at: generation.iteration,
                current: self.iteration,
            });
        }
        if fitness.len() != lambda {
            return Err(CmaesError::FitnessLengthMismatch {
                expected: lambda,
                got: fitness.len(),
            });
        }
        if fitness.iter().all(|f| f.is_nan()) {
            return Err(CmaesError::AllFitnessNan { lambda });
        }
        let w = p.weights();
        let nf = n as f64;
        let g = self.iteration; // generation index counted from 0
        let evaluations = self.evaluations + lambda;

        // --- Sort: ascending f, NaN last, stable.
        let mut order: Vec<usize> = (0..lambda).collect();
        order.sort_by(|&i, &j| rank_order(fitness[i], fitness[j]));
        let y: Vec<&DVector<f64>> = order.iter().map(|&k| &generation.steps[k]).collect();

        // --- Recombine: <y>_w = Σ_{i≤μ} w_i y_{i:λ};  m ← m + c_m σ <y>_w  (c_m = 1).
        let mut y_w = DVector::zeros(n);
        for (wi, yi) in w.iter().zip(&y).take(mu) {
            y_w.axpy(*wi, yi, 1.0);
        }
        let mean = &self.mean + self.sigma * &y_w;

        // --- Cumulate.
        // p_σ ← (1 − c_σ) p_σ + √(c_σ(2 − c_σ) μ_eff) C^{-1/2} <y>_w
        let cs = p.cs();
        let ps = (1.0 - cs) * &self.ps
            + (cs * (2.0 - cs) * p.mueff()).sqrt() * (&self.eigen.inv_sqrt * &y_w);
        // h_σ = 1 if ‖p_σ‖ / √(1 − (1 − c_σ)^{2(g+1)}) < (1.4 + 2/(n+1)) E‖N(0,I)‖
        // (purecma: ‖p_σ‖²/n / (1 − (1 − c_σ)^{2(g+1)}) < 2 + 4/(n+1))
        let bias = 1.0 - (1.0 - cs).powf(2.0 * (g + 1) as f64);
        let hsig = if p.set().is_purecma() {
            ps.norm_squared() / nf / bias < 2.0 + 4.0 / (nf + 1.0)
        } else {
            ps.norm() / bias.sqrt() < (1.4 + 2.0 / (nf + 1.0)) * p.chi_n()
        };
        let hsig = if hsig { 1.0 } else { 0.0 };
        // p_c ← (1 − c_c) p_c + h_σ √(c_c(2 − c_c) μ_eff) <y>_w
        let cc = p.cc();
        let pc = (1.0 - cc) * &self.pc + (hsig * (cc * (2.0 - cc) * p.mueff()).sqrt()) * &y_w;

        // --- Adapt C.
        // C ← (1 + c₁δ(h_σ) − c₁ − c_μ Σ_j w_j) C + c₁ p_c p_cᵀ + c_μ Σ_i w°_i y_{i:λ} y_{i:λ}ᵀ
        // δ(h_σ) = (1 − h_σ) c_c (2 − c_c);  w°_i = w_i for w_i ≥ 0,
        // w°_i = w_i n / ‖C^{-1/2} y_{i:λ}‖² for w_i < 0.
        let (c1, cmu) = (p.c1(), p.cmu());
        let delta = (1.0 - hsig) * cc * (2.0 - cc);
        let mut c = (1.0 + c1 * delta - c1 - cmu * p.sum_weights()) * &self.c;
        c.ger(c1, &pc, &pc, 1.0);
        for (&wi, yi) in w.iter().zip(&y) {
            let wo = if wi < 0.0 {
                let mahalanobis2 = (&self.eigen.inv_sqrt * *yi).norm_squared();
                if mahalanobis2 > 0.0 {
                    wi * nf / mahalanobis2
                } else {
                    0.0
                }
            } else {
                wi
            };
            if wo != 0.0 {
                c.ger(cmu * wo, yi, yi, 1.0);
            }
        }
        // Enforce symmetry: `ger` rounds (αy_j)y_i and (αy_i)y_j separately. (purecma averages
        // C_ij and C_ji before each eigendecomposition; doing it every time keeps C exact.)
        let c = (&c + c.transpose()) * 0.5;

        // --- Adapt σ.
        // σ ← σ exp((c_σ/d_σ)(‖p_σ‖/E‖N(0,I)‖ − 1)), |Δ ln σ| ≤ 1 (pycma's CSA clip);
        // purecma: σ ← σ exp(min(1, (c_σ/d_σ)(‖p_σ‖²/n − 1)/2)).
        let cn = cs / p.damps();
        let log_step = if p.set().is_purecma() {
            (cn * (ps.norm_squared() / nf - 1.0) / 2.0).min(1.0)
        } else {
            (cn * (ps.norm() / p.chi_n() - 1.0)).clamp(-1.0, 1.0)
        };
        let sigma = self.sigma * log_step.exp();

        // --- Eigendecomposition, lazily: when more than `lazy_gap_evals` evaluations passed.
        let eigen = if evaluations as f64 > self.eigen.evaluation as f64 + p.lazy_gap_evals() {
            Some(Eigen::of(&c, g + 1, evaluations)?)
        } else {
            None
        };

        // --- Commit.
        let sorted: Vec<f64> = order
            .iter()
            .map(|&k| {
                if fitness[k].is_nan() {
                    f64::INFINITY
                } else {
                    fitness[k]
                }
            })
            .collect();
        let best_k = order[0];
        if !fitness[best_k].is_nan() && self.best.as_ref().is_none_or(|b| fitness[best_k] < b.f) {
            self.best = Some(BestSolution {
                x: generation.candidates()[best_k].iter().copied().collect(),
                f: fitness[best_k],
                evaluation: evaluations,
            });
        }
        self.mean = mean;
        self.ps = ps;
        self.pc = pc;
        self.c = c;
        self.sigma = sigma;
        if let Some(e) = eigen {
            self.eigen = e;
        }
        self.iteration = g + 1;
        self.evaluations = evaluations;
        self.history.record(sorted, self.iteration, n);
        Ok(())
    }

    /// The strategy parameters.
    pub fn params(&self) -> &StrategyParams {
        &self.params
    }
    /// The stopping thresholds in force.
    pub fn termination_options(&self) -> &TerminationOptions {
        &self.termination
    }
    /// The bounds, if any.
    pub fn bounds(&self) -> Option<&BoxBounds> {
        self.bounds.as_ref()
    }
    /// Mean m of the search distribution (a genotype when bounds are set).
    pub fn mean(&self) -> &DVector<f64> {
        &self.mean
    }
    /// The mean mapped into the box (the mean itself without bounds).
    pub fn mean_phenotype(&self) -> Vec<f64> {
        match &self.bounds {
            Some(b) => (0..self.mean.len())
                .map(|i| b.transform_coord(i, self.mean[i]))
                .collect(),
            None => self.mean.iter().copied().collect(),
        }
    }
    /// Step size σ.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }
    /// Initial step size σ₀.
    pub fn sigma0(&self) -> f64 {
        self.sigma0
    }
    /// Step-size evolution path p_σ.
    pub fn ps(&self) -> &DVector<f64> {
        &self.ps
    }
    /// Covariance evolution path p_c.
    pub fn pc(&self) -> &DVector<f64> {
        &self.pc
    }
    /// Covariance matrix C.
    pub fn covariance(&self) -> &DMatrix<f64> {
        &self.c
    }
    /// Eigenvalues of C at the last (lazy) decomposition, ascending.
    pub fn eigenvalues(&self) -> DVector<f64> {
        self.eigen.d.map(|d| d * d)
    }
    /// Eigenvectors B (columns, in the order of [`eigenvalues`](CmaesState::eigenvalues)).
    pub fn eigenbasis(&self) -> &DMatrix<f64> {
        &self.eigen.b
    }
    /// Coordinate-wise standard deviations σ√C_ii (of the genotype when bounds are set).
    pub fn stds(&self) -> Vec<f64> {
        self.c
            .diagonal()
            .iter()
            .map(|c| self.sigma * c.sqrt())
            .collect()
    }
    /// Completed iterations (tells).
    pub fn iteration(&self) -> usize {
        self.iteration
    }
    /// Evaluations told so far.
    pub fn evaluations(&self) -> usize {
        self.evaluations
    }
    /// The best candidate told so far (`None` before the first tell).
    pub fn best(&self) -> Option<&BestSolution> {
        self.best.as_ref()
    }
}

/// Ascending order with NaN after everything, +∞ included; ±0 and other equal values tie.
fn rank_order(a: f64, b: f64) -> Ordering {
    match (a.is_nan(), b.is_nan()) {
        (false, false) => a.partial_cmp(&b).unwrap_or(Ordering::Equal),
        (true, true) => Ordering::Equal,
        (true, false) => Ordering::Greater,
        (false, true) => Ordering::Less,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn es(n: usize, lambda: usize) -> CmaesState {
        let p = StrategyParams::new(n, lambda).unwrap();
        CmaesState::new(p, &vec![0.0; n], 1.0, CmaesOptions::default()).unwrap()
    }

    #[test]
    fn rank_order_puts_nan_after_infinity_and_ties_equal_zeros() {
        let f = [f64::NAN, 2.0, f64::INFINITY, -0.0, f64::NEG_INFINITY, 0.0];
        let mut order: Vec<usize> = (0..f.len()).collect();
        order.sort_by(|&i, &j| rank_order(f[i], f[j]));
        assert_eq!(order, vec![4, 3, 5, 1, 2, 0]);
    }

    #[test]
    fn mean_moves_to_the_weighted_best_mu_candidates() {
        // With C = I, the new mean is Σ_{i≤μ} w_i x_{i:λ} (c_m = 1).
        let mut s = es(2, 6);
        let z: Vec<DVector<f64>> = (0..6)
            .map(|k| DVector::from_vec(vec![k as f64, -(k as f64)]))
            .collect();
        let g = s.ask_with_deviates(z).unwrap();
        let xs: Vec<DVector<f64>> = g.candidates().to_vec();
        // Reverse ranking: the last candidate is best.
        let f: Vec<f64> = (0..6).map(|k| -(k as f64)).collect();
        s.tell(g, &f).unwrap();
        let w = s.params().weights().to_vec();
        let expected = (0..3).fold(DVector::zeros(2), |acc, i| acc + w[i] * &xs[5 - i]);
        assert!((s.mean() - expected).norm() < 1e-14);
        assert_eq!(s.best().unwrap().f, -5.0);
        assert_eq!(s.best().unwrap().x, xs[5].as_slice().to_vec());
    }

    #[test]
    fn covariance_stays_symmetric_positive_definite_under_active_updates() {
        use rand::SeedableRng;
        let mut s = es(5, 10);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        for _ in 0..200 {
            let g = s.ask(&mut rng);
            // A rotated, ill-conditioned quadratic.
            let f: Vec<f64> = g
                .candidates()
                .iter()
                .map(|x| (x[0] + x[1]).powi(2) * 1e4 + x.iter().map(|v| v * v).sum::<f64>())
                .collect();
            s.tell(g, &f).unwrap();
            let c = s.covariance();
            assert_eq!(c, &c.transpose());
            assert!(s.eigenvalues().iter().all(|&e| e > 0.0));
        }
        // The long axis (1, −1) ends up with more variance than (1, 1).
        let c = s.covariance();
        let along = |u: [f64; 2]| {
            let v = DVector::from_vec(vec![u[0], u[1], 0.0, 0.0, 0.0]);
            (v.transpose() * c * &v)[0]
        };
        assert!(along([1.0, -1.0]) > 100.0 * along([1.0, 1.0]));
    }

    #[test]
    fn eigendecomposition_rejects_non_finite_and_indefinite_matrices() {
        let mut c = DMatrix::identity(2, 2);
        c[(1, 0)] = f64::NAN;
        let e = Eigen::of(&c, 3, 0).unwrap_err();
        assert!(matches!(
            e,
            CmaesError::NonFiniteCovariance {
                row: 1,
                col: 0,
                iteration: 3,
                ..
            }
        ));
        let c = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        let e = Eigen::of(&c, 4, 0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "covariance matrix is not positive definite at iteration 4: smallest eigenvalue -1"
        );
    }

    #[test]
    fn eigenvalues_are_ascending_and_reconstruct_c() {
        let c = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 1.0]);
        let e = Eigen::of(&c, 1, 0).unwrap();
        assert!(e.d[0] <= e.d[1] && e.d[1] <= e.d[2]);
        let d2 = DMatrix::from_diagonal(&e.d.map(|d| d * d));
        assert!((&e.b * d2 * e.b.transpose() - &c).norm() < 1e-13);
        assert!((&e.inv_sqrt * &c * &e.inv_sqrt - DMatrix::identity(3, 3)).norm() < 1e-13);
    }
}
