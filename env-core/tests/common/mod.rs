//! Shared helpers of the integration tests.
#![allow(dead_code)]

use env_core::sim::{FallCriteria, Subsystems};
use env_core::{GaitSummary, Model, SimOptions, Walker};

/// Walk the default model for `seconds` with `options` (nothing recorded).
pub fn walk(options: SimOptions, seconds: f64) -> GaitSummary {
    let options = SimOptions {
        record_interval: None,
        ..options
    };
    Walker::new(Model::default(), options)
        .expect("valid model")
        .run(seconds)
}

/// The passive skeleton: no muscles, contact or joint limits, and no fall detection.
pub fn passive(options: SimOptions) -> SimOptions {
    SimOptions {
        subsystems: Subsystems {
            muscles: false,
            contact: false,
            joint_limits: false,
        },
        fall: FallCriteria {
            min_hip_height: f64::NEG_INFINITY,
            non_foot_contact: false,
            joint_ranges: false,
        },
        ..options
    }
}

/// Relative difference |a − b|/|b|.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}
