//! Stopping criteria as pycma's `_CMAStopDict` (docs/metrics.md §7.3).

use std::collections::VecDeque;

use super::{CmaesError, CmaesState};

/// Thresholds of the stopping criteria. `Default` gives pycma's defaults (docs/metrics.md §7.3).
///
/// A criterion is switched off by a threshold it can never meet: `0.0` for the `tol_*`
/// "below" tests, `f64::INFINITY` for the "above" tests, `Some(0)` for `tol_stagnation`.
#[derive(Clone, Debug, PartialEq)]
pub struct TerminationOptions {
    /// Stop once the best f-value is ≤ this. Off by default.
    pub ftarget: Option<f64>,
    /// Iteration limit; `None` means pycma's `100 + 150 (n+3)² // √λ`.
    pub max_iter: Option<usize>,
    /// Evaluation limit (checked as evaluations ≥ limit); `None` means unlimited.
    pub max_fevals: Option<usize>,
    /// `tolfun` (1e-11): the range of the current f-values is below it, and (if
    /// `tol_fun_uses_history`) so is the range of the recent best f-values.
    pub tol_fun: f64,
    /// pycma: `true`. purecma tests the current generation only: `false`.
    pub tol_fun_uses_history: bool,
    /// `tolfunhist` (1e-12): the range of the best f-values of the last 10 + 30n/λ
    /// iterations (once there are more than 9) is below it.
    pub tol_fun_hist: f64,
    /// `tolx` (1e-11): all σ√C_ii and all |σ p_c,i| are below it.
    pub tol_x: f64,
    /// `tolstagnation` in iterations; `None` means `int(100 + 100 n^1.5/λ)`, `Some(0)` is off.
    pub tol_stagnation: Option<usize>,
    /// `tolconditioncov` (1e14): the condition number of C exceeds it.
    pub tol_condition_cov: f64,
    /// `tolfacupx` (1e3): some σ√C_ii exceeds σ₀ times this (divergence, σ₀ too small).
    pub tol_fac_up_x: f64,
    /// `tolupsigma` (1e20): σ / max √eig(C) exceeds σ₀ times this ("creeping").
    pub tol_up_sigma: f64,
    /// `tolflatfitness` (1): iterations in a row with the best f-value equal to the one at
    /// rank ⌊0.75λ⌋ tolerated before stopping.
    pub tol_flat_fitness: usize,
    /// `noeffectaxis`: adding 0.1σ times a principal axis does not change the mean.
    pub no_effect_axis: bool,
    /// `noeffectcoord`: adding 0.2σ√C_ii to some coordinate does not change the mean.
    pub no_effect_coord: bool,
}

impl Default for TerminationOptions {
    fn default() -> Self {
        Self {
            ftarget: None,
            max_iter: None,
            max_fevals: None,
            tol_fun: 1e-11,
            tol_fun_uses_history: true,
            tol_fun_hist: 1e-12,
            tol_x: 1e-11,
            tol_stagnation: None,
            tol_condition_cov: 1e14,
            tol_fac_up_x: 1e3,
            tol_up_sigma: 1e20,
            tol_flat_fitness: 1,
            no_effect_axis: true,
            no_effect_coord: true,
        }
    }
}

impl TerminationOptions {
    /// purecma's `stop()` (docs/metrics.md §7.3): maxfevals = 100λ + 150(n+3)²√λ, tolfun 1e-12 on
    /// the current generation only, condition > 1e14 and tolx 1e-11; everything else off.
    ///
    /// purecma's tolx tests σ·√max eig(C); this keeps pycma's per-coordinate test, which can
    /// only fire later (max eig(C) ≥ max C_ii), so runs that stop on tolfun are unaffected.
    pub fn purecma(dim: usize, lambda: usize) -> Self {
        let (n, lam) = (dim as f64, lambda as f64);
        let max_fevals = 100.0 * lam + 150.0 * (n + 3.0).powi(2) * lam.sqrt();
        Self {
            ftarget: None,
            max_iter: Some(usize::MAX),
            max_fevals: Some(max_fevals.ceil() as usize),
            tol_fun: 1e-12,
            tol_fun_uses_history: false,
            tol_fun_hist: 0.0,
            tol_x: 1e-11,
            tol_stagnation: Some(0),
            tol_condition_cov: 1e14,
            tol_fac_up_x: f64::INFINITY,
            tol_up_sigma: f64::INFINITY,
            tol_flat_fitness: usize::MAX,
            no_effect_axis: false,
            no_effect_coord: false,
        }
    }

