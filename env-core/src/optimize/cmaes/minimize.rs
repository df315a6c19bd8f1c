//! `minimize`: the ask/tell loop with parallel evaluation and optional IPOP restarts.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::{
    BestSolution, CmaesError, CmaesOptions, CmaesState, ParameterSet, StrategyParams, Termination,
};

/// IPOP restarts (Auger & Hansen 2005): when a run stops on anything but the target or the
/// evaluation budget, start again from x0 and σ₀ with λ multiplied by `inc_popsize`.
#[derive(Clone, Debug, PartialEq)]
pub struct IpopOptions {
    /// Restarts after the first run.
    pub max_restarts: usize,
    /// Factor on λ per restart (pycma's `incpopsize`, 2); must be ≥ 1.
    pub inc_popsize: f64,
}

impl Default for IpopOptions {
    fn default() -> Self {
        Self {
            max_restarts: 9,
            inc_popsize: 2.0,
        }
    }
}

/// Options of [`minimize`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MinimizeOptions {
    /// Parameter variant (default [`ParameterSet::Tutorial2016`]).
    pub set: ParameterSet,
    /// Population size of the first run; `None` means 4 + ⌊3 ln n⌋.
    pub lambda: Option<usize>,
    /// Seed of the ChaCha8 generator of all deviates, restarts included.
    pub seed: u64,
    /// Stopping criteria and bounds of each run. `termination.max_fevals` is the budget of
    /// all runs together.
    pub cmaes: CmaesOptions,
    /// IPOP restarts; `None` for a single run.
    pub ipop: Option<IpopOptions>,
}

/// What [`minimize`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct MinimizeResult {
    /// Best candidate of all runs; its `evaluation` counts the evaluations of all runs.
    pub best: BestSolution,
    /// Final mean of the last run (inside the box when bounds are set).
    pub mean: Vec<f64>,
    /// Final σ√C_ii of the last run.
    pub stds: Vec<f64>,
    /// Evaluations of all runs.
    pub evaluations: usize,
    /// Iterations of all runs.
    pub iterations: usize,
    /// Restarts done (0 without IPOP).
    pub restarts: usize,
    /// Population size of the last run.
    pub lambda: usize,
    /// Why the last run stopped.
    pub termination: Vec<Termination>,
}

/// Minimises `f` from `x0` with step size `sigma0` (docs/metrics.md §7).
///
/// Each generation is evaluated in parallel on the current rayon pool into a Vec indexed like
/// the candidates, so for a given seed the result is bit-identical whatever the number of
/// threads (as long as `f` itself is deterministic).
///
/// ```
/// use env_core::optimize::cmaes::{minimize, MinimizeOptions};
/// let rosen = |x: &[f64]| {
///     x.windows(2).map(|w| 100.0 * (w[0] * w[0] - w[1]).powi(2) + (w[0] - 1.0).powi(2)).sum()
/// };
/// let r = minimize(rosen, &[0.0; 3], 0.3, &MinimizeOptions::default())?;
/// assert!(r.best.f < 1e-10);
/// # Ok::<(), env_core::optimize::cmaes::CmaesError>(())
/// ```
///
/// # Errors
/// Any [`CmaesError`] of [`StrategyParams::with_set`], [`CmaesState::new`] or
/// [`CmaesState::tell`], and [`CmaesError::InvalidOption`] for `inc_popsize < 1`.
pub fn minimize<F>(
    f: F,
    x0: &[f64],
    sigma0: f64,
    options: &MinimizeOptions,
) -> Result<MinimizeResult, CmaesError>
where
    F: Fn(&[f64]) -> f64 + Sync,
{
    if let Some(ipop) = options
        .ipop
        .as_ref()
        .filter(|i| i.inc_popsize.is_nan() || i.inc_popsize < 1.0)
    {
        return Err(CmaesError::InvalidOption {
            name: "inc_popsize",
            value: ipop.inc_popsize.to_string(),
            reason: "must be >= 1",
        });
    }
    let n = x0.len();
    let budget = options.cmaes.termination.max_fevals;
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut lambda = options.lambda.unwrap_or(StrategyParams::default_lambda(n));
    let (mut evaluations, mut iterations, mut restarts) = (0, 0, 0);
    let mut best: Option<BestSolution> = None;
    loop {
        let params = StrategyParams::with_set(n, lambda, options.set)?;
        let mut run_options = options.cmaes.clone();
        run_options.termination.max_fevals = budget.map(|b| b - evaluations);
        let mut es = CmaesState::new(params, x0, sigma0, run_options)?;
        let termination = loop {
            let stop = es.stop();
            if !stop.is_empty() {
                break stop;
            }
            let generation = es.ask(&mut rng);
            let fitness: Vec<f64> = generation
                .candidates()
                .par_iter()
                .map(|x| f(x.as_slice()))
                .collect();
            es.tell(generation, &fitness)?;
        };
        if let Some(b) = es.best() {
            if best.as_ref().is_none_or(|old| b.f < old.f) {
                best = Some(BestSolution {
                    evaluation: evaluations + b.evaluation,
                    ..b.clone()
                });
            }
        }
        evaluations += es.evaluations();
        iterations += es.iteration();
        let budget_left = budget.is_none_or(|b| evaluations < b);
        let restart = options
            .ipop
            .as_ref()
            .filter(|i| restarts < i.max_restarts && budget_left)
            .filter(|_| !termination.iter().any(Termination::is_final));
        match restart {
            Some(ipop) => {
                restarts += 1;
                lambda = ((lambda as f64 * ipop.inc_popsize) as usize).max(lambda);
            }
            None => {
                // Every run tells at least one generation with a non-NaN f-value, so `best`
                // is set; the error only covers what cannot happen.
                let best = best.ok_or(CmaesError::AllFitnessNan { lambda })?;
                return Ok(MinimizeResult {
                    best,
                    mean: es.mean_phenotype(),
                    stds: es.stds(),
                    evaluations,
                    iterations,
                    restarts,
                    lambda,
                    termination,
                });
            }
        }
    }
}
