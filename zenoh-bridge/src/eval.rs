//! Evaluation of reflex parameter sets for distributed CMA-ES: (base model, K reflex vectors,
//! seconds, task) → K staged costs and a fixed table of metrics.
//!
//! A stand-in until `env_core::optimize` exposes its staged objective: the cost follows
//! metrics-spec §5.2 with its suggested constants (K₁ = 2000, K₂ = 1000, stage-3 values clipped
//! to [−1000, 999]). The walk itself is env-core's: `Walker` through
//! `metrics::simulate_with_metrics` and `metrics::analyze`. Deterministic: a candidate's cost
//! depends on nothing but its inputs, so any split over servers gives the local result.

use env_core::metrics::{simulate_with_metrics, AnalysisOptions, StrideMetrics};
use env_core::params::ReflexParams;
use env_core::{Model, SimOptions};
use rayon::prelude::*;

/// Stage offset of walks that fell (metrics-spec §5.2).
pub const K1: f64 = 2000.0;
/// Stage offset of walks that survived but are not steady.
pub const K2: f64 = 1000.0;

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
    /// IP gait: J₃ = −R².
    MaxR2,
    /// Non-IP gait: J₃ = +R².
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
    let mut opts = options.clone();
    if opts.record_interval.is_none() {
        opts.record_interval = Some(SimOptions::default().record_interval.unwrap_or(1e-3));
    }
    let mut ignore = |_: &StrideMetrics| {};
    let e = simulate_with_metrics(
        model,
        opts,
        &AnalysisOptions::default(),
        seconds,
        &mut ignore,
    )
    .map_err(|e| e.to_string())?;
    let s = &e.summary;
    let m = e.metrics.as_ref();
    let nan = f64::NAN;
    let metrics = [
        f64::from(u8::from(s.fell)),
        s.sim_seconds,
        s.distance_m,
        m.map_or(s.speed_mps.unwrap_or(nan), |m| m.speed_mps),
        m.map_or(s.step_length_m.unwrap_or(nan), |m| m.step_length_m),
        m.map_or(nan, |m| m.r2),
        m.map_or(nan, |m| m.collision_fraction),
        m.map_or(nan, |m| m.mos_range_m),
        m.map_or(0.0, |m| f64::from(u8::from(m.steady))),
    ];
    let cost = if s.fell {
        // Stage 1: the longer it walked, the better.
        K1 + (seconds - s.sim_seconds).max(0.0)
    } else {
        match m {
            None => K1,
            Some(m) if !m.steady => K2 + finite_or(m.mos_range_m, K2 - 1.0).clamp(0.0, K2 - 1.0),
            Some(m) => {
                let j3 = match task {
                    Task::MaxR2 => -m.r2,
                    Task::MinR2 => m.r2,
                    Task::Cot => m.cot_mech,
                };
                finite_or(j3, K2 - 1.0).clamp(-1000.0, K2 - 1.0)
            }
        }
    };
    Ok(Evaluation { cost, metrics })
}

fn finite_or(v: f64, or: f64) -> f64 {
    if v.is_finite() {
        v
    } else {
        or
    }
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
