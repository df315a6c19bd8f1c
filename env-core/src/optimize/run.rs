//! An optimisation run: settings → CMA-ES generations, each evaluated in parallel with the
//! staged objective → archive of steady gaits, log, checkpoint and best model in a directory.
//! docs/metrics.md §5.2 (objective) and §7 (CMA-ES); paper Methods (12 parameters from the
//! defaults, two runs with eqs. 1 and 2).
//!
//! ```no_run
//! use env_core::optimize::config::RunConfig;
//! use env_core::optimize::run::run;
//! use env_core::optimize::objective::Task;
//! let config = RunConfig { generations: 100, ..RunConfig::new(Task::MinR2) };
//! let mut progress = |g: &env_core::optimize::run::GenerationReport| {
//!     eprintln!("gen {} best {:.3}", g.generation, g.best_cost)
//! };
//! let summary = run(&config, std::path::Path::new("out/min_r2"), &mut progress)?;
//! println!("best cost {}", summary.best_cost);
//! # Ok::<(), env_core::optimize::OptimizeError>(())
//! ```
//!
//! **Determinism.** The candidates of a generation are evaluated into a vector indexed like the
//! candidates; each walk is deterministic and the CMA-ES draws from one ChaCha8 stream seeded by
//! `seed`, so a run is bit-identical on any number of threads (run it inside a
//! `rayon::ThreadPool::install` to choose the count).
//!
//! **Where candidates are walked.** [`run`] and [`Optimizer::step`] walk them locally with
//! rayon ([`LocalEvaluator`]); [`run_with`] and [`Optimizer::step_with`] take any
//! [`CandidateEvaluator`], e.g. zenoh-bridge's remote evaluator that farms a generation out to
//! `vpp-bridge serve` processes. The CMA-ES only sees the costs in candidate order, so any
//! evaluator that returns the local outcomes gives the local run, file for file.

use std::collections::BTreeMap;
use std::path::Path;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::archive::{
    truncate_log, write_atomic, Archive, ArchiveRecord, ARCHIVE_FILE, BEST_FILE, CHECKPOINT_FILE,
    LOG_FILE,
};
use super::cmaes::{CmaesOptions, CmaesState, IpopOptions, StrategyParams, Termination};
use super::config::{Checkpoint, RunConfig, CHECKPOINT_VERSION};
use super::objective::{evaluate, ObjectiveOptions, Outcome, Score, Stage};
use super::space::ParamSpace;
use super::OptimizeError;
use crate::{Model, SimOptions};

/// One evaluated candidate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidateResult {
    /// Normalised coordinates evaluated (inside [0, 1]ⁿ).
    pub u: Vec<f64>,
    /// The parameter values by name.
    pub params: BTreeMap<String, f64>,
    /// The walk.
    pub outcome: Outcome,
    /// Its staged cost.
    pub score: Score,
}

impl CandidateResult {
    fn r2(&self) -> Option<f64> {
        self.outcome.metrics.as_ref().map(|m| m.r2)
    }
    fn speed(&self) -> Option<f64> {
        self.outcome.metrics.as_ref().map(|m| m.speed_mps)
    }
}

/// What happened in one generation (the per-generation callback's argument and a log row).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GenerationReport {
    /// Generation index (0-based).
    pub generation: usize,
    /// Evaluations of the run after it.
    pub evaluations: usize,
    /// σ after the update.
    pub sigma: f64,
    /// Lowest cost of the generation.
    pub gen_best_cost: f64,
    /// Its stage.
    pub gen_best_stage: Stage,
    /// Its R², if it has metrics.
    pub gen_best_r2: Option<f64>,
    /// Its speed, if it has metrics.
    pub gen_best_speed_mps: Option<f64>,
    /// Lowest cost of the run so far.
    pub best_cost: f64,
    /// R² of the run's best so far.
    pub best_r2: Option<f64>,
    /// Speed of the run's best so far.
    pub best_speed_mps: Option<f64>,
    /// Candidates that fell, were unsteady, were steady.
    pub stages: [usize; 3],
    /// Median cost of the generation (the middle of its spread, for convergence plots).
    pub gen_median_cost: f64,
    /// Median R² of the generation's candidates that have metrics (none: `None`).
    pub gen_median_r2: Option<f64>,
    /// Candidates archived so far.
    pub archived: usize,
    /// Wall-clock seconds of the run so far.
    pub wall_seconds: f64,
    /// IPOP restarts done so far (docs/metrics.md §7.3).
    pub restarts: usize,
    /// Population size of the next generation (doubled at each restart).
    pub lambda: usize,
}

