//! Step-down robustness protocol: model + options → one walk per drop height h = 1, 2, … cm, each
//! with the ground lowered by h beyond an edge placed at a fixed gait event after steady walking
//! → which heights the walker recovered from, and the largest before the first failure.
//! docs/metrics.md §6 (Haeufle et al. 2018; Schreff et al. 2022: the reflex model recovers 3 cm).
//!
//! Until the edge is placed the ground is flat whatever the drop, so every height shares one
//! walk up to the edge (the approach) and each trial continues a copy of its state with its own
//! drop: a trial costs the walk-on after the edge, not the 10 s before it too. The trials run in
//! parallel (rayon); results come back in height order and each trial is deterministic, so the
//! report does not depend on the thread count, and it equals that of independent walks per
//! height (tested).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::body::Leg;
use crate::error::ModelError;
use crate::progress::{Progress, Silent};
use crate::sim::{dynamics, FallReason, State, StepDownAt, Terrain};
use crate::{Model, SimOptions, Status, Walker};

/// Options of the protocol (docs/metrics.md §6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StepDownOptions {
    /// Largest drop tried (m, positive = down); default 0.10.
    pub max_height: f64,
    /// Height increment (m); default 0.01 **\[paper\]**.
    pub increment: f64,
    /// The edge is placed at `leg`'s first touchdown after this time (s); default 10 s, when the
    /// default gait has long been steady (docs/model.md §8.5; docs/metrics.md §6 step 2).
    pub drop_after_s: f64,
    /// The leg whose touchdown places the edge; the other leg meets the drop (default left).
    pub leg: Leg,
    /// Gap between that foot's toe and the edge (m); default 0.05.
    pub margin: f64,
    /// Walking time after the edge is placed that counts as recovered (s); default 10 s
    /// (**UNVERIFIED**: the walk-on criterion, docs/metrics.md §6 step 3).
    pub walk_on_s: f64,
}

impl Default for StepDownOptions {
    fn default() -> Self {
        Self {
            max_height: 0.10,
            increment: 0.01,
            drop_after_s: 10.0,
            leg: Leg::Left,
            margin: 0.05,
            walk_on_s: 10.0,
        }
    }
}

impl StepDownOptions {
    /// The heights tried: `increment`, 2·`increment`, … up to `max_height` (m).
    pub fn heights(&self) -> Result<Vec<f64>, ModelError> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ModelError::Options(format!(
                    "step-down {name} = {v} must be positive and finite"
                )))
            }
        };
        positive("max_height", self.max_height)?;
        positive("increment", self.increment)?;
        positive("walk_on_s", self.walk_on_s)?;
        if !(self.drop_after_s.is_finite() && self.drop_after_s >= 0.0) {
            return Err(ModelError::Options(format!(
                "step-down drop_after_s = {} must be finite and >= 0",
                self.drop_after_s
            )));
        }
        let n = (self.max_height / self.increment + 1e-9).floor() as usize;
        if n == 0 || n > 1000 {
            return Err(ModelError::Options(format!(
                "step-down max_height = {} with increment = {} gives {n} trials (1 to 1000)",
                self.max_height, self.increment
            )));
        }
        Ok((1..=n).map(|k| k as f64 * self.increment).collect())
    }
}

/// One drop height's walk.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepDownTrial {
    /// Drop height (m, positive = down).
    pub height_m: f64,
    /// No fall for `walk_on_s` after the edge was placed.
    pub recovered: bool,
    /// When the edge was placed (s); `None` if the walker fell before.
    pub edge_time_s: Option<f64>,
    /// Why the walk stopped, if it did.
    pub fall_reason: Option<FallReason>,
    /// Simulated time at the end of the walk (s).
    pub sim_seconds: f64,
}

/// The outcome of the protocol (`vpp stepdown --json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepDownReport {
    /// The largest height recovered before the first failure (m); 0 when the first fails.
    pub max_recovered_m: f64,
    /// The smallest height that was not recovered (m), if any.
    pub first_failure_m: Option<f64>,
    /// Heights above the first failure that were recovered anyway: the result need not be
    /// monotonic (docs/metrics.md §6 step 4).
    pub recovered_above_failure_m: Vec<f64>,
    /// Every trial, in height order.
    pub trials: Vec<StepDownTrial>,
    /// The options used.
    pub options: StepDownOptions,
    /// Wall-clock time of the protocol (s).
    pub wall_seconds: f64,
}