    /// The iteration limit for dimension `dim` and population `lambda`.
    pub fn max_iter_for(&self, dim: usize, lambda: usize) -> usize {
        self.max_iter.unwrap_or_else(|| {
            let (n, lam) = (dim as f64, lambda as f64);
            100 + (150.0 * (n + 3.0).powi(2) / lam.sqrt()).floor() as usize
        })
    }

    /// The stagnation window for dimension `dim` and population `lambda` (0 = off).
    pub fn tol_stagnation_for(&self, dim: usize, lambda: usize) -> usize {
        self.tol_stagnation.unwrap_or_else(|| {
            let (n, lam) = (dim as f64, lambda as f64);
            (100.0 + 100.0 * n.powf(1.5) / lam) as usize
        })
    }

    /// Rejects NaN and negative tolerances and zero limits.
    pub(crate) fn validate(&self) -> Result<(), CmaesError> {
        let tolerances = [
            ("tol_fun", self.tol_fun),
            ("tol_fun_hist", self.tol_fun_hist),
            ("tol_x", self.tol_x),
            ("tol_condition_cov", self.tol_condition_cov),
            ("tol_fac_up_x", self.tol_fac_up_x),
            ("tol_up_sigma", self.tol_up_sigma),
        ];
        for (name, value) in tolerances {
            if value.is_nan() || value < 0.0 {
                return Err(CmaesError::InvalidOption {
                    name,
                    value: value.to_string(),
                    reason: "must be >= 0 (and not NaN)",
                });
            }
        }
        if let Some(f) = self.ftarget.filter(|f| f.is_nan()) {
            return Err(CmaesError::InvalidOption {
                name: "ftarget",
                value: f.to_string(),
                reason: "must not be NaN",
            });
        }
        for (name, limit) in [("max_iter", self.max_iter), ("max_fevals", self.max_fevals)] {
            if limit == Some(0) {
                return Err(CmaesError::InvalidOption {
                    name,
                    value: "0".into(),
                    reason: "must be at least 1",
                });
            }
        }
        Ok(())
    }
}

/// A satisfied stopping criterion, with the value that triggered it.
#[derive(Clone, Debug, PartialEq)]
pub enum Termination {
    /// Best f-value ≤ the target.
    FTarget {
        /// The target.
        target: f64,
        /// The best f-value.
        best: f64,
    },
    /// Iteration limit reached.
    MaxIter {
        /// The limit.
        limit: usize,
    },
    /// Evaluation limit reached.
    MaxFevals {
        /// The limit.
        limit: usize,
    },
    /// f-value range below `tol_fun`.
    TolFun {
        /// Range of the current f-values.
        range: f64,
    },
    /// Range of the recent best f-values below `tol_fun_hist`.
    TolFunHist {
        /// That range.
        range: f64,
    },
    /// All coordinate standard deviations and σ p_c below `tol_x`.
    TolX {
        /// Largest σ√C_ii.
        max_std: f64,
    },
    /// No improvement of the median and best f-values over the stagnation window.
    TolStagnation {
        /// The window, in iterations.
        iterations: usize,
    },
    /// Condition number of C above `tol_condition_cov`.
    ConditionCov {
        /// The condition number max eig / min eig.
        condition: f64,
    },
    /// Some σ√C_ii grew beyond σ₀·`tol_fac_up_x`.
    TolFacUpX {
        /// Largest σ√C_ii.
        max_std: f64,
    },
    /// σ / max √eig(C) grew beyond σ₀·`tol_up_sigma`.
    TolUpSigma {
        /// σ / max √eig(C).
        ratio: f64,
    },
    /// The f-values were flat for more than `tol_flat_fitness` iterations.
    TolFlatFitness {
        /// Number of flat iterations in a row.
        iterations: usize,
    },
    /// A step of 0.1σ along a principal axis does not change the mean.
    NoEffectAxis {
        /// Index of the axis (eigenvalues ascending).
        axis: usize,
    },
    /// A step of 0.2σ√C_ii does not change the mean in these coordinates.
    NoEffectCoord {
        /// The coordinates.
        coords: Vec<usize>,
    },
}

