//! The settings of a run ([`RunConfig`]) and the checkpoint that stores them with the
//! f-values told so far ([`Checkpoint`]): one module, so the files of a run ([`super::archive`])
//! and the loop that writes them ([`super::run`]) both import it and neither imports the other.
//!
//! **Checkpoints are re-derived, not dumped.** A [`Checkpoint`] holds the run's settings and
//! the f-values told in each generation (as IEEE bit patterns, so they survive JSON exactly).
//! Resuming rebuilds the CMA-ES from scratch with the same seed and tells it the recorded
//! f-values generation by generation: `ask` draws the same deviates from the same ChaCha8
//! stream, so the state after the replay is bit-identical to the interrupted one (checked
//! against the mean and σ stored with the checkpoint) and no simulation is repeated. This needs
//! no serialisation of the CMA-ES internals or of the RNG.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::archive::write_atomic;
use super::objective::{ObjectiveOptions, Task};
use super::space::ParamSpace;
use super::OptimizeError;
use crate::params::HIP_PARAMETERS;
use crate::{Model, SimOptions};

/// Format version of the checkpoint file.
pub const CHECKPOINT_VERSION: u32 = 1;

/// Default initial step size in normalised coordinates (2 % of each parameter's range).
pub const DEFAULT_SIGMA0: f64 = 0.02;

/// The settings of a run (all of it is stored in the checkpoint).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// The staged objective.
    pub objective: ObjectiveOptions,
    /// Names of the optimised reflex parameters; default [`HIP_PARAMETERS`] (docs/model.md §9.4,
    /// **UNVERIFIED**).
    pub params: Vec<String>,
    /// The start point and the values of every parameter not optimised; default the GH2010
    /// defaults, as the paper.
    pub base: Model,
    /// Initial step size in normalised coordinates (see [`super::space`]); default
    /// [`DEFAULT_SIGMA0`].
    pub sigma0: f64,
    /// Population size; `None` for 4 + ⌊3 ln n⌋ (11 for n = 12).
    pub lambda: Option<usize>,
    /// Seed of the CMA-ES deviates.
    pub seed: u64,
    /// Generations to run, over all restarts (a resumed run continues up to this count).
    pub generations: usize,
    /// IPOP restarts (docs/metrics.md §7.3): when the CMA-ES stops on a stopping rule other
    /// than the target or the evaluation budget, it starts again from the base model with σ₀
    /// and λ doubled, up to this many times; default 0 (absent in checkpoints of older runs).
    #[serde(default)]
    pub restarts: usize,
    /// The CMA-ES `tol_x` (docs/metrics.md §7.3) in normalised coordinates: the run stops, or
    /// restarts while restarts are left, once every σ√C_ii and |σ p_c,i| is below it. `None`
    /// (the default, and absent in checkpoints of older runs) keeps pycma's 1e-11, which the
    /// staged objective never reaches: the study's non-IP legs 3 and 4 stalled at σ ≈ 2e-4
    /// without a restart.
    #[serde(default)]
    pub tol_x: Option<f64>,
    /// Simulation options; always [`SimOptions::default`] unless a test needs otherwise.
    pub sim: SimOptions,
}

impl RunConfig {
    /// The defaults for `task`: hip parameters, GH2010 start, σ₀ = 0.02, seed 1, 100
    /// generations of 20 s walks.
    pub fn new(task: Task) -> Self {
        Self {
            objective: ObjectiveOptions {
                task,
                ..Default::default()
            },
            params: HIP_PARAMETERS.iter().map(|s| s.to_string()).collect(),
            base: Model::default(),
            sigma0: DEFAULT_SIGMA0,
            lambda: None,
            seed: 1,
            generations: 100,
            restarts: 0,
            tol_x: None,
            sim: SimOptions::default(),
        }
    }

    /// The search space of `params`.
    pub fn space(&self) -> Result<ParamSpace, OptimizeError> {
        ParamSpace::new(&self.params)
    }