impl GenerationReport {
    fn csv(&self) -> String {
        let o = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
        format!(
            "{},{},{},{},{:?},{},{},{},{},{},{},{},{},{},{},{},{},{:.1}\n",
            self.generation,
            self.evaluations,
            self.sigma,
            self.gen_best_cost,
            self.gen_best_stage,
            o(self.gen_best_r2),
            o(self.gen_best_speed_mps),
            self.best_cost,
            o(self.best_r2),
            o(self.best_speed_mps),
            self.stages[0],
            self.stages[1],
            self.stages[2],
            self.gen_median_cost,
            o(self.gen_median_r2),
            self.restarts,
            self.lambda,
            self.wall_seconds
        )
    }
}

/// Receives each generation as it completes (per-generation metric callbacks).
/// Any `FnMut(&GenerationReport)` closure is an observer.
pub trait GenerationObserver {
    /// Generation `report.generation` was evaluated and told; `candidates` are its results in
    /// candidate order.
    fn on_generation(&mut self, report: &GenerationReport, candidates: &[CandidateResult]);
}

impl<F: FnMut(&GenerationReport)> GenerationObserver for F {
    fn on_generation(&mut self, report: &GenerationReport, _: &[CandidateResult]) {
        self(report)
    }
}

/// One generation's candidates, as handed to a [`CandidateEvaluator`].
#[derive(Debug, Clone, Copy)]
pub struct CandidateBatch<'a> {
    /// The run's base model. Every candidate equals it except in `reflex` (a [`ParamSpace`]
    /// only sets reflex parameters), so a remote evaluator can send the base once and one
    /// reflex vector per candidate.
    pub base: &'a Model,
    /// Candidate k's model, in candidate order.
    pub models: &'a [Model],
    /// Simulation options of every walk.
    pub sim: &'a SimOptions,
    /// The staged objective.
    pub objective: &'a ObjectiveOptions,
}

/// Walks and scores the candidates of one generation (the seam between the CMA-ES loop and
/// where the walks run).
///
/// Contract: return one `(Outcome, Score)` per model of `batch.models`, in the same order, each
/// what [`evaluate`]`(model, batch.sim, batch.objective)` returns. A run is then bit-identical
/// to a local one whatever the evaluator does in between (threads, servers, retries).
pub trait CandidateEvaluator {
    /// Evaluates `batch`; an `Err` stops the run (its checkpoint keeps the generations before).
    fn evaluate(
        &mut self,
        batch: &CandidateBatch<'_>,
    ) -> Result<Vec<(Outcome, Score)>, OptimizeError>;
}

/// The default evaluator: every candidate on the current rayon pool.
#[derive(Debug, Clone, Copy, Default)]
pub struct LocalEvaluator;

impl CandidateEvaluator for LocalEvaluator {
    fn evaluate(
        &mut self,
        batch: &CandidateBatch<'_>,
    ) -> Result<Vec<(Outcome, Score)>, OptimizeError> {
        batch
            .models
            .par_iter()
            .map(|m| evaluate(m, batch.sim, batch.objective))
            .collect()
    }
}

