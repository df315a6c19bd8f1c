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

/// Path of a test vector under the repository's `tests/fixtures/` (see its README for the
/// source of each file).
pub fn fixture_path(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures")
        .join(name)
}

/// A JSON test vector of `tests/fixtures/`, parsed; panics with the path on any error.
pub fn fixture<T: serde::de::DeserializeOwned>(name: &str) -> T {
    let path = fixture_path(name);
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("fixture {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("fixture {}: {e}", path.display()))
}