impl Termination {
    /// True for the criteria after which an IPOP restart makes no sense: the target was reached
    /// or the evaluation budget is spent.
    pub fn is_final(&self) -> bool {
        matches!(
            self,
            Termination::FTarget { .. } | Termination::MaxFevals { .. }
        )
    }
}

/// The f-value histories the criteria need (pycma's `fit.hist`, `histbest`, `histmedian`).
#[derive(Clone, Debug, Default)]
pub(crate) struct FitnessHistory {
    /// Sorted f-values of the last generation, NaN replaced by +inf.
    pub(crate) current: Vec<f64>,
    /// Best f-values of the last 10 + 30n/λ iterations, newest first.
    recent_best: VecDeque<f64>,
    /// Best and median f-values of every 5th iteration, newest first, at most 20 000.
    every5_best: VecDeque<f64>,
    every5_median: VecDeque<f64>,
    /// Iterations in a row with f_best == f at rank ⌊0.75λ⌋.
    flat_iterations: usize,
}

impl FitnessHistory {
    /// Records the sorted f-values of generation `iteration` (counted from 1).
    pub(crate) fn record(&mut self, sorted: Vec<f64>, iteration: usize, dim: usize) {
        let lambda = sorted.len();
        let best = sorted[0];
        let median = median_of_sorted(&sorted);
        self.recent_best.push_front(best);
        let recent_len = 10.0 + 30.0 * dim as f64 / lambda as f64;
        while self.recent_best.len() as f64 > recent_len {
            self.recent_best.pop_back();
        }
        if iteration.is_multiple_of(5) {
            self.every5_best.push_front(best);
            self.every5_median.push_front(median);
            if self.every5_best.len() > 20_000 {
                self.every5_best.pop_back();
                self.every5_median.pop_back();
            }
        }
        if best < sorted[(0.75 * lambda as f64) as usize] {
            self.flat_iterations = 0;
        } else {
            self.flat_iterations += 1;
        }
        self.current = sorted;
    }
}

fn median_of_sorted(v: &[f64]) -> f64 {
    let i = v.len() / 2;
    if v.len() % 2 == 1 {
        v[i]
    } else {
        (v[i - 1] + v[i]) / 2.0
    }
}

fn median(v: impl Iterator<Item = f64>) -> f64 {
    let mut s: Vec<f64> = v.collect();
    s.sort_by(f64::total_cmp);
    median_of_sorted(&s)
}

fn range(v: impl Iterator<Item = f64>) -> f64 {
    let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
        (lo.min(x), hi.max(x))
    });
    hi - lo
}