/// Runs the step-down protocol of docs/metrics.md §6 for `model` with `sim` (whose terrain is
/// replaced; nothing is recorded). All heights up to `max_height` are tried, in parallel.
pub fn stepdown(
    model: &Model,
    sim: &SimOptions,
    options: &StepDownOptions,
) -> Result<StepDownReport, ModelError> {
    stepdown_with(model, sim, options, &Silent)
}

/// [`stepdown`], reporting each finished height to `progress` (phase "step-down heights").
pub fn stepdown_with(
    model: &Model,
    sim: &SimOptions,
    options: &StepDownOptions,
    progress: &dyn Progress,
) -> Result<StepDownReport, ModelError> {
    let started = std::time::Instant::now();
    let heights = options.heights()?;
    progress.phase("step-down heights", heights.len() as u64);
    let approach = Approach::walk(model, sim, options)?;
    let trials = heights
        .par_iter()
        .map(|&h| {
            let t = approach.trial(model, sim, options, h);
            progress.advance(1);
            t
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(report(trials, options, started))
}

/// The protocol of docs/metrics.md §6 as the paper runs it: heights in order, one after the
/// other, stopping at the first failure (so a gait that recovers k cm costs k + 1 walks instead
/// of all of them). `max_recovered_m` and `first_failure_m` equal [`stepdown`]'s;
/// `recovered_above_failure_m` is empty because nothing above the failure is tried.
pub fn stepdown_to_first_failure(
    model: &Model,
    sim: &SimOptions,
    options: &StepDownOptions,
) -> Result<StepDownReport, ModelError> {
    let started = std::time::Instant::now();
    let heights = options.heights()?;
    let approach = Approach::walk(model, sim, options)?;
    let mut trials = Vec::new();
    for h in heights {
        let t = approach.trial(model, sim, options, h)?;
        let failed = !t.recovered;
        trials.push(t);
        if failed {
            break;
        }
    }
    Ok(report(trials, options, started))
}

/// The report of `trials` (in height order).
fn report(
    trials: Vec<StepDownTrial>,
    options: &StepDownOptions,
    started: std::time::Instant,
) -> StepDownReport {
    let first_failure = trials.iter().position(|t| !t.recovered);
    let max_recovered = match first_failure {
        Some(0) => 0.0,
        Some(k) => trials[k - 1].height_m,
        None => trials.last().map_or(0.0, |t| t.height_m),
    };
    let above = first_failure.map_or(Vec::new(), |k| {
        trials[k..]
            .iter()
            .filter(|t| t.recovered)
            .map(|t| t.height_m)
            .collect()
    });
    StepDownReport {
        max_recovered_m: max_recovered,
        first_failure_m: first_failure.map(|k| trials[k].height_m),
        recovered_above_failure_m: above,
        trials,
        options: *options,
        wall_seconds: started.elapsed().as_secs_f64(),
    }
}

/// Longest wait for the edge-placing touchdown after `drop_after_s` (s): a walker that takes no
/// step for this long has stopped walking.
const EDGE_WAIT_S: f64 = 5.0;

/// The options of a trial with a drop of `height`: `sim` with the step-down terrain, unrecorded.
fn trial_options(sim: &SimOptions, options: &StepDownOptions, height: f64) -> SimOptions {
    SimOptions {
        record_interval: None,
        terrain: Terrain::StepDown {
            height,
            at: StepDownAt::TouchdownAfter {
                time: options.drop_after_s,
                leg: options.leg,
                margin: options.margin,
            },
        },
        ..sim.clone()
    }
}

/// The walk up to the edge that every height shares (docs/metrics.md §6 steps 2-3).
enum Approach {
    /// The edge was placed; `state` is the walk at `edge_time`, the end of the 10 ms chunk
    /// that placed it, with every point of the body still short of the edge.
    Edge { state: Box<State>, edge_time: f64 },
    /// No edge: the walker fell, stopped or took no step in time; every height ends so.
    None(StepDownTrial),
    /// The edge was placed but a point of the body had passed it by the end of the chunk, so
    /// the drop may already have acted: each height walks on its own from the start.
    Independent,
}

impl Approach {
    /// Walks `model` with a drop of 0 until the edge is placed (the drop is not read before).
    fn walk(
        model: &Model,
        sim: &SimOptions,
        options: &StepDownOptions,
    ) -> Result<Self, ModelError> {
        let mut walker = Walker::new(model.clone(), trial_options(sim, options, 0.0))?;
        let Some(edge_time) = walk_to_edge(&mut walker, options) else {
            return Ok(Self::None(outcome(&walker, 0.0, None)));
        };
        let edge = walker.state().ground.edge_x.unwrap_or(f64::INFINITY);
        let x = &walker.state().x;
        let kin = walker
            .plant()
            .skeleton
            .kinematics(&dynamics::q_of(x), &dynamics::qd_of(x));
        Ok(if kin.pos.iter().all(|p| p.x < edge) {
            Self::Edge {
                state: Box::new(walker.state().clone()),
                edge_time,
            }
        } else {
            Self::Independent
        })
    }

    /// The trial with a drop of `height` (docs/metrics.md §6 step 3).
    fn trial(
        &self,
        model: &Model,
        sim: &SimOptions,
        options: &StepDownOptions,
        height: f64,
    ) -> Result<StepDownTrial, ModelError> {
        let mut walker = Walker::new(model.clone(), trial_options(sim, options, height))?;
        let edge_time = match self {
            Self::None(t) => {
                return Ok(StepDownTrial {
                    height_m: height,
                    ..t.clone()
                })
            }
            Self::Edge { state, edge_time } => {
                let mut state = (**state).clone();
                state.ground.drop = height;
                walker.set_state(state)?;
                Some(*edge_time)
            }
            Self::Independent => walk_to_edge(&mut walker, options),
        };
        if let Some(t) = edge_time {
            walker.advance(t + options.walk_on_s - walker.state().time);
        }
        Ok(outcome(&walker, height, edge_time))
    }
}

/// Walks `drop_after_s`, then in 10 ms chunks until the edge is placed; the time at the end of
/// the chunk that placed it, or `None` if the walker stopped or took no step within
/// [`EDGE_WAIT_S`].
fn walk_to_edge(walker: &mut Walker, options: &StepDownOptions) -> Option<f64> {
    walker.advance(options.drop_after_s);
    let give_up = options.drop_after_s + EDGE_WAIT_S;
    while walker.state().ground.edge_x.is_none()
        && *walker.status() == Status::Running
        && walker.state().time < give_up
    {
        walker.advance(0.01);
    }
    walker.state().ground.edge_x.map(|_| walker.state().time)
}

/// The trial record of a walk that ended (or walked on) after an edge placed at `edge_time`.
fn outcome(walker: &Walker, height: f64, edge_time: Option<f64>) -> StepDownTrial {
    let fall_reason = match walker.status() {
        Status::Running => None,
        Status::Stopped(r) => Some(r.clone()),
    };
    StepDownTrial {
        height_m: height,
        recovered: edge_time.is_some() && fall_reason.is_none(),
        edge_time_s: edge_time,
        fall_reason,
        sim_seconds: walker.state().time,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shared approach changes nothing: every trial equals an independent walk of its
    /// height from the start, field for field (the default gait over a short protocol, heights
    /// it recovers and heights it fails).
    #[test]
    fn trials_continuing_the_shared_approach_equal_independent_walks() {
        let model = Model::default();
        let sim = SimOptions::default();
        let options = StepDownOptions {
            max_height: 0.06,
            drop_after_s: 3.0,
            walk_on_s: 3.0,
            ..Default::default()
        };
        let shared = Approach::walk(&model, &sim, &options).unwrap();
        assert!(
            matches!(shared, Approach::Edge { .. }),
            "no shared approach"
        );
        let mut outcomes = Vec::new();
        for h in options.heights().unwrap() {
            let a = shared.trial(&model, &sim, &options, h).unwrap();
            let b = Approach::Independent
                .trial(&model, &sim, &options, h)
                .unwrap();
            assert_eq!(a, b, "height {h}");
            outcomes.push(a.recovered);
        }
        assert!(
            outcomes.contains(&true) && outcomes.contains(&false),
            "{outcomes:?}"
        );
    }
}
