//! The command-line face of an optimisation run: clap options → [`RunConfig`], the thread pool
//! and the final summary (progress: [`crate::progress`]). Shared by `vpp optimize` and `vpp-bridge optimize`, so
//! both take the same options and build the same run from them (and so write the same files).

use std::path::PathBuf;

use clap::ValueEnum;
use env_core::analysis::DEFAULT_SKIP_SECONDS;
use env_core::metrics::CollisionWeighting;
use env_core::optimize::config::{RunConfig, DEFAULT_SIGMA0};
use env_core::optimize::objective::Task;
use env_core::optimize::run::RunSummary;
use env_core::optimize::OptimizeError;
use env_core::Model;

/// Stage-3 task on the command line.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum TaskArg {
    /// Non-IP gait: J = R² (paper eq. 1).
    #[value(name = "min_r2")]
    MinR2,
    /// IP gait: J = 1 − R² + |v − v_tgt| (paper eq. 2).
    #[value(name = "max_r2")]
    MaxR2,
    /// J = |v − v_tgt|.
    Speed,
    /// J = mechanical cost of transport.
    Cot,
    /// Non-IP gait with low collision (the paper's third run): J = R² + w·CF (paper eq. 1 plus
    /// the CF term; w = --cf-weight, CF under --cf-weighting).
    #[value(name = "min_r2_cf")]
    MinR2Cf,
}

/// Weighting of the collision angles (docs/metrics.md §3.2).
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum WeightingArg {
    /// w = |F|·|v| (the default; Lee et al. 2013: Φ equals CoT_mech).
    #[value(name = "force_times_speed")]
    ForceTimesSpeed,
    /// w = 1, a plain time average.
    Uniform,
}

impl From<WeightingArg> for CollisionWeighting {
    fn from(w: WeightingArg) -> Self {
        match w {
            WeightingArg::ForceTimesSpeed => CollisionWeighting::ForceTimesSpeed,
            WeightingArg::Uniform => CollisionWeighting::Uniform,
        }
    }
}

/// Options of one optimisation run (`vpp optimize`).
#[derive(clap::Args, Debug)]
pub struct OptimizeArgs {
    /// Stage-3 task.
    #[arg(long, value_enum)]
    pub task: TaskArg,
    /// Target speed of `max_r2` and `speed` (m/s).
    #[arg(long, default_value_t = 1.25)]
    pub target_speed: f64,
    /// Weight w of the CF term of `min_r2_cf` (R² units per unit CF; docs/metrics.md §5.2).
    #[arg(long, default_value_t = Task::DEFAULT_CF_WEIGHT)]
    pub cf_weight: f64,
    /// Weighting of the collision fraction the objective sees (docs/metrics.md §3.2).
    #[arg(long, value_enum, default_value = "force_times_speed")]
    pub cf_weighting: WeightingArg,
    /// IPOP restarts (docs/metrics.md §7.3): when a stopping rule fires, start again from the
    /// start model with --sigma0 and the population doubled, up to N times.
    #[arg(long, default_value_t = 0)]
    pub restarts: usize,
    /// CMA-ES tol_x in normalised coordinates (docs/metrics.md §7.3): stop, or restart while
    /// --restarts are left, once the step size along every coordinate is below it. Default
    /// pycma's 1e-11, which this objective never reaches; e.g. --sigma0 / 20 restarts a run that
    /// has shrunk its step twentyfold.
    #[arg(long)]
    pub tol_x: Option<f64>,
    /// Start model (JSON parameter file); the GH2010 defaults if absent.
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Generations (a resumed run continues up to this count).
    #[arg(long, default_value_t = 100)]
    pub generations: usize,
    /// The engine every walk of the run uses (default `SimOptions::default()`). The study's
    /// non-IP gaits optimised under the default did not survive the RK4 reference (results/
    /// README.md); `--scheme semi-implicit-euler` optimises under the converged fine scheme, at
    /// about 13 times the cost per walk. A setting of the checkpoint.
    #[command(flatten)]
    pub integrator: crate::integrator::IntegratorArgs,
    /// Seed, threads, walk length, quiet.
    #[command(flatten)]
    pub common: RunArgs,
    /// Start of the analysis window (s); the first seconds are aperiodic (docs/model.md §8.5).
    #[arg(long, default_value_t = DEFAULT_SKIP_SECONDS)]
    pub skip: f64,
    /// Initial step size in normalised coordinates (fraction of each parameter's range).
    #[arg(long, default_value_t = DEFAULT_SIGMA0)]
    pub sigma0: f64,
    /// Population size (default 4 + ⌊3 ln n⌋).
    #[arg(long)]
    pub lambda: Option<usize>,
    /// Comma-separated reflex parameters to optimise (default: the 12 hip parameters of
    /// docs/model.md §9.4, UNVERIFIED).
    #[arg(long, value_delimiter = ',')]
    pub optimize: Option<Vec<String>>,
    /// Stage-2 speed window LO,HI (m/s): steady walks outside it count as unsteady.
    #[arg(long, value_delimiter = ',')]
    pub speed_window: Option<Vec<f64>>,
    /// Output directory: best.json, archive.jsonl, log.csv, checkpoint.json.
    #[arg(long)]
    pub out: PathBuf,
    /// Whether and with which Python the run's convergence plot is drawn.
    #[command(flatten)]
    pub figures: crate::figures::FigureArgs,
}