/// The CMA-ES over a [`ParamSpace`] with the staged objective, one generation per
/// [`Optimizer::step`]; files are the caller's business (see [`run`]).
#[derive(Debug)]
pub struct Optimizer {
    config: RunConfig,
    space: ParamSpace,
    es: CmaesState,
    rng: ChaCha8Rng,
    fitness: Vec<Vec<f64>>,
    best: Option<CandidateResult>,
    restarts: usize,
}

impl Optimizer {
    /// A fresh run at the base model's parameters.
    ///
    /// # Errors
    /// Invalid settings ([`OptimizeError::InvalidOption`], a parameter-set or model error) or
    /// a CMA-ES setup error.
    pub fn new(config: RunConfig) -> Result<Self, OptimizeError> {
        config.validate()?;
        let space = config.space()?;
        let lambda = config
            .lambda
            .unwrap_or(StrategyParams::default_lambda(space.dim()));
        let es = Self::fresh_cmaes(&config, &space, lambda)?;
        Ok(Self {
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            config,
            space,
            es,
            fitness: Vec::new(),
            best: None,
            restarts: 0,
        })
    }

    /// A CMA-ES at the base model with σ₀ and population `lambda` (the start of the run and
    /// of every restart).
    fn fresh_cmaes(
        config: &RunConfig,
        space: &ParamSpace,
        lambda: usize,
    ) -> Result<CmaesState, OptimizeError> {
        let params = StrategyParams::new(space.dim(), lambda)?;
        let x0 = space.normalise(&config.base.reflex);
        let mut options = CmaesOptions {
            bounds: Some(space.box_bounds()),
            ..Default::default()
        };
        if let Some(tol_x) = config.tol_x {
            options.termination.tol_x = tol_x;
        }
        Ok(CmaesState::new(params, &x0, config.sigma0, options)?)
    }

    /// Tells one generation's f-values, then restarts (IPOP, docs/metrics.md §7.3) if a
    /// stopping rule other than the target or the budget fired and restarts are left: from
    /// the base model with σ₀ and λ × `inc_popsize` (2). The same path serves a fresh step
    /// and the replay of a checkpoint, so restarts replay where they happened.
    fn tell(
        &mut self,
        generation: super::cmaes::Generation,
        f: Vec<f64>,
    ) -> Result<(), OptimizeError> {
        self.es.tell(generation, &f)?;
        self.fitness.push(f);
        let stop = self.es.stop();
        if !stop.is_empty()
            && !stop.iter().any(Termination::is_final)
            && self.restarts < self.config.restarts
        {
            let lambda = self.es.params().lambda();
            let grown = (lambda as f64 * IpopOptions::default().inc_popsize) as usize;
            self.es = Self::fresh_cmaes(&self.config, &self.space, grown.max(lambda))?;
            self.restarts += 1;
        }
        Ok(())
    }

    /// Rebuilds the run of `checkpoint` by replaying its f-values (see [`super::config`]),
    /// continuing with `config` (which may ask for more generations).
    ///
    /// # Errors
    /// [`OptimizeError::CheckpointMismatch`] if the settings differ or the replay does not
    /// reproduce the stored mean and σ; CMA-ES errors.
    pub fn resume(
        config: RunConfig,
        checkpoint: &Checkpoint,
        path: &Path,
    ) -> Result<Self, OptimizeError> {
        let mismatch = |what, checkpoint: String, now: String| OptimizeError::CheckpointMismatch {
            path: path.display().to_string(),
            what,
            checkpoint,
            now,
        };
        if let Some((what, a, b)) = checkpoint.config.difference(&config) {
            return Err(mismatch(what, a, b));
        }
        let mut opt = Self::new(config)?;
        for bits in &checkpoint.fitness_bits {
            let f: Vec<f64> = bits.iter().map(|b| f64::from_bits(*b)).collect();
            let generation = opt.es.ask(&mut opt.rng);
            opt.tell(generation, f)?;
        }
        let mean: Vec<u64> = opt.es.mean().iter().map(|v| v.to_bits()).collect();
        if mean != checkpoint.mean_bits || opt.es.sigma().to_bits() != checkpoint.sigma_bits {
            return Err(mismatch(
                "replayed mean and sigma",
                format!("sigma {}", f64::from_bits(checkpoint.sigma_bits)),
                format!("sigma {}", opt.es.sigma()),
            ));
        }
        Ok(opt)
    }