    /// Checks the settings that [`Optimizer::new`](super::run::Optimizer::new) needs valid.
    pub(crate) fn validate(&self) -> Result<(), OptimizeError> {
        self.objective.validate()?;
        if !(self.sigma0.is_finite() && self.sigma0 > 0.0 && self.sigma0 <= 0.5) {
            return Err(OptimizeError::InvalidOption {
                name: "sigma0",
                value: self.sigma0.to_string(),
                reason: "must be in (0, 0.5] (normalised coordinates)",
            });
        }
        if let Some(t) = self
            .tol_x
            .filter(|t| !(t.is_finite() && *t > 0.0 && *t < self.sigma0))
        {
            // At or above σ₀ it fires after the first generation, and every restart then
            // doubles the population at once.
            return Err(OptimizeError::InvalidOption {
                name: "tol_x",
                value: t.to_string(),
                reason: "must be positive and below sigma0 (normalised coordinates)",
            });
        }
        self.base.validate()?;
        Ok(())
    }

    /// The first setting (other than `generations`) in which `self` and `other` differ.
    /// `restarts` counts: a replay with another restart budget would restart elsewhere.
    pub(crate) fn difference(&self, other: &RunConfig) -> Option<(&'static str, String, String)> {
        let json = |v: &dyn erased::Json| v.json();
        let fields: [(&'static str, &dyn erased::Json, &dyn erased::Json); 9] = [
            ("objective", &self.objective, &other.objective),
            ("params", &self.params, &other.params),
            ("base", &self.base, &other.base),
            ("sigma0", &self.sigma0, &other.sigma0),
            ("lambda", &self.lambda, &other.lambda),
            ("seed", &self.seed, &other.seed),
            ("restarts", &self.restarts, &other.restarts),
            ("tol_x", &self.tol_x, &other.tol_x),
            ("sim", &self.sim, &other.sim),
        ];
        fields
            .into_iter()
            .find(|(_, a, b)| json(*a) != json(*b))
            .map(|(name, a, b)| (name, json(a), json(b)))
    }
}

mod erased {
    /// Any serialisable value as its JSON text (for comparing and quoting settings).
    pub trait Json {
        fn json(&self) -> String;
    }
    impl<T: serde::Serialize> Json for T {
        fn json(&self) -> String {
            serde_json::to_string(self).expect("settings serialise")
        }
    }
}

/// Enough to rebuild a run exactly: its settings and every f-value told (see the module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// [`CHECKPOINT_VERSION`].
    pub version: u32,
    /// The run's settings.
    pub config: RunConfig,
    /// Per generation, the f-values told, as `f64::to_bits`.
    pub fitness_bits: Vec<Vec<u64>>,
    /// The CMA-ES mean after the last generation, as bits (the replay check).
    pub mean_bits: Vec<u64>,
    /// σ after the last generation, as bits.
    pub sigma_bits: u64,
    /// Wall-clock seconds spent so far (all sessions).
    pub wall_seconds: f64,
}

impl Checkpoint {
    /// Generations recorded.
    pub fn generations(&self) -> usize {
        self.fitness_bits.len()
    }

    /// Writes the checkpoint atomically to `path`.
    pub fn save(&self, path: &Path) -> Result<(), OptimizeError> {
        write_atomic(
            path,
            &serde_json::to_string(self).expect("checkpoints serialise"),
        )
    }

    /// Reads a checkpoint, checking its version.
    pub fn load(path: &Path) -> Result<Self, OptimizeError> {
        let text = std::fs::read_to_string(path).map_err(|e| OptimizeError::io(path, e))?;
        let c: Self = serde_json::from_str(&text).map_err(|e| OptimizeError::Parse {
            path: path.display().to_string(),
            line: 0,
            message: e.to_string(),
        })?;
        if c.version != CHECKPOINT_VERSION {
            return Err(OptimizeError::CheckpointMismatch {
                path: path.display().to_string(),
                what: "version",
                checkpoint: c.version.to_string(),
                now: CHECKPOINT_VERSION.to_string(),
            });
        }
        Ok(c)
    }
}
