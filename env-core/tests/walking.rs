//! Walking gate (issue: "with default parameters the walker walks 20 s on flat ground").

mod common;

use env_core::{Model, SimOptions, Walker};

#[test]
fn default_model_walks_20_s_at_the_papers_gait() {
    let s = common::walk(SimOptions::default(), 20.0);
    assert!(!s.fell, "fell: {:?}", s.fall_reason);
    let speed = s.speed_mps.unwrap();
    let step = s.step_length_m.unwrap();
    let stride = s.stride_time_s.unwrap();
    eprintln!("default gait 10-20 s: {speed:.4} m/s, step {step:.4} m, stride {stride:.4} s");
    // The paper's default gait is 1.36 m/s with 0.77 m steps (Schreff et al.); the
    // decoding's prototype (docs/model.md §8.5) walked 1.364 m/s, 0.767 m, 1.163 s. Allow 2 % for the window definition.
    assert!(common::rel(speed, 1.36) < 0.02, "speed {speed}");
    assert!(common::rel(step, 0.77) < 0.02, "step length {step}");
    assert!(common::rel(stride, 1.163) < 0.02, "stride {stride}");
}

#[test]
fn same_inputs_give_bit_identical_runs() {
    let run = || {
        let mut w = Walker::new(Model::default(), SimOptions::default()).unwrap();
        w.advance(1.5);
        (w.state().x, w.trajectory().clone())
    };
    let (a, ta) = run();
    let (b, tb) = run();
    assert_eq!(a.as_slice(), b.as_slice());
    // Compare through JSON: the CoP channels hold NaN while a foot is unloaded (NaN != NaN).
    assert!(ta.len() > 1000);
    assert_eq!(
        serde_json::to_string(&ta).unwrap(),
        serde_json::to_string(&tb).unwrap()
    );
}

#[test]
fn bad_parameters_are_rejected_with_the_offending_value() {
    let mut m = Model::default();
    m.reflex.g_sol = f64::NAN;
    let err = Walker::new(m, SimOptions::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("g_sol") && err.contains("NaN"), "{err}");
    let mut m = Model::default();
    m.body.hat_mass = -1.0;
    assert!(Walker::new(m, SimOptions::default())
        .unwrap_err()
        .to_string()
        .contains("hat_mass"));
    let err = Walker::new(
        Model::default(),
        SimOptions {
            step: 0.0,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(err.to_string().contains("step"), "{err}");
}

#[test]
fn a_walker_pushed_to_fall_stops_with_a_reason_and_never_panics() {
    // Full flexor drive on every muscle: the walker collapses; the run must stop cleanly.
    let mut w = Walker::new(Model::default(), SimOptions::default()).unwrap();
    let mut hook = |s: &mut [f64; 14], _: &env_core::sim::State| s.fill(1.0);
    let status = w.advance_with(5.0, Some(&mut hook)).clone();
    assert!(matches!(status, env_core::Status::Stopped(_)), "{status:?}");
    assert!(w.state().x.iter().all(|v| v.is_finite()));
    let before = w.state().time;
    w.advance(1.0);
    assert_eq!(w.state().time, before, "a stopped walker does not advance");
}

#[test]
fn non_finite_stimulations_from_a_hook_are_clipped_not_propagated() {
    let mut w = Walker::new(Model::default(), SimOptions::default()).unwrap();
    let mut hook = |s: &mut [f64; 14], _: &env_core::sim::State| s[3] = f64::NAN;
    w.advance_with(0.2, Some(&mut hook));
    assert!(w.state().x.iter().all(|v| v.is_finite()));
    assert!(w
        .state()
        .stimulation
        .iter()
        .all(|v| (0.01..=1.0).contains(v)));
}

#[test]
fn trajectory_exports_to_csv_and_json_with_one_row_per_sample() {
    let mut w = Walker::new(Model::default(), SimOptions::default()).unwrap();
    w.advance(0.05);
    let dir = std::env::temp_dir().join(format!("vpp-traj-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (csv, json) = (dir.join("t.csv"), dir.join("t.json"));
    w.trajectory().save(&csv).unwrap();
    w.trajectory().save(&json).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let header = env_core::Trajectory::csv_header();
    assert_eq!(lines[0].split(',').count(), header.len());
    assert_eq!(lines.len() - 1, w.trajectory().len());
    assert!(lines[1..]
        .iter()
        .all(|l| l.split(',').count() == header.len()));
    let parsed: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(
        parsed["time"].as_array().unwrap().len(),
        w.trajectory().len()
    );
    assert!(
        w.trajectory().save(&dir.join("t.txt")).is_err(),
        "unknown extension is an error"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn rigid_thigh_substitute_also_walks() {
    // docs/model.md §8.5: the rigid-thigh substitute walks too, at a different gait.
    let mut m = Model::default();
    m.body.thigh = env_core::params::ThighModel::RigidThigh;
    let s = Walker::new(
        m,
        SimOptions {
            record_interval: None,
            ..SimOptions::default()
        },
    )
    .unwrap()
    .run(20.0);
    eprintln!("rigid thigh: {s:?}");
    assert!(!s.fell, "{:?}", s.fall_reason);
}
