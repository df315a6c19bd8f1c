//! Evaluation of reflex parameter sets for distributed CMA-ES: (base model, K reflex vectors,
//! seconds, task) → K staged costs and a fixed table of metrics.
//!
//! The cost is env-core's own staged objective (`optimize::objective`, metrics-spec §5.2), so a
//! candidate scores the same on a server as in `vpp optimize`. Deterministic: a candidate's cost
//! depends on nothing but its inputs, so any split over servers gives the local result.

use env_core::optimize::objective::{self, ObjectiveOptions};
use env_core::params::ReflexParams;
use env_core::{Model, SimOptions};
use rayon::prelude::*;

/// Target speed of the `max_r2` task (paper eq. 2: v_tgt = 1.25 m/s); the wire protocol v1 has
/// no field for it.
pub const MAX_R2_TARGET_SPEED: f64 = 1.25;

/// Columns of the metrics table of an eval reply.
pub const METRIC_NAMES: [&str; 9] = [
    "fell",
    "sim_seconds",
    "distance_m",
    "speed_mps",
    "step_length_m",
    "r2",
    "collision_fraction",
    "mos_range_m",
    "steady",
];

/// Stage-3 task.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Task {
    /// IP gait: paper eq. 2 with v_tgt = [`MAX_R2_TARGET_SPEED`].
    MaxR2,
    /// Non-IP gait: paper eq. 1, J₃ = R².
    MinR2,
    /// Mechanical cost of transport.
    Cot,
}

impl Task {
    /// Parse `max_r2`, `min_r2` or `cot`.
    pub fn parse(s: &str) -> Result<Task, String> {
        match s {
            "max_r2" => Ok(Task::MaxR2),
            "min_r2" => Ok(Task::MinR2),
            "cot" => Ok(Task::Cot),
            _ => Err(format!("task {s:?} must be max_r2, min_r2 or cot")),
        }
    }

    /// The objective's task.
    fn objective(self) -> objective::Task {
        match self {
            Task::MaxR2 => objective::Task::MaxR2 {
                target_speed: MAX_R2_TARGET_SPEED,
            },
            Task::MinR2 => objective::Task::MinR2,
            Task::Cot => objective::Task::Cot,
        }
    }
}

/// Result of one candidate.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    /// Staged cost (lower is better).
    pub cost: f64,
    /// [`METRIC_NAMES`] values; NaN where not available.
    pub metrics: [f64; METRIC_NAMES.len()],
}

/// Evaluate one reflex vector (`ReflexParams::COUNT` values) on `base`.
pub fn evaluate(
    base: &Model,
    options: &SimOptions,
    reflex: &[f64],
    seconds: f64,
    task: Task,
) -> Result<Evaluation, String> {
    let mut model = base.clone();
    model.reflex = ReflexParams::from_slice(reflex).map_err(|e| e.to_string())?;
    let options_obj = ObjectiveOptions {
        task: task.objective(),
        sim_seconds: seconds,
        ..ObjectiveOptions::default()
    };
    let (outcome, score) =
        objective::evaluate(&model, options, &options_obj).map_err(|e| e.to_string())?;
    let m = outcome.metrics.as_ref();
    let nan = f64::NAN;
    let metrics = [
        f64::from(u8::from(outcome.fall.is_some())),
        outcome.sim_seconds,
        outcome.distance_m,
        m.map_or(nan, |m| m.speed_mps),
        m.map_or(nan, |m| m.step_length_m),
        m.map_or(nan, |m| m.r2),
        m.map_or(nan, |m| m.collision_fraction),
        m.map_or(nan, |m| m.mos_range_m),
        m.map_or(0.0, |m| f64::from(u8::from(m.steady))),
    ];
    Ok(Evaluation {
        cost: score.cost,
        metrics,
    })
}

/// Evaluate `k` candidates (rows of `params`, `ReflexParams::COUNT` columns) in parallel.
pub fn evaluate_all(
    base: &Model,
    options: &SimOptions,
    params: &[f64],
    seconds: f64,
    task: Task,
) -> Result<Vec<Evaluation>, String> {
    params
        .par_chunks(ReflexParams::COUNT)
        .map(|row| evaluate(base, options, row, seconds, task))
        .collect()
}
