//! Evaluation of reflex parameter sets for distributed CMA-ES: (base model, K reflex vectors,
//! simulation options, objective) → K walks' outcomes and staged costs, and the `eval` request
//! and reply messages that carry them (`PROTOCOL.md`, kinds 7 and 8).
//!
//! The cost is env-core's own staged objective (`optimize::objective`, docs/metrics.md §5.2), so a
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
        self.request_of(Kind::EvalRequest, seq, params)
    }

    /// A request of `kind` with `params` and every setting (the fields of an `EvalRequest`).
    pub(crate) fn request_of(&self, kind: Kind, seq: u64, params: &[f64]) -> Message {
        let k = (params.len() / ReflexParams::COUNT) as u32;
        let json = |v: &dyn erased_json::Json| v.json();
        Message::new(kind, seq)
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

pub(crate) mod erased_json {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The settings of an eval request with `fields` (text or f64 scalars) and no candidates.
    fn settings(fields: &[(&str, &str)], seconds: Option<f64>) -> Result<EvalSettings, String> {
        let mut m = Message::new(Kind::EvalRequest, 1).with(
            "params",
            vec![0, ReflexParams::COUNT as u32],
            Data::F64(vec![]),
        );
        for (name, text) in fields {
            m = m.with_str(name, *text);
        }
        if let Some(s) = seconds {
            m.push("seconds", vec![], Data::F64(vec![s]));
        }
        EvalSettings::of_request(&m, &Model::default(), &SimOptions::default())
    }

    fn objective(json: &str) -> Result<ObjectiveOptions, String> {
        settings(&[("objective", json)], None).map(|s| s.objective)
    }

    /// The rules of PROTOCOL.md "Eval settings" for the `objective` JSON.
    #[test]
    fn objective_json_is_decoded_as_protocol_md_says() {
        // Absent keys take ObjectiveOptions' defaults (min_r2 over 20 s), not `task`/`seconds`.
        let o = settings(&[("objective", "{}"), ("task", "max_r2")], Some(12.0))
            .expect("{} is valid")
            .objective;
        assert_eq!(o, ObjectiveOptions::default());
        assert_eq!((o.task, o.sim_seconds), (objective::Task::MinR2, 20.0));
        // `task` is an object, never a bare string.
        let e = objective(r#"{"task": "max_r2"}"#).unwrap_err();
        assert!(e.contains("field \"objective\""), "{e}");
        // max_r2 and speed need target_speed (finite, > 0); min_r2 and cot take nothing.
        for task in ["max_r2", "speed"] {
            let e = objective(&format!(r#"{{"task": {{"task": "{task}"}}}}"#)).unwrap_err();
            assert!(e.contains("target_speed"), "{task}: {e}");
            let e = objective(&format!(
                r#"{{"task": {{"task": "{task}", "target_speed": -1}}}}"#
            ))
            .unwrap_err();
            assert!(e.contains("target_speed"), "{task}: {e}");
        }
        let o = objective(r#"{"task": {"task": "max_r2", "target_speed": 1.3}}"#).expect("max_r2");
        assert_eq!(o.task, objective::Task::MaxR2 { target_speed: 1.3 });
        for (json, task) in [
            ("min_r2", objective::Task::MinR2),
            ("cot", objective::Task::Cot),
        ] {
            let o = objective(&format!(r#"{{"task": {{"task": "{json}"}}}}"#)).expect(json);
            assert_eq!(o.task, task);
        }
        // Other keys inside the task object are ignored; unknown top-level keys are errors.
        let o = objective(r#"{"task": {"task": "cot", "target_speed": 2}}"#).expect("ignored");
        assert_eq!(o.task, objective::Task::Cot);
        assert!(objective(r#"{"seconds": 10}"#).is_err());
        assert!(objective(r#"{"analysis": {"skip": 1}}"#).is_err());
        // `analysis` keys default one by one; `mos` and `steadiness` need all of theirs.
        let o = objective(r#"{"analysis": {"skip_seconds": 4}}"#).expect("partial analysis");
        assert_eq!(o.analysis.skip_seconds, 4.0);
        assert_eq!(
            o.analysis.contact_threshold,
            ObjectiveOptions::default().analysis.contact_threshold
        );
        assert!(objective(r#"{"analysis": {"mos": {"leg_length": 1}}}"#).is_err());
        assert!(objective(r#"{"analysis": {"steadiness": {"max_range": 0.01}}}"#).is_err());
        // estimator and speed_window spellings.
        let o = objective(r#"{"estimator": "least_squares", "speed_window": [0.5, 2]}"#)
            .expect("estimator, window");
        assert_eq!(o.estimator, objective::R2Estimator::LeastSquares);
        assert_eq!(o.speed_window, Some([0.5, 2.0]));
        assert!(objective(r#"{"speed_window": [2, 1]}"#).is_err());
    }

    /// The walk must be longer than the analysis skip (5 s by default) and at most 600 s.
    #[test]
    fn seconds_must_exceed_the_analysis_skip() {
        let e = settings(&[], Some(5.0)).unwrap_err();
        assert_eq!(
            e,
            "invalid option sim_seconds = 5 (skip_seconds 5): must be finite and longer than \
             the skipped start"
        );
        assert!(settings(&[], Some(5.5)).is_ok());
        assert!(settings(&[], Some(600.5)).unwrap_err().contains("600"));
        let o = settings(&[], None).expect("defaults").objective;
        assert_eq!(
            (o.sim_seconds, o.task),
            (DEFAULT_SECONDS, Task::MaxR2.objective())
        );
        // With `objective`, `seconds` and `task` are not read (not even type-checked).
        let m = Message::new(Kind::EvalRequest, 1)
            .with("seconds", vec![], Data::I64(vec![3]))
            .with_str("task", "nonsense")
            .with_str("objective", "{}");
        assert!(EvalSettings::of_request(&m, &Model::default(), &SimOptions::default()).is_ok());
    }
}
