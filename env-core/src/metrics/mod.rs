//! # Gait metrics: pure functions of recorded signals
//!
//! Inputs are plain slices sampled at common time stamps (SI units, docs/metrics.md §1: 2-D
//! sagittal plane, x forward, z up, so the vertical axis called `y` in docs/model.md is `z` here);
//! outputs are plain, serialisable structs. Nothing here knows about the simulator (no module
//! of this crate is imported here): the same functions serve simulated walks and force-plate
//! data. The walker's summary (`sim`) uses them; the analysis of a recorded walk and the
//! protocols that run walkers are one layer up, in [`crate::analysis`].
//!
//! | module | inputs → outputs | docs/metrics.md |
//! |---|---|---|
//! | [`events`] | time, vertical GRF per foot → contacts, touchdowns, lift-offs, heel strikes, single/double support, strides | docs/metrics.md §2.1 |
//! | [`ip`] | CoP relative to CoM, GRF → intersection point and angle R², per single-support phase and pooled | §2.2–§2.6 |
//! | [`collision`] | total GRF, CoM velocity → collision, force and velocity angles, collision fraction | §3 |
//! | [`stability`] | CoM position and velocity, foot points, heel strikes → margin of stability, steadiness | §4 |
//! | [`spatiotemporal`] | events, positions, GRF, velocity → speed, step length, stride time, cadence, mechanical CoT | §3.2, §8 |
//!
//! Every choice that docs/metrics.md §9 lists as **UNVERIFIED** is a named option with the
//! documented default, and its documentation says so. Bad input never panics: it gives a [`MetricsError`]
//! that quotes the offending values.

pub(crate) mod checks;
pub mod collision;
mod error;
pub mod events;
pub mod ip;
mod lad;
pub mod spatiotemporal;
pub mod stability;

pub use collision::*;
pub use error::MetricsError;
pub use events::*;
pub use ip::*;
pub use spatiotemporal::*;
pub use stability::*;
