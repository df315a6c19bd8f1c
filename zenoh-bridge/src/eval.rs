//! Evaluation of reflex parameter sets for distributed CMA-ES: (base model, K reflex vectors,
//! simulation options, objective) → K walks' outcomes and staged costs, and the `eval` request
//! and reply messages that carry them (`PROTOCOL.md`, kinds 7 and 8).
//!
//! The cost is env-core's own staged objective (`optimize::objective`, metrics-spec §5.2), so a
//! candidate scores the same on a server as in `vpp optimize`. Deterministic: a candidate's
//! outcome depends on nothing but its inputs, so any split over servers gives the local result.
//! For that to hold bit for bit, a request carries everything the cost depends on (the optional
//! `model`, `sim` and `objective` fields); a v1 request without them gets the server's env model
//! and simulation options and the objective named by `task` and `seconds`, as before. A reply
//! carries each walk's whole [`Outcome`] as a float table (NaN-exact, unlike JSON), so a client
//! can rebuild the outcome and re-score it, and a run's archive is the same as a local run's.

use env_core::optimize::objective::EpisodeMetrics;
use env_core::optimize::objective::{self, ObjectiveOptions, Outcome, Score};
use env_core::params::ReflexParams;
use env_core::sim::FallReason;
use env_core::{Model, SimOptions};
use rayon::prelude::*;

use crate::codec::{Data, Field, FieldError, Kind, Message};

/// Target speed of the `max_r2` task of a request without an `objective` field (paper eq. 2:
/// v_tgt = 1.25 m/s). A request with `objective` carries its own.
pub const MAX_R2_TARGET_SPEED: f64 = 1.25;

/// Walk length of a request without `seconds` or `objective` (s).
pub const DEFAULT_SECONDS: f64 = 10.0;

/// Longest walk a server accepts (s): bounds the work one request can ask for.
pub const MAX_SECONDS: f64 = 600.0;

/// Most candidates in one request.
pub const MAX_CANDIDATES: usize = 4096;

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

/// Columns of the `outcome` table of an eval reply: the floats of an [`Outcome`] and its
/// [`EpisodeMetrics`] (NaN when `has_metrics` is 0; `steady` and `has_metrics` are 0/1).
pub const OUTCOME_NAMES: [&str; 16] = [
    "sim_seconds",
    "distance_m",
    "has_metrics",
    "r2",
    "r2_a",
    "r2_lsq",
    "ip_x_m",
    "ip_z_m",
    "speed_mps",
    "step_length_m",
    "stride_time_s",
    "collision_fraction",
    "cot_mech",
    "mos_range_m",
    "steady",
    "heel_strikes",
];

/// Stage-3 task of a request without an `objective` field.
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

/// Everything a candidate's cost depends on besides its reflex vector.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalSettings {
    /// The model each reflex vector is put into.
    pub base: Model,
    /// Simulation options of every walk.
    pub sim: SimOptions,
    /// The staged objective (task, target speed, walk length, analysis, speed window).
    pub objective: ObjectiveOptions,
}

impl EvalSettings {
    /// The settings of an `EvalRequest`: its `model`, `sim` and `objective` fields where
    /// present, else `server_model`, `server_sim` and the objective of `task` and `seconds`.
    pub fn of_request(
        msg: &Message,
        server_model: &Model,
        server_sim: &SimOptions,
    ) -> Result<Self, String> {
        let text = |name: &str| msg.text(name).map_err(|e| e.to_string());
        let base = match text("model")? {
            Some(json) => Model::from_json(json).map_err(|e| format!("field \"model\": {e}"))?,
            None => server_model.clone(),
        };
        let sim = match text("sim")? {
            Some(json) => serde_json::from_str(json).map_err(|e| format!("field \"sim\": {e}"))?,
            None => server_sim.clone(),
        };
        let objective = match text("objective")? {
            Some(json) => serde_json::from_str::<ObjectiveOptions>(json)
                .map_err(|e| format!("field \"objective\": {e}"))?,
            None => ObjectiveOptions {
                task: Task::parse(text("task")?.unwrap_or("max_r2"))?.objective(),
                sim_seconds: msg
                    .scalar_f64("seconds")
                    .map_err(|e| e.to_string())?
                    .unwrap_or(DEFAULT_SECONDS),
                ..ObjectiveOptions::default()
            },
        };
        let seconds = objective.sim_seconds;
        if !(seconds.is_finite() && seconds > 0.0 && seconds <= MAX_SECONDS) {
            return Err(format!("seconds = {seconds} must be in (0, {MAX_SECONDS}]"));
        }
        objective.validate().map_err(|e| e.to_string())?;
        Ok(Self {
            base,
            sim,
            objective,
        })
    }

