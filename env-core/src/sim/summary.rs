//! Gait summary of a run: fall status and the spatiotemporal numbers the paper reports (speed,
//! step length, stride time), computed from the walker's own touchdown events.
//!
//! Touchdown here is the kinematic leg contact (heel or ball on the ground, docs/model.md §2.2), exact to
//! one integration step. The GRF-threshold gait events of docs/metrics.md §1 are
//! `metrics::detect_gait_events`, applied to a recorded walk by `analysis`.

use serde::{Deserialize, Serialize};

use super::{dynamics, FallReason, Status, Walker};
use crate::body::{Leg, Point};
use crate::metrics;

impl From<Leg> for metrics::Foot {
    /// The metrics' name of the simulator's leg. It lives here, in the simulator, because the
    /// metrics know nothing of the simulator (they serve force-plate data too).
    fn from(leg: Leg) -> Self {
        match leg {
            Leg::Left => metrics::Foot::Left,
            Leg::Right => metrics::Foot::Right,
        }
    }
}

/// Analysis window: the last 10 s of the run, or the whole run if it is shorter.
pub const WINDOW_SECONDS: f64 = 10.0;

/// Summary of one run (the `vpp simulate --json` object).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GaitSummary {
    /// The walker stopped early.
    pub fell: bool,
    /// Why, if it did.
    pub fall_reason: Option<FallReason>,
    /// Simulated time (s).
    pub sim_seconds: f64,
    /// Forward hip travel over the run (m).
    pub distance_m: f64,
    /// Mean hip speed between the first and last left touchdown of the window (m/s).
    pub speed_mps: Option<f64>,
    /// Mean step length in the window, ankle to ankle at touchdown, positive when the landing
    /// foot is ahead ([`crate::metrics::step_lengths`]) (m).
    pub step_length_m: Option<f64>,
    /// Mean time between touchdowns of the same leg in the window (s).
    pub stride_time_s: Option<f64>,
    /// Touchdowns in the window (both legs).
    pub touchdowns: usize,
    /// Start of the analysis window (s).
    pub window_start_s: f64,
    /// Wall-clock time of the run (s).
    pub wall_seconds: f64,
    /// Simulated seconds per wall-clock second.
    pub realtime_factor: f64,
}

impl GaitSummary {
    /// Summarise a walker after a run that took `wall_seconds`.
    pub fn of(w: &Walker, wall_seconds: f64) -> Self {
        let t_end = w.state().time;
        let window_start = (t_end - WINDOW_SECONDS).max(0.0);
        let tds: Vec<_> = w
            .events()
            .iter()
            .filter(|e| e.touchdown && e.time >= window_start)
            .collect();
        // The touchdowns as metrics events indexing the per-event ankle and hip positions, so
        // the spatiotemporal formulas are those of `metrics` (docs/metrics.md §8).
        let strikes: Vec<metrics::GaitEvent> = tds
            .iter()
            .enumerate()
            .map(|(index, e)| metrics::GaitEvent {
                foot: e.leg.into(),
                index,
                time: e.time,
            })
            .collect();
        let ankle = |leg: Leg| -> Vec<f64> { tds.iter().map(|e| e.ankle_x[leg.index()]).collect() };
        let steps = metrics::step_lengths(&strikes, &ankle(Leg::Left), &ankle(Leg::Right))
            .unwrap_or_default();
        let left: Vec<_> = strikes
            .iter()
            .filter(|e| e.foot == metrics::Foot::Left)
            .collect();
        let (speed, stride) = match (left.first(), left.last()) {
            (Some(&&a), Some(&&b)) if left.len() >= 2 => {
                let strides: Vec<_> = left
                    .windows(2)
                    .map(|p| metrics::Stride {
                        start: *p[0],
                        end: *p[1],
                    })
                    .collect();
                let hip = [tds[a.index].hip_x, tds[b.index].hip_x];
                (
                    metrics::average_speed(&[a.time, b.time], &hip).ok(),
                    metrics::mean_stride_time(&strides).ok(),
                )
            }
            _ => (None, None),
        };
        let x = &w.state().x;
        let kin = w
            .plant()
            .skeleton
            .kinematics(&dynamics::q_of(x), &dynamics::qd_of(x));
        let (q0, _) = crate::body::initial_coordinates(&w.model().initial);
        let kin0 = w.plant().skeleton.kinematics(&q0, &q0);
        let fall_reason = match w.status() {
            Status::Running => None,
            Status::Stopped(r) => Some(r.clone()),
        };
        Self {
            fell: fall_reason.is_some(),
            fall_reason,
            sim_seconds: t_end,
            distance_m: kin.pos(Point::Hip).x - kin0.pos(Point::Hip).x,
            speed_mps: speed,
            step_length_m: (!steps.is_empty())
                .then(|| steps.iter().sum::<f64>() / steps.len() as f64),
            stride_time_s: stride,
            touchdowns: tds.len(),
            window_start_s: window_start,
            wall_seconds,
            realtime_factor: if wall_seconds > 0.0 {
                t_end / wall_seconds
            } else {
                f64::INFINITY
            },
        }
    }
}