    /// The settings.
    pub fn config(&self) -> &RunConfig {
        &self.config
    }
    /// The search space.
    pub fn space(&self) -> &ParamSpace {
        &self.space
    }
    /// The CMA-ES state.
    pub fn cmaes(&self) -> &CmaesState {
        &self.es
    }
    /// Completed generations (over all restarts).
    pub fn generation(&self) -> usize {
        self.fitness.len()
    }
    /// Evaluations (over all restarts).
    pub fn evaluations(&self) -> usize {
        self.fitness.iter().map(Vec::len).sum()
    }
    /// IPOP restarts done.
    pub fn restarts(&self) -> usize {
        self.restarts
    }
    /// The best candidate evaluated in this session (a resumed run starts without one; see
    /// [`run`] for the best over the whole run).
    pub fn best(&self) -> Option<&CandidateResult> {
        self.best.as_ref()
    }

    /// Why the run is over: the generation budget, or the CMA-ES stopping rules (docs/metrics.md
    /// §7.3). Empty while it goes on.
    pub fn stop(&self) -> Vec<String> {
        let mut why: Vec<String> = self.es.stop().iter().map(|t| format!("{t:?}")).collect();
        if self.generation() >= self.config.generations {
            why.push(format!("generations = {}", self.config.generations));
        }
        why
    }

    /// The model of normalised coordinates `u`.
    pub fn model_of(&self, u: &[f64]) -> Result<Model, OptimizeError> {
        self.space.apply(&self.config.base, u)
    }

    /// Samples, evaluates (in parallel, on the current rayon pool) and tells one generation.
    /// Returns the results in candidate order.
    pub fn step(&mut self) -> Result<Vec<CandidateResult>, OptimizeError> {
        self.step_with(&mut LocalEvaluator)
    }

    /// [`Optimizer::step`] with the walks done by `evaluator`.
    ///
    /// # Errors
    /// The evaluator's error, or [`OptimizeError::Evaluation`] when it returns another number
    /// of results than candidates; nothing is told then, so the run can go on with another
    /// evaluator.
    pub fn step_with(
        &mut self,
        evaluator: &mut dyn CandidateEvaluator,
    ) -> Result<Vec<CandidateResult>, OptimizeError> {
        // Ask on a copy of the generator: a failed evaluation leaves the run where it was.
        let mut rng = self.rng.clone();
        let generation = self.es.ask(&mut rng);
        let models = generation
            .candidates()
            .iter()
            .map(|u| self.model_of(u.as_slice()))
            .collect::<Result<Vec<_>, _>>()?;
        let batch = CandidateBatch {
            base: &self.config.base,
            models: &models,
            sim: &self.config.sim,
            objective: &self.config.objective,
        };
        let scored = evaluator.evaluate(&batch)?;
        if scored.len() != models.len() {
            return Err(OptimizeError::Evaluation(format!(
                "{} results for {} candidates",
                scored.len(),
                models.len()
            )));
        }
        let results: Vec<CandidateResult> = generation
            .candidates()
            .iter()
            .zip(&models)
            .zip(scored)
            .map(|((u, model), (outcome, score))| CandidateResult {
                u: u.as_slice().to_vec(),
                params: self
                    .space
                    .names()
                    .iter()
                    .cloned()
                    .zip(self.space.values(&model.reflex))
                    .collect(),
                outcome,
                score,
            })
            .collect();
        self.rng = rng;
        let f: Vec<f64> = results.iter().map(|r| r.score.cost).collect();
        self.tell(generation, f)?;
        for r in &results {
            if self
                .best
                .as_ref()
                .is_none_or(|b| r.score.cost < b.score.cost)
            {
                self.best = Some(r.clone());
            }
        }
        Ok(results)
    }