    /// An `EvalRequest` for `params` (rows of `ReflexParams::COUNT` values) that fixes every
    /// setting, so the server's own env model and options play no part.
    pub fn request(&self, seq: u64, params: &[f64]) -> Message {
        let k = (params.len() / ReflexParams::COUNT) as u32;
        let json = |v: &dyn erased_json::Json| v.json();
        Message::new(Kind::EvalRequest, seq)
            .with(
                "params",
                vec![k, ReflexParams::COUNT as u32],
                Data::F64(params.to_vec()),
            )
            // Also for v1 servers that ignore `objective`: the walk length and a task.
            .with(
                "seconds",
                vec![],
                Data::F64(vec![self.objective.sim_seconds]),
            )
            .with_str("task", self.objective.task.name())
            .with_str("model", json(&self.base))
            .with_str("sim", json(&self.sim))
            .with_str("objective", json(&self.objective))
    }

    /// Walk and score one reflex vector (`ReflexParams::COUNT` values).
    pub fn evaluate(&self, reflex: &[f64]) -> Result<(Outcome, Score), String> {
        let mut model = self.base.clone();
        model.reflex = ReflexParams::from_slice(reflex).map_err(|e| e.to_string())?;
        objective::evaluate(&model, &self.sim, &self.objective).map_err(|e| e.to_string())
    }

    /// Walk and score the rows of `params` in parallel, in row order.
    pub fn evaluate_all(&self, params: &[f64]) -> Result<Vec<(Outcome, Score)>, String> {
        params
            .par_chunks(ReflexParams::COUNT)
            .map(|row| self.evaluate(row))
            .collect()
    }
}

mod erased_json {
    /// A setting as compact JSON (serde_json with `float_roundtrip`, so floats come back
    /// bit for bit).
    pub trait Json {
        fn json(&self) -> String;
    }
    impl<T: serde::Serialize> Json for T {
        fn json(&self) -> String {
            serde_json::to_string(self).unwrap_or_default()
        }
    }
}

/// The [`METRIC_NAMES`] row of an outcome (NaN where not available).
pub fn metrics_row(outcome: &Outcome) -> [f64; METRIC_NAMES.len()] {
    let m = outcome.metrics.as_ref();
    let nan = f64::NAN;
    [
        f64::from(u8::from(outcome.fall.is_some())),
        outcome.sim_seconds,
        outcome.distance_m,
        m.map_or(nan, |m| m.speed_mps),
        m.map_or(nan, |m| m.step_length_m),
        m.map_or(nan, |m| m.r2),
        m.map_or(nan, |m| m.collision_fraction),
        m.map_or(nan, |m| m.mos_range_m),
        m.map_or(0.0, |m| f64::from(u8::from(m.steady))),
    ]
}

/// The [`OUTCOME_NAMES`] row of an outcome.
fn outcome_row(o: &Outcome) -> [f64; OUTCOME_NAMES.len()] {
    let nan = f64::NAN;
    let m = o.metrics.as_ref();
    let f = |get: fn(&EpisodeMetrics) -> f64| m.map_or(nan, get);
    [
        o.sim_seconds,
        o.distance_m,
        f64::from(u8::from(m.is_some())),
        f(|m| m.r2),
        f(|m| m.r2_a),
        f(|m| m.r2_lsq),
        f(|m| m.ip_m[0]),
        f(|m| m.ip_m[1]),
        f(|m| m.speed_mps),
        f(|m| m.step_length_m),
        f(|m| m.stride_time_s),
        f(|m| m.collision_fraction),
        f(|m| m.cot_mech),
        f(|m| m.mos_range_m),
        f(|m| f64::from(u8::from(m.steady))),
        f(|m| m.heel_strikes as f64),
    ]
}

/// The outcome of an [`OUTCOME_NAMES`] row, its fall reason and its metrics error.
fn outcome_of(
    row: &[f64],
    fall: Option<FallReason>,
    metrics_error: Option<String>,
) -> Result<Outcome, String> {
    let flag = |v: f64, what: &str| match v {
        0.0 => Ok(false),
        1.0 => Ok(true),
        _ => Err(format!("outcome column {what} = {v} is not 0 or 1")),
    };
    let metrics = if flag(row[2], "has_metrics")? {
        let strikes = row[15];
        if !(strikes >= 0.0 && strikes.fract() == 0.0 && strikes < 2f64.powi(53)) {
            return Err(format!(
                "outcome column heel_strikes = {strikes} is not a count"
            ));
        }
        Some(EpisodeMetrics {
            r2: row[3],
            r2_a: row[4],
            r2_lsq: row[5],
            ip_m: [row[6], row[7]],
            speed_mps: row[8],
            step_length_m: row[9],
            stride_time_s: row[10],
            collision_fraction: row[11],
            cot_mech: row[12],
            mos_range_m: row[13],
            steady: flag(row[14], "steady")?,
            heel_strikes: strikes as usize,
        })
    } else {
        None
    };
    Ok(Outcome {
        sim_seconds: row[0],
        fall,
        distance_m: row[1],
        metrics,
        metrics_error,
    })
}

