//! # Gait metrics: pure functions of recorded signals
//!
//! Inputs are plain slices sampled at common time stamps (SI units, metrics-spec §1: 2-D
//! sagittal plane, x forward, z up, so the vertical axis called `y` in model-spec is `z` here);
//! outputs are plain, serialisable structs. Nothing here knows about the simulator: the same
//! functions serve simulated walks and force-plate data.
//!
//! | module | inputs → outputs | spec |
//! |---|---|---|
//! | [`events`] | time, vertical GRF per foot → contacts, touchdowns, lift-offs, heel strikes, single/double support, strides | metrics-spec §2.1 |
//! | [`ip`] | CoP relative to CoM, GRF → intersection point and angle R², per single-support phase and pooled | §2.2–§2.6 |
//! | [`collision`] | total GRF, CoM velocity → collision, force and velocity angles, collision fraction | §3 |
//! | [`stability`] | CoM position and velocity, foot points, heel strikes → margin of stability, steadiness | §4 |
//! | [`spatiotemporal`] | events, positions, GRF, velocity → speed, step length, stride time, cadence, mechanical CoT | §3.2, §8 |
//! | [`gait`] | a recorded [`Trajectory`](crate::sim::Trajectory) + model → all of the above per stride and over the steady window | §1–§4, §8 |
//! | [`observer`] | model + options + callbacks → a walk reporting each stride's metrics as it completes | design.md |
//! | [`stepdown`] | model + options → one walk per drop height, the largest height recovered | §6 |
//!
//! Every choice that metrics-spec marks **UNVERIFIED** is a named option whose default is the
//! spec's, and its documentation says so. Bad input never panics: it gives a [`MetricsError`]
//! that quotes the offending values.

mod checks;
pub mod collision;
mod error;
pub mod events;
pub mod gait;
pub mod ip;
mod lad;
pub mod observer;
pub mod spatiotemporal;
pub mod stability;
pub mod stepdown;

pub use collision::*;
pub use error::MetricsError;
pub use events::*;
pub use gait::{analyze, body_weight, gait_events, AnalysisOptions, GaitMetrics, StrideMetrics};
pub use ip::*;
pub use observer::{simulate_with_metrics, Episode, MetricsObserver};
pub use spatiotemporal::*;
pub use stability::*;
pub use stepdown::{stepdown, StepDownOptions, StepDownReport, StepDownTrial};