    /// The checkpoint of the run so far.
    pub fn checkpoint(&self, wall_seconds: f64) -> Checkpoint {
        Checkpoint {
            version: CHECKPOINT_VERSION,
            config: self.config.clone(),
            fitness_bits: self
                .fitness
                .iter()
                .map(|f| f.iter().map(|v| v.to_bits()).collect())
                .collect(),
            mean_bits: self.es.mean().iter().map(|v| v.to_bits()).collect(),
            sigma_bits: self.es.sigma().to_bits(),
            wall_seconds,
        }
    }
}

/// What [`run`] returns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Generations completed (all sessions).
    pub generations: usize,
    /// Evaluations (all sessions).
    pub evaluations: usize,
    /// Lowest cost seen (all sessions).
    pub best_cost: f64,
    /// The best candidate's record, if it was steady.
    pub best: Option<ArchiveRecord>,
    /// Steady candidates in the archive.
    pub archived: usize,
    /// IPOP restarts done (docs/metrics.md §7.3).
    pub restarts: usize,
    /// Why the run stopped.
    pub stopped: Vec<String>,
    /// Wall-clock seconds (all sessions).
    pub wall_seconds: f64,
}

/// Runs (or resumes, when `dir` holds a checkpoint) `config` into `dir`: `archive.jsonl` (every
/// steady candidate), `log.csv` (one row per generation), `checkpoint.json` (after every
/// generation) and `best.json` (the lowest-cost model, a full parameter file). `observer`
/// sees every generation.
///
/// # Errors
/// Settings, checkpoint, file and CMA-ES errors; evaluation errors of invalid models.
pub fn run(
    config: &RunConfig,
    dir: &Path,
    observer: &mut dyn GenerationObserver,
) -> Result<RunSummary, OptimizeError> {
    run_with(config, dir, observer, &mut LocalEvaluator)
}