/// Options shared by `optimize` and `reproduce`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Seed of the CMA-ES (`reproduce`: of the non-IP run; the IP run uses seed + 1).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Simulated time per walk (s).
    #[arg(long, default_value_t = 20.0)]
    pub seconds: f64,
    /// No progress lines on stderr.
    #[arg(long)]
    pub quiet: bool,
}

impl OptimizeArgs {
    /// The run these options describe.
    ///
    /// # Errors
    /// An unreadable start model, or a speed window that is not two values.
    pub fn config(&self) -> Result<RunConfig, OptimizeError> {
        let task = match self.task {
            TaskArg::MinR2 => Task::MinR2,
            TaskArg::MaxR2 => Task::MaxR2 {
                target_speed: self.target_speed,
            },
            TaskArg::Speed => Task::Speed {
                target_speed: self.target_speed,
            },
            TaskArg::Cot => Task::Cot,
            TaskArg::MinR2Cf => Task::MinR2Cf {
                cf_weight: self.cf_weight,
            },
        };
        let mut config = RunConfig::new(task);
        config.base = match &self.params {
            Some(path) => Model::load(path)?,
            None => Model::default(),
        };
        config.generations = self.generations;
        config.restarts = self.restarts;
        config.sim = self.integrator.options();
        config.tol_x = self.tol_x;
        config.objective.analysis.collision_weighting = self.cf_weighting.into();
        config.seed = self.common.seed;
        config.sigma0 = self.sigma0;
        config.lambda = self.lambda;
        config.objective.sim_seconds = self.common.seconds;
        config.objective.analysis.skip_seconds = self.skip;
        if let Some(names) = &self.optimize {
            config.params = names.clone();
        }
        config.objective.speed_window = match self.speed_window.as_deref() {
            None => None,
            Some(&[lo, hi]) => Some([lo, hi]),
            Some(w) => {
                return Err(OptimizeError::InvalidOption {
                    name: "speed_window",
                    value: format!("{w:?}"),
                    reason: "needs two values LO,HI",
                })
            }
        };
        Ok(config)
    }
}

/// Runs `f` on a pool of `threads` workers (all cores when `None`).
///
/// # Errors
/// `threads = 0`, a pool that cannot start, or `f`'s error.
pub fn with_threads<T: Send>(
    threads: Option<usize>,
    f: impl FnOnce() -> Result<T, OptimizeError> + Send,
) -> Result<T, OptimizeError> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        if t == 0 {
            return Err(OptimizeError::InvalidOption {
                name: "threads",
                value: t.to_string(),
                reason: "must be at least 1",
            });
        }
        builder = builder.num_threads(t);
    }
    let pool = builder.build().map_err(|e| OptimizeError::InvalidOption {
        name: "threads",
        value: format!("{threads:?} ({e})"),
        reason: "cannot start the thread pool",
    })?;
    pool.install(f)
}

/// Prints the end-of-run summary on stdout.
pub fn print_run(s: &RunSummary) {
    println!("generations     {}", s.generations);
    println!("evaluations     {}", s.evaluations);
    println!("best cost       {:.6}", s.best_cost);
    if let Some(b) = &s.best {
        let m = &b.metrics;
        println!(
            "best gait       R² {:.4}  speed {:.3} m/s  step {:.3} m  CF {:.3}  MoS range {:.5} m",
            m.r2, m.speed_mps, m.step_length_m, m.collision_fraction, m.mos_range_m
        );
    }
    println!("archived        {} steady gaits", s.archived);
    println!("restarts        {}", s.restarts);
    println!("stopped         {}", s.stopped.join("; "));
    println!("wall time       {:.1} s", s.wall_seconds);
}