/// The `EvalReply` of `results` (without its header `seq`; the server sets it).
pub fn reply(results: &[(Outcome, Score)]) -> Message {
    let k = results.len() as u32;
    let outcomes = || results.iter().map(|(o, _)| o);
    let json = |v: Vec<serde_json::Value>| serde_json::Value::Array(v).to_string();
    Message::new(Kind::EvalReply, 0)
        .with(
            "cost",
            vec![k],
            Data::F64(results.iter().map(|(_, s)| s.cost).collect()),
        )
        .with(
            "metrics",
            vec![k, METRIC_NAMES.len() as u32],
            Data::F64(outcomes().flat_map(metrics_row).collect()),
        )
        .with_str("metric_names", METRIC_NAMES.join(","))
        .with(
            "outcome",
            vec![k, OUTCOME_NAMES.len() as u32],
            Data::F64(outcomes().flat_map(outcome_row).collect()),
        )
        .with_str("outcome_names", OUTCOME_NAMES.join(","))
        .with_str(
            "fall",
            json(
                outcomes()
                    .map(|o| serde_json::to_value(&o.fall).unwrap_or_default())
                    .collect(),
            ),
        )
        .with_str(
            "metrics_error",
            json(
                outcomes()
                    .map(|o| serde_json::to_value(&o.metrics_error).unwrap_or_default())
                    .collect(),
            ),
        )
}

/// The `k` outcomes of an `EvalReply`, re-scored with `objective`; checks that the server's
/// costs are the same bits (a different build or version of the objective would show here).
pub fn outcomes_of_reply(
    msg: &Message,
    k: usize,
    objective: &ObjectiveOptions,
) -> Result<Vec<(Outcome, Score)>, String> {
    if msg.kind != Kind::EvalReply {
        return Err(format!("got a {:?} message, expected EvalReply", msg.kind));
    }
    let cost = match msg.field("cost") {
        Some(Field {
            data: Data::F64(v),
            shape,
            ..
        }) if shape == &[k as u32] => v,
        Some(f) => {
            return Err(format!(
                "field \"cost\" has shape {:?}, expected [{k}]",
                f.shape
            ))
        }
        None => return Err(FieldError::Missing("cost".into()).to_string()),
    };
    let (rows, table) = msg
        .f64_rows("outcome", OUTCOME_NAMES.len() as u32)
        .map_err(|e| format!("{e} (a server older than the outcome table?)"))?;
    if rows != k {
        return Err(format!("{rows} outcome rows for {k} candidates"));
    }
    let names = msg.text("outcome_names").map_err(|e| e.to_string())?;
    if names != Some(OUTCOME_NAMES.join(",").as_str()) {
        return Err(format!(
            "outcome columns {names:?} are not {OUTCOME_NAMES:?}"
        ));
    }
    let list = |name: &str| -> Result<Vec<serde_json::Value>, String> {
        let text = msg
            .text(name)
            .map_err(|e| e.to_string())?
            .ok_or_else(|| FieldError::Missing(name.into()).to_string())?;
        match serde_json::from_str::<Vec<serde_json::Value>>(text) {
            Ok(v) if v.len() == k => Ok(v),
            Ok(v) => Err(format!("field {name:?} has {} entries for {k}", v.len())),
            Err(e) => Err(format!("field {name:?}: {e}")),
        }
    };
    let (falls, errors) = (list("fall")?, list("metrics_error")?);
    table
        .chunks(OUTCOME_NAMES.len())
        .zip(falls.into_iter().zip(errors))
        .zip(cost)
        .enumerate()
        .map(|(i, ((row, (fall, error)), &cost))| {
            let fall = serde_json::from_value(fall).map_err(|e| format!("fall[{i}]: {e}"))?;
            let error =
                serde_json::from_value(error).map_err(|e| format!("metrics_error[{i}]: {e}"))?;
            let outcome = outcome_of(row, fall, error).map_err(|e| format!("row {i}: {e}"))?;
            let score = objective::score(&outcome, objective);
            if score.cost.to_bits() != cost.to_bits() {
                return Err(format!(
                    "candidate {i}: the server's cost {cost} is not the cost {} of its outcome \
                     here (another objective version?)",
                    score.cost
                ));
            }
            Ok((outcome, score))
        })
        .collect()
}