/// [`run`] with the walks done by `evaluator` (the files are the same for any evaluator that
/// keeps the [`CandidateEvaluator`] contract, apart from the wall-clock columns).
///
/// # Errors
/// As [`run`], and the evaluator's errors.
pub fn run_with(
    config: &RunConfig,
    dir: &Path,
    observer: &mut dyn GenerationObserver,
    evaluator: &mut dyn CandidateEvaluator,
) -> Result<RunSummary, OptimizeError> {
    std::fs::create_dir_all(dir).map_err(|e| OptimizeError::io(dir, e))?;
    let (checkpoint_path, archive_path, log_path, best_path) = (
        dir.join(CHECKPOINT_FILE),
        dir.join(ARCHIVE_FILE),
        dir.join(LOG_FILE),
        dir.join(BEST_FILE),
    );
    let (mut opt, wall_before) = if checkpoint_path.exists() {
        let c = Checkpoint::load(&checkpoint_path)?;
        let opt = Optimizer::resume(config.clone(), &c, &checkpoint_path)?;
        (opt, c.wall_seconds)
    } else {
        (Optimizer::new(config.clone())?, 0.0)
    };
    let done = opt.generation();
    Archive::truncate_to(&archive_path, done)?;
    truncate_log(&log_path, done)?;
    let previous = if archive_path.exists() {
        Archive::read(&archive_path)?
    } else {
        Vec::new()
    };
    let mut archived = previous.len();
    // The best over all sessions: from the archive for steady ones, the log for the rest.
    let mut best_record = previous
        .iter()
        .min_by(|a, b| a.cost.total_cmp(&b.cost))
        .cloned();
    let mut best_cost = opt
        .fitness
        .iter()
        .flatten()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let mut archive = Archive::open(&archive_path)?;
    let mut log = std::fs::OpenOptions::new()
        .append(true)
        .open(&log_path)
        .map_err(|e| OptimizeError::io(&log_path, e))?;
    let started = std::time::Instant::now();
    while opt.stop().is_empty() {
        let g = opt.generation();
        let results = opt.step_with(evaluator)?;
        let base_eval = opt.evaluations() - results.len();
        let records: Vec<ArchiveRecord> = results
            .iter()
            .enumerate()
            .filter(|(_, r)| r.score.stage == Stage::Steady)
            .filter_map(|(k, r)| {
                r.outcome.metrics.clone().map(|metrics| ArchiveRecord {
                    generation: g,
                    index: k,
                    evaluation: base_eval + k + 1,
                    cost: r.score.cost,
                    stage: r.score.stage,
                    params: r.params.clone(),
                    metrics,
                })
            })
            .collect();
        archive.append(&records)?;
        archived += records.len();
        let gen_best = results
            .iter()
            .min_by(|a, b| a.score.cost.total_cmp(&b.score.cost))
            .expect("a generation has candidates");
        if gen_best.score.cost < best_cost {
            best_cost = gen_best.score.cost;
            let model = opt.model_of(&gen_best.u)?;
            write_atomic(&best_path, &model.to_json())?;
            best_record = records
                .iter()
                .find(|r| r.cost == best_cost && gen_best.score.stage == Stage::Steady)
                .cloned();
        }
        let wall = wall_before + started.elapsed().as_secs_f64();
        let count = |s: Stage| results.iter().filter(|r| r.score.stage == s).count();
        let report = GenerationReport {
            generation: g,
            evaluations: opt.evaluations(),
            sigma: opt.cmaes().sigma(),
            gen_best_cost: gen_best.score.cost,
            gen_best_stage: gen_best.score.stage,
            gen_best_r2: gen_best.r2(),
            gen_best_speed_mps: gen_best.speed(),
            best_cost,
            best_r2: best_record.as_ref().map(|r| r.metrics.r2),
            best_speed_mps: best_record.as_ref().map(|r| r.metrics.speed_mps),
            stages: [
                count(Stage::Fell),
                count(Stage::Unsteady),
                count(Stage::Steady),
            ],
            gen_median_cost: median(results.iter().map(|r| r.score.cost).collect())
                .unwrap_or(f64::NAN),
            gen_median_r2: median(results.iter().filter_map(|r| r.r2()).collect()),
            archived,
            wall_seconds: wall,
            restarts: opt.restarts(),
            lambda: opt.cmaes().params().lambda(),
        };
        use std::io::Write;
        log.write_all(report.csv().as_bytes())
            .and_then(|_| log.flush())
            .map_err(|e| OptimizeError::io(&log_path, e))?;
        opt.checkpoint(wall).save(&checkpoint_path)?;
        observer.on_generation(&report, &results);
    }
    if !best_path.exists() {
        // A run resumed after its last generation, or with a zero budget: the start point.
        write_atomic(&best_path, &config.base.to_json())?;
    }
    Ok(RunSummary {
        generations: opt.generation(),
        evaluations: opt.evaluations(),
        best_cost,
        best: best_record,
        archived,
        restarts: opt.restarts(),
        stopped: opt.stop(),
        wall_seconds: wall_before + started.elapsed().as_secs_f64(),
    })
}

/// The median of `values` (the mean of the middle two for an even count; NaN sorts last);
/// `None` for no values.
fn median(mut values: Vec<f64>) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(values[n / 2]),
        _ => Some(0.5 * (values[n / 2 - 1] + values[n / 2])),
    }
}

#[cfg(test)]
mod tests {
    use super::median;

    #[test]
    fn median_of_odd_even_and_no_values() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(vec![4.0, 1.0, 3.0, 2.0]), Some(2.5));
        assert_eq!(median(vec![]), None);
    }
}