impl CmaesState {
    /// The stopping criteria met now, in pycma's order (docs/metrics.md §7.3); empty while the
    /// run should go on, and always empty before the first [`tell`](CmaesState::tell).
    pub fn stop(&self) -> Vec<Termination> {
        let mut out = Vec::new();
        if self.iteration == 0 {
            return out;
        }
        let opts = &self.termination;
        let (n, lambda) = (self.params.dim(), self.params.lambda());
        let hist = &self.history;

        if let (Some(target), Some(best)) = (opts.ftarget, &self.best) {
            if best.f <= target {
                out.push(Termination::FTarget {
                    target,
                    best: best.f,
                });
            }
        }
        if let Some(limit) = opts.max_fevals.filter(|&m| self.evaluations >= m) {
            out.push(Termination::MaxFevals { limit });
        }
        let max_iter = opts.max_iter_for(n, lambda);
        if self.iteration >= max_iter {
            out.push(Termination::MaxIter { limit: max_iter });
        }

        // tolfacupx, tolx on σ√C_ii.
        let stds: Vec<f64> = (0..n).map(|i| self.sigma * self.c[(i, i)].sqrt()).collect();
        let max_std = stds.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if stds.iter().any(|&s| s > self.sigma0 * opts.tol_fac_up_x) {
            out.push(Termination::TolFacUpX { max_std });
        }
        if stds.iter().all(|&s| s < opts.tol_x)
            && self.pc.iter().all(|&p| (self.sigma * p).abs() < opts.tol_x)
        {
            out.push(Termination::TolX { max_std });
        }

        // tolfun, tolfunhist.
        let current_range = range(hist.current.iter().copied());
        let recent_range = range(hist.recent_best.iter().copied());
        if current_range < opts.tol_fun
            && (!opts.tol_fun_uses_history || recent_range < opts.tol_fun)
        {
            out.push(Termination::TolFun {
                range: current_range,
            });
        }
        if hist.recent_best.len() > 9 && recent_range < opts.tol_fun_hist {
            out.push(Termination::TolFunHist {
                range: recent_range,
            });
        }

        // tolstagnation: compare the medians of the newest l and the l before (every 5th
        // iteration recorded, hence the /5; /2 for the two halves).
        let stagnation = opts.tol_stagnation_for(n, lambda);
        if stagnation > 0 {
            let recorded = hist.every5_best.len();
            let l = (stagnation as f64 / 5.0 / 2.0).max(recorded as f64 / 10.0);
            let since_best = self
                .best
                .as_ref()
                .map_or(0, |b| self.evaluations - b.evaluation);
            if l <= self.iteration as f64
                && self.iteration as f64 > n as f64 * (5.0 + 100.0 / lambda as f64)
                && since_best as f64 / lambda as f64 > stagnation as f64 / 2.0
                && recorded > 100
                && 2 * (l as usize) < recorded
            {
                let l = l as usize;
                let newer_worse = |h: &VecDeque<f64>| {
                    median(h.iter().take(l).copied()) >= median(h.iter().skip(l).take(l).copied())
                };
                if newer_worse(&hist.every5_median) && newer_worse(&hist.every5_best) {
                    out.push(Termination::TolStagnation {
                        iterations: stagnation,
                    });
                }
            }
        }

        // tolupsigma.
        let d_max = self.eigen.d[n - 1];
        let d_min = self.eigen.d[0];
        if self.sigma / d_max > self.sigma0 * opts.tol_up_sigma {
            out.push(Termination::TolUpSigma {
                ratio: self.sigma / d_max,
            });
        }

        // noeffectcoord, noeffectaxis, conditioncov.
        if opts.no_effect_coord {
            let coords: Vec<usize> = (0..n)
                .filter(|&i| self.mean[i] == self.mean[i] + 0.2 * stds[i])
                .collect();
            if !coords.is_empty() {
                out.push(Termination::NoEffectCoord { coords });
            }
        }
        if opts.no_effect_axis {
            let axis = self.iteration % n;
            let scale = 0.1 * self.sigma * self.eigen.d[axis];
            if (0..n).all(|i| self.mean[i] == self.mean[i] + scale * self.eigen.b[(i, axis)]) {
                out.push(Termination::NoEffectAxis { axis });
            }
        }
        let condition = (d_max / d_min).powi(2);
        if condition > opts.tol_condition_cov {
            out.push(Termination::ConditionCov { condition });
        }

        if hist.flat_iterations > opts.tol_flat_fitness {
            out.push(Termination::TolFlatFitness {
                iterations: hist.flat_iterations,
            });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_follow_pycma_formulas() {
        let t = TerminationOptions::default();
        // n = 10, λ = 10: 100 + 150·169 // √10 = 100 + 8016.
        assert_eq!(t.max_iter_for(10, 10), 8116);
        // int(100 + 100·10^1.5/10) = int(416.2).
        assert_eq!(t.tol_stagnation_for(10, 10), 416);
        assert!(t.validate().is_ok());
    }

    #[test]
    fn invalid_options_are_errors_quoting_the_value() {
        let t = TerminationOptions {
            tol_x: -1.0,
            ..Default::default()
        };
        let e = t.validate().unwrap_err();
        assert_eq!(
            e.to_string(),
            "option tol_x = -1 is invalid: must be >= 0 (and not NaN)"
        );
        let t = TerminationOptions {
            max_fevals: Some(0),
            ..Default::default()
        };
        assert!(t
            .validate()
            .unwrap_err()
            .to_string()
            .contains("max_fevals = 0"));
    }

    #[test]
    fn history_keeps_the_pycma_window_and_counts_flat_iterations() {
        let mut h = FitnessHistory::default();
        // n = 4, λ = 8: window 10 + 30·4/8 = 25.
        for it in 1..=40 {
            h.record(vec![1.0; 8], it, 4);
        }
        assert_eq!(h.recent_best.len(), 25);
        assert_eq!(h.every5_best.len(), 8);
        assert_eq!(h.flat_iterations, 40);
        h.record((0..8).map(f64::from).collect(), 41, 4);
        assert_eq!(h.flat_iterations, 0);
    }
}
